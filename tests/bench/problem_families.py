"""Seeded generator of design problems in three families, for judging the search (issue 23).

    python tests/bench/problem_families.py [--seed 0] [--family F] [--count N] [--write DIR]

Families (each problem a dict loaded by `mountopt.load`, the same seed giving the same problem):

- `paper16`: problems/paper_16dof.yaml with the engine and chassis masses and inertias, the
  engine-mount points (their offsets from the engine CG) and the mounts' baseline rates each
  moved by ±10–20 % (sign and size drawn per entry); the file's isolation band (√2 around
  850 rpm × order 1), its load-case limits and its DSR-at-idle objective.
- `rigid6`: engines on a rigid base, three mounts, 9 rate variables, masses, inertias, points
  and rates moved ±10–20 % as above:
    * `nvhteam_windows`: problems/nvhteam_6dof.yaml with per-mode windows set around the modes
      of a witness design drawn log-uniform in the box (so a feasible design exists), no
      load-case limits, objective rate_deviation or mount_force_sum (alternating);
    * `nvhteam_band`: the same engine with a band (an isolation ratio, or an exclusion ±Δ when
      no gap is wide enough) placed in the widest gap between the witness's mode frequencies
      (the idle rpm set to put the excitation there), objective rate_deviation or
      mount_force_sum;
    * `nvhcalc_band`: problems/nvhcalc_6dof.yaml with a design section (the 9 rates in
      20–400 N/mm) and its √2 isolation band around 800 rpm × order 2, objective
      rate_deviation (feasibility not known in advance: the yardstick tells).
- `limits_windows`: load-case limits and per-mode windows together:
    * `paper_windows`: the perturbed paper case with windows around a witness design drawn
      log-uniform within ×/÷ 2 of the baseline (instead of the band), the file's load-case
      limits raised to 1.05–1.2 × the witness's deflection where the witness exceeds them,
      objective dsr_idle;
    * `nvhteam_limits`: the perturbed nvhteam engine with the file's load-case limits (raised
      the same way) and windows around a witness, objective rate_deviation or mount_force_sum.

The design's geometry variables (nvhteam_6dof.yaml's `positions`) are removed: both the
search and the yardstick then solve for the rates only, the same problem.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
FAMILIES = ("paper16", "rigid6", "limits_windows")
DEFAULT_COUNTS = {"paper16": 14, "rigid6": 14, "limits_windows": 14}
PERTURB = (0.10, 0.20)  # each perturbed entry moves by ± this fraction (uniform)
WINDOW_HALF = (0.05, 0.15)  # window edges: witness frequency × (1 ∓ this), drawn per edge
LIMIT_SLACK = (1.05, 1.20)  # a limit the witness exceeds is raised to this × its deflection
RIGID_BOX_N_PER_MM = (30.0, 400.0)  # nvhteam_6dof.yaml's box
NVHCALC_BOX_N_PER_MM = (20.0, 400.0)


@dataclass(frozen=True)
class GeneratedProblem:
    name: str
    family: str
    kind: str  # the recipe within the family
    seed: int
    data: dict
    witness_n_per_mm: dict | None = None  # a design that meets the windows (when built so)

    def load(self):
        import mountopt

        return mountopt.load(copy.deepcopy(self.data), file=self.name)

    def yaml_text(self) -> str:
        return yaml.safe_dump(self.data, sort_keys=False)


# ----------------------------------------------------------------------------- helpers


@cache
def _base(file: str) -> dict:
    return yaml.safe_load((PROBLEMS / file).read_text())  # YAML anchors resolved


def base(file: str) -> dict:
    return copy.deepcopy(_base(file))


def factor(rng) -> float:
    """1 ± (10–20 %): sign and size drawn."""
    return 1.0 + float(rng.choice([-1.0, 1.0])) * float(rng.uniform(*PERTURB))


def _r(x: float, digits: int = 6) -> float:
    return float(round(float(x), digits))


def perturb_bodies(d: dict, rng, names) -> None:
    """Mass, diagonal inertias (each) and products (one factor) of the named bodies."""
    for name in names:
        b = d["bodies"][name]
        b["mass_kg"] = _r(b["mass_kg"] * factor(rng))
        inertia = b["inertia_kg_m2"]
        if isinstance(inertia[0], list):
            diag = [inertia[i][i] * factor(rng) for i in range(3)]
            fp = factor(rng)
            b["inertia_kg_m2"] = [[_r(diag[i] if i == j else inertia[i][j] * fp)
                                   for j in range(3)] for i in range(3)]
        else:
            b["inertia_kg_m2"] = [_r(v * factor(rng)) for v in inertia]


def perturb_mounts(d: dict, rng, mounts, box) -> None:
    """Each mount point's offset from the engine CG per component, and each baseline rate
    (kept inside the box, so the baseline stays a start)."""
    cg = np.array(d["bodies"]["engine"]["cg_mm"], dtype=float)
    lo, hi = box
    for name in mounts:
        e = d["elements"][name]
        off = np.array(e["point_mm"], dtype=float) - cg
        e["point_mm"] = [_r(c + o * factor(rng), 3) for c, o in zip(cg, off, strict=True)]
        e["rates_n_per_mm"] = [_r(min(max(r * factor(rng), lo * 1.02), hi * 0.98), 4)
                               for r in e["rates_n_per_mm"]]


def engine_mounts(d: dict) -> list[str]:
    return [n for n, e in d["elements"].items()
            if e.get("body") == "engine" and e.get("kind", "mount") == "mount"]


def rate_variables(d: dict, mounts, box) -> list[dict]:
    return [{"element": m, "axis": a, "lower_n_per_mm": box[0], "upper_n_per_mm": box[1]}
            for m in mounts for a in "uvw"]


def witness(dp, rng, around_baseline: float | None = None) -> np.ndarray:
    """A design (N/m) drawn log-uniform in the box (or within ×/÷ around_baseline of the
    baseline, inside the box)."""
    lo, hi = np.log(dp.lower), np.log(dp.upper)
    if around_baseline is not None:
        b = np.log(dp.baseline)
        lo, hi = np.maximum(lo, b - math.log(around_baseline)), \
            np.minimum(hi, b + math.log(around_baseline))
    return np.exp(rng.uniform(lo, hi))


def load_dp(d: dict, name: str):
    from mountopt.optim.design import design_problem

    import mountopt

    return design_problem(mountopt.load(copy.deepcopy(d), file=name))


def windows_around(dp, k, rng) -> list[dict]:
    """A window per identified mode of the body at design k: [f(1 − a), f(1 + b)] Hz."""
    from mountopt.optim.verify import verify

    v = verify(dp, k, constraints=[])
    f = v.modes.frequencies_hz
    out = []
    for label, j in sorted(v.identity.items()):
        lo = f[j] * (1 - rng.uniform(*WINDOW_HALF))
        hi = f[j] * (1 + rng.uniform(*WINDOW_HALF))
        out.append({"mode": label, "lo_hz": _r(math.floor(lo * 1e3) / 1e3, 3),
                    "hi_hz": _r(math.ceil(hi * 1e3) / 1e3, 3)})
    return out


def limits_met_by(d: dict, dp, k, rng, name: str) -> None:
    """Raise each load-case limit the witness k exceeds to 1.05–1.2 × its deflection (split
    per load case where needed, so the other cases keep the file's limit)."""
    from mountopt.model.loads import element_deflections, static_solve
    from mountopt.optim.verify import design_problem_at

    problem = design_problem_at(dp, k)
    u = static_solve(problem)
    defl = {c: element_deflections(problem.system, x) for c, x in u.items()}
    lc = d["load_cases"]
    out = []
    for lim in lc["limits"]:
        cases = lim.get("load_cases") or list(lc["cases"])
        ax = "uvw".index(lim["axis"])
        keep, raised = [], []
        for c in cases:
            dmm = 1e3 * abs(float(defl[c][lim["element"]][ax]))
            if dmm <= lim["limit_mm"]:
                keep.append(c)
            else:
                raised.append({**lim, "load_cases": [c],
                               "limit_mm": _r(math.ceil(dmm * rng.uniform(*LIMIT_SLACK) * 10)
                                              / 10, 1)})
        if keep:
            out.append({**lim, "load_cases": keep})
        out += raised
    lc["limits"] = out


def n_per_mm(dp, k) -> dict:
    return {n: _r(v, 4) for n, v in dp.variables_n_per_mm(k).items()}


# ---------------------------------------------------------------------------- families


def paper16(i: int, rng) -> GeneratedProblem:
    d = base("paper_16dof.yaml")
    perturb_bodies(d, rng, ["engine", "chassis"])
    perturb_mounts(d, rng, engine_mounts(d), (20.0, 480.0))
    name = f"paper16_{i:02d}"
    d["name"] = name
    d["description"] = "paper_16dof.yaml perturbed ±10–20 % (problem_families.py)"
    return GeneratedProblem(name, "paper16", "paper_band", 0, d)


def nvhteam(rng) -> dict:
    d = base("nvhteam_6dof.yaml")
    perturb_bodies(d, rng, ["engine"])
    perturb_mounts(d, rng, engine_mounts(d), RIGID_BOX_N_PER_MM)
    d["design"].pop("positions", None)  # rates only: the yardstick keeps geometry fixed
    return d


def alternate_objective(i: int) -> dict:
    return {"rate_deviation": 1.0} if i % 2 == 0 else {"mount_force_sum": 1.0}


def nvhteam_windows(i: int, rng, name: str) -> GeneratedProblem:
    d = nvhteam(rng)
    d["name"] = name
    d["design"]["constraints"] = {"deflection_limits": False}
    d["design"]["objective"] = alternate_objective(i)
    dp = load_dp(d, name)
    k = witness(dp, rng)
    d["design"]["constraints"]["windows"] = windows_around(dp, k, rng)
    return GeneratedProblem(name, "rigid6", "nvhteam_windows", 0, d, n_per_mm(dp, k))


def nvhteam_band(i: int, rng, name: str) -> GeneratedProblem:
    from mountopt.optim.verify import verify

    d = nvhteam(rng)
    d["name"] = name
    d["design"]["constraints"] = {"deflection_limits": False}
    d["design"]["objective"] = alternate_objective(i)
    dp = load_dp(d, name)
    k = witness(dp, rng)
    f = np.sort(verify(dp, k, constraints=[]).modes.frequencies_hz)
    gaps = [(f[j + 1] / f[j], j) for j in range(len(f) - 1)]
    ratio, j = max(gaps)
    centre = math.sqrt(f[j] * f[j + 1])  # geometric centre of the widest gap
    order = d["excitation"]["order"]
    d["excitation"]["idle_rpm"] = _r(centre * 60 / order, 3)
    r = math.sqrt(ratio) * rng.uniform(0.97, 0.995)
    if r > 1.1:
        d["design"]["constraints"]["isolation"] = {"ratio": _r(r, 6)}
    else:
        d["design"]["constraints"]["exclusion"] = {
            "delta_hz": _r(0.45 * (f[j + 1] - f[j]), 4)}
    return GeneratedProblem(name, "rigid6", "nvhteam_band", 0, d, n_per_mm(dp, k))


def nvhcalc_band(i: int, rng, name: str) -> GeneratedProblem:
    d = base("nvhcalc_6dof.yaml")
    perturb_bodies(d, rng, ["engine"])
    mounts = engine_mounts(d)
    perturb_mounts(d, rng, mounts, NVHCALC_BOX_N_PER_MM)
    d["name"] = name
    d["design"] = {"variables": rate_variables(d, mounts, NVHCALC_BOX_N_PER_MM),
                   "constraints": {"isolation": {"ratio": math.sqrt(2.0)}},
                   "objective": {"rate_deviation": 1.0}}
    return GeneratedProblem(name, "rigid6", "nvhcalc_band", 0, d)


def rigid6(i: int, rng) -> GeneratedProblem:
    name = f"rigid6_{i:02d}"
    recipe = (nvhteam_windows, nvhteam_band, nvhcalc_band)[i % 3]
    return recipe(i // 3, rng, name)


def paper_windows(i: int, rng, name: str) -> GeneratedProblem:
    d = paper16(i, rng).data
    d["name"] = name
    d["description"] = ("paper_16dof.yaml perturbed ±10–20 %, windows around a witness "
                        "design instead of the band (problem_families.py)")
    d["design"]["constraints"] = {}
    dp = load_dp(d, name)
    k = witness(dp, rng, around_baseline=2.0)
    d["design"]["constraints"]["windows"] = windows_around(dp, k, rng)
    limits_met_by(d, dp, k, rng, name)
    return GeneratedProblem(name, "limits_windows", "paper_windows", 0, d, n_per_mm(dp, k))


def nvhteam_limits(i: int, rng, name: str) -> GeneratedProblem:
    d = nvhteam(rng)
    d["name"] = name
    d["design"]["constraints"] = {}
    d["design"]["objective"] = alternate_objective(i)
    dp = load_dp(d, name)
    k = witness(dp, rng, around_baseline=2.0)
    d["design"]["constraints"]["windows"] = windows_around(dp, k, rng)
    limits_met_by(d, dp, k, rng, name)
    return GeneratedProblem(name, "limits_windows", "nvhteam_limits", 0, d, n_per_mm(dp, k))


def limits_windows(i: int, rng) -> GeneratedProblem:
    name = f"limits_windows_{i:02d}"
    recipe = (paper_windows, nvhteam_limits)[i % 2]
    return recipe(i // 2, rng, name)


BUILDERS = {"paper16": paper16, "rigid6": rigid6, "limits_windows": limits_windows}


def generate_one(family: str, i: int, seed: int = 0) -> GeneratedProblem:
    """Problem i of a family: its own generator, seeded by (seed, family, i), so a problem
    does not depend on how many others are generated."""
    rng = np.random.default_rng([seed, FAMILIES.index(family), i])
    p = BUILDERS[family](i, rng)
    return GeneratedProblem(p.name, p.family, p.kind, seed, p.data, p.witness_n_per_mm)


def generate(seed: int = 0, families=FAMILIES, counts: dict | None = None
             ) -> list[GeneratedProblem]:
    counts = {**DEFAULT_COUNTS, **(counts or {})}
    return [generate_one(f, i, seed) for f in families for i in range(counts[f])]


# --------------------------------------------------------------------------------- CLI


def describe(p: GeneratedProblem) -> str:
    from mountopt.optim.constraints import declared_constraints
    from mountopt.optim.design import design_problem
    from mountopt.optim.verify import verify

    dp = design_problem(p.load())
    cons = declared_constraints(dp)
    kinds = {}
    for c in cons:
        kinds[type(c).__name__] = kinds.get(type(c).__name__, 0) + 1
    text = (f"{p.name:18} {p.kind:16} {len(dp.variables):2} vars  "
            + " ".join(f"{k}×{v}" for k, v in kinds.items())
            + f"  objective {','.join(dp.spec.objective)}")
    if p.witness_n_per_mm is not None:
        from mountopt.model import units

        k = np.array([units.rate(p.witness_n_per_mm[n]) for n in dp.names])
        text += f"  witness feasible: {verify(dp, k).satisfied}"
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--family", choices=FAMILIES, action="append")
    ap.add_argument("--count", type=int, help="problems per family (default 14 each)")
    ap.add_argument("--write", metavar="DIR", help="write each problem as DIR/<name>.yaml")
    args = ap.parse_args(argv)
    families = tuple(args.family or FAMILIES)
    counts = {f: args.count for f in families} if args.count else None
    problems = generate(args.seed, families, counts)
    for p in problems:
        print(describe(p))
        if args.write:
            out = Path(args.write)
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{p.name}.yaml").write_text(p.yaml_text())
    print(f"{len(problems)} problems, seed {args.seed}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
