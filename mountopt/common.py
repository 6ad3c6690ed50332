"""Helpers shared by the subcommands: loading a problem, the results folder, JSON printing."""

from __future__ import annotations

import json
from pathlib import Path

from model.problem import Problem, load_problem


def add_file_arguments(parser, json_help="print machine-readable JSON on stdout"):
    parser.add_argument("file", help="problem file (YAML)")
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.add_argument("--out", default="results",
                        help="results folder; output goes to OUT/<problem-name>/ (default results)")


def load(args) -> Problem:
    return load_problem(args.file)


def results_dir(args, problem: Problem, *sub: str) -> Path:
    path = Path(args.out, problem.name, *sub)
    path.mkdir(parents=True, exist_ok=True)
    return path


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
