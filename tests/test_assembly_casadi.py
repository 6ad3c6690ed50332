"""The one backend-agnostic assembly gives the same K in numpy and in CasADi.

Rates, points and angles of every element are CasADi SX symbols; the CasADi K is evaluated by a
casadi Function at random values and compared with the numpy K of the model holding those
values (relative to max|K|).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from mountopt.model.system import Element, casadi_ops, stiffness_matrix


def _symbolic_stiffness(system):
    ops = casadi_ops()
    n_el = len(system.elements)
    k = ca.SX.sym("k", 3 * n_el)
    p = ca.SX.sym("p", 3 * n_el)
    a = ca.SX.sym("a", 3 * n_el)
    names = [e.name for e in system.elements]
    rates = {nm: k[3 * i:3 * i + 3] for i, nm in enumerate(names)}
    points = {nm: p[3 * i:3 * i + 3] for i, nm in enumerate(names)}
    angles = {nm: a[3 * i:3 * i + 3] for i, nm in enumerate(names)}
    expr = stiffness_matrix(system, rates, ops=ops, points=points, angles=angles)
    return ca.Function("K", [k, p, a], [expr])


def _with_values(system, k, p, a):
    elements = tuple(
        Element(e.name, e.body_a, e.body_b, tuple(p[3 * i:3 * i + 3]), tuple(k[3 * i:3 * i + 3]),
                tuple(a[3 * i:3 * i + 3]), e.damping, e.loss_factor, e.kind)
        for i, e in enumerate(system.elements)
    )
    return system.replace_elements(elements)


@pytest.mark.parametrize("seed", range(4))
def test_numpy_and_casadi_stiffness_agree(random_system, seed):
    # random models: several bodies with DOF subsets, elements between bodies and to ground
    system = random_system(seed, n_bodies=3 + seed % 2, n_links=5)
    assert {e.body_b for e in system.elements} - {None}  # some elements join two bodies
    assert len({b.dofs for b in system.bodies}) > 1  # DOF subsets differ between bodies
    k_fun = _symbolic_stiffness(system)
    rng = np.random.default_rng(1000 + seed)
    n_el = len(system.elements)
    for _ in range(3):
        k = rng.uniform(1e4, 5e5, 3 * n_el)
        p = np.concatenate([np.asarray(e.point) + rng.uniform(-0.2, 0.2, 3)
                            for e in system.elements])
        a = rng.uniform(-np.pi, np.pi, 3 * n_el)
        k_casadi = np.array(k_fun(k, p, a))
        k_numpy = stiffness_matrix(_with_values(system, k, p, a))
        assert k_casadi.shape == (system.n, system.n)
        scale = np.abs(k_numpy).max()
        assert np.abs(k_casadi - k_numpy).max() <= 1e-12 * scale


def test_casadi_stiffness_is_sensitive_to_every_input(random_system):
    # guard against a comparison that passes because an input is ignored: moving any point,
    # turning any element or changing any rate changes K (full DOFs: on a body that only
    # translates, moving a point changes nothing)
    system = random_system(11, n_bodies=2, full_dofs=True, n_links=2)
    k_fun = _symbolic_stiffness(system)
    n_el = len(system.elements)
    k = np.array([r for e in system.elements for r in e.rates])
    p = np.array([c for e in system.elements for c in e.point])
    a = np.array([c for e in system.elements for c in e.angles])
    base = np.array(k_fun(k, p, a))
    for vec in range(3):
        for i in range(3 * n_el):
            args = [k.copy(), p.copy(), a.copy()]
            args[vec][i] *= 1.01 if vec == 0 else 1.0
            args[vec][i] += 0.0 if vec == 0 else 0.01
            change = np.abs(np.array(k_fun(*args)) - base).max()
            assert change > 1e-9 * np.abs(base).max(), ("rates", "points", "angles")[vec] + str(i)
