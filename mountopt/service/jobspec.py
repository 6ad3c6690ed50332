"""A job request checked at the edge: the problem (YAML text or a JSON object) validated as the
command line validates a file, and the options parsed by the command line's own parser.
Anything wrong raises RequestError with a one-line message (or several, for the problem)."""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

COMMANDS = ("modes", "respond", "check", "solve", "compare", "sweep", "pareto", "robust",
            "calibrate")
DESIGN_COMMANDS = ("check", "robust")  # the commands that take a `design` (their --design)
PROBLEM_NAME = "problem.yaml"  # how messages name the submitted problem
DESIGN_NAME = "design.yaml"
MEASURED_NAME = "measured.yaml"  # calibrate's measurements (its --measured)
# set by the service (each job has its own folder and answers in JSON), or not options at all
_RESERVED = {"--out": "the service gives each job its own folder",
             "--json": "the service always runs commands with --json",
             "--design": "send check's or robust's design as the request's `design` field",
             "--measured": "send calibrate's measurements as the request's `measured` field",
             "--help": "not an option of a job", "-h": "not an option of a job",
             "--version": "not an option of a job",
             "--dask-scheduler": "a job runs where the service runs it (no job names a host "
             "to connect to)"}

Problem = str | dict[str, Any]
Options = list[str] | dict[str, str | int | float | bool | None]


class JobRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    problem: Problem = Field(description="the problem file: YAML text, or the same as a JSON "
                             "object (see GET /v1/schema)")
    command: Literal[COMMANDS] = Field(description="the command to run on it")  # type: ignore[valid-type]
    options: Options = Field(default_factory=list, description="the command's options as "
                             'on the command line (["--max-iter", "200"]) or as an object '
                             '({"max-iter": 200, "no-relaxation": true})')
    design: Problem | None = Field(None, description="check and robust: the design "
                                   "(a problem file with changed design variables, e.g. a "
                                   "solve's design.yaml), YAML text or a JSON object")
    measured: Problem | None = Field(None, description="calibrate: the measured modes "
                                     "({modes: [{frequency_hz, std_hz?, shape?}]}, optional "
                                     "frf: [{rpm|frequency_hz, output: dsr, value, std}] "
                                     "or [{frequency_hz, output: accelerance|mobility|"
                                     "receptance, response, reference, value, std}]; no "
                                     "uff: the service reads no files, `mountopt submit` "
                                     "reads it on the client), YAML text or a JSON object")
    time_limit_s: float | None = Field(None, gt=0, description="stop the job after this many "
                                       "seconds (at most the server's limit, the default)")


class ValidateRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    problem: Problem


class RequestError(ValueError):
    def __init__(self, message: str, errors: list[dict] | None = None, status: int = 422):
        self.errors = errors or [{"path": "", "message": message}]
        self.status = status
        super().__init__(message)


def pydantic_errors(exc) -> RequestError:
    errors = [{"path": ".".join(str(p) for p in e["loc"]) or "(body)",
               "message": e["msg"]} for e in exc.errors()]
    first = errors[0]
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return RequestError(f"request body: {first['path']}: {first['message']}{more}", errors)


MAX_JSON_DEPTH = 40  # nesting of a request body: a problem needs about 7, the request 2 more
MAX_NUMBER_CHARS = 100  # as in problem files (model.problem.MAX_NUMBER_CHARS)


def parse_json_body(raw: bytes) -> Any:
    """The request body as JSON, refused (400) before any work if it is not plain JSON of a
    bounded shape: nesting, numbers' length, no NaN/Infinity."""
    try:
        data = json.loads(raw, parse_int=_json_int, parse_float=_json_float,
                          parse_constant=_json_constant)
    except UnicodeDecodeError as exc:
        raise RequestError(f"request body: byte {exc.start}: expected UTF-8 JSON",
                           status=400) from None
    except RecursionError:
        raise RequestError(f"request body: JSON nested deeper than {MAX_JSON_DEPTH} levels",
                           status=400) from None
    except json.JSONDecodeError as exc:
        raise RequestError(f"request body: line {exc.lineno}, column {exc.colno}: not valid "
                           f"JSON: {exc.msg}", status=400) from None
    path = _too_deep(data)
    if path is not None:
        raise RequestError(f"request body: {path}: JSON nested deeper than {MAX_JSON_DEPTH} "
                           "levels (a problem needs about 7)", status=400)
    return data


def _json_number(text: str) -> str:
    if len(text) > MAX_NUMBER_CHARS:
        raise RequestError(f"request body: a number written with {len(text)} characters: "
                           f"expected at most {MAX_NUMBER_CHARS}", status=400)
    return text


def _json_int(text: str) -> int:
    return int(_json_number(text))


def _json_float(text: str) -> float:
    return float(_json_number(text))


def _json_constant(name: str):
    raise RequestError(f"request body: {name}: not JSON (write a number, or a string)",
                       status=400)


def _too_deep(data) -> str | None:
    """The key path of the first value nested deeper than MAX_JSON_DEPTH, or None (iterative:
    any depth is judged without recursion)."""
    stack = [(data, "(body)", 1)]
    while stack:
        value, path, depth = stack.pop()
        items = value.items() if isinstance(value, dict) else enumerate(value) \
            if isinstance(value, list) else ()
        for key, child in items:
            if isinstance(child, (dict, list)):
                where = f"{path}[{key}]" if isinstance(key, int) else \
                    (key if path == "(body)" else f"{path}.{key}")
                if depth + 1 > MAX_JSON_DEPTH:
                    return where[:120]
                stack.append((child, where, depth + 1))
    return None


def problem_text(problem: Problem) -> str:
    if isinstance(problem, str):
        return problem
    import yaml

    return yaml.safe_dump(problem, sort_keys=False, allow_unicode=True)


def check_problem(text: str, file: str = PROBLEM_NAME) -> tuple[Any, list[str]]:
    """The problem validated whole (as every command validates it), with its unit warnings.
    Raises RequestError listing every error with its key path."""
    from mountopt.model.plausibility import unit_warnings
    from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, parse_yaml

    try:
        from mountopt.model.catalogue import refuse_file_reference

        data = parse_yaml(text, file)
        refuse_file_reference(data, file)  # no file of the server is read for a job
        if isinstance(data.get("variants"), list):  # every variant validated whole
            from mountopt.analysis import load_variants

            problem = load_variants(data, file).variants[0].problem
            return problem, list(unit_warnings(problem))
        problem = from_dict(data, file)  # the command line's reader
        if problem.spec.design is not None:
            from mountopt.optim.constraints import declared_constraints
            from mountopt.optim.design import design_problem

            declared_constraints(design_problem(problem, validate_only=True))
    except ProblemErrors as exc:
        errors = [_problem_error(e) for e in exc.errors]
        raise RequestError(str(exc.errors[0]) + f" (and {len(errors) - 1} more)", errors) \
            from None
    except ProblemError as exc:
        raise RequestError(str(exc), [_problem_error(exc)]) from None
    return problem, list(unit_warnings(problem))


LINEAR_LOAD_COMMANDS = ("check", "solve", "compare", "sweep", "pareto", "robust",
                        "calibrate")  # their load cases are linear (no snubber curves)


def check_command(problem, command: str) -> None:
    """A command whose load cases are linear, on a problem with snubbers: refused at
    submission (422) with the command line's message, not failed in a worker. (Dynamic
    rates are taken by every command: self-consistent modes, K*(f) responses.)"""
    from mountopt.model.problem import ProblemError
    from mountopt.model.snubbers import refuse_snubbers

    if command in LINEAR_LOAD_COMMANDS:
        try:
            refuse_snubbers(problem, f"`{command}`")
        except ProblemError as exc:
            raise RequestError(str(exc), [_problem_error(exc)]) from None


def _problem_error(e) -> dict:
    return {"path": e.path, "message": str(e)}


def options_argv(command: str, options: Options, has_design: bool,
                 problem=None, has_measured: bool = False) -> list[str]:
    """The options as command-line arguments, parsed by the command's own parser (so the
    same rules and the same messages); check's design becomes `--design design.yaml`. With
    the problem, each option's value is checked as the command checks it before any work
    (`print-level 99`, `points 100000` are refused here, not when the job runs)."""
    argv = _to_argv(options)
    for arg in argv:
        key = arg.split("=", 1)[0]
        # argparse takes any unambiguous prefix (--ou for --out): refuse those too
        hit = key if key in _RESERVED else next(
            (r for r in _RESERVED if len(key) > 2 and r.startswith(key)), None)
        if hit:
            raise RequestError(f"options: {key}: {_RESERVED[hit]}")
    if has_design:
        if command not in DESIGN_COMMANDS:
            raise RequestError(f"design: only {' and '.join(DESIGN_COMMANDS)} take a design, "
                               f"not `{command}`")
        argv += ["--design", DESIGN_NAME]
    if command == "calibrate" and not has_measured:
        raise RequestError("measured: calibrate needs the request's `measured` field (the "
                           "measured modes: {modes: [{frequency_hz, std_hz?, shape?}]})")
    if has_measured and command != "calibrate":
        raise RequestError(f"measured: only calibrate takes measurements, not `{command}`")
    if has_measured:
        argv += ["--measured", MEASURED_NAME]
    ns, module = _parse(command, argv)
    if problem is not None:
        _check_values(module, ns, problem)
    return argv


def _check_values(module, ns, problem) -> None:
    """The command's own checks of its option values (`check_arguments`), as a 422."""
    from mountopt.model.problem import ProblemError

    check = getattr(module, "check_arguments", None)
    if check is None:
        return
    try:
        check(ns, problem)
    except ProblemError as exc:
        option = exc.path.replace("--", "")
        message = f"options: {option}: {exc.value!r}: {exc.expected}"
        raise RequestError(message, [{"path": f"options.{option}", "message": message}]) \
            from None


def _to_argv(options: Options) -> list[str]:
    if isinstance(options, list):
        return [str(o) for o in options]
    argv = []
    for key, value in options.items():
        flag = key if key.startswith("-") else "--" + key.replace("_", "-")
        if value is True:
            argv.append(flag)
        elif value is False or value is None:
            continue
        else:
            argv += [flag, str(value)]
    return argv


class _ArgumentError(Exception):
    pass


def _raise(message: str):
    raise _ArgumentError(message)


def _parse(command: str, argv: list[str]) -> tuple:
    """(the parsed namespace, the command's module)"""
    import importlib

    from mountopt import cli

    module = importlib.import_module(cli._module_name(command))
    parser = cli.build_parser(command, module)
    parser.error = _raise
    for action in parser._subparsers._group_actions:  # the subcommands' parsers
        for sub in action.choices.values():
            sub.error = _raise
    try:
        ns = parser.parse_args([command, PROBLEM_NAME, *argv])
    except _ArgumentError as exc:
        raise RequestError(f"options: {exc}") from None
    except SystemExit:  # argparse exits only for --help/--version, refused above
        raise RequestError("options: not accepted") from None
    # the service's own paths, however the options were spelled
    if ns.out != "results" or getattr(ns, "design", None) not in (None, DESIGN_NAME) \
            or getattr(ns, "measured", None) not in (None, MEASURED_NAME) \
            or getattr(ns, "json", False):
        raise RequestError("options: the job's files and output are set by the service "
                           "(--out, --json, --design, --measured are not options of a job)")
    return ns, module


def check_measured(text: str, problem) -> None:
    """calibrate's measurements validated as the command validates its --measured file."""
    from mountopt.model.measurements import measurements_from_dict
    from mountopt.model.problem import ProblemError, ProblemErrors, parse_yaml

    try:
        measurements_from_dict(parse_yaml(text, MEASURED_NAME), problem, MEASURED_NAME)
    except ProblemErrors as exc:
        errors = [{"path": f"measured.{e.path}", "message": str(e)} for e in exc.errors]
        raise RequestError(str(exc.errors[0]), errors) from None
    except ProblemError as exc:
        raise RequestError(str(exc), [{"path": f"measured.{exc.path}",
                                       "message": str(exc)}]) from None
