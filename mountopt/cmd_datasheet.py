"""`mountopt datasheet FILE.csv --rate-n-per-mm K [--axes w]`: a supplier's dynamic-stiffness
data sheet as the `dynamic:` block of an element (model.datasheet), printed as YAML to paste
under the element whose rate on the measured axis is K N/mm (or, with --json, as JSON).
Exit 2 on a defect in the file, naming the column and the line."""

from __future__ import annotations

import json

from mountopt.common import print_json


def add_arguments(parser):
    parser.add_argument("file", help="the data sheet (CSV with a header row: f_hz and "
                        "k_storage_<u> with k_loss_<u> or loss_factor, or k_abs_<u> with "
                        "loss_angle_deg; <u> n_per_mm or n_per_m)")
    parser.add_argument("--rate-n-per-mm", type=float, required=True,
                        help="the element's rate on the measured axis (N/mm): the table's "
                        "scale is K′/rate, so rates_n_per_mm stay the rates at scale 1")
    parser.add_argument("--axes", nargs="+", choices=("u", "v", "w"), default=["w"],
                        help="the local axes the table applies to (default w)")
    parser.add_argument("--json", action="store_true", help="print the block as JSON")


def run(args) -> int:
    from mountopt.model.datasheet import read_datasheet

    table = read_datasheet(args.file, args.rate_n_per_mm)
    block = {"dynamic": {"table": [[round(v, 9) for v in row] for row in table],
                         "axes": sorted(set(args.axes), key="uvw".index)}}
    if args.json:
        print_json(block)
        return 0
    rows = ",\n".join(f"      [{', '.join(f'{v:.9g}' for v in row)}]" for row in table)
    print(f"# from {args.file}, scale = K′ / {args.rate_n_per_mm:g} N/mm")
    print(f"dynamic:\n  table: [\n{rows}]\n  axes: {json.dumps(block['dynamic']['axes'])}")
    return 0
