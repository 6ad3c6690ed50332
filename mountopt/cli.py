"""`mountopt` command line. Each subcommand lives in mountopt/cmd_<name>.py with
`add_arguments(parser)` and `run(args) -> exit code`; modules are imported only when used.

Exit codes shared by every command: 0 ok, 2 invalid input (message on stderr); commands that
judge a design add 1 (not optimal / violates a constraint) and 3 (certified infeasible).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import sys

# Small dense matrices (16 × 16) throughout: OpenBLAS's thread pool only adds overhead to them
# (sweeps ran 2-3× slower with its default threads than with one). Set before numpy is first
# imported; a value the user sets wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

COMMANDS = {
    "modes": "natural frequencies, KEF and mode names (Table II of the paper)",
    "respond": "harmonic response at idle, DSR acceleration over rpm, static load cases",
    "solve": "optimise the declared design problem (CasADi + IPOPT), verified by numpy",
    "check": "evaluate constraints and certify feasibility with the convex relaxation",
    "compare": "solve one problem with several optimisers and compare verified results",
    "sweep": "scale rates from soft to hard (the paper's optimisation programme)",
    "pareto": "NVH vs durability front by the epsilon-constraint method",
    "robust": "Monte Carlo of a design over the declared production tolerances (yield)",
    "calibrate": "fit rates, masses, inertia and points to measured modes (with stds)",
    "schema": "print the JSON schema of problem files",
    "datasheet": "a supplier's dynamic-stiffness CSV as an element's `dynamic:` table",
    "serve": "the design-optimisation service: HTTP API, results page, job store, workers",
    "submit": "run a command on a problem through a `mountopt serve` server",
}
EXIT_OK, EXIT_NOT_MET, EXIT_INPUT, EXIT_INFEASIBLE = 0, 1, 2, 3


def _module_name(command: str) -> str:
    return f"mountopt.cmd_{command}"


def _available() -> list[str]:
    """The commands whose module is installed (found without importing it)."""
    return [name for name in COMMANDS if importlib.util.find_spec(_module_name(name))]


def _command_in(argv: list[str]) -> str | None:
    """The subcommand argv names: its first argument that is not an option."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS else None


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mountopt")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """--version, with the package metadata read only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")
        parser.exit()


def build_parser(command: str | None = None, module=None) -> argparse.ArgumentParser:
    """The parser: every command listed, only `command`'s own arguments added (from `module`),
    so `mountopt --help` imports no command module and `mountopt X` only X's."""
    parser = argparse.ArgumentParser(
        prog="mountopt",
        description="Design engine-mount systems: modal analysis, forced response, certified "
        "feasibility and optimisation of mount rates.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in _available():
        p = sub.add_parser(name, help=COMMANDS[name], description=COMMANDS[name])
        if name == command:
            module.add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command_in(argv)
    module = None
    if command is not None and importlib.util.find_spec(_module_name(command)):
        module = importlib.import_module(_module_name(command))
    args = build_parser(command, module).parse_args(argv)
    stdout = sys.stdout
    sys.stdout = _PipeSafe(stdout)
    try:
        # under --json, stdout carries the JSON alone: solver logs go to stderr
        with _json_only() if getattr(args, "json", False) else contextlib.nullcontext():
            return int(_run(command, module, args))
    except ValueError as exc:
        code = _input_error(args, exc)
        if code is None:
            raise
        return code
    finally:
        sys.stdout = stdout


def _run(command, module, args) -> int:
    """The command; on a file with `variants:` and no --variant, each variant side by side."""
    from mountopt.variant_runs import run_each, variant_names

    names = variant_names(command, args)
    return module.run(args) if names is None else run_each(command, module, args, names)


def _json_only():
    from mountopt.common import json_stdout

    return json_stdout(_PipeSafe)


def _input_error(args, exc: ValueError) -> int | None:
    """Print an input error (exit 2) in one line per defect; None for any other ValueError."""
    from mountopt.model.dynamic_modes import ModeIterationError
    from mountopt.model.modal import UnrestrainedDofError
    from mountopt.model.problem import ProblemError, ProblemErrors, source_label

    if isinstance(exc, (ProblemError, ProblemErrors)):
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if isinstance(exc, (UnrestrainedDofError, ModeIterationError)):
        print(f"error: {source_label(getattr(args, 'file', ''))}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    return None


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
