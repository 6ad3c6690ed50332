"""A certificate is never false: exit 3 of `check` (and solve's "infeasible") only for proofs.

The two reproductions of the false certificate (a windowed mode that must move to the other side
of the band and change its place in the frequency order), each kind of proof on a problem where
it applies, and property tests: random rigid-base problems with a planted feasible design whose
windowed mode must cross the band (check never proves them infeasible, solve finds a verified
design), and random problems with a mode that no design in the box can move out of the band
(the screen proves them infeasible, and no sampled design meets them).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
MOUNTS = {"mount_1": [350, 300, 0], "mount_2": [350, -300, 0], "mount_3": [-350, 300, 0],
          "mount_4": [-350, -300, 0]}


def _aligned_problem(name, w_rate, w_box, idle_rpm, ratio, window) -> dict:
    """The issue's reproduction: a symmetric engine on four aligned mounts, only the four
    vertical rates vary."""
    return {
        "name": name,
        "bodies": {"engine": {"mass_kg": 100, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [3.0, 5.0, 6.0], "crank_axis": [0, 1, 0]}},
        "elements": {m: {"body": "engine", "point_mm": p,
                         "rates_n_per_mm": [142.122, 166.796, w_rate]}
                     for m, p in MOUNTS.items()},
        "excitation": {"idle_rpm": idle_rpm, "order": 1},
        "design": {
            "variables": [{"element": m, "axis": "w", "lower_n_per_mm": w_box[0],
                           "upper_n_per_mm": w_box[1]} for m in MOUNTS],
            "constraints": {"isolation": {"ratio": ratio},
                            "windows": [{"mode": "engine.z", "lo_hz": window[0],
                                         "hi_hz": window[1]}]},
            "objective": {"rate_deviation": 1.0}},
    }


def _write(tmp_path: Path, data: dict, name: str | None = None) -> Path:
    path = tmp_path / f"{name or data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run(capsys, *argv) -> tuple[int, dict]:
    capsys.readouterr()
    code = main([*map(str, argv), "--json"])
    return code, json.loads(capsys.readouterr().out)


def _with_rates(data: dict, rates: dict[str, list[float]]) -> dict:
    out = copy.deepcopy(data)
    for m, r in rates.items():
        out["elements"][m]["rates_n_per_mm"] = [float(x) for x in r]
    return out


def _vertical_hz(w_n_per_mm: float) -> float:
    # closed form: four equal vertical springs k under a mass m at its CG, aligned axes:
    # the bounce mode decouples, f = sqrt(4k/m) / 2π
    return float(np.sqrt(4 * w_n_per_mm * 1e3 / 100.0) / (2 * np.pi))


# -------------------------------------------------------------------- the two reproductions

DOWN = dict(name="h_screen_down", w_rate=193.445, w_box=(58.0335, 193.445), idle_rpm=630,
            ratio=1.05, window=(5.0, 9.5))  # engine.z at 14 Hz must drop below the band
UP = dict(name="h_screen_up", w_rate=79.95, w_box=(60.0, 250.0), idle_rpm=825, ratio=1.02,
          window=(14.5, 16.0))  # engine.z at 9 Hz must climb above x, y and the band


@pytest.mark.parametrize("case, w_feasible", [(DOWN, 0.4 * 193.445), (UP, 222.0)],
                         ids=["down", "up"])
def test_a_windowed_mode_that_must_cross_the_band_is_not_certified_infeasible(
        tmp_path, capsys, case, w_feasible):
    data = _aligned_problem(**case)
    path = _write(tmp_path, data)
    lo_hz, hi_hz = case["window"]
    assert lo_hz <= _vertical_hz(w_feasible) <= hi_hz  # the planted design meets the window

    design = _write(tmp_path, _with_rates(data, {m: [142.122, 166.796, w_feasible]
                                                 for m in MOUNTS}), "design")
    code, out = _run(capsys, "check", path, "--design", design, "--out", tmp_path)
    assert code == 0 and out["design_feasible"] and out["verdict"].startswith("feasible")
    assert out["screen"]["infeasible"] is False and out["proofs"] == []

    code, out = _run(capsys, "check", path, "--out", tmp_path)
    assert code == 1  # the baseline misses the window; nothing is proved
    assert out["screen"]["infeasible"] is False and out["exit_code"] == 1
    assert not all(c["reason"] for c in out["screen"]["cases"])

    code, out = _run(capsys, "solve", path, "--out", tmp_path)
    assert code == 0 and out["verified"] and out["status"] == "optimal"
    z = [c for c in out["constraints"] if c["name"].startswith("window engine.z")]
    assert z and z[0]["satisfied"]


def test_solve_calls_locally_infeasible_no_design_found_not_infeasible():
    from mountopt.optim.ipopt import IPOPT_STATUS
    from mountopt.optim.result import Status

    assert IPOPT_STATUS["Infeasible_Problem_Detected"] == Status.LOCALLY_INFEASIBLE
    assert Status.NO_DESIGN.value == "no_design_found"


# ----------------------------------------------------------------- each kind of proof fires

def test_the_screen_proves_a_band_that_holds_a_mode_at_every_design(tmp_path, capsys):
    """The vertical mode of DOWN's box lies in [f(58.0335), f(193.445)] = [7.67, 14.0] Hz at
    every design (closed form above); a band (7.5, 14.5) Hz therefore always holds it."""
    lo, hi = 7.5, 14.5
    assert lo < _vertical_hz(58.0335) and _vertical_hz(193.445) < hi
    data = _aligned_problem(**DOWN)
    f = np.sqrt(lo * hi)
    data["excitation"]["idle_rpm"] = float(60 * f)
    data["design"]["constraints"] = {"isolation": {"ratio": float(np.sqrt(hi / lo))}}
    code, out = _run(capsys, "check", _write(tmp_path, data), "--out", tmp_path)
    assert code == 3 and "the eigenvalue screen" in out["proofs"]  # the relaxation may too
    assert out["screen"]["infeasible"] and all(c["reason"] for c in out["screen"]["cases"])
    assert any("Weyl" in a for a in out["screen"]["assumptions"])
    # without the relaxation, solve's own screen proves it before IPOPT runs
    code, out = _run(capsys, "solve", _write(tmp_path, data), "--out", tmp_path,
                     "--no-relaxation")
    assert code == 1 and out["status"] == "infeasible"
    assert "eigenvalue screen" in out["message"] and out["solver"]["iterations"] == 0


def test_the_relaxation_certificate_still_proves_the_shipped_infeasible_window(tmp_path,
                                                                                capsys):
    code, out = _run(capsys, "check", PROBLEMS / "infeasible_window.yaml", "--out", tmp_path)
    assert code == 3 and "the relaxation" in out["proofs"]
    assert out["relaxation"]["certified_infeasible"] is True
    assert out["internal_error"] is None


def test_a_coupled_model_applies_the_band_only_to_windowed_modes(tmp_path, capsys):
    """On the 16-DOF paper case the number of engine modes can change with the rates, so the
    screen makes no band-count claim; it has no window, so nothing is screened."""
    code, out = _run(capsys, "check", PROBLEMS / "paper_16dof.yaml", "--out", tmp_path)
    assert code == 1 and out["screen"]["verdict"] == "not screened"
    assert out["screen"]["infeasible"] is False


# ------------------------------------------------------------------------ property tests

def _random_engine(rng) -> dict:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    inertia = q @ np.diag(rng.uniform(2.5, 7.0, 3)) @ q.T
    return {"mass_kg": float(rng.uniform(80, 160)), "cg_mm": [0.0, 0.0, 0.0],
            "inertia_kg_m2": [[float(round(v, 6)) for v in row]
                              for row in (inertia + inertia.T) / 2],
            "crank_axis": [0, 1, 0]}


def _random_problem(rng, name: str) -> dict:
    a, b = rng.uniform(250, 420), rng.uniform(200, 350)
    points = {m: [float(sx * a + rng.uniform(-40, 40)), float(sy * b + rng.uniform(-40, 40)),
                  float(rng.uniform(-120, 120))]
              for m, (sx, sy) in zip(MOUNTS, [(1, 1), (1, -1), (-1, 1), (-1, -1)], strict=True)}
    rates = {m: [float(round(v, 3)) for v in rng.uniform(80, 300, 3)] for m in MOUNTS}
    return {"name": name, "bodies": {"engine": _random_engine(rng)},
            "elements": {m: {"body": "engine", "point_mm": points[m], "rates_n_per_mm": rates[m]}
                         for m in MOUNTS},
            "design": {"variables": [
                {"element": m, "axis": ax, "lower_n_per_mm": round(0.3 * rates[m][i], 3),
                 "upper_n_per_mm": round(3.0 * rates[m][i], 3)}
                for m in MOUNTS for i, ax in enumerate("uvw")],
                "objective": {"rate_deviation": 1.0}}}


def _modes_of(data: dict, tmp_path: Path):
    """(frequencies Hz, DOF label → mode) of a problem file's rates, by the project's modal
    analysis and KEF assignment (what check --design judges by)."""
    from mountopt.model.modal import solve_modes
    from mountopt.model.problem import load_problem
    from mountopt.optim.design import identify

    path = _write(tmp_path, data, "probe")
    system = load_problem(path).system
    modes = solve_modes(system)
    ident = identify(system, modes, "engine")
    own_kef = {lab: modes.kef[system.dof_index(lab), j] for lab, j in ident.items()}
    return modes.frequencies_hz, ident, own_kef


def _independent_frequencies(data: dict) -> np.ndarray:
    """The same rigid body on aligned springs assembled here from scratch (SI): K = Σ Lᵀ diag(k)
    L with L = [I, −skew(r − c)], M = diag(m, m, m) ⊕ J; frequencies of (K, M)."""
    import scipy.linalg

    eng = data["bodies"]["engine"]
    mass = np.zeros((6, 6))
    mass[:3, :3] = eng["mass_kg"] * np.eye(3)
    mass[3:, 3:] = np.asarray(eng["inertia_kg_m2"])
    K = np.zeros((6, 6))
    for e in data["elements"].values():
        x, y, z = np.asarray(e["point_mm"]) / 1e3
        L = np.hstack([np.eye(3), -np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])])
        K += L.T @ np.diag(np.asarray(e["rates_n_per_mm"]) * 1e3) @ L
    return np.sqrt(scipy.linalg.eigvalsh(K, mass)) / (2 * np.pi)


def _planted(seed: int, tmp_path: Path):
    """A random problem whose box just holds its baseline and a planted design (only the
    vertical rates vary on even seeds, all twelve on odd ones), a band in a gap of the planted
    spectrum such that one labelled mode lies on the other side of it at the baseline, and a
    window on that mode around its planted frequency. A narrow box lets the eigenvalue bounds
    rule out most spreads, so the spread that holds the planted design must be enumerated.
    None if this seed gives no such mode."""
    rng = np.random.default_rng(seed)
    data = _random_problem(rng, f"planted_{seed}")
    base_f, base_id, base_kef = _modes_of(data, tmp_path)
    axes = "w" if seed % 2 == 0 else "uvw"
    factors = rng.uniform(0.3, 2.5, (len(MOUNTS), 3))
    planted = {m: [r * s if ax in axes else r for r, s, ax in
                   zip(e["rates_n_per_mm"], factors[n], "uvw", strict=True)]
               for n, (m, e) in enumerate(data["elements"].items())}
    data["design"]["variables"] = [
        {"element": m, "axis": ax,
         "lower_n_per_mm": float(round(0.97 * min(data["elements"][m]["rates_n_per_mm"][i],
                                                  planted[m][i]), 3)),
         "upper_n_per_mm": float(round(1.03 * max(data["elements"][m]["rates_n_per_mm"][i],
                                                  planted[m][i]), 3))}
        for m in MOUNTS for i, ax in enumerate("uvw") if ax in axes]
    design = _with_rates(data, planted)
    f, ident, kef = _modes_of(design, tmp_path)
    np.testing.assert_allclose(f, _independent_frequencies(design), rtol=1e-9)
    for i in range(5):
        if f[i + 1] / f[i] < 1.08:
            continue
        gap = f[i + 1] - f[i]
        lo, hi = f[i] + 0.25 * gap, f[i + 1] - 0.25 * gap
        for label, j in sorted(ident.items()):
            below_now, below_base = f[j] < lo, base_f[base_id[label]] < 0.5 * (lo + hi)
            if below_now == below_base or min(kef[label], base_kef[label]) < WELL_NAMED:
                continue
            half = 0.1 * gap
            window = [float(f[j] - half), float(f[j] + half)]
            data["excitation"] = {"idle_rpm": float(60 * np.sqrt(lo * hi)), "order": 1}
            data["design"]["constraints"] = {
                "isolation": {"ratio": float(np.sqrt(hi / lo))},
                "windows": [{"mode": label, "lo_hz": window[0], "hi_hz": window[1]}]}
            return data, _with_rates(data, planted), label
    return None


N_PLANTED = 10
# a window on a mode that is mostly its own DOF at the baseline and at the planted design (KEF
# %): with strongly mixed modes which one carries the label changes by a KEF assignment that
# IPOPT's continuous tracking may not follow (a known limit, not a certificate question)
WELL_NAMED = 70.0


@pytest.fixture(scope="module")
def planted_problems(tmp_path_factory):
    """The first N_PLANTED seeds that give a planted problem with a crossing mode."""
    tmp = tmp_path_factory.mktemp("planted")
    found = [p for p in (_planted(seed, tmp) for seed in range(200)) if p is not None]
    assert len(found) >= N_PLANTED
    return found[:N_PLANTED]


@pytest.mark.parametrize("index", range(N_PLANTED))
def test_planted_feasible_problems_are_never_certified_infeasible(tmp_path, capsys,
                                                                  planted_problems, index):
    data, design, label = planted_problems[index]
    path = _write(tmp_path, data)
    code, out = _run(capsys, "check", path, "--design", _write(tmp_path, design, "design"),
                     "--out", tmp_path)
    assert code == 0, [c for c in out["constraints"] if not c["satisfied"]]
    assert out["proofs"] == [] and out["internal_error"] is None
    code, out = _run(capsys, "check", path, "--out", tmp_path)
    assert code != 3 and out["proofs"] == [] and out["screen"]["infeasible"] is False
    code, out = _run(capsys, "solve", path, "--out", tmp_path)
    assert out["status"] != "infeasible"
    assert out["verified"], out["message"]


@pytest.mark.parametrize("seed", range(6))
def test_random_problems_with_a_trapped_mode_are_proved_infeasible(tmp_path, capsys, seed):
    """Weyl: the j-th frequency of every design in the box lies in [f_j(soft), f_j(stiff)];
    a band strictly around that interval holds the j-th mode at every design."""
    from mountopt.model.modal import solve_modes
    from mountopt.model.problem import load_problem
    from mountopt.optim.design import design_problem

    rng = np.random.default_rng(100 + seed)
    data = _random_problem(rng, f"trapped_{seed}")
    for v in data["design"]["variables"]:  # a narrow box: ×0.9 … ×1.1
        r = data["elements"][v["element"]]["rates_n_per_mm"]["uvw".index(v["axis"])]
        v["lower_n_per_mm"], v["upper_n_per_mm"] = round(0.9 * r, 3), round(1.1 * r, 3)
    dp = design_problem(load_problem(_write(tmp_path, data)))
    soft, stiff = (solve_modes(dp.system_at(k)).frequencies_hz for k in (dp.lower, dp.upper))
    j = int(rng.integers(0, 6))
    lo, hi = 0.97 * soft[j], 1.03 * stiff[j]
    data["excitation"] = {"idle_rpm": float(60 * np.sqrt(lo * hi)), "order": 1}
    data["design"]["constraints"] = {"isolation": {"ratio": float(np.sqrt(hi / lo))}}
    path = _write(tmp_path, data)
    code, out = _run(capsys, "check", path, "--out", tmp_path)
    assert code == 3 and "the eigenvalue screen" in out["proofs"]
    # no sampled design meets it (a falsification test of the proof, independent of it)
    k = np.exp(rng.uniform(np.log(dp.lower), np.log(dp.upper), (300, len(dp.lower))))
    for row in k:
        f = solve_modes(dp.system_at(row)).frequencies_hz
        assert np.any((f > lo) & (f < hi))


def test_a_proof_next_to_a_verified_design_is_an_internal_error_not_a_certificate(
        tmp_path, capsys, monkeypatch):
    """The guard itself: were a proof ever wrong (here a screen made to rule out every case),
    check must not exit 3 next to a design that passes the verification; it reports an
    internal error and the verdict 'unknown'."""
    from mountopt.optim import feasibility
    from mountopt.optim.cases import Screen, ScreenCase

    data = _aligned_problem(**DOWN)
    path = _write(tmp_path, data)
    design = _write(tmp_path, _with_rates(data, {m: [142.122, 166.796, 0.4 * 193.445]
                                                 for m in MOUNTS}), "design")
    wrong = Screen(True, (ScreenCase("every case", (), "a wrong proof"),))
    monkeypatch.setattr(feasibility, "screen_box", lambda *a, **k: wrong)
    code, out = _run(capsys, "check", path, "--design", design, "--out", tmp_path)
    assert code == 0 and out["design_feasible"]
    assert out["proofs"] == [] and out["verdict"] == "unknown"
    assert out["internal_error"].startswith("internal error: the checked design passes")
