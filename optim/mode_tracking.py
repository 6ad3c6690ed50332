"""Mode labels followed by shape through a search, not re-decided at every evaluation.

A label (engine.z, engine.rx, …) names the mode with the most kinetic energy in that DOF
(`optim.design.identify`, a maximum-weight assignment on KEF). Between two strongly coupled
modes that share a DOF's energy almost equally the assignment is a near-tie, and a change of a
rate by 1e-8 can hand the label to the other mode: a window on it then jumps from one frequency
to the other between two evaluations of the same local search. The tracker keeps, from one
accepted iterate to the next, the assignment that follows each mode by shape (the modal
assurance criterion with the mass matrix, MAC = (φᵢᵀMφⱼ)² / (φᵢᵀMφᵢ · φⱼᵀMφⱼ), maximum total
MAC over a one-to-one assignment) as long as its total KEF is within `STICKY_KEF` percentage
points of the best assignment's: a label changes mode only when the energy says so clearly,
and it still means what the verification means by it (the KEF assignment) everywhere else.
Tracking against the previous iterate, not against the start design, is what works
(shared/reference/methods.md): the shapes rotate a long way over a search.
"""

from __future__ import annotations

import numpy as np
from mountopt.optim.design import identify, max_weight_assignment

STICKY_KEF = 1.0  # percentage points of total KEF a followed assignment may lose to the best


class ModeTracker:
    """Labels of one body's modes, each following its mode by shape from accepted iterate to
    accepted iterate."""

    def __init__(self, system, body: str, sticky: float = STICKY_KEF):
        self.system, self.body = system, body
        self.sticky = sticky  # 0: the best assignment at every design (the verification's)
        self.mass = system.mass_matrix()
        self.reference: dict[str, np.ndarray] = {}  # label → its mode's shape, last accepted

    def start(self, modes) -> dict[str, int]:
        """Label the modes afresh by kinetic energy (the verification's rule) and take their
        shapes as the references."""
        ident = identify(self.system, modes, self.body)
        self.reference = {lab: np.array(modes.shapes[:, j]) for lab, j in ident.items()}
        return ident

    def match(self, shapes: np.ndarray, candidates) -> dict[str, int]:
        """label → the column of `shapes` (among `candidates`, the body's modes) whose shape
        matches the label's reference best, one mode per label."""
        labels = list(self.reference)
        cols = list(candidates)
        if not labels or not cols:
            return {}
        ref = np.column_stack([self.reference[lab] for lab in labels])
        cand = shapes[:, cols]
        cross = ref.T @ self.mass @ cand
        norms = np.outer(np.einsum("ij,ij->j", ref, self.mass @ ref),
                         np.einsum("ij,ij->j", cand, self.mass @ cand))
        mac = cross**2 / norms
        r, c = max_weight_assignment(mac)
        return {labels[i]: cols[j] for i, j in zip(r, c, strict=True)}

    def labels(self, kef: np.ndarray, shapes: np.ndarray, candidates) -> dict[str, int]:
        """label → mode at a new design: the assignment that follows the shapes while its
        total KEF (percent, rows DOF, columns mode) is within `sticky` (STICKY_KEF) of the
        best assignment's, else the best (the verification's)."""
        cols = list(candidates)
        rows = [self.system.dof_index(lab) for lab in self._labels()]
        if not cols or not rows:
            return {}
        r, c = max_weight_assignment(kef[np.ix_(rows, cols)])
        best = {self._labels()[i]: cols[j] for i, j in zip(r, c, strict=True)}
        if not self.reference:
            return best
        followed = self.match(shapes, cols)

        def total(assignment):
            return sum(kef[self.system.dof_index(lab), j] for lab, j in assignment.items())

        return followed if total(followed) >= total(best) - self.sticky else best

    def _labels(self) -> list[str]:
        return [lab for lab in self.system.dof_labels if lab.split(".")[0] == self.body]

    def accept(self, shapes: np.ndarray, labels: dict[str, int]) -> None:
        """An iterate was accepted: its labelled shapes become the references (sign aligned,
        so the references never flip sign either)."""
        for lab, j in labels.items():
            phi = np.array(shapes[:, j])
            old = self.reference.get(lab)
            if old is not None and float(old @ self.mass @ phi) < 0:
                phi = -phi
            self.reference[lab] = phi
