"""Production tolerances of a problem (its `tolerances:` section) as fractions aligned with the
system's vectors, and the sampling of toleranced designs.

Distribution: every toleranced quantity x is uniform over x·(1 ± t), t its relative half-width
(the file's percent / 100). "± 15 %" on a drawing bounds the part; within the bounds nothing
says one value is likelier than another, so the uniform is the reading that claims least (a
normal with σ = t/3 would make the corners of the box about 300× rarer than the uniform does).

Correlation: `independent` draws one factor per rate; `per_element` one uniform u ∈ [−1, 1] per
element (one rubber batch), every rate p of it then k_p·(1 + t_p·u). Bodies: one factor for the
mass and one for the inertia tensor (the whole tensor about the CG is scaled, so it stays
positive definite), each independent.

Rates follow `model.system.rate_basis`: elements in declaration order, local axes u, v, w. The
default tolerance (`rates_percent`) applies to elastomer elements (kinds mount and bushing);
suspension springs and tyres get zero unless the file lists them under `elements`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model.schema import ELASTOMER_KINDS, TolerancesSpec
from mountopt.model.system import LOCAL_AXES, System

CORRELATIONS = ("independent", "per_element")


@dataclass(frozen=True)
class Tolerances:
    """Relative half-widths (fractions) of the rates, masses and inertias of one system."""

    rate_labels: tuple[tuple[str, int], ...]  # (element, local axis 0/1/2) as rate_basis
    rate_tol: tuple[float, ...]  # per rate, aligned with rate_labels
    correlation: str = "independent"
    body_names: tuple[str, ...] = ()
    mass_tol: tuple[float, ...] = ()  # per body, aligned with body_names
    inertia_tol: tuple[float, ...] = ()
    idle_rpm_band: float = 0.0  # ± rpm around the idle speed

    def __post_init__(self):
        if self.correlation not in CORRELATIONS:
            raise ValueError(f"correlation {self.correlation!r}: expected one of {CORRELATIONS}")
        if len(self.rate_tol) != len(self.rate_labels):
            raise ValueError("rate_tol and rate_labels differ in length")

    # ------------------------------------------------------------------------ vectors

    @property
    def rates(self) -> np.ndarray:
        """Relative half-width per rate (3E,), aligned with the system's rate vector."""
        return np.asarray(self.rate_tol, dtype=float)

    @property
    def masses(self) -> np.ndarray:
        return np.asarray(self.mass_tol, dtype=float)

    @property
    def inertias(self) -> np.ndarray:
        return np.asarray(self.inertia_tol, dtype=float)

    @property
    def element_index(self) -> np.ndarray:
        """Element number (declaration order) of each rate: the groups of `per_element`."""
        names = list(dict.fromkeys(e for e, _ in self.rate_labels))
        return np.array([names.index(e) for e, _ in self.rate_labels], dtype=int)

    @property
    def varies_bodies(self) -> bool:
        return bool(np.any(self.masses > 0) or np.any(self.inertias > 0))

    @property
    def toleranced_rates(self) -> np.ndarray:
        """Indices of the rates with a non-zero tolerance."""
        return np.flatnonzero(self.rates > 0)

    def to_dict(self) -> dict:
        return {
            "correlation": self.correlation,
            "distribution": "uniform",
            "rates_percent": {f"{e}.{LOCAL_AXES[j]}": 100 * t
                              for (e, j), t in zip(self.rate_labels, self.rate_tol, strict=True)
                              if t > 0},
            "bodies_percent": {b: {"mass": 100 * m, "inertia": 100 * i}
                               for b, m, i in zip(self.body_names, self.mass_tol,
                                                  self.inertia_tol, strict=True) if m or i},
            "idle_rpm_band": self.idle_rpm_band,
        }

    # ----------------------------------------------------------------------- sampling

    def corners(self, k) -> tuple[np.ndarray, np.ndarray]:
        """(k_low, k_high): the rates k (…, 3E) at the bottom and top of their tolerance."""
        k = np.asarray(k, dtype=float)
        return k * (1 - self.rates), k * (1 + self.rates)

    def unit_draws(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3E) draws u ∈ [−1, 1] per rate with the declared correlation (a rate of zero
        tolerance gets its draw too, so the stream does not depend on which rates vary)."""
        if self.correlation == "per_element":
            per_element = rng.uniform(-1.0, 1.0, size=(n, int(self.element_index.max()) + 1))
            return per_element[:, self.element_index]
        return rng.uniform(-1.0, 1.0, size=(n, len(self.rate_tol)))

    def sample(self, k, n: int, rng: np.random.Generator) -> np.ndarray:
        """n toleranced rate vectors (n, 3E) around the nominal rates k (3E,)."""
        return np.asarray(k, dtype=float) * (1 + self.rates * self.unit_draws(n, rng))

    def sample_bodies(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(mass factors, inertia factors), each (n, bodies), uniform over 1 ± tol."""
        b = len(self.body_names)
        mass = 1 + self.masses * rng.uniform(-1.0, 1.0, size=(n, b))
        inertia = 1 + self.inertias * rng.uniform(-1.0, 1.0, size=(n, b))
        return mass, inertia


def no_tolerances(system: System) -> Tolerances:
    """Every quantity exact (a problem without a tolerances section)."""
    labels = tuple((e.name, j) for e in system.elements for j in range(3))
    names = tuple(b.name for b in system.bodies)
    return Tolerances(labels, (0.0,) * len(labels), "independent", names,
                      (0.0,) * len(names), (0.0,) * len(names), 0.0)


def build_tolerances(spec: TolerancesSpec, system: System) -> Tolerances:
    """The SI/fraction form of a validated `tolerances:` section (names already checked)."""
    labels, tol = [], []
    for e in system.elements:
        default = spec.rates_percent if e.kind in ELASTOMER_KINDS else 0.0
        own = spec.elements.get(e.name)
        for j, axis in enumerate(LOCAL_AXES):
            value = None if own is None else getattr(own, axis)
            percent = default if value is None else value
            labels.append((e.name, j))
            tol.append(percent / 100.0)
    names = tuple(b.name for b in system.bodies)
    bodies = [spec.bodies.get(n) for n in names]
    return Tolerances(
        tuple(labels), tuple(tol), spec.correlation, names,
        tuple(b.mass_percent / 100.0 if b else 0.0 for b in bodies),
        tuple(b.inertia_percent / 100.0 if b else 0.0 for b in bodies),
        float(spec.idle_rpm_band),
    )
