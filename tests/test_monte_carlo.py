"""Monte Carlo over production tolerances: the batched static, response and modal evaluations
against the plain numpy model per design, the yield against a per-sample loop over
optim.verify.verify, identical results on every executor, the Wilson interval, the worst
corner, and the frequency elasticities against finite differences and Euler's theorem."""

from __future__ import annotations

import concurrent.futures
import copy
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.batch import BatchModal
from mountopt.model.batch_response import BatchIdle
from mountopt.model.batch_static import BatchStatic
from mountopt.model.conditions import SOLVER_STEP
from mountopt.model.loads import load_vectors, static_solve
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, read_yaml
from mountopt.model.response import dsr_idle, reference_dsr_mm_s2
from mountopt.model.system import rate_basis
from mountopt.optim import monte_carlo as mc
from mountopt.optim.constraints import Deflection
from mountopt.optim.design import design_problem
from mountopt.optim.verify import verify

from mountopt import executor

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _paper(tolerances=None, constraints=None, damping=None) -> dict:
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    if tolerances is not None:
        data["tolerances"] = tolerances
    if constraints is not None:
        data["design"]["constraints"] = constraints
    if damping is not None:
        data["damping"] = damping
    return data


# A design problem whose yield lies strictly between 0 and 1 under ±15 %, with every kind of
# constraint the paper's model supports (exclusion band, window, decoupling, separation,
# deflection limits, compliance, DSR), and toleranced masses and an idle band.
MIXED = {
    "exclusion": {"delta_hz": 0.8},
    "windows": [{"mode": "engine.ry", "lo_hz": 5.3, "hi_hz": 6.1}],
    "decoupling": [{"mode": "engine.z", "min_percent": 45}],
    "separation": [{"mode": "engine.x", "other": "engine.y", "delta_hz": 0.45}],
    "compliance": [{"load_case": "bump_2.5g", "max_n_mm": 370000}],
    "dsr_max_mm_s2": 42,
}
MIXED_TOL = {"rates_percent": 15, "correlation": "per_element", "idle_rpm_band": 40,
             "elements": {"suspension_FL": {"w": 10}},
             "bodies": {"engine": {"mass_percent": 3, "inertia_percent": 6}}}


@pytest.fixture(scope="module")
def mixed():
    problem = from_dict(_paper(MIXED_TOL, MIXED), "mixed.yaml")
    return design_problem(problem)


def _random_rates(system, n, seed, spread=0.4):
    k0 = np.array([r for e in system.elements for r in e.rates])
    return k0 * (1 + spread * np.random.default_rng(seed).uniform(-1, 1, (n, len(k0))))


def _with_rates(problem, rates):
    system = problem.system
    elements = [dataclasses.replace(e, rates=tuple(rates[3 * i:3 * i + 3]))
                for i, e in enumerate(system.elements)]
    return dataclasses.replace(problem, system=system.replace_elements(elements))


# ----------------------------------------------------------------------- batched = plain


def test_batched_static_solves_equal_the_plain_model():
    problem = from_dict(_paper(), "paper.yaml")
    rates = _random_rates(problem.system, 12, 1)
    batch = BatchStatic(problem)
    u = batch.displacements(rates)
    d = batch.deflections(u)
    work = batch.work(u)
    basis = rate_basis(problem.system)[0]
    for i in range(len(rates)):
        one = _with_rates(problem, rates[i])
        ref = static_solve(one)  # model.loads, scipy-free numpy solve per design
        loads = load_vectors(one)
        for c, case in enumerate(batch.cases):
            scale = np.abs(ref[case]).max()
            assert np.abs(u[i, c] - ref[case]).max() <= 1e-10 * scale
            assert np.abs(d[i, c] - basis.T @ ref[case]).max() <= 1e-10 * scale
            assert work[i, c] == pytest.approx(loads[case] @ ref[case], rel=1e-10)


def test_batched_static_with_a_heavier_engine_equals_the_plain_model():
    problem = from_dict(_paper(), "paper.yaml")
    rates = _random_rates(problem.system, 4, 2)
    factor = np.array([0.9, 1.0, 1.07, 1.2])
    u = BatchStatic(problem).displacements(rates, factor)
    for i in range(4):
        system = _with_rates(problem, rates[i]).system
        bodies = tuple(dataclasses.replace(b, mass=b.mass * factor[i]) if b.name == "engine"
                       else b for b in system.bodies)
        heavy = dataclasses.replace(problem, system=dataclasses.replace(system, bodies=bodies))
        ref = static_solve(heavy)
        for c, case in enumerate(ref):
            assert np.abs(u[i, c] - ref[case]).max() <= 1e-10 * np.abs(ref[case]).max()


@pytest.mark.parametrize("damping", [None, {"loss_factor": 0.08, "modal_ratio": 0.03}])
def test_batched_dsr_and_mount_forces_equal_dsr_idle(damping):
    problem = from_dict(_paper(damping=damping), "paper.yaml")
    rates = _random_rates(problem.system, 10, 3)
    speeds = [810.0, 850.0, 1230.0]
    batch = BatchIdle(problem, speeds)
    modes = None
    if damping:
        bm = BatchModal(problem.system).modes(rates)
        modes = ((2 * np.pi * bm.frequencies_hz) ** 2, bm.shapes)
    dsr, forces = batch.evaluate(rates, modes=modes)
    for i in range(len(rates)):
        for j, rpm in enumerate(speeds):
            one = _with_rates(problem, rates[i])
            ex = one.spec.excitation.model_copy(update={"idle_rpm": rpm})
            one = dataclasses.replace(one, spec=one.spec.model_copy(update={"excitation": ex}))
            ref = dsr_idle(one)
            assert dsr[i, j] == pytest.approx(reference_dsr_mm_s2(ref), rel=1e-10)
            f = np.concatenate([ref["mount_force_n"][m] for m in batch.mounts])
            np.testing.assert_allclose(forces[i, j], f, rtol=1e-10, atol=1e-10 * f.max())


def test_batched_modes_with_their_own_masses_equal_solve_modes():
    problem = from_dict(_paper(), "paper.yaml")
    system = problem.system
    rates = _random_rates(system, 6, 4)
    rng = np.random.default_rng(5)
    mf, jf = rng.uniform(0.9, 1.1, (6, 6)), rng.uniform(0.9, 1.1, (6, 6))
    ev = mc.SampleEvaluator(design_problem(problem), design_problem(problem).baseline)
    batch = BatchModal(system).modes_with_mass(rates, ev.mass_matrices(mf, jf))
    for i in range(6):
        one = mc.sample_problem(ev, rates[i], mf[i], jf[i])
        ref = solve_modes(one.system)  # scipy eigh on the scaled bodies
        np.testing.assert_allclose(batch.frequencies_hz[i], ref.frequencies_hz, rtol=1e-10)
        np.testing.assert_allclose(batch.kef[i], ref.kef, atol=1e-8)


# ------------------------------------------------------------------- yield = verify loop


@pytest.mark.slow  # over ~5 s in the default run's measurements
def test_monte_carlo_pass_fail_equals_verify_per_sample(mixed):
    n, chunk, seed = 200, 80, 11
    run = mc.run_monte_carlo(mixed, mixed.baseline, samples=n, seed=seed, chunk_samples=chunk)
    ev = mc.SampleEvaluator(mixed, mixed.baseline, rpm=mc.idle_speeds(mixed.problem))
    band = mixed.problem.tolerances.idle_rpm_band
    assert 850.0 in ev.rpm and (ev.rpm[0], ev.rpm[-1]) == (850.0 - band, 850.0 + band)
    assert np.max(np.diff(ev.rpm)) <= SOLVER_STEP + 1e-9  # the band resolved, as the solvers
    reference = []
    for c, size in enumerate(mc.chunk_sizes(n, chunk)):
        d = mc.draw(mixed.problem.tolerances, ev.nominal, size, mc.chunk_rng(seed, c))
        reference += [mc.reference_pass(ev, d.rates[i], d.mass[i], d.inertia[i])
                      for i in range(size)]
    np.testing.assert_array_equal(run.passed, reference)
    y = run.result.yield_estimate
    assert 0 < y.passed < n  # the comparison sees both outcomes
    assert (y.passed, y.samples) == (sum(reference), n)


def test_per_constraint_violations_equal_verify_per_sample(mixed):
    n, seed = 60, 3
    ev = mc.SampleEvaluator(mixed, mixed.baseline)  # nominal idle only: verify's own speed
    d = mc.draw(mixed.problem.tolerances, ev.nominal, n, np.random.default_rng(seed))
    batch = ev.evaluate(d)
    picked = [c for c, con in enumerate(ev.constraints) if not isinstance(con, Deflection)
              or con.element == "trans_mount_LH"]
    for i in range(n):
        problem = mc.sample_problem(ev, d.rates[i], d.mass[i], d.inertia[i])
        fixed = dataclasses.replace(mixed, problem=problem, base_rates=d.rates[i],
                                    rate_map=np.zeros((len(d.rates[i]), len(mixed.variables))))
        modes = solve_modes(problem.system)
        for c in picked:
            ver = verify(fixed, mixed.baseline, constraints=[ev.constraints[c]], modes=modes)
            assert batch.satisfied[i, c] == ver.satisfied, (i, ev.constraints[c].name)
    assert 0 < batch.satisfied[:, picked].sum() < batch.satisfied[:, picked].size


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_serial_local_processes_and_dask_give_identical_results(mixed):
    from distributed import LocalCluster

    kwargs = {"samples": 300, "seed": 5, "chunk_samples": 70}
    serial = mc.run_monte_carlo(mixed, mixed.baseline, executor=executor.Serial(), **kwargs)
    with executor.LocalProcesses(2) as local:
        forked = mc.run_monte_carlo(mixed, mixed.baseline, executor=local, **kwargs)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, executor.Dask(
                          cluster.scheduler_address) as dask, \
            concurrent.futures.ThreadPoolExecutor(1) as pool:
        remote = pool.submit(mc.run_monte_carlo, mixed, mixed.baseline, executor=dask,
                             **kwargs).result(timeout=240)
    # the same samples everywhere: identical pass/fail and yield; the values agree to round-off
    # (BLAS kernels may round differently in another process)
    for other in (forked, remote):
        np.testing.assert_array_equal(other.passed, serial.passed)
        assert other.result.yield_estimate == serial.result.yield_estimate
        assert [c.violations for c in other.result.constraints] == \
            [c.violations for c in serial.result.constraints]
        np.testing.assert_allclose(other.frequencies, serial.frequencies, rtol=1e-12)
    assert serial.result.yield_estimate.passed == int(serial.passed.sum())


def test_another_seed_gives_other_samples(mixed):
    a = mc.run_monte_carlo(mixed, mixed.baseline, samples=50, seed=1)
    b = mc.run_monte_carlo(mixed, mixed.baseline, samples=50, seed=2)
    assert not np.array_equal(a.frequencies, b.frequencies)


# ------------------------------------------------------------------------- statistics


def test_wilson_interval_against_newcombe_and_the_closed_form():
    # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score): 81/263 gives
    # 0.2553-0.3662, 15/148 gives 0.0624-0.1605
    assert mc.wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=5e-5)
    assert mc.wilson_interval(15, 148) == pytest.approx((0.0624, 0.1605), abs=5e-5)
    # closed form at 0 successes: [0, z²/(n + z²)]
    z, n = mc.Z95, 20
    assert mc.wilson_interval(0, n) == pytest.approx((0.0, z * z / (n + z * z)), rel=1e-12)
    assert mc.wilson_interval(n, n) == pytest.approx((n / (n + z * z), 1.0), rel=1e-12)


@pytest.mark.parametrize(("p", "w"), [(0.5, 0.01), (0.9, 0.01), (1.0, 0.005), (0.437, 0.02)])
def test_samples_needed_is_the_least_n_reaching_the_half_width(p, w):
    def half(n):
        z = mc.Z95
        return z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))

    n = mc.samples_for_half_width(p, w)
    assert half(n) <= w < half(n - 1)
    if 0 < p < 1:  # the normal approximation z²p(1−p)/w² is within a few samples of it
        assert n == pytest.approx(mc.Z95**2 * p * (1 - p) / w**2, rel=0.01)


# ------------------------------------------------------------------------------- corners


def test_worst_corner_of_one_toleranced_rate_is_its_soft_end():
    # one factor (trans_mount_LH.w ± 20 %): 2 corners; the bump deflection of that mount is
    # largest at the soft end, evaluated independently on the plain model at 0.8 k
    problem = from_dict(_paper({"elements": {"trans_mount_LH": {"w": 20}}}), "paper.yaml")
    dp = design_problem(problem)
    run = mc.run_monte_carlo(dp, dp.baseline, samples=100, seed=0)
    row = next(c for c in run.result.constraints
               if c.name == "deflection bump_2.5g trans_mount_LH.w")
    assert row.corner_method.startswith("all 2^1 = 2 corners")
    assert dict(row.worst_corner.ends) == {"trans_mount_LH.w": -1}
    rates = np.array([r for e in problem.system.elements for r in e.rates])
    rates[3 * 1 + 2] *= 0.8
    u = static_solve(_with_rates(problem, rates))["bump_2.5g"]
    d_mm = abs(rate_basis(problem.system)[0][:, 5] @ u) * 1e3
    assert row.worst_corner.margin == pytest.approx((20 - d_mm) / 20, rel=1e-9)
    assert row.worst_corner.margin <= row.worst_sampled_margin


def test_many_factors_use_one_at_a_time_corners(mixed):
    run = mc.run_monte_carlo(mixed, mixed.baseline, samples=40, seed=0)
    dims = mc.corner_dimensions(mixed.problem.tolerances)
    assert len(dims) == 9 and mc.MAX_CORNER_DIMS >= 9  # 7 elements + engine mass, inertia
    assert run.result.constraints[0].corner_method.startswith("all 2^9")


# -------------------------------------------------------------------------- elasticities


def test_elasticities_match_finite_differences_and_sum_to_one_half():
    problem = from_dict(_paper({"rates_percent": 15}), "paper.yaml")
    dp = design_problem(problem)
    ev = mc.SampleEvaluator(dp, dp.baseline)
    el = mc.elasticities(ev)
    basis = rate_basis(problem.system)[0]
    m = problem.system.mass_matrix()
    k0 = ev.nominal

    def log_f(k):
        lam = np.linalg.eigvals(np.linalg.solve(m, (basis * k) @ basis.T)).real
        return 0.5 * np.log(np.sort(lam))

    modes = solve_modes(problem.system)
    order = {lab: int(np.argmin(np.abs(modes.frequencies_hz - f)))
             for lab, f in zip(el.modes, el.frequencies_hz, strict=True)}
    h = 1e-6
    for p in range(0, len(k0), 5):
        up, down = k0.copy(), k0.copy()
        up[p] *= math.exp(h)
        down[p] *= math.exp(-h)
        fd = (log_f(up) - log_f(down)) / (2 * h)  # central difference in ln k
        for i, lab in enumerate(el.modes):
            assert el.values[i][p] == pytest.approx(fd[order[lab]], abs=1e-7)
    # Euler's theorem: λ(αk) = αλ(k) (K = Σ k_p b_p b_pᵀ, M fixed), so Σ_p ∂lnλ/∂ln k_p = 1
    # and, f ∝ √λ, Σ_p ∂ln f/∂ln k_p = 1/2 for every mode
    for row in el.values:
        assert sum(row) == pytest.approx(0.5, abs=1e-10)


# ------------------------------------------------------------------------------------ CLI


def _cli(tmp_path, *argv):
    return subprocess.run([sys.executable, "-m", "mountopt", *argv], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)


@pytest.mark.slow  # over ~5 s in the default run's measurements
def test_cli_robust_writes_its_outputs_and_json(tmp_path):
    path = tmp_path / "paper_tol.yaml"
    path.write_text(yaml.safe_dump(_paper({"rates_percent": 15}), sort_keys=False))
    proc = _cli(tmp_path, "robust", str(path), "--samples", "300", "--seed", "4", "--serial",
                "--json")
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    folder = tmp_path / "results" / "paper_16dof" / "robust"  # the file's name:
    assert json.loads((folder / "robust.json").read_text())["yield"] == payload["yield"]
    for name in ("constraints.csv", "modes.csv", "elasticities.csv", "mode_histograms.png",
                 "elasticities.png"):
        assert (folder / name).stat().st_size > 0, name
    # the paper's baseline has engine roll and yaw inside the isolation band: yield 0
    assert payload["yield"]["passed"] == 0 and payload["yield"]["wilson_95"][0] == 0.0
    iso = next(c for c in payload["constraints"] if c["name"].startswith("isolation"))
    assert iso["violation_probability"] == 1.0
    assert [m["label"] for m in payload["modes"]] == [f"engine.{a}" for a in
                                                     ("x", "y", "z", "rx", "ry", "rz")]
    assert payload["samples_needed"]["samples"] > 0
    again = _cli(tmp_path, "robust", str(path), "--samples", "300", "--seed", "4", "--json",
                 "--no-plots")
    assert again.returncode == 0, again.stderr
    other = json.loads(again.stdout)
    assert other["yield"] == payload["yield"]  # local processes: the same samples
    for a, b in zip(other["modes"], payload["modes"], strict=True):
        assert a["p50"] == pytest.approx(b["p50"], rel=1e-12)
    assert not (folder / "mode_histograms.png").exists()


@pytest.mark.parametrize(("argv", "words"), [
    (["--samples", "0"], "--samples: 0: expected a whole number from 1"),
    (["--seed", "-1"], "--seed: -1: expected a whole number from 0"),
    (["--half-width", "0"], "--half-width"),
])
def test_cli_robust_bad_options(tmp_path, argv, words):
    path = tmp_path / "paper_tol.yaml"
    path.write_text(yaml.safe_dump(_paper({"rates_percent": 15}), sort_keys=False))
    proc = _cli(tmp_path, "robust", str(path), "--serial", *argv)
    assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr


def test_cli_robust_needs_a_tolerances_section(tmp_path):
    proc = _cli(tmp_path, "robust", str(PROBLEMS / "paper_16dof.yaml"), "--serial")
    assert proc.returncode == 2
    assert "tolerances: '(missing)': expected a `tolerances:` section" in proc.stderr


def test_cli_robust_reads_a_design_file_as_check_does(tmp_path):
    data = _paper({"rates_percent": 15})
    path = tmp_path / "paper_tol.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    design = copy.deepcopy(data)
    design["elements"]["engine_mount_RH"]["rates_n_per_mm"][0] = 150.0  # a design variable
    design_path = tmp_path / "design.yaml"
    design_path.write_text(yaml.safe_dump(design, sort_keys=False))
    proc = _cli(tmp_path, "robust", str(path), "--design", str(design_path), "--samples",
                "50", "--serial", "--json", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["design_source"] == str(design_path)
    assert payload["design"]["engine_mount_RH.u"] == pytest.approx(150.0)
    # the yaw mode is mostly engine_mount_RH.u (elasticity 0.43 at 178 N/mm): softer here
    base = _cli(tmp_path, "robust", str(path), "--samples", "50", "--serial", "--json",
                "--no-plots")
    rz = [next(m for m in json.loads(p.stdout)["modes"] if m["label"] == "engine.rz")
          for p in (proc, base)]
    assert rz[0]["nominal_hz"] < rz[1]["nominal_hz"]
    design["bodies"]["engine"]["mass_kg"] = 140  # not a design variable: refused as check does
    design_path.write_text(yaml.safe_dump(design, sort_keys=False))
    bad = _cli(tmp_path, "robust", str(path), "--design", str(design_path), "--serial")
    assert bad.returncode == 2 and "bodies.engine.mass_kg" in bad.stderr
