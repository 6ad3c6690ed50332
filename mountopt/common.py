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
