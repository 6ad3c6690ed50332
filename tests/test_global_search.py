"""The global stage of the search (optim.global_search): its smooth model agrees with the numpy
model it stands for, its gradients with central differences, and a case-directed local search
keeps its side case."""

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, load_problem
from mountopt.optim import global_search
from mountopt.optim.constraints import Band, declared_constraints
from mountopt.optim.design import body_modes, design_problem, rate_box
from mountopt.optim.ipopt import IpoptFormulation
from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
from mountopt.optim.verify import verify

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.fixture(scope="module")
def paper():
    return design_problem(load_problem(PROBLEMS / "paper_16dof.yaml"))


def _rigid_force_problem():
    """nvhteam_6dof.yaml with its rates only (positions frozen) and a mount-force objective."""
    data = yaml.safe_load((PROBLEMS / "nvhteam_6dof.yaml").read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    data["design"].pop("positions")
    data["design"]["objective"] = {"mount_force_sum": 1.0, "rate_deviation": 0.2}
    return design_problem(from_dict(data))


def _model(dp):
    return global_search.SmoothModel(dp, declared_constraints(dp), objective_refs(dp))


def _point(dp, seed):
    rng = np.random.default_rng(seed)
    return dp.start * np.exp(rng.uniform(-0.3, 0.3, len(dp.start)))


@pytest.mark.parametrize("which", ["paper", "rigid"])
def test_objective_is_the_numpy_models_and_gradients_are_central_differences(paper, which):
    dp = paper if which == "paper" else _rigid_force_problem()
    model = _model(dp)
    k = _point(dp, 1)
    f, df, g, dg = model.evaluate(k)
    # the value: the package's numpy objective (optim.objective), computed independently
    assert f == pytest.approx(weighted_objective(dp, objective_terms(dp, k), objective_refs(dp)),
                              rel=1e-9)
    x, h = np.log(k), 1e-6
    fd_f, fd_g = [], []
    for e in np.eye(len(x)):
        plus, minus = model.evaluate(np.exp(x + h * e)), model.evaluate(np.exp(x - h * e))
        fd_f.append((plus[0] - minus[0]) / (2 * h))
        fd_g.append((plus[2] - minus[2]) / (2 * h))
    assert np.max(np.abs(np.array(fd_f) - df)) <= 1e-6 * np.max(np.abs(df))
    assert np.max(np.abs(np.array(fd_g).T - dg)) <= 1e-6 * np.max(np.abs(dg))


@pytest.fixture(scope="module")
def case4(paper):
    """The local search of the 4-below case from the "u stiff, v and w soft" axis pattern."""
    model = _model(paper)
    lo, hi = (np.log(b) for b in rate_box(paper))
    x = global_search.axis_patterns(paper, lo, hi)[4]  # (u, v, w) = (stiff, soft, soft)
    for _ in range(3):  # SLSQP stops at MAX_ITER: go on from where it stopped
        x = global_search.local_search(model, x, lo, hi, below=4)
    return np.exp(x)


def test_margins_hold_exactly_where_the_verification_passes(paper, case4):
    # the same constraints as optim.verify: the smallest margin is ≥ −tol exactly when verify
    # passes, at random designs around the (infeasible) baseline and at a feasible design
    model = _model(paper)
    tol = paper.spec.solver.verify_tol
    seen = set()
    for k in [_point(paper, seed) for seed in range(8)] + [case4]:
        _, _, g, _ = model.evaluate(k)
        ok = verify(paper, k).satisfied
        seen.add(ok)
        assert (g.min() >= -tol) == ok
    assert seen == {True, False}


def test_case_directed_search_keeps_its_side_of_the_band(paper, case4):
    # the 4-below case ends with exactly four engine modes below the band's lower edge and two
    # above its upper edge
    band = next(c for c in declared_constraints(paper) if isinstance(c, Band))
    modes = solve_modes(paper.system_at(case4))
    f = np.sqrt(modes.eigenvalues[body_modes(modes, "engine")]) / (2 * np.pi)
    tol = paper.spec.solver.verify_tol * band.hi_hz
    assert np.sum(f <= band.lo_hz + tol) == 4 and np.sum(f >= band.hi_hz - tol) == 2


def test_axis_patterns_are_the_eight_corners_by_local_axis(paper):
    lo, hi = (np.log(b) for b in rate_box(paper))
    patterns = global_search.axis_patterns(paper, lo, hi)
    axes = np.array([n.rsplit(".", 1)[-1] for n in paper.names])
    assert len(patterns) == 8
    for x in patterns:
        u = (x - lo) / (hi - lo)
        for a in "uvw":  # one value per axis, PATTERN_END or its mirror
            vals = set(np.round(u[axes == a], 12))
            end = global_search.PATTERN_END
            assert vals in ({round(end, 12)}, {round(1 - end, 12)})


def test_band_counts_are_the_cases_left_after_the_screen(paper):
    form = IpoptFormulation(paper)
    cases = [c for c in form.cases() if not form.screen(c)]
    counts = global_search.band_counts(form.constraints, cases, form.f_ref)
    # 7 counts of 6 engine modes below the band, m = 0 ruled out by the Weyl screen (at the
    # stiffest rates only 5 modes reach the band's upper edge: docs/search.md)
    assert counts == [1, 2, 3, 4, 5, 6]


def test_what_the_stage_does_not_model_is_said():
    dp = design_problem(load_problem(PROBLEMS / "nvhteam_6dof.yaml"))  # positions as variables
    why = global_search.unsupported(dp, declared_constraints(dp))
    assert why == "mount positions or angles are design variables"


def test_an_unidentified_window_label_keeps_the_number_of_margins():
    """SLSQP needs the same number of constraint rows at every evaluation: a window whose
    label no mode carries gives as many (violated) rows as one that is found (bench problem
    limits_windows_04 crashed with 228 rows against 227 before)."""
    from mountopt.optim.constraints import Window

    dp = _rigid_force_problem()
    cons = declared_constraints(dp)
    windows = [c for c in cons if isinstance(c, Window)]
    assert windows and any(np.isfinite(c.hi_hz) for c in windows)
    model = global_search.SmoothModel(dp, cons, objective_refs(dp))
    model.evaluate(dp.start)
    state = model._state
    found = [model._margins(c, state)[0].shape for c in windows]
    state._ident = {}  # no mode carries any label
    lost = [model._margins(c, state) for c in windows]
    assert [g.shape for g, _ in lost] == found
    assert all(np.all(g == -1.0) and np.all(dg == 0.0) for g, dg in lost)


def test_the_two_passes_keep_each_cases_better_best():
    """With windows the stage runs twice (labels followed by shape, then re-decided by KEF);
    per side case the merged stage keeps a verified best before an unverified one, then the
    lower objective, and counts both passes' work."""
    C, S = global_search.Candidate, global_search.GlobalStage
    k = np.ones(2)
    followed = S(True, "", 10, 4, 3, 100, 1.0, (C(k, 0.5, None, 1, True), C(k, 2.0, 3, 0, True),
                                                C(k, 9.0, 4, None, False)))
    redecided = S(True, "", 10, 5, 3, 120, 2.0, (C(2 * k, 0.4, None, 0, True),
                                                 C(2 * k, 3.0, 3, 1, True),
                                                 C(2 * k, 8.0, 4, None, True)))
    merged = global_search._merged(followed, redecided)
    by_case = {c.below: c for c in merged.candidates}
    assert by_case[None].objective == 0.4 and by_case[3].objective == 2.0
    assert by_case[4].verified and by_case[4].objective == 8.0  # verified beats unverified 9
    assert [c.objective for c in merged.candidates] == [0.4, 2.0, 8.0]
    assert (merged.starts, merged.verified, merged.hops, merged.evaluations, merged.passes) == \
        (20, 9, 6, 220, 2)
    assert merged.wall_time_s == 3.0


@pytest.mark.slow
def test_a_window_label_on_a_coupled_mode_is_reached():
    """limits_windows_08 of the bench's seeded generator (tests/bench/problem_families.py,
    seed 0): the independent 30-start SLSQP yardstick found 0.00426522 (its row in
    docs/bench/search_rigid6_limits_windows.json), at a design where the roll window's label
    sits on a mostly-bounce mode; the search with labels only followed by shape ended at
    0.00495169 (16 % worse). With the re-decided pass it must come within 1 % of the
    yardstick or better, verified."""
    import sys

    import mountopt

    sys.path.insert(0, str(Path(__file__).resolve().parent / "bench"))
    import problem_families

    p = problem_families.generate_one("limits_windows", 8, seed=0)
    assert p.name == "limits_windows_08"
    result = mountopt.solve(p.load())
    assert result.verified and result.objective <= 0.00426522 * 1.01
