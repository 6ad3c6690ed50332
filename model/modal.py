"""Modal analysis: K φ = ω² M φ, kinetic energy fractions, mode names, torque-roll axis.

KEF uses the full mass matrix: KEF[i, j] = φ_ij (M φ_j)_i / (φ_jᵀ M φ_j) × 100. Columns sum to
100. With products of inertia (off-diagonal M entries) a DOF's entry can be slightly negative:
it is that DOF's share of a cross term, not an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
from mountopt.model import units
from mountopt.model.system import System, stiffness_matrix

DIRECTION_NAMES = {
    "x": "fore-aft",
    "y": "lateral",
    "z": "vertical",
    "rx": "roll",
    "ry": "pitch",
    "rz": "yaw",
}
# Eigenvalue gap, relative to the modes' own eigenvalues, below which two modes are treated as
# one degenerate eigenspace. Relative to the largest eigenvalue it merged distinct soft modes of
# a model with a wide frequency span (their shapes then were not eigenvectors).
DEGENERATE_RTOL = 1e-7
# LAPACK's eigenvalues carry an absolute error of a few eps·max|λ|: a gap below this fraction of
# the largest eigenvalue is round-off whatever the modes' own size.
ROUNDOFF_RTOL = 1e-12
# λ below this fraction of the largest λ is a rigid-body (zero-frequency) mode.
RIGID_RTOL = 1e-9


class UnrestrainedDofError(ValueError):
    """A DOF no spring holds: the model has a rigid-body mode at 0 Hz."""

    def __init__(self, dofs: list[str]):
        self.dofs = dofs
        super().__init__(
            f"DOF {', '.join(dofs)} {'is' if len(dofs) == 1 else 'are'} held by no spring "
            "(rigid-body mode at 0 Hz); add an element that restrains it, or declare the body "
            "`free: true`"
        )


@dataclass(frozen=True)
class Modes:
    """Result of a modal analysis, modes sorted by frequency."""

    dof_labels: tuple[str, ...]
    body_names: tuple[str, ...]
    eigenvalues: np.ndarray  # ω² (rad²/s²)
    shapes: np.ndarray  # n × n, mass-normalised columns
    kef: np.ndarray  # n × n, percent, rows DOF, columns mode
    body_energy: np.ndarray  # bodies × n, percent

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.sqrt(np.clip(self.eigenvalues, 0.0, None)) / (2 * np.pi)

    @cached_property
    def dominant_dof_index(self) -> np.ndarray:
        return np.array([_argmax_stable(self.kef[:, j]) for j in range(len(self.eigenvalues))])

    @cached_property
    def dominant_dofs(self) -> list[str]:
        return [self.dof_labels[i] for i in self.dominant_dof_index]

    @cached_property
    def decoupling(self) -> np.ndarray:
        """KEF (%) of each mode's dominant DOF."""
        idx = self.dominant_dof_index
        return self.kef[idx, np.arange(len(idx))]

    @cached_property
    def dominant_bodies(self) -> list[str]:
        return [self.body_names[_argmax_stable(self.body_energy[:, j])] for j in range(len(self))]

    @cached_property
    def names(self) -> list[str]:
        return [mode_name(self, j) for j in range(len(self))]

    def __len__(self) -> int:
        return len(self.eigenvalues)


def _argmax_stable(v: np.ndarray) -> int:
    """argmax that breaks ties (within round-off) by declaration order, so names never flip."""
    top = np.max(v)
    return int(np.flatnonzero(v >= top - 1e-9 * max(abs(top), 1.0))[0])


def mode_name(modes: Modes, j: int) -> str:
    """'<body> <direction>' from the dominant body and its dominant DOF ('wheel FL vertical')."""
    body = modes.dominant_bodies[j]
    rows = [i for i, lab in enumerate(modes.dof_labels) if lab.split(".")[0] == body]
    axis = modes.dof_labels[rows[_argmax_stable(modes.kef[rows, j])]].split(".")[1]
    label = body.replace("_", " ")
    return f"{label} {DIRECTION_NAMES[axis]}"


def kinetic_energy_fractions(mass: np.ndarray, shapes: np.ndarray) -> np.ndarray:
    """Percent KEF per DOF (rows) and mode (columns), full mass matrix."""
    energy = shapes * (mass @ shapes)
    return 100.0 * energy / energy.sum(axis=0, keepdims=True)


def body_energy_shares(system: System, kef: np.ndarray) -> np.ndarray:
    return np.array([kef[s].sum(axis=0) for s in system.body_slices.values()])


def _canonical_basis(mass: np.ndarray, lam: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Deterministic basis inside each degenerate eigenspace, and a fixed sign per mode.

    Within a cluster of equal eigenvalues, the basis is rotated (pivoted QR of the modal
    coordinates of every DOF) so each vector is led by one DOF in turn: the result does not
    depend on which basis LAPACK happened to return.
    """
    phi = phi.copy()
    n = len(lam)
    start = 0
    while start < n:
        stop = start + 1
        while stop < n and _repeated(lam, start, stop):
            stop += 1
        if stop - start > 1:
            v = phi[:, start:stop]
            coords = v.T @ mass  # m × n: modal coordinate of a unit motion of each DOF
            q, _ = np.linalg.qr(coords[:, _stable_pivots(coords, stop - start)])
            phi[:, start:stop] = v @ q
        start = stop
    weights = np.sqrt(np.abs(np.diag(mass)))[:, None] * phi
    for j in range(n):
        i = _argmax_stable(np.abs(weights[:, j]))
        if weights[i, j] < 0:
            phi[:, j] = -phi[:, j]
    return phi


def _repeated(lam: np.ndarray, a: int, b: int) -> bool:
    """Modes a and b share one eigenspace: their gap is round-off of their own eigenvalues."""
    own = max(abs(lam[a]), abs(lam[b]))
    floor = ROUNDOFF_RTOL * max(abs(lam).max(), 1e-30)
    return abs(lam[b] - lam[a]) <= DEGENERATE_RTOL * own + floor


def _stable_pivots(coords: np.ndarray, m: int) -> list[int]:
    """Column pivots of a pivoted QR (largest residual norm first) with ties, within
    round-off, going to the first DOF in declaration order.

    LAPACK's pivoted QR breaks exact ties (a symmetric body: x and y alike) by round-off, so
    the basis, and the mode names, flipped with the element order or the LAPACK basis.
    """
    r = np.array(coords, dtype=float)
    piv: list[int] = []
    for _ in range(m):
        norms = np.linalg.norm(r, axis=0)
        norms[piv] = 0.0
        i = _argmax_stable(norms / max(norms.max(), 1e-300))
        piv.append(i)
        u = r[:, i] / norms[i]
        r -= np.outer(u, u @ r)
    return piv


def solve_modes(system: System, stiffness: np.ndarray | None = None) -> Modes:
    """Sorted modes with mass-normalised shapes.

    Raises UnrestrainedDofError when a rigid-body (0 Hz) mode is led by a DOF of a body that is
    not declared free.
    """
    mass = system.mass_matrix()
    k = stiffness_matrix(system) if stiffness is None else np.asarray(stiffness, dtype=float)
    key = (k.tobytes(), mass.tobytes(), system.dof_labels,
           tuple((b.name, b.free) for b in system.bodies))
    if key in _RECENT:
        return _RECENT[key]
    modes = _solve_modes(system, mass, k)
    _RECENT[key] = modes
    while len(_RECENT) > RECENT_MODES:
        _RECENT.pop(next(iter(_RECENT)))
    return modes


# The last few modal analyses, by (K, M, DOFs, bodies): one design is analysed for its start
# point, its verification and its objective terms in turn, and every side case of a solve
# starts from the same design. Modes are frozen and their arrays read-only, so sharing is safe.
RECENT_MODES = 16
_RECENT: dict = {}


def _solve_modes(system: System, mass: np.ndarray, k: np.ndarray) -> Modes:
    lam, phi = scipy.linalg.eigh(k, mass)
    rigid = lam < RIGID_RTOL * max(lam.max(), 1e-30)
    if rigid.any():
        free_bodies = {b.name for b in system.bodies if b.free}
        bad = _unheld_dofs(system, mass, phi[:, rigid], free_bodies)
        if bad:
            raise UnrestrainedDofError(bad)
        lam = np.where(rigid, 0.0, lam)
    phi = _canonical_basis(mass, lam, phi)
    kef = kinetic_energy_fractions(mass, phi)
    arrays = [lam, phi, kef, body_energy_shares(system, kef)]
    for a in arrays:
        a.flags.writeable = False
    return Modes(system.dof_labels, tuple(b.name for b in system.bodies), *arrays)


def _unheld_dofs(system: System, mass, null_vectors, free_bodies: set[str]) -> list[str]:
    """Name the DOF that leads each rigid-body mode (unless its body is declared free)."""
    basis = _canonical_basis(mass, np.zeros(null_vectors.shape[1]), null_vectors)
    kef = kinetic_energy_fractions(mass, basis)
    names = []
    for j in range(kef.shape[1]):
        label = system.dof_labels[_argmax_stable(kef[:, j])]
        if label.split(".")[0] not in free_bodies and label not in names:
            names.append(label)
    return names


def torque_roll_axis(body) -> np.ndarray:
    """Unit direction of I⁻¹·crank axis: the axis the engine rolls about under crank torque."""
    if body.crank_axis is None:
        raise ValueError(f"body {body.name} declares no crank_axis")
    d = np.linalg.solve(body.inertia_matrix, np.asarray(body.crank_axis, dtype=float))
    return d / np.linalg.norm(d)


def tra_angles_deg(system: System, modes: Modes, body: str = "engine") -> np.ndarray | None:
    """Angle (deg) between each mode's rotation axis of `body` and its torque-roll axis.

    NaN for a mode in which the body does not rotate. None when the body lacks a crank axis or
    any rotational DOF.
    """
    try:
        b = system.body(body)
    except KeyError:
        return None
    if b.crank_axis is None or not {"rx", "ry", "rz"} <= set(b.dofs):
        return None
    tra = torque_roll_axis(b)
    rows = [system.dof_index(f"{body}.{a}") for a in ("rx", "ry", "rz")]
    rot = modes.shapes[rows]
    norm = np.linalg.norm(rot, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosang = np.abs(tra @ rot) / norm
    ang = units.to_deg(np.arccos(np.clip(cosang, 0.0, 1.0)))
    return np.where(norm > 1e-12 * np.abs(modes.shapes).max(), ang, np.nan)
