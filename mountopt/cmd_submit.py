"""`mountopt submit FILE --server URL [--wait]`: run a command on a problem on a server.

Without --wait it prints the job's id and where to follow it. With --wait it prints what
`mountopt COMMAND FILE --json` prints (the payload on stdout, the one-line error on stderr)
and exits with the command's exit code; 4 when the job did not run to its end (time limit,
cancelled, its worker lost too often).
"""

from __future__ import annotations

import shlex
import sys

EXIT_NOT_FINISHED = 4


def add_arguments(parser):
    from mountopt.service.jobspec import COMMANDS

    parser.add_argument("file", help="problem file (YAML)")
    parser.add_argument("--server", required=True, metavar="URL",
                        help="the server (e.g. http://127.0.0.1:8000)")
    parser.add_argument("--command", dest="job_command", default="solve", choices=COMMANDS,
                        help="the command to run (default solve)")
    parser.add_argument("--options", default="", metavar="'OPTS'",
                        help="the command's options, quoted as one string: '--max-iter 200'")
    parser.add_argument("--measured", metavar="M.yaml",
                        help="calibrate: the measurement file (YAML, CSV or a universal file "
                        ".uff/.unv, read here and sent as the job's `measured`)")
    parser.add_argument("--wait", action="store_true",
                        help="wait for the result, print it and exit with its exit code")
    parser.add_argument("--token", help="bearer token (default: $MOUNTOPT_TOKEN)")
    parser.add_argument("--timeout", type=float, help="with --wait: give up after SECONDS")


def run(args) -> int:
    import os
    from pathlib import Path

    from mountopt.client import Client, ServiceError
    from mountopt.model.problem import ProblemError

    token = args.token or os.environ.get("MOUNTOPT_TOKEN") or None
    path = Path(args.file)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(str(path), "(file)", str(path),
                           f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        options = shlex.split(args.options)
    except ValueError as exc:  # an unclosed quote
        raise ProblemError("(command line)", "--options", args.options,
                           f"cannot be split into options ({exc}); expected the command's "
                           "options as on its command line, e.g. '--max-iter 200'") from None
    from mountopt.model.catalogue import inline_catalogue_text

    text = inline_catalogue_text(text, path)  # a catalogue file's parts travel inline
    measured = _measured(args.measured, path, text) if args.measured is not None else None
    import httpx

    try:
        with Client(args.server, token) as client:
            job = client.submit(text, args.job_command, options, measured=measured)
            if not args.wait:
                print(f"{job['id']} {job['status']} {args.server.rstrip('/')}"
                      f"{job['links']['self']}")
                return 0
            job = client.wait(job["id"], timeout=args.timeout)
            payload = client.result_text(job["id"]) if job["status"] == "succeeded" else None
    except ServiceError as exc:
        detail = exc.detail.replace("problem.yaml", str(path))  # name the user's files
        if args.measured is not None:
            from mountopt.service.jobspec import MEASURED_NAME

            detail = detail.replace(MEASURED_NAME, str(args.measured))
        print(f"error: {detail}" if not detail.startswith("error:") else detail,
              file=sys.stderr)
        return 2
    except httpx.HTTPError as exc:
        raise ProblemError("(command line)", "--server", args.server,
                           f"cannot reach the server ({exc}); expected the URL of a running "
                           "`mountopt serve`") from None
    except TimeoutError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_NOT_FINISHED
    if payload is not None:
        sys.stdout.write(payload)
    if job["message"]:
        print(job["message"], file=sys.stderr)
    return job["exit_code"] if job["exit_code"] is not None else EXIT_NOT_FINISHED


def _measured(measured: str, problem_path, problem_text: str):
    """The --measured file as the job's `measured` field: a YAML file's text; a CSV's, a
    universal file's, or a YAML file's with a `uff:` section, measurements in the YAML form
    (a universal file is read here, as `calibrate` would read it: the service reads no
    files)."""
    from pathlib import Path

    from mountopt.model.measurements import UNIVERSAL_SUFFIXES, measured_data, read_csv
    from mountopt.model.problem import ProblemError, from_dict, parse_yaml, source_label

    path = Path(measured)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path, source_label(path))
    if suffix not in UNIVERSAL_SUFFIXES:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ProblemError(str(path), "(file)", str(path),
                               f"cannot be read ({getattr(exc, 'strerror', None) or exc})"
                               ) from None
        data = parse_yaml(text, source_label(path))
        if not isinstance(data, dict) or data.get("uff") is None:
            return text
    problem = from_dict(parse_yaml(problem_text, str(problem_path)), str(problem_path))
    data, notes, _file = measured_data(path, problem)
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    return data
