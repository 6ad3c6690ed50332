"""Trade-off studies: the paper's soft-to-hard sweep and the NVH–durability Pareto front.

sweep: every selected rate × s for s from soft to hard (the paper's "optimisation programme"),
modes, static load cases and the idle response of all scales by the batched model (stacked
eigh and solves), the constraints and objective of each scale evaluated on those values as the
numpy verification does; a scale is feasible when it meets the declared constraints with every
rate inside its declared bounds.
pareto: ε-constraint front, minimise the NVH term subject to max static mount deflection ≤ ε,
one IPOPT structure re-solved per ε (warm-started from the previous point), each verified.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from mountopt.model import units
from mountopt.optim.constraints import Deflection, declared_constraints
from mountopt.optim.design import DesignProblem, body_modes
from mountopt.optim.objective import (
    durability_cases,
    max_mount_deflection_mm,
    mount_names,
    objective_refs,
    objective_terms,
    weighted_objective,
)
from mountopt.optim.verify import bound_checks, design_problem_at, verify

INACTIVE_RTOL = 1e-3  # relative slack below ε at which the ε-constraint counts as inactive
SWEEP_PARALLEL_MIN = 16  # scales below which forking costs more than it saves


def with_objective(dp: DesignProblem, objective: dict[str, float]) -> DesignProblem:
    """The same design problem with another objective (the file is not touched); a term the
    file declares as a mapping (dsr_band with its rpm band) keeps it, with the new weight."""
    declared = dp.spec.objective
    objective = {t: (declared[t].model_copy(update={"weight": w})
                     if hasattr(declared.get(t), "weight") else w)
                 for t, w in objective.items()}
    design = dp.spec.model_copy(update={"objective": objective})
    spec = dp.problem.spec.model_copy(update={"design": design})
    return dataclasses.replace(dp, problem=dataclasses.replace(dp.problem, spec=spec))


def selected_mask(dp: DesignProblem, selection: str | None) -> np.ndarray:
    """Variables to scale: all, or a comma list of element names / '<element>.<axis>'."""
    if not selection:
        return np.ones(len(dp.variables), dtype=bool)
    wanted = [s.strip() for s in selection.split(",") if s.strip()]
    mask = np.array([v.name in wanted or v.element in wanted for v in dp.variables])
    unknown = [w for w in wanted if not any(w in (v.name, v.element) for v in dp.variables)]
    if unknown:
        raise dp.problem.error("--rates", unknown[0],
                               f"expected design variables or their elements "
                               f"({', '.join(v.name for v in dp.variables)})")
    return mask


def nvh_term(dp: DesignProblem) -> str:
    """The NVH objective of the front: the declared one if any, else DSR or mount force."""
    for t in ("dsr_band", "dsr_idle", "mount_force_peak", "mount_force_sum"):
        if t in dp.spec.objective:
            return t
    return "dsr_idle" if dp.problem.spec.dsr is not None else "mount_force_peak"


# ------------------------------------------------------------------------------- sweep


def sweep(dp: DesignProblem, scales, selection: str | None = None, progress=None) -> dict:
    from mountopt.model.modal import Modes

    scales = np.asarray(scales, dtype=float)
    mask = selected_mask(dp, selection)
    designs = np.array([np.where(mask, dp.baseline * s, dp.baseline) for s in scales])
    t0 = time.perf_counter()
    rates = np.array([np.asarray(dp.rate_vector(k)).reshape(-1) for k in designs])
    system = dp.system
    batch = sweep_modes(dp, designs, rates)
    body_names = tuple(b.name for b in system.bodies)
    refs = objective_refs(dp)
    has_dsr = dp.problem.spec.dsr is not None and dp.problem.spec.excitation is not None
    has_loads = bool(dp.problem.spec.load_cases and dp.problem.spec.load_cases.cases)
    values = batched_values(dp, rates, batch)
    constraints = declared_constraints(dp)

    def row_of(i):
        s, k = scales[i], designs[i]
        kef = batch.kef[i]
        modes = Modes(system.dof_labels, body_names, (2 * np.pi * batch.frequencies_hz[i]) ** 2,
                      batch.shapes[i], kef,
                      np.array([kef[sl].sum(axis=0) for sl in system.body_slices.values()]))
        ver = verify(dp, k, modes=modes, precomputed=values[i], constraints=constraints)
        # a scaled rate can leave its declared box: that design is not one of the problem's
        bounds = bound_checks(dp, k)
        problem = design_problem_at(dp, k)
        row = {"scale": float(s), "variables": dp.variables_n_per_mm(k),
               "feasible": ver.satisfied and all(c.satisfied for c in bounds),
               "outside_bounds": [v.name for v, c in zip(dp.variables, bounds, strict=True)
                                  if not c.satisfied],
               "checks": {c.name: c.satisfied for c in ver.checks + bounds},
               "engine_modes": [{"frequency_hz": float(modes.frequencies_hz[j]),
                                 "name": modes.names[j],
                                 "decoupling_percent": float(modes.decoupling[j])}
                                for j in body_modes(modes, dp.body)]}
        terms = objective_terms(dp, k, precomputed=values[i], modes=modes)
        if has_dsr:
            row["dsr_idle_mm_s2"] = terms["dsr_idle"] if "dsr_idle" in terms else \
                values[i].dsr_mm_s2
        if has_loads:
            row["max_deflection_mm"] = terms["deflection_max"] if "deflection_max" in terms \
                else max_mount_deflection_mm(problem, dp.body, values[i].deflections)
        row["objective"] = weighted_objective(dp, terms, refs)
        row["terms"] = terms
        return row

    # The numpy checks of each scale dominate (a few ms each): chunks of scales go to forked
    # workers, the batched modes above are shared with them.
    from mountopt.optim import parallel

    chunks = [c for c in np.array_split(np.arange(len(scales)), 8) if len(c)]
    n_workers = parallel.workers(len(chunks)) if len(scales) >= SWEEP_PARALLEL_MIN else 1
    rows = []
    for chunk_rows in parallel.ordered_map(lambda idx: [row_of(i) for i in idx], chunks,
                                           n_workers):
        rows += chunk_rows
        for row in chunk_rows:
            if progress:
                progress(row)
    feasible = [r for r in rows if r["feasible"]]
    best = min(feasible, key=lambda r: r["objective"]) if feasible else None
    return {"scales": scales.tolist(), "selection": [v.name for v, m in
                                                     zip(dp.variables, mask, strict=True) if m],
            "rows": rows, "transitions": transitions(rows),
            "recommended": None if best is None else best["scale"],
            "wall_time_s": time.perf_counter() - t0}


def sweep_modes(dp: DesignProblem, designs: np.ndarray, rates: np.ndarray):
    """BatchModes of the designs: the stacked eigh of one K each, or with dynamic rates each
    design's self-consistent modes (model.dynamic_modes, one design at a time)."""
    from mountopt.model.batch import BatchModal, BatchModes
    from mountopt.model.dynamic_modes import self_consistent_modes
    from mountopt.model.dynamic_rates import has_dynamic

    if not has_dynamic(dp.system):
        return BatchModal(dp.system).modes(rates)
    found = [self_consistent_modes(dp.system_at(k)).modes for k in designs]
    return BatchModes(np.array([m.frequencies_hz for m in found]),
                      np.array([m.shapes for m in found]), np.array([m.kef for m in found]))


def batched_values(dp: DesignProblem, rates: np.ndarray, modes) -> list:
    """Per design (rows of `rates`, N/m, at the declared geometry): the static displacements
    of every load case and the idle DSR and mount forces, by the batched model (stacked
    solves), as `optim.verify.Precomputed`. modes: the designs' BatchModes (for a modal
    damping ratio)."""
    from mountopt.optim.verify import Precomputed

    problem = dp.problem
    n = len(rates)
    static, deflections = [None] * n, [None] * n
    lc = problem.spec.load_cases
    if lc is not None and lc.cases:
        from mountopt.model.batch_static import BatchStatic

        bs = BatchStatic(problem)
        u = bs.displacements(rates)
        d = bs.deflections(u).reshape(n, len(bs.cases), -1, 3)  # [design, case, element, axis]
        names = [e.name for e in problem.system.elements]
        static = [dict(zip(bs.cases, u[i], strict=True)) for i in range(n)]
        deflections = [{case: dict(zip(names, d[i, c], strict=True))
                        for c, case in enumerate(bs.cases)} for i in range(n)]
    dsr, forces = [None] * n, [None] * n
    # the idle response where the sweep reads it: a DSR point, or a force or DSR term
    wanted = problem.spec.dsr is not None or bool(
        {"dsr_idle", "mount_force_peak", "mount_force_sum"} & set(dp.spec.objective))
    if problem.spec.excitation is not None and wanted:
        from mountopt.model.batch_response import BatchIdle

        idle = BatchIdle(problem, [problem.spec.excitation.idle_rpm])
        lam = (2 * np.pi * modes.frequencies_hz) ** 2
        a, f = idle.evaluate(rates, modes=(lam, modes.shapes) if idle.zeta else None)
        if a is not None:
            dsr = [float(x) for x in a[:, 0]]
        per_axis = f[:, 0].reshape(n, -1, 3)
        forces = [dict(zip(idle.mounts, per_axis[i], strict=True)) for i in range(n)]
    return [Precomputed(static[i], dsr[i], forces[i], deflections[i]) for i in range(n)]


def transitions(rows) -> list[dict]:
    """Where each constraint starts or stops holding between consecutive scales."""
    out = []
    for a, b in zip(rows, rows[1:], strict=False):
        for name, ok in b["checks"].items():
            before = a["checks"].get(name)
            if before is not None and before != ok:
                out.append({"constraint": name, "between": [a["scale"], b["scale"]],
                            "event": "starts holding" if ok else "stops holding"})
    return out


# ------------------------------------------------------------------------------ pareto


def pareto(dp: DesignProblem, points: int = 30, progress=None) -> dict:
    """ε-constraint front NVH vs max static mount deflection, every point verified."""
    from mountopt.optim import case_driver, ipopt

    if not (dp.problem.spec.load_cases and dp.problem.spec.load_cases.cases):
        raise dp.problem.error("load_cases", "(missing)",
                               "the durability axis of the front needs load cases")
    t0 = time.perf_counter()
    term = nvh_term(dp)
    dp_nvh, dp_dur = with_objective(dp, {term: 1.0}), with_objective(dp, {"deflection_max": 1.0})
    form = ipopt.IpoptFormulation(dp_nvh, envelope=True)
    soft = case_driver.solve(dp_nvh, formulation=form)
    # The stiff end point solves each side case from the NVH optimum of the same case: a
    # verified feasible start on the case's side, far closer than the declared start.
    stiff = case_driver.solve(dp_dur, case_starts=case_driver.case_start_rates(soft))
    eps_lo = stiff.terms["deflection_max"] if stiff.verified else None
    eps_hi = _max_deflection(dp, soft.k, soft.geometry) \
        if soft.verified else None
    if eps_lo is None or eps_hi is None:
        return {"term": term, "points": [], "message": "the end points did not verify: "
                f"min deflection {stiff.status}, min {term} {soft.status}",
                "wall_time_s": time.perf_counter() - t0}
    lo = eps_lo * (1 + 1e-6)
    grid = np.linspace(lo, max(eps_hi, lo), points) if eps_hi > lo else np.array([lo])
    names = mount_names(dp.system, dp.body)
    cases = durability_cases(dp.problem)
    # Two continuations, one solve per ε each: down from the NVH optimum (tightening ε, on the
    # band side its enumeration chose) and up from the stiffest design (on its side). Each
    # point starts from the previous design of its pass; the envelope below keeps the best.
    # The passes are independent, so they run side by side on forked workers.
    def run_pass(spec):
        eps_seq, origin, tightening = spec
        side = [origin.stats.cases.chosen_case] if origin.stats.cases.chosen_case \
            else None
        start, warm = origin.k, origin.warm
        points = []
        for eps in eps_seq:
            extra = [Deflection(c, m, a, units.mm(eps))
                     for c in cases for m in names for a in range(3)]
            res = case_driver.solve(dp_nvh, formulation=form, start=start, only_cases=side,
                              g_bounds={ipopt.ENVELOPE: (-eps, eps)}, extra_constraints=extra,
                              warm=warm, warm_fallback=False)
            k = res.k
            points.append({"epsilon_mm": float(eps), "status": str(res.status),
                           "verified": res.verified, "nvh": res.terms.get(term),
                           "max_deflection_mm": _max_deflection(dp, k,
                                                                res.geometry),
                           "variables": res.variables, "iterations": res.stats.iterations,
                           "wall_time_s": res.stats.wall_time_s,
                           "solved_at_epsilon_mm": float(eps)})
            if res.verified:
                start, warm = k, res.warm
                if not tightening and points[-1]["max_deflection_mm"] < eps * (1 - INACTIVE_RTOL):
                    # ε no longer binds: a KKT point with the ε-constraint inactive stays one for
                    # every larger ε (the re-solves returned it in one iteration), so the larger
                    # ε take it from the envelope below instead of a solve each
                    break
            elif tightening:
                break  # a tighter ε on this side will not be easier; the other pass covers it
        return points

    from mountopt.optim import parallel

    passes = [(grid[::-1], soft, True), (grid, stiff, False)]
    out = []
    for points in parallel.ordered_map(run_pass, passes, parallel.workers(len(passes))):
        out += points
        for point in points:
            if progress:
                progress(point)
    out = lower_envelope(grid, out, [soft, stiff], term, dp)
    base = objective_terms(dp_nvh, dp.baseline)
    return {"term": term, "points": out,
            "baseline": {"nvh": base.get(term),
                         "max_deflection_mm": _max_deflection(dp, dp.baseline)},
            "end_points": {"min_deflection_mm": eps_lo, "deflection_at_min_nvh_mm": eps_hi},
            "infeasible_epsilon_mm": [p["epsilon_mm"] for p in out if not p["verified"]],
            "wall_time_s": time.perf_counter() - t0}


def lower_envelope(grid, points, extra_results, term, dp) -> list[dict]:
    """Each ε gets the best verified design found at any ε with deflection ≤ ε.

    Every verified design is feasible for every ε at or above its own max deflection (within
    the verification tolerance), so a local optimum of one ε-solve never hides a better design
    found by another: the front is monotone by construction. `solved_at_epsilon_mm` says where
    each design came from; an ε that no verified design fits is reported unverified.
    """
    tol = dp.spec.solver.verify_tol
    pool = [p for p in points if p["verified"]]
    for res in extra_results:
        if res.verified:
            k, geometry = res.k, res.geometry
            pool.append({"nvh": objective_terms(with_objective(dp, {term: 1.0}), k,
                                                geometry)[term],
                         "max_deflection_mm": _max_deflection(dp, k, geometry),
                         "variables": res.variables,
                         "status": str(res.status), "verified": True,
                         "solved_at_epsilon_mm": None, "iterations": res.stats.iterations,
                         "wall_time_s": res.stats.wall_time_s})
    out = []
    for eps in grid:
        fits = [q for q in pool if q["max_deflection_mm"] <= eps * (1 + tol)]
        if fits:
            out.append(dict(min(fits, key=lambda q: q["nvh"]), epsilon_mm=float(eps)))
        else:
            out.append({"epsilon_mm": float(eps), "status": "no_design_found", "verified": False,
                        "nvh": None, "max_deflection_mm": None, "variables": {},
                        "solved_at_epsilon_mm": float(eps)})
    return out


def _max_deflection(dp: DesignProblem, k, geometry=None) -> float:
    """At the design's own mount positions/angles: the declared ones understated it by 0.5 %
    and moved points across ε when positions were variables."""
    return max_mount_deflection_mm(design_problem_at(dp, k, geometry), dp.body)
