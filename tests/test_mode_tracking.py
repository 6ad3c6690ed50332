"""Mode labels followed by shape (optim.mode_tracking): a near-tie of kinetic energy between
two coupled modes cannot hand a label to the other mode under a 1e-8 change of a rate, where
the per-evaluation assignment (optim.design.identify) does flip."""

import numpy as np
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict
from mountopt.optim.design import identify
from mountopt.optim.mode_tracking import ModeTracker


def _system(k1_n_per_mm: float):
    """A body on two vertical springs, bounce (z) and pitch (ry) coupled: the front spring at
    x = 200 mm is the one that changes, the rear one at −500 mm has 100 N/mm. The uncoupled
    bounce and pitch frequencies cross near k1 ≈ 91 N/mm (z: (k1 + k2)/m, pitch:
    (k1·0.2² + k2·0.5²)/Iyy), where each coupled mode holds half the z energy."""
    data = {"bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                                  "inertia_kg_m2": [5, 15, 5], "dofs": ["z", "ry"]}},
            "elements": {"a": {"body": "engine", "point_mm": [200, 0, 0],
                               "rates_n_per_mm": [10, 10, k1_n_per_mm]},
                         "b": {"body": "engine", "point_mm": [-500, 0, 0],
                               "rates_n_per_mm": [10, 10, 100]}}}
    return from_dict(data).system


def _z_share_of_first_mode(k1):
    modes = solve_modes(_system(k1))
    return modes.kef[0, 0] / 100  # DOF z (row 0) in mode 1


def _tie() -> float:
    """k1 where mode 1 holds exactly half the z kinetic energy (bisection: the share falls
    through 0.5 between 80 and 100 N/mm)."""
    lo, hi = 80.0, 100.0
    assert _z_share_of_first_mode(lo) > 0.5 > _z_share_of_first_mode(hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _z_share_of_first_mode(mid) > 0.5 else (lo, mid)
    return 0.5 * (lo + hi)


def test_a_label_stays_with_its_mode_through_a_kef_tie():
    k = _tie()
    before, after = _system(k * (1 - 1e-8)), _system(k * (1 + 1e-8))
    m0, m1 = solve_modes(before), solve_modes(after)
    f0, f1 = np.sqrt(m0.eigenvalues), np.sqrt(m1.eigenvalues)
    assert f1[1] / f1[0] > 1.5 and np.allclose(f0, f1, rtol=1e-7)  # distinct, barely moved
    # the per-evaluation argmax hands engine.z to the other mode
    assert identify(before, m0, "engine") != identify(after, m1, "engine")
    tracker = ModeTracker(before, "engine")
    start = tracker.start(m0)
    tracker.accept(m0.shapes, start)
    assert tracker.match(m1.shapes, range(2)) == start  # each label keeps its mode
    # ... and the sticky assignment too: at the tie both assignments hold the same energy
    assert tracker.labels(m1.kef, m1.shapes, range(2)) == start
