"""Benchmark: the cost of `modes`'s plots, `mountopt modes` against `mountopt modes --no-plots`
on the paper case, in one run.

    .venv/bin/python tests/bench/bench_plots.py [--rounds N] [--before DIR]

`python -m mountopt` is run from the checkout's root, so it runs that checkout's code;
`--before DIR` times another checkout of the project (e.g. a `git worktree` of main) in the
same rounds, for the change this benchmark was written for.

Every process is started fresh (wall time of the whole process, as a user sees it, and its
user + system CPU time, which depends less on the machine's load). Each round runs both
commands back to back, alternating which goes first, so each ratio compares processes started
seconds apart under the same load. Reported: the median and range (min-max) of the per-round
ratios, wall and CPU, and the load average before and after.

Target (issue 26, item 6): `modes` with plots ≤ 2.5 × `modes --no-plots`.

The floor is timed in the same rounds: one process that runs `modes --no-plots` and then
imports matplotlib (Agg) and saves one minimal figure (a line on default axes), i.e. what any
plotting at all adds to `modes --no-plots` before it draws anything `modes` needs. Its ratio
to `--no-plots` is the lowest any `modes` with plots can reach with matplotlib.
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
PAPER = str(ROOT / "problems" / "paper_16dof.yaml")
TARGET = 2.5


def timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """(wall seconds, user + system CPU seconds) of one fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=cwd)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}")
    return wall, usage.ru_utime + usage.ru_stime


# `modes --no-plots`, then matplotlib imported and one minimal figure saved, in one process
FLOOR = """
from mountopt.cli import main
assert main(["modes", *{args!r}]) == 0
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
fig, ax = plt.subplots()
ax.plot([0, 1], [0, 1])
fig.savefig({png!r})
"""


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--before", type=Path, help="another checkout, timed alongside")
    args = parser.parse_args()
    out = tempfile.mkdtemp(prefix="bench_plots_")
    checkouts = {"this": ROOT, **({"before": args.before.resolve()} if args.before else {})}
    runs = {}
    for label, root in checkouts.items():
        cli = [sys.executable, "-m", "mountopt", "modes", PAPER]
        runs[label, "plots"] = (cli + ["--out", f"{out}/{label}-plots"], root)
        runs[label, "no-plots"] = (cli + ["--no-plots", "--out", f"{out}/{label}-tables"], root)
    runs["floor", "floor"] = ([sys.executable, "-c", FLOOR.format(
        args=[PAPER, "--no-plots", "--out", f"{out}/floor"], png=f"{out}/floor/minimal.png")],
        ROOT)
    load0 = os.getloadavg()[0]
    for cmd, root in runs.values():  # warm the file cache and the font cache
        timed(cmd, root)
    wall = {key: [] for key in runs}
    cpu = {key: [] for key in runs}
    for r in range(args.rounds):
        keys = list(runs)
        for key in keys if r % 2 == 0 else keys[::-1]:
            w, c = timed(*runs[key])
            wall[key].append(w)
            cpu[key].append(c)
    load1 = os.getloadavg()[0]
    figures = len(list(Path(out, "this-plots").rglob("*.png")))
    print(f"mountopt modes paper_16dof: {args.rounds} rounds, {figures} PNG files with plots; "
          f"load average {load0:.2f} before, {load1:.2f} after")
    for kind, data in (("wall", wall), ("CPU", cpu)):
        f, t = data["floor", "floor"], data["this", "no-plots"]
        ratios = [a / b for a, b in zip(f, t, strict=True)]
        print(f"floor {kind:4s} (--no-plots + import matplotlib + one minimal figure saved) "
              f"{statistics.median(f):.2f} s [{min(f):.2f}-{max(f):.2f}]: ratio to --no-plots "
              f"{statistics.median(ratios):.2f}x [{min(ratios):.2f}-{max(ratios):.2f}]")
    for label in checkouts:
        print(f"{label} ({checkouts[label]}):")
        for kind, data in (("wall", wall), ("CPU", cpu)):
            p, t = data[label, "plots"], data[label, "no-plots"]
            ratios = [a / b for a, b in zip(p, t, strict=True)]
            print(f"  {kind:4s} plots {statistics.median(p):.2f} s [{min(p):.2f}-{max(p):.2f}], "
                  f"no-plots {statistics.median(t):.2f} s [{min(t):.2f}-{max(t):.2f}]: ratio "
                  f"{statistics.median(ratios):.2f}x [{min(ratios):.2f}-{max(ratios):.2f}] "
                  f"(target <= {TARGET}x)")


if __name__ == "__main__":
    main()
