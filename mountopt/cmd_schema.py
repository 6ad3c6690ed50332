"""`mountopt schema`: the JSON schema of problem files, every key with its unit and meaning."""

import json
from pathlib import Path

from mountopt.common import print_json


def add_arguments(parser):
    parser.add_argument("--out", help="write the schema to this file instead of stdout (an "
                        "existing file is kept unless --force)")
    parser.add_argument("--force", action="store_true",
                        help="with --out: replace the file if it exists")
    parser.add_argument("--json", action="store_true",
                        help="accepted as by every command (the schema is JSON already)")


# pydantic writes draft 2020-12 (prefixItems for 3-vectors): say so, or a tool may assume 07
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def problem_schema() -> dict:
    from mountopt.model.schema import ProblemSpec

    return {"$schema": JSON_SCHEMA_DIALECT, **ProblemSpec.model_json_schema()}


def run(args) -> int:
    from mountopt.model.problem import ProblemError

    schema = problem_schema()
    text = json.dumps(schema, indent=2)
    if args.out:
        # a file the user wrote (perhaps a problem file) is never replaced unasked
        if Path(args.out).exists() and not Path(args.out).is_dir() and not args.force:
            raise ProblemError("(command line)", "--out", args.out,
                               "the file exists and is kept; expected a new file name, or "
                               "--force to replace it")
        try:
            with open(args.out, "w") as fh:
                fh.write(text + "\n")
        except OSError as exc:
            raise ProblemError("(command line)", "--out", args.out,
                               f"cannot be written ({exc.strerror}); expected a file path") \
                from None
    else:
        print_json(schema)  # the JSON channel: under --json plain prints go to stderr
    return 0
