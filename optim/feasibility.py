"""The verdict of `mountopt check`: one design re-evaluated, and whether the problem is proved
infeasible in its rate box.

Two proofs exist: the eigenvalue screen (`optim.cases.screen_box`) and the convex relaxation's
checked certificate (`optim.convex.relax`, rigorous on a one-body problem). Both work on the
constraints widened by the verification tolerance, so a proof and a design that passes the
verification cannot both be right: if they ever are both found, that is an internal error, the
proofs are withheld and the verdict is "unknown".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from mountopt.optim.cases import Screen, screen_box
from mountopt.optim.constraints import declared_constraints
from mountopt.optim.design import DesignProblem
from mountopt.optim.verify import Check, Verification, bound_checks, verify

SCREEN, RELAXATION = "the eigenvalue screen", "the relaxation"


class Verdict(str, Enum):
    """check's verdict on the problem (not on the checked design)."""

    FEASIBLE = "feasible (a verified design)"
    INFEASIBLE = "infeasible (certified)"
    UNKNOWN = "unknown"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Feasibility:
    """A design's checks and the problem's verdict in its declared box."""

    verification: Verification
    checks: tuple[Check, ...]  # the declared constraints, then the rate (and geometry) bounds
    screen: Screen
    relaxation: object  # optim.convex.Relaxation
    proofs: tuple[str, ...]  # what proves the problem infeasible (empty: nothing does)
    internal_error: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def design_ok(self) -> bool:
        return all(c.satisfied for c in self.checks)

    @property
    def infeasible(self) -> bool:
        return bool(self.proofs)

    @property
    def verdict(self) -> Verdict:
        if self.internal_error:
            return Verdict.UNKNOWN
        if self.proofs:
            return Verdict.INFEASIBLE
        if self.design_ok or self.relaxation.max_margin_verified:
            return Verdict.FEASIBLE
        return Verdict.UNKNOWN


def assess(dp: DesignProblem, k: np.ndarray, geometry=None, *,
           solver: str = "CLARABEL") -> Feasibility:
    """Verify design k (N/m, geometry optional) and try both proofs on the declared box."""
    from mountopt.optim.convex import relax

    ver = verify(dp, k, geometry)
    checks = tuple(ver.checks + bound_checks(dp, k, geometry))
    screen = screen_box(dp, declared_constraints(dp))
    rel = relax(dp, solver=solver)
    proofs = tuple(name for name, proved in ((SCREEN, screen.infeasible),
                                             (RELAXATION, rel.certified_infeasible)) if proved)
    notes = []
    if screen.infeasible and rel.feasible:
        notes.append("the relaxation's 'feasible' is a necessary condition on its rigid-base "
                     "statements only; the eigenvalue screen of the declared model rules out "
                     "every case, so no design in the box meets the targets")
    if geometry:
        notes.append("the design changes mount positions/angles; the relaxation uses the "
                     "declared geometry")
    witnesses = [what for what, ok in (
        ("the checked design", all(c.satisfied for c in checks)),
        ("the relaxation's max-margin design", bool(rel.max_margin_verified))) if ok]
    internal = None
    if proofs and witnesses:
        internal = (f"internal error: {' and '.join(witnesses)} passes the numpy verification "
                    f"although {' and '.join(proofs)} "
                    f"{'claims' if len(proofs) == 1 else 'claim'} that no design in the box "
                    "meets the constraints; the proof is withheld and the verdict is unknown. "
                    "Please report this problem file.")
        proofs = ()
    return Feasibility(ver, checks, screen, rel, proofs, internal, tuple(notes))
