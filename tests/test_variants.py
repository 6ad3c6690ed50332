"""Variants in one problem file (issue 29): deep-merge, validation, --variant, side-by-side
output, one design for all variants (worst and weighted), shared parts, check --variant.

Reference numbers: the merge rules are stated in the README (maps merge, lists and scalars
replace); a variant's analysis is compared with the same problem written out as a plain file;
every solve over variants is re-evaluated here by an independent numpy model of the 6-DOF
rigid-base engine (stiffness B diag(r) Bᵀ from the mount points and axes, the mass matrix from
the file's mass and inertia tensor, the static and harmonic solves with numpy.linalg)."""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, read_yaml
from mountopt.model.variants import deep_merge

import mountopt
from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
PAPER = PROBLEMS / "paper_16dof_variants.yaml"
G = 9.80665  # standard gravity (m/s² per g)
HEAVY_MASS = 147.5  # kg: dataset A's 122.922 kg engine × 1.2 (rounded)


def six_dof(objective: str = "worst", weights: dict | None = None) -> dict:
    """Dataset A (problems/nvhteam_6dof.yaml) with two variants: base, and an engine 20 %
    heavier idling at 900 rpm; mount_2 and mount_3 one shared part; minimise the mount
    forces at idle under the file's deflection limits and the √2 isolation band."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d["name"] = "six_variants"
    del d["design"]["positions"]
    d["design"]["objective"] = {"mount_force_sum": 1.0}
    d["design"]["constraints"] = {"isolation": {"ratio": math.sqrt(2)}}
    for m in ("mount_2", "mount_3"):
        d["elements"][m]["rates_n_per_mm"] = [120, 100, 145]
    d["design"]["shared"] = [["mount_2", "mount_3"]]
    d["design"]["variants_objective"] = objective
    if weights:
        d["design"]["variant_weights"] = weights
    d["variants"] = [{"name": "base"},
                     {"name": "heavy", "bodies": {"engine": {"mass_kg": HEAVY_MASS}},
                      "excitation": {"idle_rpm": 900}}]
    return d


def write(tmp_path, data, name="problem.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    return path


def errors_of(exc) -> list[str]:
    return [str(e) for e in (exc.errors if isinstance(exc, ProblemErrors) else [exc])]


# ------------------------------------------------------------------------- the merge rules


def test_deep_merge_maps_merge_lists_and_scalars_replace():
    base = {"bodies": {"engine": {"mass_kg": 135, "cg_mm": [1, 2, 3]}, "chassis": {"m": 1}},
            "limits": [{"a": 1}, {"b": 2}], "name": "x"}
    over = {"bodies": {"engine": {"mass_kg": 162, "cg_mm": [9]}}, "limits": [{"c": 3}],
            "new": {"k": 1}}
    before = copy.deepcopy((base, over))
    out = deep_merge(base, over)
    assert out == {"bodies": {"engine": {"mass_kg": 162, "cg_mm": [9]}, "chassis": {"m": 1}},
                   "limits": [{"c": 3}], "name": "x", "new": {"k": 1}}
    assert (base, over) == before  # neither argument is modified
    out["bodies"]["chassis"]["m"] = 7
    assert base["bodies"]["chassis"]["m"] == 1  # a copy, not shared structure
    assert deep_merge({"a": {"b": 1}}, {"a": 5}) == {"a": 5}  # a scalar replaces a map


def test_variant_is_the_merged_problem():
    """The heavy variant of the shipped file is the paper case with the engine 20 % heavier
    (135 kg in problems/paper_16dof.yaml → 162 kg) and idle 800 rpm; everything else as the
    file (the inertia tensor kept)."""
    heavy = mountopt.load(PAPER, variant="heavy")
    base = mountopt.load(PAPER, variant="base")
    paper = mountopt.load(PROBLEMS / "paper_16dof.yaml")
    assert paper.spec.bodies["engine"].mass_kg == 135
    assert heavy.spec.bodies["engine"].mass_kg == pytest.approx(1.2 * 135)
    assert heavy.spec.excitation.idle_rpm == 800 and base.spec.excitation.idle_rpm == 850
    assert heavy.spec.bodies["engine"].inertia_kg_m2 == paper.spec.bodies["engine"].inertia_kg_m2
    assert base.spec.elements == paper.spec.elements
    assert (heavy.name, heavy.variant) == ("paper_16dof_variants.heavy", "heavy")


# ------------------------------------------------------------------------------ validation


def test_variant_error_names_file_variant_and_key():
    d = six_dof()
    d["variants"][1]["bodies"]["engine"]["mass_kg"] = -3
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(d, "problems/x.yaml")
    msgs = errors_of(exc.value)
    assert any(m.startswith("problems/x.yaml: variants[1] (heavy): bodies.engine.mass_kg: -3")
               and "greater than 0" in m for m in msgs), msgs


def test_defect_of_the_shared_part_reported_once_without_a_variant():
    d = six_dof()
    d["damping"]["loss_factor"] = -1
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(d, "x.yaml")
    msgs = errors_of(exc.value)
    assert len([m for m in msgs if "damping.loss_factor" in m]) == 1
    assert not any("variants[" in m for m in msgs), msgs


@pytest.mark.parametrize("entry, where, says", [
    ({"name": "heavy", "bodys": {}}, "variants[1] (heavy): bodys", "did you mean 'bodies'"),
    ({"name": "base"}, "variants[1].name", "variants[0] has it"),
    ({"bodies": {}}, "variants[1].name", "plain name"),
    ({"name": "heavy", "design": {"variables": []}}, "variants[1] (heavy): design.variables",
     "one design serves every variant"),
    ({"name": "heavy", "elements": {"mount_1": {"rates_n_per_mm": [1, 2, 3]}}},
     "variants[1] (heavy): elements.mount_1.rates_n_per_mm", "the design sets"),
    ({"name": "heavy", "excitation": {"idle_rpm": "fast"}}, "variants[1] (heavy): "
     "excitation.idle_rpm", "expected"),
])
def test_variant_entry_errors(entry, where, says):
    d = six_dof()
    d["variants"][1] = entry
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        mountopt.load_variants(d, "x.yaml")
    msgs = errors_of(exc.value)
    assert any(f"x.yaml: {where}" in m and says in m for m in msgs), msgs


def test_unknown_variant_weight_and_design_section_error_name_the_variant():
    d = six_dof("weighted", {"hevy": 2})
    with pytest.raises(ProblemError, match=r"design.variant_weights.hevy: 'hevy': expected a "
                       r"variant name \(base, heavy\)"):
        mountopt.load_variants(d, "x.yaml")
    d = six_dof()  # a window on a mode the heavy variant's constraints name wrongly
    d["variants"][1]["design"] = {"constraints": {"windows": [{"mode": "engine.q",
                                                               "lo_hz": 1, "hi_hz": 2}]}}
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        mountopt.load_variants(d, "x.yaml")
    assert any("variants[1] (heavy): design.constraints.windows[0]" in m
               for m in errors_of(exc.value)), errors_of(exc.value)


def test_load_needs_a_variant_and_names_them():
    with pytest.raises(ProblemError, match="this file declares variants"):
        mountopt.load(PAPER)
    with pytest.raises(ProblemError, match=r"--variant: 'hevy': unknown variant; did you mean "
                       r"'heavy'\? the file declares base, heavy"):
        mountopt.load(PAPER, variant="hevy")
    with pytest.raises(ProblemError, match="declares no `variants:`"):
        mountopt.load(PROBLEMS / "paper_16dof.yaml", variant="base")


# ---------------------------------------------------------------------------- shared parts


def test_shared_parts_one_variable_per_axis():
    from mountopt.optim.design import design_problem

    dp = design_problem(mountopt.load(six_dof(), variant="base"))
    assert dp.names == [f"mount_{i}.{a}" for i in (1, 2) for a in "uvw"]  # mount_3 follows 2
    r = dp.rates(dp.baseline * np.array([1.1, 1.2, 1.3, 0.7, 0.8, 0.9]))
    assert np.array_equal(r["mount_2"], r["mount_3"])


@pytest.mark.parametrize("change, says", [
    (lambda d: d["design"].update(shared=[["mount_2", "mount_4"]]),
     "design.shared[0][1]: 'mount_4': expected an element name"),
    (lambda d: d["design"].update(shared=[["mount_1", "mount_2"], ["mount_2", "mount_3"]]),
     "design.shared[1][0]: 'mount_2': is already in design.shared[0]"),
    (lambda d: d["design"]["variables"][7].update(upper_n_per_mm=300),
     "design.variables[7] (mount_3.v): '[30, 300] N/mm': differs from [30, 400] N/mm of "
     "mount_2.v"),
    (lambda d: d["elements"]["mount_3"].update(rates_n_per_mm=[80, 156, 150]),
     "elements.mount_3.rates_n_per_mm: [80, 156, 150]: differs from [120, 100, 145] of mount_2"),
])
def test_shared_part_errors(change, says):
    d = six_dof()
    del d["variants"]
    change(d)
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(d, "x.yaml")
    assert any(says in m for m in errors_of(exc.value)), errors_of(exc.value)


# ------------------------------------------------------------------ --variant, side by side


def run_json(capsys, *argv):
    code = main([*map(str, argv), "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_variant_flag_equals_the_variant_written_as_a_plain_file(tmp_path, capsys):
    """modes --variant heavy is the paper case with the heavy overrides written by hand."""
    plain = read_yaml(PROBLEMS / "paper_16dof.yaml")
    plain["bodies"]["engine"]["mass_kg"] = 162
    plain["excitation"]["idle_rpm"] = 800
    plain_file = write(tmp_path, plain, "heavy_by_hand.yaml")
    code, by_hand = run_json(capsys, "modes", plain_file, "--no-plots", "--out", tmp_path)
    assert code == 0
    code, heavy = run_json(capsys, "modes", PAPER, "--variant", "heavy", "--no-plots",
                           "--out", tmp_path)
    assert code == 0
    np.testing.assert_allclose([m["frequency_hz"] for m in heavy["modes"]],
                               [m["frequency_hz"] for m in by_hand["modes"]], rtol=1e-12)
    assert (tmp_path / "paper_16dof_variants.heavy" / "modes.json").is_file()
    code, resp = run_json(capsys, "respond", PAPER, "--variant", "heavy", "--no-plots",
                          "--out", tmp_path)
    code2, resp_hand = run_json(capsys, "respond", plain_file, "--no-plots", "--out", tmp_path)
    assert code == code2 == 0
    assert resp["idle"]["dsr_acceleration_mm_s2"] == pytest.approx(
        resp_hand["idle"]["dsr_acceleration_mm_s2"], rel=1e-12)


def test_side_by_side_json_and_text(tmp_path, capsys):
    code, both = run_json(capsys, "modes", PAPER, "--no-plots", "--out", tmp_path)
    assert code == 0 and both["variants"] == ["base", "heavy"]
    for name in ("base", "heavy"):
        c, one = run_json(capsys, "modes", PAPER, "--variant", name, "--no-plots",
                          "--out", tmp_path)
        assert c == 0 and both["by_variant"][name] == one
    # the heavier engine lowers every engine mode (same rates, more mass, same inertia)
    f = {n: [m["frequency_hz"] for m in both["by_variant"][n]["modes"][6:12]]
         for n in ("base", "heavy")}
    assert all(h < b for h, b in zip(f["heavy"], f["base"], strict=True))
    assert main(["modes", str(PAPER), "--no-plots", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "=== variant base (1/2) ===" in text and "=== variant heavy (2/2) ===" in text
    assert "base Hz  base name" in text and "heavy Hz  heavy name" in text


def test_check_side_by_side_exit_code_and_unknown_variant(tmp_path, capsys):
    """The paper baseline violates the isolation band (engine roll 10.44 Hz and yaw 13.0 Hz in
    10.02-20.03 Hz, problems/paper_16dof.yaml): exit 1 for each variant and for both."""
    code, both = run_json(capsys, "check", PAPER, "--out", tmp_path)
    assert code == 1 and both["exit_codes"] == {"base": 1, "heavy": 1}
    assert not any(v["design_feasible"] for v in both["by_variant"].values())
    assert main(["check", str(PAPER), "--out", str(tmp_path)]) == 1
    text = capsys.readouterr().out
    for name, rep in both["by_variant"].items():
        bad = sum(not c["satisfied"] for c in rep["constraints"])
        assert f"{name:<7}  no         {bad}/{len(rep['constraints'])}" in text, text
    assert main(["check", str(PAPER), "--variant", "hevy", "--out", str(tmp_path)]) == 2
    assert "unknown variant; did you mean 'heavy'?" in capsys.readouterr().err


# -------------------------------------------------------------------- one design for all


def _basis(problem) -> tuple[np.ndarray, list]:
    """Independent 6-DOF rigid-base geometry: column [a; (p − cg) × a] per mount axis a, the
    local axes the columns of Rz(ψ)Ry(θ)Rx(φ) (README: angles_deg)."""
    spec = problem.spec
    cg = np.array(spec.bodies["engine"].cg_mm) / 1000
    cols, labels = [], []
    for name, e in spec.elements.items():
        phi, theta, psi = np.radians(e.angles_deg)
        rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
        ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0],
                       [-np.sin(theta), 0, np.cos(theta)]])
        rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        axes = rz @ ry @ rx
        arm = np.array(e.point_mm) / 1000 - cg
        for j in range(3):
            a = axes[:, j]
            cols.append(np.concatenate([a, np.cross(arm, a)]))
            labels.append((name, "uvw"[j]))
    return np.array(cols).T, labels


def independent(problem, rates_n_per_mm: dict) -> dict:
    """The 6-DOF engine on its mounts by plain numpy: engine frequencies, static deflections
    of every limited mount axis (static rate = static_ratio × rate), and the sum over mounts
    of each mount's dynamic force amplitude at idle (hysteretic η, the file's harmonic moment
    at its order)."""
    spec = problem.spec
    B, labels = _basis(problem)
    r = np.array([rates_n_per_mm[f"{n}.{a}"] for n, a in labels]) * 1000  # N/m
    body = spec.bodies["engine"]
    M = np.zeros((6, 6))
    M[:3, :3] = body.mass_kg * np.eye(3)
    M[3:, 3:] = np.array(body.inertia_kg_m2)
    K = (B * r) @ B.T
    lam = np.linalg.eigvals(np.linalg.solve(M, K)).real
    freqs = np.sort(np.sqrt(lam)) / (2 * np.pi)
    lc = spec.load_cases
    Ks = (B * (lc.static_ratio * r)) @ B.T
    deflections = {}
    for case, c in lc.cases.items():
        F = np.concatenate([body.mass_kg * G * np.array(c.accel_g), np.zeros(3)])
        d = B.T @ np.linalg.solve(Ks, F) * 1000  # mm, local axes
        deflections[case] = dict(zip(labels, d, strict=True))
    ex = spec.excitation
    (h,) = ex.harmonics
    w = 2 * np.pi * ex.idle_rpm / 60 * h.order
    eta = spec.damping.loss_factor
    Z = (B * (r * (1 + 1j * eta))) @ B.T - w**2 * M
    x = np.linalg.solve(Z, np.concatenate([np.array(h.force_n, dtype=float),
                                           np.array(h.moment_n_m, dtype=float)]))
    f = r * (1 + 1j * eta) * (B.T @ x)
    forces = sum(np.linalg.norm(f[3 * i: 3 * i + 3]) for i in range(len(spec.elements)))
    return {"freqs": freqs, "deflections": deflections, "force_sum": float(forces),
            "f_exc": ex.idle_rpm / 60 * ex.order}


def assert_meets(problem, ind: dict, tol: float = 1e-4) -> None:
    lo, hi = ind["f_exc"] / math.sqrt(2), ind["f_exc"] * math.sqrt(2)
    assert all(f <= lo * (1 + tol) or f >= hi * (1 - tol) for f in ind["freqs"]), ind["freqs"]
    lc = problem.spec.load_cases
    for lim in lc.limits:
        for case in lim.load_cases or lc.cases:
            d = ind["deflections"][case][(lim.element, lim.axis)]
            assert abs(d) <= lim.limit_mm * (1 + tol), (case, lim, d)


def variant_rates(result, problem) -> dict:
    """Every mount rate of the design: the variables, mount_3 = mount_2 (shared)."""
    out = dict(result.variables)
    out.update({f"mount_3.{a}": result.variables[f"mount_2.{a}"] for a in "uvw"})
    return out


def verified_per_variant(result, data) -> dict:
    """Each variant's objective (mount force sum / its own baseline's) recomputed here; the
    design must meet each variant's band and deflection limits."""
    out = {}
    for name in ("base", "heavy"):
        problem = mountopt.load(data, variant=name)
        baseline = {f"{n}.{a}": v for n, e in problem.spec.elements.items()
                    for a, v in zip("uvw", e.rates_n_per_mm, strict=True)}
        at_design = independent(problem, variant_rates(result, problem))
        assert_meets(problem, at_design)
        out[name] = at_design["force_sum"] / independent(problem, baseline)["force_sum"]
        assert result.variants[name]["objective"] == pytest.approx(out[name], rel=1e-7)
        assert result.variants[name]["satisfied"]
    return out


def test_independent_model_agrees_with_mountopt_at_the_baseline():
    """The test's own model is the same physics: engine frequencies as `mountopt modes`."""
    problem = mountopt.load(six_dof(), variant="heavy")
    baseline = {f"{n}.{a}": v for n, e in problem.spec.elements.items()
                for a, v in zip("uvw", e.rates_n_per_mm, strict=True)}
    np.testing.assert_allclose(independent(problem, baseline)["freqs"],
                               mountopt.modes(problem).frequencies_hz, rtol=1e-9)


def test_solve_worst_over_variants_and_check_each_variant(tmp_path, capsys):
    """CLI: one design, shared part equal, the worst variant active, each variant verified
    independently; check --design design.yaml --variant NAME accepts it on each (exit 0)."""
    data = six_dof("worst")
    path = write(tmp_path, data)
    code, payload = run_json(capsys, "solve", path, "--starts", "1", "--out", tmp_path)
    result = mountopt.VariantSolveResult.from_dict(payload)
    assert code == 0 and result.optimal and result.verified, payload["solver"]
    per = verified_per_variant(result, data)
    assert result.objective == pytest.approx(max(per.values()), rel=1e-7)
    assert result.active_variants == [max(per, key=per.get)]
    assert result.objective < 1  # better than the baseline (1 for each variant by definition)
    design = tmp_path / "six_variants" / "solve" / "design.yaml"
    written = read_yaml(design)
    assert written["variants"] == data["variants"]
    assert written["elements"]["mount_2"]["rates_n_per_mm"] == \
        written["elements"]["mount_3"]["rates_n_per_mm"]  # the same part
    for name in ("base", "heavy"):
        code, check = run_json(capsys, "check", path, "--design", design, "--variant", name,
                               "--out", tmp_path)
        assert code == 0 and check["design_feasible"], (name, check["constraints"])


def test_solve_weighted_over_variants_api():
    """mountopt.solve on the data: Σ w_v J_v with heavy weighing 3, recomputed here."""
    data = six_dof("weighted", {"heavy": 3})
    result = mountopt.solve(data, starts=1)
    assert isinstance(result, mountopt.VariantSolveResult) and result.optimal
    per = verified_per_variant(result, data)
    assert result.objective == pytest.approx(per["base"] + 3 * per["heavy"], rel=1e-7)
    assert result.variant_weights == {"base": 1.0, "heavy": 3.0}
    assert mountopt.VariantSolveResult.from_dict(result.to_dict()).to_dict() == result.to_dict()
    with pytest.raises(ProblemError, match="robust: True: not an option of the solve over"):
        mountopt.solve(data, robust=True)


def test_service_accepts_a_variants_file():
    """A job's problem is validated at submission as the command line validates it."""
    from mountopt.service.jobspec import RequestError, check_problem

    problem, _ = check_problem(PAPER.read_text())
    assert problem.variant == "base"
    bad = six_dof()
    bad["variants"][1]["bodies"]["engine"]["mass_kg"] = -3
    with pytest.raises(RequestError, match=r"variants\[1\] \(heavy\): bodies.engine.mass_kg"):
        check_problem(yaml.safe_dump(bad))


@pytest.mark.slow
def test_paper_case_with_a_heavy_variant_solves_and_checks(tmp_path, capsys):
    """The issue's done-when: problems/paper_16dof_variants.yaml solves to one verified design
    that check --design --variant base and heavy both accept."""
    code, payload = run_json(capsys, "solve", PAPER, "--out", tmp_path)
    assert code == 0 and payload["verified"] and payload["status"] == "optimal"
    design = tmp_path / "paper_16dof_variants" / "solve" / "design.yaml"
    for name in ("base", "heavy"):
        assert payload["variants"][name]["satisfied"]
        code, check = run_json(capsys, "check", PAPER, "--design", design, "--variant", name,
                               "--out", tmp_path)
        assert code == 0 and check["design_feasible"]
        assert check["design"] == pytest.approx(payload["variables"], rel=1e-6)


@pytest.mark.slow
def test_service_jobs_on_a_variants_file(tmp_path):
    """A real `mountopt serve` (subprocess, loopback, one worker): solve over variants as a
    job gives the command line's payload form; a job with options {variant: heavy} runs one."""
    from service_helpers import Server, assert_nothing_left

    from mountopt.client import Client

    path = write(tmp_path, six_dof("worst"))
    data = tmp_path / "data"
    srv = Server(data, workers=1)
    try:
        srv.start()
        with Client(srv.url) as c:
            job = c.wait(c.submit(path, "solve", options={"starts": 1})["id"], timeout=300)
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            result = mountopt.VariantSolveResult.from_dict(c.result(job["id"]))
            assert result.verified and sorted(result.variants) == ["base", "heavy"]
            verified_per_variant(result, six_dof("worst"))
            job = c.wait(c.submit(path, "modes", options={"variant": "heavy"})["id"],
                         timeout=120)
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            assert c.result(job["id"])["problem"] == "six_variants.heavy"
    finally:
        srv.stop()
        assert_nothing_left(data)


@pytest.mark.slow
def test_solve_one_variant_with_ipopt_and_check_it(tmp_path, capsys):
    """solve --variant heavy runs the single-problem policy (relaxation, IPOPT) on that variant,
    shared parts as links; its design.yaml (a plain problem) checks on that variant (exit 0)
    and its shared part's rates are equal."""
    path = write(tmp_path, six_dof())
    code, payload = run_json(capsys, "solve", path, "--variant", "heavy", "--starts", "1",
                             "--out", tmp_path)
    assert code == 0 and payload["verified"], payload.get("message")
    design = tmp_path / "six_variants.heavy" / "solve" / "design.yaml"
    els = read_yaml(design)["elements"]
    assert els["mount_2"]["rates_n_per_mm"] == els["mount_3"]["rates_n_per_mm"]
    code, check = run_json(capsys, "check", path, "--design", design, "--variant", "heavy",
                           "--out", tmp_path)
    assert code == 0 and check["design_feasible"]
    heavy = mountopt.load(six_dof(), variant="heavy")
    rates = {f"{n}.{a}": v for n, e in read_yaml(design)["elements"].items()
             for a, v in zip("uvw", e["rates_n_per_mm"], strict=True)}
    assert_meets(heavy, independent(heavy, rates))


def test_one_design_over_variants_with_a_catalogue_is_refused_naming_the_way_out(tmp_path,
                                                                                capsys):
    """Continuous rates from the stacked solve would not be catalogue parts: refused (exit 2),
    pointing to --variant, which runs the branch-and-bound on that variant."""
    data = yaml.safe_load((PROBLEMS / "catalogue_4mount.yaml").read_text())
    data["design"]["catalogue"]["file"] = str(PROBLEMS / "catalogue_parts.csv")
    data["variants"] = [{"name": "base"},
                        {"name": "heavy", "bodies": {"engine": {"mass_kg": HEAVY_MASS}}}]
    path = write(tmp_path, data)
    assert main(["solve", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "design.catalogue" in err and "--variant NAME" in err and "base, heavy" in err
