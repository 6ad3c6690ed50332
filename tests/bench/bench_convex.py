"""Benchmark: the 2n tightest-bound problems of the convex relaxation (cvxpy + Clarabel).

    python tests/bench/bench_convex.py

Model: dataset A's engine (datasets.md; mass, CG, inertia of problems/nvhteam_6dof.yaml) on SIX
mounts × three axes = 18 rate variables, rigid base (6 DOF): dataset A's three mounts plus
three made up for the benchmark (their mirror images through the engine CG, same rates). Window
"every engine mode in [6, 24] Hz", rates 30–400 N/mm. Then the same engine and mounts in a
16-DOF vehicle: problems/paper_16dof.yaml when it exists with six engine mounts, else a
vehicle built here (chassis 6 DOF, four z-only wheels, plausible small-car numbers, as in
bench_response.py). relax() states the LMIs on the engine on a rigid base (6×6); the LMIs on
the full 16×16 pencil (every mode, chassis at 1–2 Hz included, window [0.5, 30] Hz) are timed
as well, for comparison with methods.md (0.81 s for 36 solves).

Timed in the same run: (a) one DPP problem with a Parameter c, canonicalised once, re-solved
36 times; (b) a new problem per c (canonicalised 36 times). Target: (a) ≤ 0.5 s on 6 DOF.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import copy  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from mountopt.model.problem import from_dict, load_problem, read_yaml  # noqa: E402
from mountopt.optim import conic, convex  # noqa: E402
from mountopt.optim.design import design_problem  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 0.5
LOWER, UPPER = 30.0, 400.0
DOFS = ("x", "y", "z", "rx", "ry", "rz")


def six_mount_engine() -> dict:
    d = copy.deepcopy(read_yaml(ROOT / "problems" / "nvhteam_6dof.yaml"))
    d.pop("load_cases", None)
    cg = np.array(d["bodies"]["engine"]["cg_mm"])
    for i in (1, 2, 3):
        e = copy.deepcopy(d["elements"][f"mount_{i}"])
        e["point_mm"] = (2 * cg - np.array(e["point_mm"])).round(3).tolist()
        d["elements"][f"mount_{i + 3}"] = e
    d["name"] = "bench_6mounts"
    return d


def design_section(mounts, lo_hz, hi_hz) -> dict:
    return {"variables": [{"element": m, "axis": a, "lower_n_per_mm": LOWER,
                           "upper_n_per_mm": UPPER} for m in mounts for a in "uvw"],
            "constraints": {"windows": [{"mode": f"engine.{a}", "lo_hz": lo_hz,
                                         "hi_hz": hi_hz} for a in DOFS]},
            "objective": {"rate_deviation": 1.0}}


def vehicle_16dof() -> tuple[dict, str]:
    path = ROOT / "problems" / "paper_16dof.yaml"
    if path.exists():
        p = load_problem(path)
        mounts = [e.name for e in p.system.elements
                  if "engine" in (e.body_a, e.body_b) and e.kind == "mount"]
        if p.system.n == 16 and len(mounts) == 6:
            return copy.deepcopy(p.raw), str(path.relative_to(ROOT))
    d = six_mount_engine()
    d["name"] = "bench_16dof"
    for e in d["elements"].values():
        e["to"] = "chassis"
    d["bodies"]["chassis"] = {"mass_kg": 900, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [350, 1200, 1300]}
    wheels = {"FL": (-1400, -720), "RL": (1400, -720), "RR": (1400, 720), "FR": (-1400, 720)}
    for w, (x, y) in wheels.items():
        d["bodies"][f"wheel_{w}"] = {"mass_kg": 30, "cg_mm": [x, y, -250],
                                     "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}
        d["elements"][f"suspension_{w}"] = {"kind": "suspension", "body": "chassis",
                                            "to": f"wheel_{w}", "point_mm": [x, y, -250],
                                            "rates_n_per_mm": [60, 60, 22]}
        d["elements"][f"tyre_{w}"] = {"kind": "tyre", "body": f"wheel_{w}",
                                      "point_mm": [x, y, -250], "rates_n_per_mm": [1, 1, 200]}
    return d, "built in bench (paper_16dof.yaml absent or without six engine mounts)"


def bound_timings(dp, system=None, lo_hz=6.0, hi_hz=24.0, solver="CLARABEL") -> dict:
    """36 bound solves, DPP (canonicalised once) vs a new problem per c (Clarabel only)."""
    import cvxpy as cp

    model = convex.RigidBaseModel(dp, system)
    n = model.n
    statements = [convex.Spectral("lower", 1, (2 * np.pi * lo_hz) ** 2, n),
                  convex.Spectral("upper", 1, (2 * np.pi * hi_hz) ** 2, n)]
    case = conic.CaseProblem(model, statements, solver)
    checker = convex.Checker(model)
    t0 = time.perf_counter()
    res = case.bounds(checker, np.zeros(model.nv, dtype=bool))
    t_dpp = time.perf_counter() - t0
    first = res["first_solve_s"]
    nv = model.nv
    if solver != "CLARABEL":
        return {"dpp_s": t_dpp, "solves": len(res["statuses"]), "res": res,
                "ok": all(s.value == "optimal" for s in res["statuses"])}
    t0 = time.perf_counter()
    values = []
    for i in range(nv):
        for sense in (1.0, -1.0):
            x = cp.Variable(nv)
            lmis = conic._Lmis(model, statements, x, 0.0, case.a0, case.ai)
            c = np.zeros(nv)
            c[i] = sense
            prob = cp.Problem(cp.Minimize(c @ x), [*lmis.constraints, x >= case.lower_x,
                                                     x <= case.upper_x])
            prob.solve(solver="CLARABEL")
            values.append(float(x.value[i]) * model.nominal[i])
    t_each = time.perf_counter() - t0
    primal = np.array([[res["primal_lower"][i], res["primal_upper"][i]] for i in range(nv)])
    diff = float(np.max(np.abs(primal.reshape(-1) - np.array(values)))) / 1e3
    gap = float(max(np.max(res["primal_lower"] - res["lower"]),
                    np.max(res["upper"] - res["primal_upper"]))) / 1e3
    return {"n": n, "nv": nv, "solves": len(res["statuses"]), "dpp_s": t_dpp, "res": res,
            "first_s": first, "rest_s": t_dpp - first, "each_s": t_each,
            "diff_n_per_mm": diff, "cert_gap_n_per_mm": gap,
            "ok": all(s.value == "optimal" for s in res["statuses"])}


def line(label, r) -> str:
    return (f"{label}: {r['n']} DOF, {r['nv']} variables, {r['solves']} solves (all optimal: "
            f"{r['ok']})\n"
            f"  canonicalised once (DPP): {r['dpp_s']:.3f} s total = first {r['first_s']:.3f} s "
            f"+ {r['solves'] - 1} re-solves {r['rest_s']:.3f} s "
            f"({1e3 * r['rest_s'] / max(r['solves'] - 1, 1):.1f} ms each)\n"
            f"  canonicalised per solve:  {r['each_s']:.3f} s total "
            f"(x{r['each_s'] / r['dpp_s']:.1f}); same bounds to {r['diff_n_per_mm']:.1e} N/mm;"
            f" certified (dual) bound looser than the primal by <= "
            f"{r['cert_gap_n_per_mm']:.1e} N/mm")


def main() -> int:
    import cvxpy as cp

    mounts = [f"mount_{i}" for i in range(1, 7)]
    d6 = six_mount_engine()
    d6["design"] = design_section(mounts, 6.0, 24.0)
    dp6 = design_problem(from_dict(d6, "bench_6mounts.yaml"))
    bound_timings(dp6)  # warm-up: imports, first canonicalisation paths
    r6 = bound_timings(dp6)
    d16, source = vehicle_16dof()
    mounts16 = [n for n, e in d16["elements"].items() if "engine" in (e["body"], e.get("to"))]
    d16["design"] = design_section(mounts16, 6.0, 24.0)
    for v in d16["design"]["variables"]:  # keep each baseline rate inside its box
        k = d16["elements"][v["element"]]["rates_n_per_mm"]["uvw".index(v["axis"])]
        v["lower_n_per_mm"] = min(v["lower_n_per_mm"], k)
        v["upper_n_per_mm"] = max(v["upper_n_per_mm"], k)
    dp16 = design_problem(from_dict(d16, "bench_16dof.yaml"))
    r16_rb = bound_timings(dp16)
    r16_full = bound_timings(dp16, system=dp16.system, lo_hz=0.5, hi_hz=30.0)
    r6_scs = bound_timings(dp6, solver="SCS")
    scs_diff = max(float(np.max(np.abs(r6_scs["res"][k] - r6["res"][k]))) / 1e3
                   for k in ("lower", "upper"))
    t0 = time.perf_counter()
    rel = convex.relax(dp16)
    t_relax16 = time.perf_counter() - t0
    t0 = time.perf_counter()
    rel6 = convex.relax(dp6)
    t_relax6 = time.perf_counter() - t0
    print(f"cvxpy {cp.__version__}, Clarabel; OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}; rates {LOWER:g}-{UPPER:g} N/mm")
    print(line("6-DOF (dataset A engine, six mounts, window [6, 24] Hz)", r6))
    print(line(f"16-DOF problem, LMIs on the rigid base ({source})", r16_rb))
    print(line("16-DOF, LMIs on the full 16x16 pencil (window [0.5, 30] Hz)", r16_full))
    print(f"SCS (eps 1e-9), 6-DOF, DPP: {r6_scs['dpp_s']:.3f} s for {r6_scs['solves']} solves "
          f"(all optimal: {r6_scs['ok']}); certified bounds differ from Clarabel's by <= "
          f"{scs_diff:.2e} N/mm")
    print(f"relax() end to end: 6-DOF {t_relax6:.3f} s ({rel6.verdict}, "
          f"{rel6.stats.relaxation.solves} solves); 16-DOF problem {t_relax16:.3f} s "
          f"({rel.verdict}, {rel.stats.relaxation.solves} solves)")
    ok = r6["dpp_s"] <= TARGET_S and r6["ok"]
    print(f"target: 36 bound solves on 6 DOF <= {TARGET_S} s: {'met' if ok else 'NOT MET'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
