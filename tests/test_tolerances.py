"""The `tolerances:` section: schema, bad input, the SI vectors aligned with the rate basis,
corners and sampling (uniform over ±tol, independent or one factor per element)."""

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, read_yaml
from mountopt.model.system import rate_basis

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _paper(tolerances=None) -> dict:
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    if tolerances is not None:
        data["tolerances"] = tolerances
    return data


def test_no_section_gives_no_tolerances():
    assert from_dict(_paper(), "paper.yaml").tolerances is None


def test_default_applies_to_mounts_only_and_overrides_per_element_and_axis():
    problem = from_dict(_paper({"rates_percent": 15,
                                "elements": {"engine_mount_RH": {"u": 10},
                                             "tyre_FL": 5,
                                             "suspension_RL": {"w": 7}}}), "paper.yaml")
    tol = problem.tolerances
    _, labels = rate_basis(problem.system)
    assert list(tol.rate_labels) == labels  # aligned with the system's rate vector
    kinds = {e.name: e.kind for e in problem.system.elements}
    for (name, axis), t in zip(tol.rate_labels, tol.rates, strict=True):
        if name == "engine_mount_RH":
            expected = 0.10 if axis == 0 else 0.15  # u overridden, v and w keep the default
        elif name == "tyre_FL":
            expected = 0.05
        elif name == "suspension_RL":
            expected = 0.07 if axis == 2 else 0.0
        else:
            expected = 0.15 if kinds[name] == "mount" else 0.0
        assert t == pytest.approx(expected), (name, axis)


def test_corners_and_bodies():
    problem = from_dict(_paper({"rates_percent": 20, "idle_rpm_band": 50,
                                "bodies": {"engine": {"mass_percent": 3,
                                                      "inertia_percent": 8}}}), "paper.yaml")
    tol = problem.tolerances
    k = np.array([r for e in problem.system.elements for r in e.rates])
    low, high = tol.corners(k)
    np.testing.assert_allclose(low, k * (1 - tol.rates))
    np.testing.assert_allclose(high, k * (1 + tol.rates))
    assert low[0] == pytest.approx(0.8 * k[0]) and high[-1] == k[-1]  # a mount, a tyre
    assert tol.body_names[0] == "engine"
    assert (tol.masses[0], tol.inertias[0]) == pytest.approx((0.03, 0.08))
    assert not tol.masses[1:].any() and tol.idle_rpm_band == 50
    assert tol.varies_bodies


def test_independent_samples_are_uniform_within_the_box():
    problem = from_dict(_paper({"rates_percent": 15}), "paper.yaml")
    tol = problem.tolerances
    k = np.array([r for e in problem.system.elements for r in e.rates])
    s = tol.sample(k, 20000, np.random.default_rng(3))
    u = (s / k - 1)[:, tol.rates > 0] / 0.15
    assert u.min() >= -1 and u.max() <= 1
    # uniform on [-1, 1]: mean 0, variance 1/3; 20000 draws: standard errors 0.004, 0.002
    assert abs(u.mean()) < 0.02 and u.var(axis=0) == pytest.approx(1 / 3, abs=0.015)
    # independent: the correlation of two axes of one mount is ~0 (standard error 1/√n)
    assert abs(np.corrcoef(u[:, 0], u[:, 1])[0, 1]) < 0.03
    np.testing.assert_array_equal(s[:, tol.rates == 0], np.broadcast_to(k[tol.rates == 0],
                                                                          (20000, 24)))
    again = tol.sample(k, 20000, np.random.default_rng(3))
    np.testing.assert_array_equal(s, again)  # the seed fixes the draw


def test_per_element_shares_one_factor_across_the_three_axes():
    problem = from_dict(_paper({"rates_percent": 15, "correlation": "per_element",
                                "elements": {"gearbox_mount": {"u": 5, "v": 10, "w": 20}}}),
                        "paper.yaml")
    tol = problem.tolerances
    k = np.array([r for e in problem.system.elements for r in e.rates])
    s = tol.sample(k, 500, np.random.default_rng(1))
    rel = (s / k - 1)
    for e in range(6):  # the mounts
        cols = slice(3 * e, 3 * e + 3)
        u = rel[:, cols] / tol.rates[cols]
        np.testing.assert_allclose(u, np.repeat(u[:, :1], 3, axis=1), rtol=1e-12)
    assert abs(np.corrcoef(rel[:, 0], rel[:, 3])[0, 1]) < 0.2  # elements independent


@pytest.mark.parametrize(("section", "path", "words"), [
    ({"rates_percent": 120}, "tolerances.rates_percent", "less than 100"),
    ({"rates_percent": -1}, "tolerances.rates_percent", "greater than or equal to 0"),
    ({"rate_percent": 10}, "tolerances.rate_percent", "did you mean 'rates_percent'"),
    ({"correlation": "batch"}, "tolerances.correlation", "'independent' or 'per_element'"),
    ({"elements": {"nope": 3}}, "tolerances.elements.nope", "expected an element name"),
    ({"elements": {"tyre_FL": "abc"}}, "tolerances.elements.tyre_FL", "a number, got str"),
    ({"elements": {"tyre_FL": 100}}, "tolerances.elements.tyre_FL", "less than 100"),
    ({"elements": {"tyre_FL": {"x": 1}}}, "tolerances.elements.tyre_FL.x",
     "allowed keys: u, v, w"),
    ({"elements": {"tyre_FL": {"u": float("nan")}}}, "tolerances.elements.tyre_FL.u",
     "finite number"),
    ({"bodies": {"engin": {"mass_percent": 3}}}, "tolerances.bodies.engin",
     "expected a body name"),
    ({"bodies": {"engine": {"mass_percent": True}}}, "tolerances.bodies.engine.mass_percent",
     "a number, got bool"),
    ({"idle_rpm_band": 900}, "tolerances.idle_rpm_band", "below the idle speed (850 rpm)"),
])
def test_bad_tolerances_name_file_key_value_and_expectation(section, path, words):
    with pytest.raises((ProblemError, ProblemErrors)) as info:
        from_dict(_paper(section), "paper.yaml")
    errors = getattr(info.value, "errors", [info.value])
    match = [e for e in errors if e.path == path]
    assert match, [str(e) for e in errors]
    assert words in match[0].expected and match[0].file == "paper.yaml"


def test_idle_band_needs_an_excitation():
    data = _paper({"idle_rpm_band": 20})
    del data["excitation"]
    data["design"]["constraints"] = {}
    data["design"]["objective"] = {"rate_deviation": 1}
    with pytest.raises(ProblemError) as info:
        from_dict(data, "paper.yaml")
    assert info.value.path == "tolerances.idle_rpm_band"
    assert "excitation" in info.value.expected


def test_cli_reports_a_bad_tolerance_with_exit_2_and_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_paper({"rates_percent": "15%"}), sort_keys=False))
    proc = subprocess.run([sys.executable, "-m", "mountopt", "modes", str(path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert "tolerances.rates_percent: '15%': expected a number" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_schema_shows_the_tolerances_section():
    from mountopt.cmd_schema import problem_schema

    schema = problem_schema()
    assert "tolerances" in schema["properties"]
    spec = schema["$defs"]["TolerancesSpec"]["properties"]
    assert set(spec) == {"rates_percent", "elements", "correlation", "bodies", "idle_rpm_band"}
    one_element = spec["elements"]["additionalProperties"]["anyOf"]
    assert one_element[0]["type"] == "number" and set(one_element[1]["properties"]) == set("uvw")
