"""Frequency-dependent (tabulated) rates: validation, the constant-rate limit, closed forms of
an engine on four identical mounts, static rates, calibrate on self-consistent frequencies, and
every command taking them (the optimisers: tests/test_dynamic_solve.py)."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from mountopt.model import dynamic_modes
from mountopt.model.batch_response import BatchIdle
from mountopt.model.batch_static import BatchStatic
from mountopt.model.dynamic_modes import ModeIterationError, self_consistent_modes
from mountopt.model.loads import static_axis_ratios, static_solve
from mountopt.model.modal import solve_modes
from mountopt.model.plausibility import unit_warnings
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, load_problem
from mountopt.model.response import dsr_idle, sweep
from mountopt.model.system import rate_basis
from mountopt.model.transmissibility import transmissibility

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

# ------------------------------------------------------- one engine on four identical mounts
# test input: a 150 kg engine on four mounts at (±250, ±200) mm, at the CG's height, so the
# vertical (w) rates couple to nothing and bounce is a pure z mode with K_zz = 4·k_w
MASS, KW_N_PER_MM, F_Z, IDLE_RPM = 150.0, 200.0, 300.0, 900.0
SLOPE = 0.01  # a: scale(f) = 1 + a·f (per Hz), exact between the two rows below
F_TOP = 400.0  # Hz: the table's last row


def four_mounts(table=None, loss_factor=0.1, **extra_el):
    el = {"body": "engine", "rates_n_per_mm": [120.0, 90.0, KW_N_PER_MM],
          "loss_factor": loss_factor, **extra_el}
    if table is not None:
        el["dynamic"] = {"table": table}
    return from_dict({
        "bodies": {"engine": {"mass_kg": MASS, "cg_mm": [0, 0, 500],
                              "inertia_kg_m2": [4.0, 6.0, 7.0], "crank_axis": [0, 1, 0]}},
        "elements": {f"m{i}": {**el, "point_mm": [x, y, 500]}
                     for i, (x, y) in enumerate([(250, 200), (250, -200), (-250, 200),
                                                 (-250, -200)])},
        "excitation": {"body": "engine", "idle_rpm": IDLE_RPM, "sweep_points": 7,
                       "sweep_rpm": [600, 3000],
                       "harmonics": [{"order": 1, "force_n": [0, 0, F_Z]}]},
        "load_cases": {"body": "engine", "static_ratio": 0.7,
                       "cases": {"weight": {"accel_g": [0, 0, -1]}}},
    })


def linear_table(eta0=0.1, eta_slope=2e-4):
    """scale = 1 + a·f and η = η₀ + b·f, exactly linear between 0 and F_TOP Hz."""
    return [[0.0, 1.0, eta0], [F_TOP, 1 + SLOPE * F_TOP, eta0 + eta_slope * F_TOP]]


def test_bounce_frequency_solves_the_nonlinear_eigenproblem():
    p = four_mounts(linear_table())
    kw = 1e3 * KW_N_PER_MM
    # closed form: (2πf)²·m = 4·k_w·(1 + a·f), solved by a scalar root finder
    f_ref = scipy.optimize.brentq(lambda f: (2 * math.pi * f) ** 2 * MASS
                                  - 4 * kw * (1 + SLOPE * f), 1.0, 100.0, xtol=1e-14)
    sc = self_consistent_modes(p.system)
    j = sc.modes.dominant_dofs.index("engine.z")
    assert sc.modes.kef[p.system.dof_index("engine.z"), j] == pytest.approx(100.0, abs=1e-9)
    assert sc.modes.frequencies_hz[j] == pytest.approx(f_ref, rel=1e-6)
    # the nominal frequency (scale 1) is reported beside it: √(4k_w/m)/2π
    assert sc.nominal_frequencies_hz[j] == pytest.approx(
        math.sqrt(4 * kw / MASS) / (2 * math.pi), rel=1e-12)
    assert sc.modes.frequencies_hz[j] > sc.nominal_frequencies_hz[j]


def complex_rate(f_hz, eta0=0.1, eta_slope=2e-4):
    return 1e3 * KW_N_PER_MM * (1 + SLOPE * f_hz) * (1 + 1j * (eta0 + eta_slope * f_hz))


def test_idle_mount_force_uses_the_rate_at_the_idle_frequency():
    p = four_mounts(linear_table())
    f_idle = IDLE_RPM / 60
    w = 2 * math.pi * f_idle
    k = complex_rate(f_idle)  # K* = K*(f_idle)
    ref = abs(k * F_Z / (4 * k - MASS * w**2))  # per mount, along w (pure bounce)
    idle = dsr_idle(p)
    for m in ("m0", "m1", "m2", "m3"):
        u, v, wz = idle["mount_force_n"][m]
        assert wz == pytest.approx(ref, rel=1e-6)
        assert max(u, v) < 1e-9 * ref
    assert idle["damping"]["dynamic_rates"] == ["m0", "m1", "m2", "m3"]


def test_sweep_batch_and_transmissibility_use_k_star_at_each_frequency():
    p = four_mounts(linear_table())
    rpm = np.array([700.0, 1500.0, 2400.0])
    f = rpm / 60
    w = 2 * math.pi * f
    k = complex_rate(f)
    ref = np.abs(k * F_Z / (4 * k - MASS * w**2))
    sw = sweep(p, rpm=rpm)
    assert sw["mount_force_n"]["m0"][:, 2] == pytest.approx(ref, rel=1e-9)
    # the batched kernel (Monte Carlo, band evaluation): the same numbers
    batch = BatchIdle(p, rpm)
    rates = np.array([[r for e in p.system.elements for r in e.rates]])
    _, forces = batch.evaluate(rates)
    assert forces[0, :, 2] == pytest.approx(ref, rel=1e-9)
    # transmissibility per unit z force: each mount carries |K*/(4K* − mω²)|
    tr = transmissibility(p, hz=f)
    assert tr["loads"]["force z"]["mount_force_n"]["m0"] == pytest.approx(ref / F_Z, rel=1e-9)


def test_response_without_the_table_differs():
    """The closed form above is not met by the constant-rate model (the test can fail)."""
    f_idle = IDLE_RPM / 60
    k = complex_rate(f_idle)
    w = 2 * math.pi * f_idle
    ref = abs(k * F_Z / (4 * k - MASS * w**2))
    const = dsr_idle(four_mounts(None))["mount_force_n"]["m0"][2]
    assert abs(const - ref) > 1e-3 * ref


# ------------------------------------------------------------- the constant-rate limit


def with_flat_tables(raw):
    """paper_16dof with every mount given a flat table: scale 1, η the damping.loss_factor."""
    data = copy.deepcopy(raw)
    eta = data["damping"]["loss_factor"]
    for el in data["elements"].values():
        if el.get("kind", "mount") == "mount":
            el["dynamic"] = {"table": [[0.0, 1.0, eta], [30.0, 1.0, eta], [300.0, 1.0, eta]]}
    return data


def close(a, b, rtol=1e-12):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.max(np.abs(a - b)) <= rtol * np.max(np.abs(b))


def test_flat_table_reproduces_the_constant_rate_model():
    base = load_problem(PROBLEMS / "paper_16dof.yaml")
    flat = from_dict(with_flat_tables(base.raw), "flat.yaml")
    assert any(e.dynamic is not None for e in flat.system.elements)
    i0, i1 = dsr_idle(base), dsr_idle(flat)
    assert close(i1["dsr_acceleration_mm_s2"], i0["dsr_acceleration_mm_s2"])
    for m, f in i0["mount_force_n"].items():
        assert close(i1["mount_force_n"][m], f)
    rpm = np.linspace(700, 5000, 9)
    s0, s1 = sweep(base, rpm=rpm), sweep(flat, rpm=rpm)
    assert close(s1["dsr_acceleration_mm_s2"], s0["dsr_acceleration_mm_s2"])
    for m, f in s0["mount_force_n"].items():
        assert close(s1["mount_force_n"][m], f)
    m0, m1 = solve_modes(base.system), self_consistent_modes(flat.system).modes
    assert close(m1.frequencies_hz, m0.frequencies_hz)
    assert close(m1.kef, m0.kef, 1e-9)  # percent; shapes of the same K
    hz = np.geomspace(2, 80, 25)
    t0, t1 = transmissibility(base, hz), transmissibility(flat, hz)
    for label, load in t0["loads"].items():
        assert close(t1["loads"][label]["total_force_n"], load["total_force_n"])
        assert close(t1["loads"][label]["dsr_acceleration_mm_s2"],
                     load["dsr_acceleration_mm_s2"])
    rates = np.array([[r for e in base.system.elements for r in e.rates]])
    b0, b1 = BatchIdle(base, rpm[:3]).evaluate(rates), BatchIdle(flat, rpm[:3]).evaluate(rates)
    assert close(b1[0], b0[0]) and close(b1[1], b0[1])


# --------------------------------------------------------------------------- static rates


def test_static_cases_use_the_table_at_zero_hz():
    table = [[5.0, 0.8, 0.1], [F_TOP, 2.0, 0.1]]  # held at 0.8 below 5 Hz
    p = four_mounts(table)
    assert static_axis_ratios(p)["m0"] == pytest.approx([0.8, 0.8, 0.8])
    # closed form: the weight on four mounts, each w rate × 0.8 (load_cases.static_ratio 0.7
    # is the file-wide default the table replaces)
    u = static_solve(p)["weight"]
    z = u[p.system.dof_index("engine.z")]
    assert z == pytest.approx(-MASS * 9.80665 / (4 * 0.8 * 1e3 * KW_N_PER_MM), rel=1e-9)
    basis, _ = rate_basis(p.system)
    rates = np.array([[r for e in p.system.elements for r in e.rates]])
    assert BatchStatic(p).displacements(rates)[0, 0] == pytest.approx(u, rel=1e-12, abs=1e-15)
    assert not unit_warnings(p)


def test_element_static_ratio_wins_over_the_table_with_a_warning():
    p = four_mounts([[0.0, 0.8, 0.1], [F_TOP, 2.0, 0.1]], static_ratio=0.6)
    assert static_axis_ratios(p)["m0"] == pytest.approx([0.6, 0.6, 0.6])
    warn = [w for w in unit_warnings(p) if "static_ratio" in w]
    assert len(warn) == 4 and "elements.m0.static_ratio: 0.6" in warn[0]
    assert "0.8" in warn[0]


def test_table_on_some_axes_only():
    el_table = {"table": [[0.0, 2.0, 0.3]], "axes": ["w"]}
    data = copy.deepcopy(four_mounts(None).raw)
    for el in data["elements"].values():
        el["dynamic"] = el_table
    p = from_dict(data)
    assert static_axis_ratios(p)["m0"] == pytest.approx([0.7, 0.7, 2.0])
    f_idle = IDLE_RPM / 60
    w = 2 * math.pi * f_idle
    k = 1e3 * KW_N_PER_MM * 2.0 * (1 + 0.3j)  # one row: held at every frequency
    assert dsr_idle(p)["mount_force_n"]["m0"][2] == pytest.approx(
        abs(k * F_Z / (4 * k - MASS * w**2)), rel=1e-9)
    sc = self_consistent_modes(p.system)
    j = sc.modes.dominant_dofs.index("engine.z")
    assert sc.modes.frequencies_hz[j] == pytest.approx(
        math.sqrt(4 * 2.0 * 1e3 * KW_N_PER_MM / MASS) / (2 * math.pi), rel=1e-9)


def test_non_convergence_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(dynamic_modes, "MAX_ITERATIONS", 1)
    with pytest.raises(ModeIterationError, match=r"did not converge in 1 iterations"):
        self_consistent_modes(four_mounts(linear_table()).system)


# ----------------------------------------------------------------------------- validation


def raw_four(dynamic):
    data = copy.deepcopy(four_mounts(None).raw)
    data["elements"]["m1"]["dynamic"] = dynamic
    return data


@pytest.mark.parametrize("dynamic, path, words", [
    ({"table": [[10, 1, 0.1], [5, 1.2, 0.1]]}, "elements.m1.dynamic.table",
     "row 1 has f_hz 5 after 10"),
    ({"table": [[10, 1, 0.1], [10, 1.2, 0.1]]}, "elements.m1.dynamic.table", "ascending"),
    ({"table": [[0, 1, 0.1], [10, 0, 0.1]]}, "elements.m1.dynamic.table[1][1]", "greater than 0"),
    ({"table": [[0, 1, -0.1]]}, "elements.m1.dynamic.table[0][2]", "greater than or equal"),
    ({"table": [[-1, 1, 0.1]]}, "elements.m1.dynamic.table[0][0]", "greater than or equal"),
    ({"table": [[0, 1]]}, "elements.m1.dynamic.table[0]", ""),
    ({"table": []}, "elements.m1.dynamic.table", "at least one row"),
    ({"table": [[0, 1, 0.1]], "axes": ["w", "w"]}, "elements.m1.dynamic.axes", "distinct"),
    ({"table": [[0, 1, 0.1]], "axes": ["z"]}, "elements.m1.dynamic.axes[0]", "'u'"),
    ({"tabel": [[0, 1, 0.1]]}, "elements.m1.dynamic", "table"),
])
def test_bad_tables_name_file_key_and_value(dynamic, path, words):
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(raw_four(dynamic), "mounts.yaml")
    text = str(exc.value)
    assert text.startswith("mounts.yaml: ") and f" {path}" in text and words in text


def test_modal_method_with_tables_is_refused():
    data = raw_four({"table": [[0, 1, 0.1]]})
    data["damping"] = {"method": "modal", "modal_ratio": 0.05}
    with pytest.raises(ProblemError, match=r"mounts.yaml: damping.method: 'modal': expected "
                       r"direct or auto: elements m1"):
        from_dict(data, "mounts.yaml")


# ------------------------------------------------------------ calibrate on dynamic rates


def test_calibrate_takes_self_consistent_frequencies(tmp_path):
    """The bounce of the four-mount engine (a pure z mode) measured on the true engine of
    180 kg: the closed-form root of (2πf)²·m = 4·k_w·(1 + a·f). Calibrating the mass from it
    recovers 180 kg only when the model's frequency is the self-consistent one (the nominal
    √(4k_w/m)/2π would give m/(1 + a·f) instead), and calibrated.yaml reproduces it."""
    import yaml

    from mountopt.calibration import calibrate

    kw, m_true = 1e3 * KW_N_PER_MM, 180.0
    f_meas = scipy.optimize.brentq(lambda f: (2 * math.pi * f) ** 2 * m_true
                                   - 4 * kw * (1 + SLOPE * f), 1.0, 100.0, xtol=1e-14)
    data = copy.deepcopy(four_mounts(linear_table()).raw)
    data["calibration"] = {"parameters": [
        {"body": "engine", "quantity": "mass", "lower_kg": 100, "upper_kg": 250}]}
    problem = tmp_path / "four.yaml"
    problem.write_text(yaml.safe_dump(data, sort_keys=False))
    measured = tmp_path / "m.yaml"
    # the shape pairs it with the model's bounce by MAC (by frequency order it would be mode 1)
    measured.write_text(yaml.safe_dump({"modes": [{"frequency_hz": f_meas, "std_hz": 0.01,
                                                   "shape": {"engine.z": 1.0}}]}))
    payload = calibrate(str(problem), str(measured)).to_dict()
    assert payload["status"] == "calibrated", payload["warnings"]
    (row,) = payload["parameters"]
    assert row["value"] == pytest.approx(m_true, rel=1e-6)
    # the mass a nominal-mode fit would give, 4k_w/(2πf)²: far off, so the test discriminates
    assert abs(4 * kw / (2 * math.pi * f_meas) ** 2 / m_true - 1) > 0.05
    (pair,) = payload["pairs"]
    assert pair["model_hz"] == pytest.approx(f_meas, rel=1e-8)
    assert payload["verification"]["verified"]


# ------------------------------------------------------------------ commands on a dynamic file


def stiffening_file(tmp_path) -> Path:
    """paper_16dof with its mounts stiffening 1.4× from 0 to 40 Hz (test input)."""
    import yaml

    data = copy.deepcopy(load_problem(PROBLEMS / "paper_16dof.yaml").raw)
    for el in data["elements"].values():
        if el.get("kind", "mount") == "mount":
            el["dynamic"] = {"table": [[0.0, 1.0, 0.08], [40.0, 1.4, 0.12]]}
    path = tmp_path / "stiffening.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_modes_reports_self_consistent_and_nominal_frequencies(tmp_path, capsys):
    import json

    path = stiffening_file(tmp_path)
    code = main(["modes", str(path), "--out", str(tmp_path / "out"), "--json", "--no-plots"])
    rep = json.loads(capsys.readouterr().out)
    assert code == 0
    sc = self_consistent_modes(load_problem(path).system)
    f = [m["frequency_hz"] for m in rep["modes"]]
    f_nom = [m["nominal_frequency_hz"] for m in rep["modes"]]
    assert f == pytest.approx(sc.modes.frequencies_hz.tolist(), rel=1e-12)
    assert f_nom == pytest.approx(sc.nominal_frequencies_hz.tolist(), rel=1e-12)
    # stiffening mounts: every engine mode moves up (the wheel hop modes, crossed by engine
    # yaw, may move a little either way)
    engine = [j for j, m in enumerate(rep["modes"]) if m["name"].startswith("engine")]
    assert len(engine) == 6 and all(f[j] > 1.02 * f_nom[j] for j in engine)
    # each frequency is an eigenfrequency of K(f) at itself: a root of det(K(f) − (2πf)²M)
    system = load_problem(path).system
    for fj in f:
        own = solve_modes(system, dynamic_modes.stiffness_at(system, fj)).frequencies_hz
        assert np.min(np.abs(own - fj)) <= 1e-9 * fj
    code = main(["modes", str(path), "--out", str(tmp_path / "out"), "--no-plots"])
    assert code == 0 and "nominal Hz" in capsys.readouterr().out


def test_respond_runs_with_dynamic_rates(tmp_path, capsys):
    import json

    path = stiffening_file(tmp_path)
    code = main(["respond", str(path), "--out", str(tmp_path / "out"), "--json", "--no-plots"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    idle = out["idle"]
    assert idle["damping"]["dynamic_rates"]
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(
        dsr_idle(load_problem(path))["dsr_acceleration_mm_s2"], rel=1e-12)
    shares = [m["share_percent"] for m in idle["per_order"][0]["participation"]]
    assert sum(shares) == pytest.approx(100.0, abs=1e-6)  # Φη = X decomposes exactly


def test_service_submission_takes_every_command_on_dynamic_rates(tmp_path):
    from mountopt.service import jobspec

    text = stiffening_file(tmp_path).read_text()
    problem, _ = jobspec.check_problem(text)
    for command in ("modes", "respond", "solve", "check", "robust", "sweep", "pareto",
                    "compare", "calibrate"):
        jobspec.check_command(problem, command)  # none refused (snubbers: test_snubbers)


def test_respond_draws_the_rates_and_the_nominal_modes(tmp_path, capsys):
    import yaml

    path = tmp_path / "four.yaml"
    path.write_text(yaml.safe_dump(four_mounts(linear_table()).raw))
    code = main(["respond", str(path), "--out", str(tmp_path / "out")])
    capsys.readouterr()
    assert code == 0
    folder = tmp_path / "out" / "four"
    assert (folder / "dynamic_rates.png").stat().st_size > 0
    assert (folder / "campbell.png").stat().st_size > 0


def test_worked_example_modes_and_idle_dsr():
    """problems/paper_16dof_dynamic.yaml: the README's numbers (rounded as written there)."""
    dyn = load_problem(PROBLEMS / "paper_16dof_dynamic.yaml")
    sc = self_consistent_modes(dyn.system)
    engine = {n: f for n, f in zip(sc.modes.names, sc.modes.frequencies_hz, strict=True)
              if n.startswith("engine")}
    assert engine["engine roll"] == pytest.approx(11.02, abs=0.005)
    assert engine["engine vertical"] == pytest.approx(7.80, abs=0.005)
    assert dsr_idle(dyn)["dsr_acceleration_mm_s2"] == pytest.approx(53.1, abs=0.05)
    const = load_problem(PROBLEMS / "paper_16dof.yaml")
    assert dsr_idle(const)["dsr_acceleration_mm_s2"] == pytest.approx(31.9, abs=0.05)


def test_the_rates_figure_draws_one_line_per_distinct_law():
    """paper_16dof_dynamic.yaml: one hydromount and five mounts on the same table (the file's
    text, read here) give two curves, the shared one naming its five mounts, instead of five
    lines drawn over one another."""
    import yaml
    from mountopt.model.dynamic_rates import dynamic_elements
    from mountopt.model.problem import load_problem

    from mountopt.response_plots import _law_label, _same_law_groups

    path = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof_dynamic.yaml"
    raw = yaml.safe_load(path.read_text())["elements"]
    by_law: dict[str, list[str]] = {}
    for name, spec in raw.items():
        if "dynamic" in spec:
            by_law.setdefault(repr(spec["dynamic"]), []).append(name)
    groups = _same_law_groups(dynamic_elements(load_problem(path).system),
                              np.linspace(0.0, 60.0, 200))
    assert sorted(sorted(g[0]) for g in groups) == sorted(sorted(v) for v in by_law.values())
    shared = next(g for g in groups if len(g[0]) > 1)
    label = _law_label(shared[0], shared[1])
    assert label.startswith(f"the same law on {len(shared[0])} mounts (uvw):")
    assert all(n in label.replace("\n", " ") for n in shared[0])
