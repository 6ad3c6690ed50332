"""The powertrain's axes: torque-roll axis and elastic axes, with their angles to the crank axis.

- Torque-roll axis (TRA): the direction I⁻¹·c the body rotates about when a torque about its
  crank axis c acts on the free body (model.modal.torque_roll_axis).
- Elastic axes: with the body's mounts alone (their other ends held), its 6 × 6 stiffness at
  the CG is K = [[Ktt, Ktr], [Krt, Krr]] (force, moment about the CG). A force F through a
  point r gives translation only (θ = 0) when F = Ktt·t and r × F = Krt·t. Translation along
  the force needs F ∥ Ktt·F: the three directions d are the eigenvectors of Ktt (the principal
  translational rates k). The moment such a force must carry is m = Krt·d / k; the line
  through r = d × m carries its part normal to d, and the remainder along d, the pitch
  p = d·m (a length), is zero for a true elastic axis (a symmetric layout). A non-zero pitch
  says a force along that line alone cannot give pure translation: the layout couples it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.modal import torque_roll_axis
from mountopt.model.system import System, point_transfer, rotation_matrix


@dataclass(frozen=True)
class ElasticAxis:
    direction: np.ndarray  # unit vector, global axes
    point: np.ndarray  # m, global: the point of the line nearest the CG
    rate: float  # N/m: the principal translational rate along it
    pitch: float  # m: d·m, zero for a true elastic axis

    def to_dict(self, crank) -> dict:
        return {"direction": self.direction.tolist(),
                "point_mm": units.to_mm(self.point).tolist(),
                "rate_n_per_mm": float(units.to_n_per_mm(self.rate)),
                "pitch_mm": float(units.to_mm(self.pitch)),
                "angle_to_crank_deg": None if crank is None else angle_deg(self.direction, crank)}


def angle_deg(a, b) -> float:
    """Angle (deg, 0 to 90) between two lines of directions a and b (a line has no sign)."""
    c = abs(float(np.dot(a, b))) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(units.to_deg(np.arccos(min(c, 1.0))))


def body_stiffness(system: System, body: str) -> np.ndarray:
    """6 × 6 stiffness (N/m, N·m/rad) at the CG of `body` on its own elements, every other end
    held (the body on a rigid base)."""
    b = system.body(body)
    k6 = np.zeros((6, 6))
    for e in system.elements:
        if body not in (e.body_a, e.body_b):
            continue
        t = point_transfer([e.point[i] - b.cg[i] for i in range(3)])  # 3 × 6
        a = rotation_matrix(e.angles)
        k6 += t.T @ a @ np.diag(e.rates) @ a.T @ t
    return k6


def elastic_axes(system: System, body: str) -> list[ElasticAxis]:
    """The three elastic axes of `body` on its mounts, stiffest last (see the module doc)."""
    b = system.body(body)
    k6 = body_stiffness(system, body)
    rates, dirs = np.linalg.eigh(k6[:3, :3])
    out = []
    for k, d in zip(rates, dirs.T, strict=True):
        d = d * (1.0 if d[np.argmax(np.abs(d))] > 0 else -1.0)  # a fixed sign: largest > 0
        m = k6[3:, :3] @ d / k
        out.append(ElasticAxis(d, np.asarray(b.cg) + np.cross(d, m), float(k),
                               float(d @ m)))
    return out


def axes_report(system: System, body: str) -> dict | None:
    """JSON-ready axes of `body`: crank axis, TRA and elastic axes with their angles to the
    crank axis. None when the body is missing or lacks any of its six DOFs."""
    try:
        b = system.body(body)
    except KeyError:
        return None
    if len(b.dofs) != 6:
        return None
    crank = None if b.crank_axis is None else np.asarray(b.crank_axis, float)
    crank = None if crank is None else crank / np.linalg.norm(crank)
    tra = None if crank is None else torque_roll_axis(b)
    return {
        "body": body,
        "cg_mm": units.to_mm(np.asarray(b.cg)).tolist(),
        "crank_axis": None if crank is None else crank.tolist(),
        "torque_roll_axis": None if tra is None else {
            "direction": tra.tolist(), "angle_to_crank_deg": angle_deg(tra, crank),
            "through": "the CG"},
        "elastic_axes": [a.to_dict(crank) for a in elastic_axes(system, body)],
        "note": ("elastic axes of the body on its own mounts (other ends held): direction = "
                 "principal translational rate; a force along the line through point_mm gives "
                 "translation only when pitch_mm is 0 (otherwise the layout couples it with "
                 "rotation by that lever). Angles to the crank axis in degrees (0-90)."),
    }
