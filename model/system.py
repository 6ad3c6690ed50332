"""Rigid bodies, elastic elements and the assembly of M, K (and C) from geometry.

Conventions (SI inside):
- Generalised coordinates of a body are the small translation of its CG (x, y, z) and its
  small rotation (rx, ry, rz) about global axes; a body keeps only its declared subset.
- A point r on a body with CG c moves d = t + θ × (r − c) = T(r − c)·q, T(s) = [I₃, −skew(s)].
- An element joins body a to body b (or ground) at one point. Its local axes are the columns of
  A = Rz(ψ)·Ry(θ)·Rx(φ) (angles φ, θ, ψ); its deflection in local axes is u = Aᵀ(d_a − d_b) and
  its stiffness adds Lᵀ A diag(k) Aᵀ L to K, L = T_a G_a − T_b G_b.

The assembly is written once against a tiny array namespace (`NUMPY` or `casadi_ops()`), so the
same code gives numpy matrices and CasADi expressions (rates, points and angles may be symbols).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

AXES = ("x", "y", "z", "rx", "ry", "rz")
LOCAL_AXES = ("u", "v", "w")


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), CG (m), inertia tensor about the CG (kg·m², tensor entries)."""

    name: str
    mass: float
    cg: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    dofs: tuple[str, ...] = AXES
    free: bool = False
    crank_axis: tuple[float, float, float] | None = None

    @property
    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia, dtype=float)

    def mass_block(self) -> np.ndarray:
        """6×6 mass matrix of the body in CG coordinates, restricted to its DOF subset."""
        return self._mass_block.copy()

    @cached_property
    def _mass_block(self) -> np.ndarray:
        m6 = np.zeros((6, 6))
        m6[:3, :3] = self.mass * np.eye(3)
        m6[3:, 3:] = self.inertia_matrix
        keep = [AXES.index(a) for a in self.dofs]
        return m6[np.ix_(keep, keep)]


@dataclass(frozen=True)
class Element:
    """A three-rate elastic element (mount, suspension spring, tyre, bushing) at one point.

    rates: principal rates in local axes u, v, w (N/m); damping: viscous (N·s/m) per local
    axis; loss_factor: hysteretic η (adds iη·k); angles (rad): φ, θ, ψ of A = Rz(ψ)Ry(θ)Rx(φ).
    body_b None means ground. dynamic: a frequency-dependent rate law (the rates are then
    those at scale 1; model.dynamic_rates).
    """

    name: str
    body_a: str
    body_b: str | None
    point: tuple[float, float, float]
    rates: tuple[float, float, float]
    angles: tuple[float, float, float] = (0.0, 0.0, 0.0)
    damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    loss_factor: float = 0.0
    kind: str = "mount"
    # model.dynamic_rates.DynamicRates: tabulated K*(f) on some axes; None: constant rates
    dynamic: Any = None


@dataclass(frozen=True)
class System:
    """Bodies and elements; global DOFs are the bodies' DOFs in declaration order."""

    bodies: tuple[Body, ...]
    elements: tuple[Element, ...]
    name: str = "model"
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)

    @cached_property
    def dof_labels(self) -> tuple[str, ...]:
        return tuple(f"{b.name}.{a}" for b in self.bodies for a in b.dofs)

    @property
    def n(self) -> int:
        return len(self.dof_labels)

    def body(self, name: str) -> Body:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)

    def element(self, name: str) -> Element:
        for e in self.elements:
            if e.name == name:
                return e
        raise KeyError(name)

    def dof_index(self, label: str) -> int:
        return self.dof_labels.index(label)

    @cached_property
    def body_slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for b in self.bodies:
            out[b.name] = slice(i, i + len(b.dofs))
            i += len(b.dofs)
        return out

    @cached_property
    def placement(self) -> dict[str, np.ndarray]:
        """G_body (6 × n): maps global q to the body's six CG coordinates (absent DOFs → 0)."""
        out = {}
        for b in self.bodies:
            g = np.zeros((6, self.n))
            start = self.body_slices[b.name].start
            for j, a in enumerate(b.dofs):
                g[AXES.index(a), start + j] = 1.0
            out[b.name] = g
        return out

    def mass_matrix(self) -> np.ndarray:
        return self._mass_matrix.copy()

    @cached_property
    def _mass_matrix(self) -> np.ndarray:
        # a design changes rates, never bodies: every System of one design problem (one per
        # evaluated design) shares its Body objects, whose blocks are computed once
        m = np.zeros((self.n, self.n))
        for b in self.bodies:
            s = self.body_slices[b.name]
            m[s, s] = b._mass_block
        return m

    def replace_elements(self, elements: Sequence[Element]) -> System:
        return System(tuple(self.bodies), tuple(elements), self.name, self.meta)


# --------------------------------------------------------------------------------------------
# Array namespaces: the only backend-specific code of the assembly.


class _NumpyOps:
    name = "numpy"

    @staticmethod
    def mat(rows):
        return np.array(rows, dtype=float)

    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)

    @staticmethod
    def diag(v):
        return np.diag(np.asarray(v, dtype=float).reshape(-1))

    @staticmethod
    def zeros(n, m):
        return np.zeros((n, m))


NUMPY = _NumpyOps()


class _CasadiOps:
    name = "casadi"

    def __init__(self):
        import casadi as ca  # lazy: the numpy model never needs CasADi

        self.ca = ca

    def mat(self, rows):
        ca = self.ca
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])

    def cos(self, x):
        return self.ca.cos(x)

    def sin(self, x):
        return self.ca.sin(x)

    def diag(self, v):
        ca = self.ca
        if isinstance(v, (list, tuple)):
            v = ca.vertcat(*v)
        return ca.diag(v)

    def zeros(self, n, m):
        return self.ca.DM.zeros(n, m)


def casadi_ops() -> _CasadiOps:
    return _CasadiOps()


# --------------------------------------------------------------------------------------------
# Kinematics and assembly, backend-agnostic.


def rotation_matrix(angles, ops=NUMPY):
    """A = Rz(ψ)·Ry(θ)·Rx(φ) for angles (φ, θ, ψ) in rad; columns are the local axes u, v, w."""
    phi, theta, psi = angles[0], angles[1], angles[2]
    cx, sx = ops.cos(phi), ops.sin(phi)
    cy, sy = ops.cos(theta), ops.sin(theta)
    cz, sz = ops.cos(psi), ops.sin(psi)
    return ops.mat(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


def point_transfer(offset, ops=NUMPY):
    """T(s) = [I₃, −skew(s)]: displacement of a point at offset s from the CG is T·q."""
    s0, s1, s2 = offset[0], offset[1], offset[2]
    return ops.mat(
        [
            [1.0, 0.0, 0.0, 0.0, s2, -s1],
            [0.0, 1.0, 0.0, -s2, 0.0, s0],
            [0.0, 0.0, 1.0, s1, -s0, 0.0],
        ]
    )


def point_kinematics(system: System, body: str, point, ops=NUMPY):
    """3 × n matrix mapping global q to the displacement of `point` on `body` (ground: 0)."""
    b = system.body(body)
    offset = [point[i] - b.cg[i] for i in range(3)]
    return point_transfer(offset, ops) @ system.placement[body]


def relative_kinematics(system: System, element: Element, point=None, ops=NUMPY):
    """L = T_a G_a − T_b G_b: relative displacement d_a − d_b at the element point."""
    p = element.point if point is None else point
    lk = point_kinematics(system, element.body_a, p, ops)
    if element.body_b is not None:
        lk = lk - point_kinematics(system, element.body_b, p, ops)
    return lk


def element_deflection_map(system: System, element: Element, point=None, angles=None, ops=NUMPY):
    """Aᵀ L (3 × n): local deflections (u, v, w) of the element from global q."""
    if ops is NUMPY and point is None and angles is None:
        return _cached_deflection_map(system, element)
    a = rotation_matrix(element.angles if angles is None else angles, ops)
    return a.T @ relative_kinematics(system, element, point, ops)


_MAP_CACHE: dict = {}
_MAP_CACHE_SIZE = 4096


def _cached_deflection_map(system: System, element: Element) -> np.ndarray:
    """The numpy map depends on geometry only, not on rates: designs that change rates
    (sweeps, verification, Monte Carlo) reuse it. Read-only, keyed on everything it uses."""
    ends = tuple((b.name, b.cg, b.dofs) for b in system.bodies
                 if b.name in (element.body_a, element.body_b))
    key = (system.dof_labels, ends, element.body_a, element.body_b, element.point,
           element.angles)
    hit = _MAP_CACHE.get(key)
    if hit is None:
        a = rotation_matrix(element.angles)
        hit = a.T @ relative_kinematics(system, element)
        hit.flags.writeable = False
        if len(_MAP_CACHE) >= _MAP_CACHE_SIZE:
            _MAP_CACHE.clear()
        _MAP_CACHE[key] = hit
    return hit


def assemble(
    system: System,
    values: Mapping[str, Any],
    points: Mapping[str, Any] | None = None,
    angles: Mapping[str, Any] | None = None,
    ops=NUMPY,
):
    """Σ_e (AᵀL)ᵀ diag(v_e) (AᵀL) over elements; v_e a 3-vector per element name.

    With v = rates this is K, with v = viscous dampers C, with v = η·k the hysteretic matrix.
    points / angles override element geometry (used by the optimiser with CasADi symbols).
    """
    points, angles = points or {}, angles or {}
    total = ops.zeros(system.n, system.n)
    for e in system.elements:
        if e.name not in values:
            continue
        d = element_deflection_map(system, e, points.get(e.name), angles.get(e.name), ops)
        total = total + d.T @ ops.diag(values[e.name]) @ d
    return total


def stiffness_matrix(system: System, rates: Mapping[str, Any] | None = None, ops=NUMPY, **geometry):
    rates = rates or {}
    values = {e.name: rates.get(e.name, e.rates) for e in system.elements}
    return assemble(system, values, ops=ops, **geometry)


def damping_matrix(system: System) -> np.ndarray:
    """Viscous damping matrix from the elements' dampers (N·s/m)."""
    return assemble(system, {e.name: e.damping for e in system.elements if any(e.damping)})


def hysteretic_matrix(system: System, rates: Mapping[str, Any] | None = None) -> np.ndarray:
    """Σ η_e K_e: the imaginary part of the complex stiffness K(1 + iη) per element."""
    rates = rates or {}
    values = {
        e.name: e.loss_factor * np.asarray(rates.get(e.name, e.rates), dtype=float)
        for e in system.elements
        if e.loss_factor
    }
    return assemble(system, values)


def rate_basis(system: System) -> tuple[np.ndarray, list[tuple[str, int]]]:
    """B (n × 3E) and its column labels, with K = B diag(k) Bᵀ (K affine in every rate)."""
    cols, labels = [], []
    for e in system.elements:
        d = element_deflection_map(system, e)
        for j in range(3):
            cols.append(d[j])
            labels.append((e.name, j))
    return np.array(cols).T, labels
