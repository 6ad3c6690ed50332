"""An analysis command on a file with `variants:` and no --variant: every variant, side by side.

The command runs once per variant (each with --variant set, its results in
OUT/<name>.<variant>/); the text output has one section per variant and a summary (for
`modes`, the variants' frequencies in adjacent columns), --json one document with each
variant's payload under its name. The exit code is the most severe of the variants' (3 certified
infeasible, then 1 not met, else 0). `solve` is not run this way: it finds one design for all.
"""

from __future__ import annotations

import copy
from pathlib import Path

# nothing heavy at import: cli imports this module for every command (`schema`, `serve` too)
SIDE_BY_SIDE = ("modes", "respond", "check", "robust", "sweep", "compare", "pareto",
                "calibrate")


def variant_names(command: str | None, args) -> list[str] | None:
    """The variants to run side by side (None: run the command as usual)."""
    if command not in SIDE_BY_SIDE or getattr(args, "variant", None) is not None:
        return None
    from mountopt.model.problem import STDIN, ProblemError, read_yaml

    file = getattr(args, "file", None)
    if not file or str(file) == STDIN:  # stdin is read once: the command says to pick one
        return None
    try:
        data = read_yaml(Path(file))
    except ProblemError:
        return None  # the command itself reports it
    if not isinstance(data.get("variants"), list):
        return None
    from mountopt.analysis import load_variants

    variants = load_variants(Path(file))  # every variant validated before any runs
    return variants.names


def severity(code: int) -> int:
    return {3: 3, 1: 2, 0: 0}.get(code, 1)


def run_each(command: str, module, args, names: list[str]) -> int:
    from mountopt import common
    from mountopt.model.problem import source_label

    codes, payloads = {}, {}
    for i, name in enumerate(names):
        one = copy.copy(args)
        one.variant = name
        if args.json:
            common._json_payloads = []
        else:
            print(f"=== variant {name} ({i + 1}/{len(names)}) ===", flush=True)
        try:
            codes[name] = int(module.run(one))
        finally:
            kept, common._json_payloads = common._json_payloads, None
        if args.json:
            payloads[name] = kept[0] if kept and len(kept) == 1 else kept
        else:
            print()
    code = max(codes.values(), key=severity)
    if args.json:
        common.print_json({"file": source_label(args.file), "command": command,
                           "variants": names, "exit_codes": codes, "exit_code": code,
                           "by_variant": payloads})
    else:
        _summary(command, args, names, codes)
    return code


def _summary(command: str, args, names: list[str], codes: dict) -> None:
    from mountopt import report
    from mountopt.model.problem import source_label

    print(f"=== {source_label(args.file)}: {command} of {len(names)} variants side by side ===")
    if command == "modes":
        print(modes_side_by_side(args, names))
    if command == "check":
        print(checks_side_by_side(args, names))
    rows = [[n, str(codes[n])] for n in names]
    print(report.format_table(["variant", "exit code"], rows, "lr"))


def _written(args, name: str, *parts: str) -> dict:
    """A variant's JSON file as its run wrote it (OUT/<problem>.<variant>/...)."""
    import json

    from mountopt.analysis import load

    folder = Path(args.out, load(Path(args.file), variant=name).name, *parts)
    return json.loads(folder.read_text(encoding="utf-8"))


def modes_side_by_side(args, names: list[str]) -> str:
    """The natural frequencies of every variant in adjacent columns, mode by mode (each
    variant's own mode names: a heavier engine can reorder them), from each run's modes.json."""
    from mountopt import report

    reps = [_written(args, n, "modes.json")["modes"] for n in names]
    rows = []
    for j in range(max(len(r) for r in reps)):
        row = [str(j + 1)]
        for r in reps:
            row += [f"{r[j]['frequency_hz']:.3f}", r[j]["name"]] if j < len(r) else ["-", "-"]
        rows.append(row)
    head = ["mode"] + [h for n in names for h in (f"{n} Hz", f"{n} name")]
    return report.format_table(head, rows, "r" + "rl" * len(names))


def checks_side_by_side(args, names: list[str]) -> str:
    """Per variant: does the design meet every constraint, how many are violated, the
    tightest one and the relaxation's verdict, from each run's check.json."""
    from mountopt import report

    rows = []
    for n in names:
        rep = _written(args, n, "check", "check.json")
        cons = rep["constraints"]
        worst = min(cons, key=report.relative_margin) if cons else None
        rows.append([n, "yes" if rep["design_feasible"] else "no",
                     f"{sum(not c['satisfied'] for c in cons)}/{len(cons)}",
                     "-" if worst is None else f"{worst['name']} ({worst['margin']:.4g})",
                     rep["relaxation"]["verdict"]])
    return report.format_table(["variant", "meets all", "violated", "tightest (margin)",
                                "relaxation"], rows, "lllll")
