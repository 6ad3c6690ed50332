"""`mountopt schema`: the JSON schema of problem files (units are in the field names)."""

import json


def add_arguments(parser):
    parser.add_argument("--out", help="write the schema to this file instead of stdout")


def run(args) -> int:
    from model.schema import ProblemSpec

    text = json.dumps(ProblemSpec.model_json_schema(), indent=2)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    else:
        print(text)
    return 0
