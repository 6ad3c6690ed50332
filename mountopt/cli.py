"""`mountopt` command line. Each subcommand lives in mountopt/cmd_<name>.py with
`add_arguments(parser)` and `run(args) -> exit code`; modules are imported only when used.

Exit codes shared by every command: 0 ok, 2 invalid input (message on stderr); commands that
judge a design add 1 (not optimal / violates a constraint) and 3 (certified infeasible).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

COMMANDS = {
    "modes": "natural frequencies, KEF and mode names (Table II of the paper)",
    "respond": "harmonic response at idle, DSR acceleration over rpm, static load cases",
    "solve": "optimise the declared design problem (CasADi + IPOPT), verified by numpy",
    "check": "evaluate constraints and certify feasibility with the convex relaxation",
    "compare": "solve one problem with several optimisers and compare verified results",
    "sweep": "scale rates from soft to hard (the paper's optimisation programme)",
    "pareto": "NVH vs durability front by the epsilon-constraint method",
    "schema": "print the JSON schema of problem files",
    "serve": "the design-optimisation service: HTTP API, results page, job store, workers",
    "submit": "run a command on a problem through a `mountopt serve` server",
}
EXIT_OK, EXIT_NOT_MET, EXIT_INPUT, EXIT_INFEASIBLE = 0, 1, 2, 3


def _available() -> dict[str, object]:
    mods = {}
    for name in COMMANDS:
        try:
            mods[name] = importlib.import_module(f"mountopt.cmd_{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mountopt.cmd_{name}":
                raise
    return mods


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mountopt")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def build_parser(mods) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mountopt",
        description="Design engine-mount systems: modal analysis, forced response, certified "
        "feasibility and optimisation of mount rates.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, mod in mods.items():
        p = sub.add_parser(name, help=COMMANDS[name], description=COMMANDS[name])
        mod.add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    from mountopt.common import json_stdout
    from mountopt.model.modal import UnrestrainedDofError
    from mountopt.model.problem import ProblemError, ProblemErrors

    mods = _available()
    args = build_parser(mods).parse_args(argv)
    stdout = sys.stdout
    sys.stdout = _PipeSafe(stdout)
    # under --json, stdout carries the JSON alone: solver logs go to stderr
    quiet = json_stdout(_PipeSafe) if getattr(args, "json", False) else contextlib.nullcontext()
    try:
        with quiet:
            return int(mods[args.command].run(args))
    except (ProblemError, ProblemErrors) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except UnrestrainedDofError as exc:
        print(f"error: {getattr(args, 'file', '')}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    finally:
        sys.stdout = stdout


class _PipeSafe:
    """stdout that, once its reader has gone (output piped into `head`), drops the rest of
    the output instead of raising: the command still finishes, writes its files and returns
    its own exit code (a `| head` must not turn "infeasible" into 0)."""

    def __init__(self, stream):
        self._stream, self._closed = stream, False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def _drop(self) -> None:
        self._closed = True
        try:  # the interpreter flushes stdout at exit: point it at /dev/null
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
        except (OSError, ValueError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


if __name__ == "__main__":
    sys.exit(main())
