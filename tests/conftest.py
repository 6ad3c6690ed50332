"""Shared fixtures: random multi-body models, a small design problem and the shipped problem
files."""

from __future__ import annotations

import sys
from pathlib import Path

# The tests run against the installed package. `python -m pytest` puts the repository root on
# sys.path, where the source folder mountopt/ (without model/ and optim/ inside it) would
# shadow it: take the root off before anything imports mountopt.
_ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT]

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from mountopt.model.system import AXES, Body, Element, System  # noqa: E402

PROBLEMS = _ROOT / "problems"


def _random_spd(rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    a = q @ np.diag(rng.uniform(lo, hi, 3)) @ q.T
    return (a + a.T) / 2


def make_random_system(
    seed: int,
    n_bodies: int = 3,
    full_dofs: bool = False,
    n_ground: int = 3,
    n_links: int = 4,
) -> System:
    """Random bodies (products of inertia, DOF subsets unless full_dofs) and elements.

    Every body has `n_ground` elements to ground at random points with three positive rates
    (three non-collinear points hold all six DOF, so K is positive definite), plus `n_links`
    elements between random pairs of bodies; all elements have random Euler angles.
    """
    rng = np.random.default_rng(seed)
    bodies = []
    for i in range(n_bodies):
        if full_dofs or i == 0:
            dofs = AXES
        else:
            k = int(rng.integers(1, 7))
            dofs = tuple(a for a in AXES if a in set(rng.choice(AXES, k, replace=False)))
        inertia = _random_spd(rng, 0.5, 8.0)
        bodies.append(Body(f"b{i}", float(rng.uniform(5.0, 200.0)),
                           tuple(rng.uniform(-1.0, 1.0, 3)),
                           tuple(tuple(r) for r in inertia), dofs))
    elements = []

    def element(name, a, b, around):
        return Element(name, a, b, tuple(np.asarray(around) + rng.uniform(-0.4, 0.4, 3)),
                       tuple(rng.uniform(2e4, 3e5, 3)), tuple(rng.uniform(-np.pi, np.pi, 3)))

    for b in bodies:
        for j in range(n_ground):
            elements.append(element(f"g_{b.name}_{j}", b.name, None, b.cg))
    for j in range(n_links if n_bodies > 1 else 0):
        ia, ib = rng.choice(n_bodies, 2, replace=False)
        a, b = bodies[ia], bodies[ib]
        mid = (np.asarray(a.cg) + np.asarray(b.cg)) / 2
        elements.append(element(f"link_{j}", a.name, b.name, mid))
    return System(tuple(bodies), tuple(elements), f"random_{seed}")


@pytest.fixture
def random_system():
    """Factory: random_system(seed, n_bodies=3, full_dofs=False, n_ground=3, n_links=4)."""
    return make_random_system


@pytest.fixture
def problems_dir() -> Path:
    return PROBLEMS


def make_small_problem() -> dict:
    """An engine (z, ry) on a front and a rear mount to ground, a 1st-order force and pitch
    moment at idle, two load cases with limits, an isolation band around 14.17 Hz."""
    return {
        "bodies": {"engine": {"mass_kg": 120.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [4.0, 5.0, 4.0], "dofs": ["z", "ry"]}},
        "elements": {
            "front": {"body": "engine", "point_mm": [300, 0, 0], "rates_n_per_mm": [100] * 3},
            "rear": {"body": "engine", "point_mm": [-200, 0, 0], "rates_n_per_mm": [100] * 3},
        },
        "damping": {"loss_factor": 0.1},
        "excitation": {"idle_rpm": 850, "order": 1, "harmonics": [
            {"order": 1, "force_n": [0, 0, 50], "moment_n_m": [0, 20, 0]}]},
        "dsr": {"body": "engine", "point_mm": [500, 0, 0]},
        "load_cases": {"cases": {"down": {"accel_g": [0, 0, -1]},
                                 "bump": {"accel_g": [0, 0, 2.5]}},
                       "limits": [{"element": "front", "axis": "w", "limit_mm": 12},
                                  {"element": "rear", "axis": "w", "limit_mm": 12}]},
        "design": {
            "variables": [
                {"element": "front", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
                {"element": "rear", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
            ],
            "constraints": {"isolation": {"ratio": 1.4142135623730951}},
            "objective": {"dsr_idle": 1.0},
        },
    }


@pytest.fixture(scope="session")
def small_problem():
    """Factory: small_problem() -> a fresh problem dict (make_small_problem), shared by
    test_tradeoff and test_parallel without one test module importing another."""
    return make_small_problem


@pytest.fixture
def calibrate_error(tmp_path, capsys):
    """calibrate_error(problem_text, measured) -> stderr of `mountopt calibrate` on them
    (measured: YAML text or data), asserting an input error: exit 2 and no traceback. Shared
    by the calibrate tests without one test module importing another."""
    import yaml

    from mountopt.cli import main

    def run(problem_text: str, measured) -> str:
        problem = tmp_path / "p.yaml"
        problem.write_text(problem_text)
        m = tmp_path / "m.yaml"
        m.write_text(measured if isinstance(measured, str) else yaml.safe_dump(measured))
        code = main(["calibrate", str(problem), "--measured", str(m), "--out",
                     str(tmp_path / "out"), "--no-plots"])
        err = capsys.readouterr().err
        assert code == 2, err
        assert "Traceback" not in err
        return err

    return run
