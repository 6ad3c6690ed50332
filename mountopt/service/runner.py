"""Run one job: a command of the command line on a problem, in this process.

The one place that knows how a job is computed. Today it calls the command-line entry point
`mountopt.cli.main([command, problem, "--json", "--out", ...])`: its stdout is exactly the
command's `--json` payload, its files land in the job's folder, its return value is the exit
code and a failure's one-line message is what it prints on stderr. Swapping in the typed
library API later changes this file only.
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

PROBLEM_FILE = "problem.yaml"
EXIT_INTERNAL = 70  # an exception the command did not turn into a message (EX_SOFTWARE)
LOG_HEAD_CHARS = 1_000_000  # a job's stderr (stderr.txt) keeps its first million characters,
LOG_TAIL_CHARS = 100_000  # and its last 100 000 (where the error is)
NATIVE_LOG = "native-log.txt"  # what C code (IPOPT) writes to file descriptors 1 and 2
MAX_FILE_BYTES = 64 * 1024 * 1024  # any one file a job's own process writes, that log included


@dataclass(frozen=True)
class JobOutcome:
    exit_code: int
    payload: str  # the command's stdout: its --json payload ("" when it printed none)
    message: str  # the one-line error, "" when none
    log: str  # everything the command wrote on stderr (warnings, solver logs)
    elapsed_s: float
    files: dict[str, bytes] = field(default_factory=dict)  # filled only for remote runs

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("files")
        return d


def run_job(command: str, problem_text: str, options: list[str], job_dir: Path,
            inputs: dict[str, str] | None = None, progress=None) -> JobOutcome:
    """Write the problem (and extra input files, e.g. check's design) under job_dir/input,
    run the command with its results under job_dir/out, and return what it said.
    `progress(desc, total)` makes the command's progress reporters (see common.progress_bar).
    A relative job_dir (the job's own process, started in its folder: job_dir ".") keeps
    the server's paths out of the payload: it names `input/problem.yaml`."""
    from mountopt import cli, common

    job_dir = Path(job_dir)
    inp = job_dir / "input"
    inp.mkdir(parents=True, exist_ok=True)
    (inp / PROBLEM_FILE).write_text(problem_text, encoding="utf-8")
    for name, text in (inputs or {}).items():
        (inp / name).write_text(text, encoding="utf-8")
    argv = [command, str(inp / PROBLEM_FILE), "--json", "--out", str(job_dir / "out"),
            *_with_input_paths(options, inp)]
    out, err = io.StringIO(), CappedLog(LOG_HEAD_CHARS, LOG_TAIL_CHARS)
    start = time.perf_counter()
    before = common._progress_sink
    common._progress_sink = progress
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(argv)
    except SystemExit as exc:  # argparse (options are checked before a job is queued)
        code = exc.code if isinstance(exc.code, int) else 2
    except Exception as exc:  # noqa: BLE001 - a bug in a command: the job fails with its name
        import traceback

        err.write(traceback.format_exc())
        err.write(f"error: internal error in `{command}`: {type(exc).__name__}: {exc}\n")
        code = EXIT_INTERNAL
    finally:
        common._progress_sink = before
    elapsed = time.perf_counter() - start
    log = err.getvalue()
    return JobOutcome(int(code), out.getvalue(), _message(log, code), log, elapsed)


class CappedLog(io.StringIO):
    """A text stream that keeps the first `head` characters and the last `tail` ones (a
    `--print-level 12` solve prints gigabytes): getvalue() says how many were dropped."""

    def __init__(self, head: int, tail: int):
        super().__init__()
        self.head, self.tail_cap, self.dropped = head, tail, 0
        self._kept = 0
        self._tail: collections.deque[str] = collections.deque()
        self._tail_len = 0

    def write(self, text: str) -> int:
        written = len(text)
        room = self.head - self._kept
        if room > 0:
            self._kept += super().write(text[:room])
            text = text[room:]
        if text:
            self._tail.append(text)
            self._tail_len += len(text)
            while self._tail_len - len(self._tail[0]) >= self.tail_cap:
                gone = self._tail.popleft()
                self._tail_len -= len(gone)
                self.dropped += len(gone)
        return written

    def getvalue(self) -> str:
        head = super().getvalue()
        tail = "".join(self._tail)
        if not self.dropped:
            return head + tail
        return (f"{head}\n[... {self.dropped} characters of log dropped: a job keeps its "
                f"first {self.head} and its last ~{self.tail_cap} ...]\n{tail}")


def cap_native_output(job_dir: Path) -> None:
    """In a job's own process: what C code writes to stdout/stderr (IPOPT's log) goes to the
    job's NATIVE_LOG, not the server's log, and no file the process writes grows past
    MAX_FILE_BYTES (RLIMIT_FSIZE; with SIGXFSZ ignored, writes past it fail and C's printf
    drops them). Forked children (the solver's case pool) inherit both."""
    import resource
    import signal

    fd = os.open(Path(job_dir) / NATIVE_LOG, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    _soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    cap = MAX_FILE_BYTES if hard == resource.RLIM_INFINITY else min(MAX_FILE_BYTES, hard)
    resource.setrlimit(resource.RLIMIT_FSIZE, (cap, hard))


def _with_input_paths(options: list[str], inp: Path) -> list[str]:
    """Options that name an input file (check's --design, calibrate's --measured) carry the
    file's name in the job's input folder; the path is made here, never taken from the
    request."""
    out, it = [], iter(options)
    for opt in it:
        out.append(opt)
        if opt in ("--design", "--measured"):
            out.append(str(inp / Path(next(it)).name))
    return out


def _message(log: str, code: int) -> str:
    """The command's one-line error; none for an answer (exit 0, 1 not met, 3 infeasible)."""
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    if errors:
        return errors[-1]
    if code in (0, 1, 3):
        return ""
    return lines[-1] if lines else f"exit code {code}"


# ------------------------------------------------------------------ executor task


def execute(spec: dict) -> JobOutcome:
    """The executor task (plain-data spec in, plain outcome out). With `job_dir`, the files
    are written there (a worker on this machine); without, the job runs in a scratch folder
    and its files come back inside the outcome (a Dask worker elsewhere)."""
    if spec.get("job_dir"):
        if spec.get("own_process"):  # a process of its own (LocalProcesses): run in its folder
            os.chdir(spec["job_dir"])
            job_dir = Path(".")
            cap_native_output(job_dir)
        else:
            job_dir = Path(spec["job_dir"])
        return run_job(spec["command"], spec["problem"], spec["options"], job_dir,
                       spec.get("inputs"), progress=_file_progress(job_dir))
    from mountopt.optim import parallel

    options = list(spec["options"])
    if spec["command"] == "robust" and "--serial" not in options:
        options.append("--serial")  # a Dask worker may not fork: its chunks in turn, here
    scratch = Path(tempfile.mkdtemp(prefix="mountopt-job-"))
    forks = parallel._IN_WORKER
    parallel._IN_WORKER = True  # a Dask worker (a daemon process) may not fork: cases in turn
    try:
        outcome = run_job(spec["command"], spec["problem"], options, scratch,
                          spec.get("inputs"))
        files = {str(p.relative_to(scratch)): p.read_bytes()
                 for p in sorted(scratch.rglob("*")) if p.is_file()}
        return JobOutcome(**{**outcome.__dict__, "files": files})
    finally:
        parallel._IN_WORKER = forks
        shutil.rmtree(scratch, ignore_errors=True)


PROGRESS_FILE = "progress.json"


def read_progress(job_dir: Path) -> dict | None:
    try:
        return json.loads((Path(job_dir) / PROGRESS_FILE).read_text())
    except (OSError, ValueError):
        return None


def _file_progress(job_dir: Path):
    """Progress reporters that write {phase, done, total} to job_dir/progress.json (replaced
    atomically, read by the worker at each heartbeat)."""

    class FileProgress:
        def __init__(self, desc: str, total: int | None):
            self.desc, self.total, self.done = desc, total, 0
            self._write()

        def update(self, _item=None) -> None:
            self.done += 1
            self._write()

        def close(self) -> None:
            pass

        def _write(self) -> None:
            tmp = job_dir / (PROGRESS_FILE + ".tmp")
            tmp.write_text(json.dumps({"phase": self.desc, "done": self.done,
                                       "total": self.total}))
            os.replace(tmp, job_dir / PROGRESS_FILE)

    return FileProgress
