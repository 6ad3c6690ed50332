"""The sweep on the batched model (stacked static and idle solves) gives the payload the
per-scale numpy path gives: the rows are recomputed here one design at a time with verify,
objective_terms, dsr_idle and the static solve, without any batched value."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, read_yaml
from mountopt.model.response import dsr_idle, reference_dsr_mm_s2
from mountopt.optim.design import body_modes, design_problem
from mountopt.optim.objective import (
    max_mount_deflection_mm,
    objective_refs,
    objective_terms,
    weighted_objective,
)
from mountopt.optim.tradeoff import sweep, transitions
from mountopt.optim.verify import bound_checks, design_problem_at, verify

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
EVERY_TERM = {"dsr_idle": 1.0, "mount_force_peak": 0.5, "mount_force_sum": 0.2,
              "deflection_total": 0.3, "deflection_max": 0.1, "rate_deviation": 0.1,
              "decoupling": 0.1}


def per_scale_rows(dp, scales):
    """The sweep's rows the way the sweep computed them before batching: one design at a
    time, every value from the plain numpy model (modes by scipy eigh here)."""
    refs = objective_refs(dp)
    rows = []
    for s in scales:
        k = dp.baseline * s
        problem = design_problem_at(dp, k)
        modes = solve_modes(problem.system)
        ver = verify(dp, k, modes=modes)
        bounds = bound_checks(dp, k)
        terms = objective_terms(dp, k)
        row = {"scale": float(s), "variables": dp.variables_n_per_mm(k),
               "feasible": ver.satisfied and all(c.satisfied for c in bounds),
               "outside_bounds": [v.name for v, c in zip(dp.variables, bounds, strict=True)
                                  if not c.satisfied],
               "checks": {c.name: c.satisfied for c in ver.checks + bounds},
               "engine_modes": [{"frequency_hz": float(modes.frequencies_hz[j]),
                                 "name": modes.names[j],
                                 "decoupling_percent": float(modes.decoupling[j])}
                                for j in body_modes(modes, dp.body)]}
        if problem.spec.dsr is not None:
            row["dsr_idle_mm_s2"] = terms.get("dsr_idle",
                                              reference_dsr_mm_s2(dsr_idle(problem)))
        row["max_deflection_mm"] = terms.get("deflection_max",
                                             max_mount_deflection_mm(problem, dp.body))
        row["objective"] = weighted_objective(dp, terms, refs)
        row["terms"] = terms
        rows.append(row)
    return rows


def assert_same(new, old, path="payload"):
    """Equal structure, keys, strings and booleans; numbers to round-off (batched solves sum
    in another order)."""
    if isinstance(old, dict):
        assert list(new) == list(old), path
        for key in old:
            assert_same(new[key], old[key], f"{path}.{key}")
    elif isinstance(old, list):
        assert len(new) == len(old), path
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            assert_same(a, b, f"{path}[{i}]")
    elif isinstance(old, float) and not isinstance(new, bool):
        assert new == pytest.approx(old, rel=1e-9, abs=1e-12), path
    else:
        assert new == old and type(new) is type(old), path


def _problem(objective=None, damping=None, constraints=None):
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    if objective:
        data["design"]["objective"] = objective
    if damping:
        data["damping"] = damping
    if constraints:
        data["design"]["constraints"] = constraints
    return design_problem(from_dict(data, "paper.yaml"))


@pytest.mark.parametrize("case", ["declared", "every term, modal damping"])
def test_batched_sweep_gives_the_per_scale_payload(case):
    if case == "declared":
        dp = _problem()
    else:
        dp = _problem(EVERY_TERM, {"loss_factor": 0.08, "modal_ratio": 0.02},
                      {"exclusion": {"delta_hz": 0.6}, "dsr_max_mm_s2": 50,
                       "decoupling": [{"mode": "engine.z",
                                                            "min_percent": 50}],
                       "compliance": [{"load_case": "bump_2.5g", "max_n_mm": 400000}]})
    scales = np.geomspace(0.4, 2.5, 12)
    out = sweep(dp, scales)
    old = per_scale_rows(dp, scales)
    assert_same(out["rows"], old)
    assert out["transitions"] == transitions(old)
    feasible = [r for r in old if r["feasible"]]
    best = min(feasible, key=lambda r: r["objective"])["scale"] if feasible else None
    assert out["recommended"] == best
    assert any(r["feasible"] for r in old) != all(r["feasible"] for r in old) or case == \
        "declared"  # the second case sees both outcomes
