"""Helpers shared by the subcommands: loading a problem, the results folder, JSON printing."""

from __future__ import annotations

import contextlib
import glob
import json
import os
import sys
from pathlib import Path

from mountopt.model.problem import Problem, ProblemError
from mountopt.model.schema import MAX_NAME_LENGTH, PLAIN_NAME


def add_file_arguments(parser, json_help="print machine-readable JSON on stdout"):
    parser.add_argument("file", help="problem file (YAML)")
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.add_argument("--out", default="results",
                        help="results folder; output goes to OUT/<problem-name>/ (default results)")
    parser.add_argument("--variant", metavar="NAME",
                        help="a file with `variants:`: run this variant alone (default: every "
                        "variant, side by side; solve: one design for all)")


def add_no_plots_argument(parser):
    parser.add_argument("--no-plots", action="store_true",
                        help="write the tables only (no PNG; an older run's plots there are "
                        "removed)")


def load(args) -> Problem:
    """The problem file, validated whole (`mountopt.analysis.load`: a `design:` section with a
    defect is an input error for every command), its unit-slip warnings on stderr."""
    from mountopt.analysis import load as load_source

    problem = load_source(Path(args.file), variant=getattr(args, "variant", None))
    if problem.spec.name is None:
        _check_stem(problem)
    warn_unit_slips(problem)
    return problem


def warn_unit_slips(problem: Problem) -> None:
    """Values that validate but look like a unit slip (metres for mm, kN/mm, radians), on
    stderr: the schema cannot reject them, each is possible alone."""
    from mountopt.analysis import unit_warnings

    where = "" if problem.variant is None else f"(variant {problem.variant}) "
    for warning in unit_warnings(problem):
        print(f"warning: {where}{warning}", file=sys.stderr)


def _check_stem(problem: Problem) -> None:
    """Without `name:`, the file stem names the results folder: the same rule as `name:` (a
    stem '.dotfile' would write into a hidden folder, '.' of '..yaml' into --out itself)."""
    if not PLAIN_NAME.fullmatch(problem.name):
        raise problem.error("name (the file stem)", problem.name,
                            "the file name gives the results folder when no `name:` is set: "
                            f"expected at most {MAX_NAME_LENGTH} letters, digits, '_', '-', '.' "
                            "(not starting with '.'); rename the file or set `name:`")


def results_dir(args, problem: Problem, *sub: str, outputs: tuple[str, ...] | None = None
                ) -> Path:
    """OUT/<name>/<sub...>, created. `outputs` names every file the command may write or clear
    there (glob patterns allowed, relative to the folder); none of them may be an input file.
    Without `outputs`, no input file may lie inside the folder at all."""
    if not args.out:  # Path("") is the current folder: an empty --out is a slip, not "."
        raise ProblemError("(command line)", "--out", args.out,
                           "expected a folder name (empty); write --out . for the current "
                           "folder")
    path = Path(args.out, problem.name, *sub)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # --out names a file, or a folder that cannot be written
        raise ProblemError("(command line)", "--out", args.out,
                           f"cannot create the results folder {path} ({exc.strerror}); expected "
                           "a folder that can be written (it is created when missing)") from None
    refuse_input_overwrite(args, path, outputs)
    return path


def _inputs(args) -> list[Path]:
    """The files the command reads: the problem file, check's --design, calibrate's
    --measured."""
    return [Path(p) for p in (getattr(args, "file", None), getattr(args, "design", None),
                              getattr(args, "measured", None))
            if p and Path(p).is_file()]


def _targets(folder: Path, outputs: tuple[str, ...]):
    for name in outputs:
        yield from folder.glob(name) if glob.has_magic(name) else (folder / name,)


def refuse_input_overwrite(args, folder: Path, outputs: tuple[str, ...] | None) -> None:
    """Refuse (exit 2) before anything is written when an output would replace or remove an
    input file, e.g. `solve OUT/p/solve/design.yaml --out OUT`: results go beside the inputs
    but never onto them (samefile also catches symlinks and hard links)."""
    for src in _inputs(args):
        if outputs is None:
            hit = src.resolve().is_relative_to(folder.resolve())
            target = src
        else:
            target = next((t for t in _targets(folder, outputs)
                           if t.exists() and os.path.samefile(t, src)), None)
            hit = target is not None
        if hit:
            raise ProblemError("(command line)", "--out", args.out,
                               f"a folder where this command's output {target} would replace "
                               f"the input file {src}; inputs are never overwritten: choose "
                               "another --out (or move the input file out of the results "
                               "folder)")


def clear_stale(folder: Path, outputs: tuple[str, ...], written: set[str]) -> None:
    """Remove this command's own output files that the current run did not write, so that a
    folder never mixes a new result with an old report or design (e.g. an optimal design.yaml
    left beside a result certified infeasible). Only the listed output names are touched."""
    for name in outputs:
        if name not in written:
            (folder / name).unlink(missing_ok=True)


# -------------------------------------------------------------------------------- stdout

_json_stream = None  # where print_json writes while json_stdout() is active


_json_payloads: list | None = None  # set by mountopt.variant_runs: payloads kept, not printed


def print_json(payload: dict) -> None:
    from mountopt.report import _json_default

    if _json_payloads is not None:
        _json_payloads.append(payload)
        return

    print(json.dumps(payload, indent=2, default=_json_default),
          file=_json_stream or sys.stdout, flush=True)  # out before any plot is drawn


@contextlib.contextmanager
def json_stdout(wrap=lambda stream: stream):
    """Keep stdout for the JSON payload alone (`--json`). Solver logs (IPOPT with
    --print-level > 0) reach stdout two ways: CasADi prints through Python's sys.stdout, and C
    code writes to file descriptor 1 (also in forked workers). While active, both point at
    stderr, and print_json writes to the original stdout (through `wrap`)."""
    global _json_stream
    original = sys.stdout
    original.flush()
    _flush_c_stdio()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1: nothing C could corrupt
        saved = None
    stream = original
    if saved is not None and _fileno(original) == 1:  # fd 1 is about to move: keep its target
        stream = open(os.dup(saved), "w", encoding=original.encoding,
                      errors=original.errors)
    if saved is not None:
        err = _fileno(sys.stderr)
        os.dup2(2 if err is None else err, 1)
    _json_stream, sys.stdout = wrap(stream), sys.stderr
    try:
        yield
    finally:
        out, sys.stdout, _json_stream = _json_stream, original, None
        with contextlib.suppress(OSError, ValueError):  # a reader gone (`| head`): see cli
            out.flush()
        _flush_c_stdio()
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)
        if stream is not original:
            with contextlib.suppress(OSError, ValueError):
                stream.close()


def _fileno(stream) -> int | None:
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):  # pytest's capsys, StringIO
        return None


def _flush_c_stdio() -> None:
    """Flush C's stdout buffer, so C output written before a redirection goes where it was
    meant to (no libc on some platforms: then nothing to flush from here)."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError, TypeError):
        ctypes.CDLL(None).fflush(None)


class _Progress:
    """A tqdm bar on stderr (never stdout, so --json output stays clean)."""

    def __init__(self, desc: str, total: int | None):
        from tqdm import tqdm

        enabled = sys.stderr.isatty() or os.environ.get("MOUNTOPT_PROGRESS") == "1"
        # shown once a run has taken a second: a quick run prints nothing
        self.bar = tqdm(desc=desc, total=total, file=sys.stderr, leave=False,
                        disable=not enabled, delay=1.0)

    def update(self, _item=None) -> None:
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


_progress_sink = None  # set by a service worker (mountopt.service.runner): progress to its job


def progress_bar(desc: str, total: int | None = None):
    """A progress reporter with update() and close(): a tqdm bar, or the service job's."""
    return (_progress_sink or _Progress)(desc, total)
