"""Helpers shared by the subcommands: loading a problem, the results folder, JSON printing."""

from __future__ import annotations

import json
from pathlib import Path

from model.problem import Problem, ProblemError, load_problem


def add_file_arguments(parser, json_help="print machine-readable JSON on stdout"):
    parser.add_argument("file", help="problem file (YAML)")
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.add_argument("--out", default="results",
                        help="results folder; output goes to OUT/<problem-name>/ (default results)")


def load(args) -> Problem:
    """The problem file, validated whole: a `design:` section with a defect (an unknown mount,
    a window with lo ≥ hi) is an input error for every command, not only for the design ones."""
    problem = load_problem(args.file)
    if problem.spec.design is not None:
        from optim.constraints import declared_constraints
        from optim.design import design_problem

        declared_constraints(design_problem(problem))
    return problem


def results_dir(args, problem: Problem, *sub: str) -> Path:
    path = Path(args.out, problem.name, *sub)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # --out names a file, or a folder that cannot be written
        raise ProblemError("--out", str(path), args.out,
                           f"cannot create the results folder ({exc.strerror}); expected a "
                           "folder that can be written (it is created when missing)") from None
    return path


def clear_stale(folder: Path, outputs: tuple[str, ...], written: set[str]) -> None:
    """Remove this command's own output files that the current run did not write, so that a
    folder never mixes a new result with an old report or design (e.g. an optimal design.yaml
    left beside a result certified infeasible). Only the listed output names are touched."""
    for name in outputs:
        if name not in written:
            (folder / name).unlink(missing_ok=True)


def print_json(payload: dict) -> None:
    from mountopt.report import _json_default

    print(json.dumps(payload, indent=2, default=_json_default))


class _Progress:
    """A tqdm bar on stderr (never stdout, so --json output stays clean)."""

    def __init__(self, desc: str, total: int | None):
        import os
        import sys

        from tqdm import tqdm

        enabled = sys.stderr.isatty() or os.environ.get("MOUNTOPT_PROGRESS") == "1"
        self.bar = tqdm(desc=desc, total=total, file=sys.stderr, leave=False,
                        disable=not enabled)

    def update(self, _item=None) -> None:
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def progress_bar(desc: str, total: int | None = None) -> _Progress:
    return _Progress(desc, total)
