"""Benchmark: command-line latency against the bare imports it cannot avoid, in one run.

    .venv/bin/python tests/bench/bench_cli.py [--rounds N]

Every process is started fresh (wall time of the whole process, as a user sees it). The floors
are measured first; then each round runs every command once, in the same order, so each ratio
compares processes started seconds apart under the same machine load. Reported per ratio: the
median over rounds and the range (min-max) of the per-round ratios; the load average before and
after.

Targets (issue 17):
- `mountopt --help` ≤ 1.5 × `python -c "import numpy"`
- `mountopt modes problems/paper_16dof.yaml --json --no-plots` ≤ 1.3 × the bare imports it
  needs, `python -c "import numpy, scipy.linalg, yaml, pydantic"`
- `mountopt modes problems/paper_16dof.yaml` (with plots) ≤ 2.5 × the same bare imports, and
  its table printed before the plots are drawn (time to the table's header line, measured on
  the process's stdout)
- BLAS threads: `mountopt respond problems/paper_16dof.yaml --json --no-plots` as shipped
  (pinned to one thread) against OPENBLAS_NUM_THREADS=2 (OpenBLAS's default on two cores).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
MOUNTOPT = str(Path(PYTHON).parent / "mountopt")
PAPER = str(ROOT / "problems" / "paper_16dof.yaml")
TABLE_HEADER = " #      Hz"


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env.update(extra)
    return env


CPU: dict[str, list[float]] = {}  # user + system CPU seconds per command, less load-sensitive


def timed(cmd: list[str], env=None, first_line: str | None = None) -> tuple[float, float | None]:
    """(wall seconds, seconds until a stdout line starting with `first_line` appeared); the
    process's user + system CPU time is appended to CPU[' '.join(cmd)]."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env or _env(), cwd=ROOT)
    seen = None
    for line in proc.stdout:
        if seen is None and first_line is not None and line.startswith(first_line):
            seen = time.perf_counter() - t0
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    CPU.setdefault(" ".join(cmd) + repr(sorted((env or {}).items())), []).append(
        usage.ru_utime + usage.ru_stime)
    return wall, seen


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=7)
    rounds = parser.parse_args().rounds
    out = tempfile.mkdtemp(prefix="bench_cli_")
    commands = {
        "floor: python -c 'import numpy'": [PYTHON, "-c", "import numpy"],
        "floor: python -c 'import numpy, scipy.linalg, yaml, pydantic'":
            [PYTHON, "-c", "import numpy, scipy.linalg, yaml, pydantic"],
        "mountopt --help": [MOUNTOPT, "--help"],
        "mountopt modes --json --no-plots": [MOUNTOPT, "modes", PAPER, "--json", "--no-plots",
                                             "--out", out],
        "mountopt modes (plots)": [MOUNTOPT, "modes", PAPER, "--out", out],
        "respond --no-plots, BLAS pinned (as shipped)": [MOUNTOPT, "respond", PAPER, "--json",
                                                         "--no-plots", "--out", out],
        "respond --no-plots, OPENBLAS_NUM_THREADS=2": [MOUNTOPT, "respond", PAPER, "--json",
                                                       "--no-plots", "--out", out],
    }
    envs = {"respond --no-plots, OPENBLAS_NUM_THREADS=2": _env(OPENBLAS_NUM_THREADS="2")}
    names = list(commands)
    floors = names[:2]
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min) at start; "
          f"{rounds} rounds")
    for name in names:  # warm-up: page cache, .pyc files
        timed(commands[name], envs.get(name))
    t: dict[str, list[float]] = {n: [] for n in names}
    table_at: list[float] = []
    # the floors first, alone
    for _ in range(rounds):
        for name in floors:
            t[name].append(timed(commands[name])[0])
    print("\nfloors (measured first, s): " + "; ".join(
        f"{n.removeprefix('floor: ')} median {statistics.median(t[n]):.3f} "
        f"[{min(t[n]):.3f}-{max(t[n]):.3f}]" for n in floors))
    for name in floors:
        t[name].clear()
    CPU.clear()
    for _ in range(rounds):
        for name in names:
            header = TABLE_HEADER if name == "mountopt modes (plots)" else None
            wall, seen = timed(commands[name], envs.get(name), header)
            t[name].append(wall)
            if header:
                table_at.append(seen if seen is not None else float("nan"))
    print("\nwall time per command (s): median [min-max] over rounds")
    for name in names:
        print(f"  {name:<62} {statistics.median(t[name]):.3f} "
              f"[{min(t[name]):.3f}-{max(t[name]):.3f}]")
    print(f"  modes (plots): table printed after {statistics.median(table_at):.3f} s "
          f"[{min(table_at):.3f}-{max(table_at):.3f}] of "
          f"{statistics.median(t['mountopt modes (plots)']):.3f} s")

    numpy_floor, bare = floors
    cpu = {name: CPU[" ".join(commands[name]) + repr(sorted((envs.get(name) or {}).items()))]
           for name in names}

    def ratio(a: str, b: str, target: float | None) -> None:
        r = [x / y for x, y in zip(t[a], t[b], strict=True)]
        c = [x / y for x, y in zip(cpu[a], cpu[b], strict=True)]
        verdict = "" if target is None else (
            f"  target <= {target:g}: {'met' if statistics.median(r) <= target else 'NOT met'}")
        print(f"  {a} / {b.removeprefix('floor: ')}: wall median {statistics.median(r):.2f} "
              f"[{min(r):.2f}-{max(r):.2f}]{verdict}; CPU time median "
              f"{statistics.median(c):.2f} [{min(c):.2f}-{max(c):.2f}]")

    print("\nratios per round: median [min-max] (the targets are on wall time)")
    ratio("mountopt --help", numpy_floor, 1.5)
    ratio("mountopt modes --json --no-plots", bare, 1.3)
    ratio("mountopt modes (plots)", bare, 2.5)
    ratio("respond --no-plots, OPENBLAS_NUM_THREADS=2",
          "respond --no-plots, BLAS pinned (as shipped)", None)
    print(f"\nload average at end: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")


if __name__ == "__main__":
    main()
