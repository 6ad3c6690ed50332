"""Mode shapes in modes.json / mode_shapes.csv and the figures, against the modal solution.

The reference is computed here: the generalised eigenproblem K φ = ω² M φ of the declared
model (scipy), mass-normalised, and each element's local deflection Aᵀ(t + θ × (p − c)) from
its point, angles and the body's CG motion.
"""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from mountopt.model.problem import load_problem
from mountopt.model.system import rotation_matrix, stiffness_matrix

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.fixture(scope="module")
def modes_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("modes")
    assert main(["modes", str(PROBLEMS / "nvhteam_6dof.yaml"), "--shapes", "--out",
                 str(out)]) == 0
    return out / "nvhteam_6dof"


def test_shapes_in_json_are_the_mass_normalised_eigenvectors(modes_run):
    rep = json.loads((modes_run / "modes.json").read_text())
    system = load_problem(PROBLEMS / "nvhteam_6dof.yaml").system
    M, K = system.mass_matrix(), stiffness_matrix(system)
    lam, _ = scipy.linalg.eigh(K, M)
    for j, m in enumerate(rep["modes"]):
        phi = np.array([m["shape"][d] for d in rep["dofs"]])
        assert phi @ M @ phi == pytest.approx(1.0, rel=1e-9)  # mass-normalised
        # an eigenvector of K φ = λ M φ with this mode's eigenvalue
        np.testing.assert_allclose(K @ phi, lam[j] * (M @ phi), rtol=0, atol=1e-7 * lam[j])
        assert m["frequency_hz"] == pytest.approx(np.sqrt(lam[j]) / (2 * np.pi), rel=1e-9)


def test_element_motion_is_the_rigid_motion_at_each_mount(modes_run):
    rep = json.loads((modes_run / "modes.json").read_text())
    system = load_problem(PROBLEMS / "nvhteam_6dof.yaml").system
    engine = system.body("engine")
    for m in rep["modes"]:
        q = np.array([m["shape"][f"engine.{a}"] for a in ("x", "y", "z", "rx", "ry", "rz")])
        for e in system.elements:
            d = q[:3] + np.cross(q[3:], np.subtract(e.point, engine.cg))  # m per unit η
            got = m["at_elements"][e.name]
            np.testing.assert_allclose(got["body_point_xyz"], 1e3 * d, rtol=1e-9, atol=1e-12)
            local = rotation_matrix(e.angles).T @ d  # ground side does not move
            np.testing.assert_allclose(got["deflection_uvw"], 1e3 * local, rtol=1e-9,
                                       atol=1e-12)


def test_csv_holds_the_same_values_and_a_figure_per_engine_mode(modes_run):
    rep = json.loads((modes_run / "modes.json").read_text())
    with (modes_run / "mode_shapes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for m in rep["modes"]:
        mine = {(r["kind"], r["where"], r["component"]): float(r["value"])
                for r in rows if int(r["mode"]) == m["number"]}
        for dof, v in m["shape"].items():
            assert mine[("dof", dof, "")] == pytest.approx(v, rel=1e-12)
        for el, mo in m["at_elements"].items():
            for a, v in zip("uvw", mo["deflection_uvw"], strict=True):
                assert mine[("element deflection", el, a)] == pytest.approx(v, rel=1e-12)
    engine_modes = [m["number"] for m in rep["modes"] if m["name"].startswith("engine")]
    assert len(engine_modes) == 6  # a rigid base: every mode is an engine mode
    assert sorted(p.name for p in (modes_run / "mode_shapes").iterdir()) == [
        f"mode_{n:02d}.png" for n in engine_modes]


def test_figure_motion_is_the_shape_at_the_outline():
    """The deformed outline drawn is the CG motion carried to each corner, d = t + θ × r."""
    from mountopt.model.modal import solve_modes

    from mountopt.mode_figure import body_motion, moved, outline

    system = load_problem(PROBLEMS / "nvhteam_6dof.yaml").system
    modes = solve_modes(system)
    phi = modes.shapes[:, 3]
    q6 = body_motion(system, "engine", phi)
    np.testing.assert_array_equal(q6, phi)  # the engine's six DOFs are the model's
    corners = outline(system, "engine")
    cg = np.asarray(system.body("engine").cg)
    expected = np.array([phi[:3] + np.cross(phi[3:], c - cg) for c in corners])
    np.testing.assert_allclose(moved(corners, cg, q6), expected, rtol=1e-12, atol=1e-15)
    # the box encloses every mount point and the CG
    pts = np.array([e.point for e in system.elements] + [cg])
    assert (pts >= corners.min(axis=0)).all() and (pts <= corners.max(axis=0)).all()


def test_a_figure_drawn_after_another_mode_is_the_figure_drawn_alone(modes_run, tmp_path):
    """`modes` draws every mode over one background (blitting): the file of a mode drawn after
    another is pixel for pixel the file of the same mode drawn on a fresh figure, so nothing of
    the previous mode is left in it, and the moved artists lie inside the fixed view limits."""
    from PIL import Image

    from mountopt.mode_figure import ModeShapeFigure

    problem = load_problem(PROBLEMS / "nvhteam_6dof.yaml")
    rep = json.loads((modes_run / "modes.json").read_text())
    first, later = rep["modes"][0], rep["modes"][4]
    shared = ModeShapeFigure(problem.system, "engine", rep["axes"], problem.name)
    try:
        shared.save(tmp_path / "first.png", first)
        shared.save(tmp_path / "after.png", later)
    finally:
        shared.close()
    alone = ModeShapeFigure(problem.system, "engine", rep["axes"], problem.name)
    try:
        alone.save(tmp_path / "alone.png", later)
        for ax, line in zip(alone.axs, alone.deformed, strict=True):
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            x, y = (np.asarray(v, dtype=float) for v in line.get_data())
            ok = ~np.isnan(x)
            assert (x[ok] > x0).all() and (x[ok] < x1).all()
            assert (y[ok] > y0).all() and (y[ok] < y1).all()
    finally:
        alone.close()
    pixels = [np.asarray(Image.open(tmp_path / f"{n}.png")) for n in ("first", "after", "alone")]
    np.testing.assert_array_equal(pixels[1], pixels[2])
    assert not np.array_equal(pixels[0], pixels[1])  # another mode is another picture
