"""Monte Carlo over the production tolerances of a design, on the batched model.

Each sample is the design with its rates (and, if toleranced, body masses and inertias) drawn
by `model.tolerances.Tolerances` (uniform over ±tol, independent or one factor per element).
Every declared constraint (`optim.constraints`) is evaluated on stacked arrays across samples,
with the same values, limits and acceptance (`holds`, the verification tolerance) as
`optim.verify.verify` on the plain numpy model:

- modes: `model.batch.BatchModal` (stacked eigh; a stacked Cholesky per sample when masses
  vary); engine-mode identity by the maximum-KEF assignment of `optim.design.identify` (when
  every body DOF's largest KEF falls on a different body mode, that is the assignment, since
  each row then takes its own maximum; otherwise the Hungarian algorithm runs for the sample);
- static deflections and work: `model.batch_static.BatchStatic` (stacked solves);
- DSR and mount forces at idle: `model.batch_response.BatchIdle` (stacked complex solves).
  With `tolerances.idle_rpm_band` they are the worst over speeds at most 5 rpm apart across
  idle ± band (both ends and the nominal among them): a resonance peak between two points can
  be missed. The isolation/exclusion bands stay at the nominal idle (their definition).

Samples are split into chunks of a fixed size, each with its own generator from
np.random.SeedSequence(seed).spawn(...)[chunk] (built directly as SeedSequence(seed,
spawn_key=(chunk,)), the same child), so every executor, and any order of execution, gives the
same samples and results. A chunk task takes plain data (the problem's parsed file, the design)
and builds its model itself: nothing but dicts and arrays crosses a process.

Declared rate bounds are not checked: they bound the design space, not the production parts.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from mountopt.model import units
from mountopt.model.batch import BatchModal, BatchModes
from mountopt.model.dynamic_modes import frequency_gradient, self_consistent_modes
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.model.modal import solve_modes
from mountopt.model.system import LOCAL_AXES, rate_basis
from mountopt.model.tolerances import Tolerances
from mountopt.optim.constraints import (
    Band,
    Compliance,
    Constraint,
    Decoupling,
    Deflection,
    DsrMax,
    RateRatio,
    Rotation,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import DesignProblem, identify, max_weight_assignment
from mountopt.optim.verify import design_problem_at

CHUNK_SAMPLES = 10_000  # samples per task (fixed: the seeds of the chunks depend on it)
EVAL_ROWS = 1024  # samples per stacked evaluation inside a task (temporaries stay small)
MAX_CORNER_DIMS = 12  # up to 2^12 corners are all evaluated; beyond, one-at-a-time corners
Z95 = 1.959963984540054  # Φ⁻¹(0.975)
TIE_RTOL = 1e-9  # as model.modal._argmax_stable


# ------------------------------------------------------------------------------ sampling


@dataclass(frozen=True)
class Draws:
    """Toleranced samples: rates (N, 3E) N/m, mass and inertia factors (N, bodies)."""

    rates: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray

    def __len__(self) -> int:
        return len(self.rates)

    def factors(self, nominal: np.ndarray) -> np.ndarray:
        """(N, 3E + 2·bodies): every toleranced factor (rate / nominal, mass, inertia)."""
        return np.hstack([self.rates / nominal, self.mass, self.inertia])


def draw(tol: Tolerances, nominal: np.ndarray, n: int, rng: np.random.Generator) -> Draws:
    """n samples around the nominal rates: the rates first, then the bodies, from one stream."""
    rates = tol.sample(nominal, n, rng)
    mass, inertia = tol.sample_bodies(n, rng)
    return Draws(rates, mass, inertia)


def chunk_rng(seed: int, chunk: int) -> np.random.Generator:
    """The generator of chunk `chunk`: np.random.SeedSequence(seed).spawn(n)[chunk]."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(chunk,)))


def chunk_sizes(samples: int, chunk: int = CHUNK_SAMPLES) -> list[int]:
    return [min(chunk, samples - i) for i in range(0, samples, chunk)]


# ---------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class SampleBatch:
    """Every declared constraint at N samples: per constraint (all its checks together)
    whether it holds and its worst margin relative to its limit's scale (`tolerance_scale`;
    it holds when that is ≥ −verify_tol)."""

    satisfied: np.ndarray  # (N, constraints) bool
    margin: np.ndarray  # (N, constraints) relative
    frequencies: np.ndarray  # (N, labels) Hz of the mode identified as each body DOF (nan: none)
    dsr: np.ndarray | None  # (N,) mm/s², worst over the speeds (None without a DSR point)
    force_peak: np.ndarray | None  # (N,) N: largest mount force, worst over the speeds

    @property
    def passed(self) -> np.ndarray:
        return self.satisfied.all(axis=1)


class SampleEvaluator:
    """The batched model of one design and its declared constraints (plain numpy)."""

    def __init__(self, dp: DesignProblem, k, geometry=None, *, rpm=None,
                 constraints: list[Constraint] | None = None, tol: float | None = None):
        self.dp = dp
        self.constraints = declared_constraints(dp) if constraints is None else constraints
        self.tol = dp.spec.solver.verify_tol if tol is None else tol
        self.problem = design_problem_at(dp, k, geometry)
        system = self.system = self.problem.system
        self.nominal = np.array([r for e in system.elements for r in e.rates], dtype=float)
        self.body = dp.body
        self.body_names = [b.name for b in system.bodies]
        self.labels = [lab for lab in system.dof_labels if lab.split(".")[0] == self.body]
        self.label_rows = [system.dof_index(lab) for lab in self.labels]
        self.modal = BatchModal(system, chunk_size=EVAL_ROWS)
        self.dynamic = has_dynamic(system)
        self._mass_pieces = _mass_pieces(system)
        ex = self.problem.spec.excitation
        self.rpm = () if ex is None else tuple(
            float(r) for r in np.atleast_1d(ex.idle_rpm if rpm is None else rpm))
        needs_loads = any(isinstance(c, (Deflection, Compliance, Rotation))
                          for c in self.constraints)
        self.static = None
        if needs_loads:
            from mountopt.model.batch_static import BatchStatic

            self.static = BatchStatic(self.problem, chunk_size=EVAL_ROWS)
        self.idle = None
        if ex is not None and (ex.engine is not None or ex.harmonics):  # forces to respond to
            from mountopt.model.batch_response import BatchIdle

            self.idle = BatchIdle(self.problem, self.rpm, chunk_size=EVAL_ROWS)

    def mass_matrices(self, mass_factor, inertia_factor) -> np.ndarray:
        """(N, n, n) mass matrices with each body's mass and inertia tensor scaled."""
        trans, rot = self._mass_pieces
        f = np.hstack([mass_factor, inertia_factor])
        return (f @ np.concatenate([trans, rot]).reshape(len(f[0]), -1)).reshape(
            len(f), self.system.n, self.system.n)

    def evaluate(self, draws: Draws) -> SampleBatch:
        parts = [self._evaluate(Draws(draws.rates[s], draws.mass[s], draws.inertia[s]))
                 for s in (slice(i, i + EVAL_ROWS) for i in range(0, len(draws), EVAL_ROWS))]
        cat = (lambda xs: None if xs[0] is None else np.concatenate(xs))  # noqa: E731
        return SampleBatch(*(cat([getattr(p, f.name) for p in parts])
                             for f in dataclasses.fields(SampleBatch)))

    def _evaluate(self, d: Draws) -> SampleBatch:
        varies = bool(np.any(d.mass != 1) or np.any(d.inertia != 1))
        mass = self.mass_matrices(d.mass, d.inertia) if varies else None
        if self.dynamic:  # each sample's modes at their own frequencies
            modes = self_consistent_batch(self, d)
        else:
            modes = self.modal.modes_with_mass(d.rates, mass) if varies else \
                self.modal.modes(d.rates)
        state = _State(self, d, modes, mass)
        sat = np.empty((len(d), len(self.constraints)), dtype=bool)
        margin = np.empty((len(d), len(self.constraints)))
        for c, con in enumerate(self.constraints):
            sat[:, c], margin[:, c] = _evaluate(con, state)
        freqs = np.full((len(d), len(self.labels)), np.nan)
        ident = state.identity
        hit = ident >= 0
        rows = np.nonzero(hit)
        freqs[rows] = state.freq[rows[0], ident[rows]]
        dsr, force = state.idle if self.idle is not None else (None, None)
        return SampleBatch(sat, margin, freqs, dsr, force)


def self_consistent_batch(ev: SampleEvaluator, d: Draws) -> BatchModes:
    """The samples' self-consistent modes (model.dynamic_modes, Brent per mode), stacked as
    the batched kernel's: with dynamic rates each mode is a root of det(K(f) − (2πf)²M) = 0,
    which the stacked eigh of one K per sample does not give. One sample at a time (about
    n Brent solves of ~10-20 eigh each per sample)."""
    freqs, shapes, kefs = [], [], []
    for i in range(len(d)):
        system = sample_problem(ev, d.rates[i], d.mass[i], d.inertia[i]).system
        m = self_consistent_modes(system).modes
        freqs.append(m.frequencies_hz)
        shapes.append(m.shapes)
        kefs.append(m.kef)
    return BatchModes(np.array(freqs), np.array(shapes), np.array(kefs))


def _mass_pieces(system) -> tuple[np.ndarray, np.ndarray]:
    """Per body, (translational, rotational) parts of the mass matrix (bodies, n, n)."""
    n = system.n
    trans, rot = np.zeros((len(system.bodies), n, n)), np.zeros((len(system.bodies), n, n))
    for b, body in enumerate(system.bodies):
        s = system.body_slices[body.name]
        block = body.mass_block()
        is_rot = np.array([a.startswith("r") for a in body.dofs])
        t = block.copy()
        t[is_rot] = 0
        t[:, is_rot] = 0
        trans[b, s, s], rot[b, s, s] = t, block - t
    return trans, rot


def _stable_argmax(v: np.ndarray, axis: int) -> np.ndarray:
    """argmax with ties within round-off broken by declaration order (model.modal's rule)."""
    top = v.max(axis=axis, keepdims=True)
    return np.argmax(v >= top - TIE_RTOL * np.maximum(np.abs(top), 1.0), axis=axis)


class _State:
    """The samples' modes, identities, statics and idle response, each computed on first use."""

    def __init__(self, ev: SampleEvaluator, draws: Draws, modes, mass):
        self.ev, self.draws, self.modes, self.mass = ev, draws, modes, mass
        self.freq = modes.frequencies_hz
        self.kef = modes.kef  # [sample, DOF, mode]

    @cached_property
    def dominant_body(self) -> np.ndarray:
        slices = self.ev.system.body_slices.values()
        energy = np.stack([self.kef[:, s, :].sum(axis=1) for s in slices], axis=1)
        return _stable_argmax(energy, axis=1)  # (N, modes)

    @cached_property
    def dominant_dof(self) -> np.ndarray:
        return _stable_argmax(self.kef, axis=1)

    def body_mask(self, body: str) -> np.ndarray:
        return self.dominant_body == self.ev.body_names.index(body)

    def modes_of(self, other: str) -> np.ndarray:
        if "." in other:
            return self.dominant_dof == self.ev.system.dof_index(other)
        return self.body_mask(other)

    @cached_property
    def identity(self) -> np.ndarray:
        """(N, labels): the mode identified as each body DOF (−1: none), as
        optim.design.identify."""
        rows = self.ev.label_rows
        mask = self.body_mask(self.ev.body)
        w = np.where(mask[:, None, :], self.kef[:, rows, :], -np.inf)
        best = w.argmax(axis=2)
        distinct = np.all(np.diff(np.sort(best, axis=1), axis=1) != 0, axis=1)
        fast = (mask.sum(axis=1) == len(rows)) & distinct
        out = np.where(fast[:, None], best, -1)
        for i in np.flatnonzero(~fast):
            cols = np.flatnonzero(mask[i])
            if cols.size == 0:
                continue
            r, c = max_weight_assignment(self.kef[i][np.ix_(rows, cols)])
            out[i, r] = cols[c]
        return out

    @cached_property
    def displacements(self) -> np.ndarray:
        """(N, cases, n) static displacements (m)."""
        return self.ev.static.displacements(self.draws.rates, self._load_mass())

    @cached_property
    def deflections(self) -> np.ndarray:
        """(N, cases, 3E) local element deflections (m)."""
        return self.ev.static.deflections(self.displacements)

    @cached_property
    def work(self) -> np.ndarray:
        """(N, cases) static work fᵀu (J)."""
        return self.ev.static.work(self.displacements, self._load_mass())

    def _load_mass(self):
        st = self.ev.static
        f = self.draws.mass[:, st.load_body_index]
        return None if np.all(f == 1) else f

    @cached_property
    def idle(self) -> tuple[np.ndarray | None, np.ndarray]:
        """(DSR (N,) mm/s², largest mount force (N,) N), each the worst over the speeds."""
        idle = self.ev.idle
        modes = None
        if idle.zeta:
            modes = ((2 * np.pi * self.freq) ** 2, self.modes.shapes)
        dsr, forces = idle.evaluate(self.draws.rates, self.mass, modes)
        per_mount = np.linalg.norm(forces.reshape(*forces.shape[:2], -1, 3), axis=3)
        return (None if dsr is None else dsr.max(axis=1)), per_mount.max(axis=2).max(axis=1)


def _holds(margin, limit, tol, unit) -> tuple[np.ndarray, np.ndarray]:
    """(satisfied, relative margin) as optim.constraints.holds (its tolerance_scale),
    elementwise."""
    scale = np.maximum(np.abs(limit), 1e-3 if unit == "mm" else 1.0)
    rel = margin / scale
    return margin >= -tol * scale, rel


def _evaluate(con, s: _State) -> tuple[np.ndarray, np.ndarray]:
    """(satisfied (N,), relative margin (N,)) of one declared constraint at every sample."""
    tol, n = s.ev.tol, len(s.draws)
    if isinstance(con, (Window, Decoupling, Separation)):
        j = s.identity[:, s.ev.labels.index(con.label)]
        found = j >= 0
        jj = np.where(found, j, 0)
        f = s.freq[np.arange(n), jj]
    if isinstance(con, Window):
        below = f - con.lo_hz < con.hi_hz - f
        limit = np.where(below, con.lo_hz, con.hi_hz)
        ok, rel = _holds(np.minimum(f - con.lo_hz, con.hi_hz - f), limit, tol, "Hz")
        return _unidentified(ok, rel, found, con.lo_hz)
    if isinstance(con, Decoupling):
        value = s.kef[np.arange(n), s.ev.system.dof_index(con.label), jj]
        ok, rel = _holds(value - con.min_percent, con.min_percent, tol, "%")
        return _unidentified(ok, rel, found, con.min_percent)
    if isinstance(con, Separation):
        others = s.modes_of(con.other)
        gap = np.where(others, np.abs(f[:, None] - s.freq), np.inf).min(axis=1)
        found = found & others.any(axis=1)
        ok, rel = _holds(gap - con.delta_hz, con.delta_hz, tol, "Hz")
        return _unidentified(ok, rel, found, con.delta_hz)
    if isinstance(con, Band):
        mask = s.body_mask(con.body)
        margin = np.maximum(con.lo_hz - s.freq, s.freq - con.hi_hz)
        limit = np.where(s.freq < 0.5 * (con.lo_hz + con.hi_hz), con.lo_hz, con.hi_hz)
        ok, rel = _holds(margin, limit, tol, "Hz")
        return (np.where(mask, ok, True).all(axis=1),
                np.where(mask, rel, np.inf).min(axis=1))
    if isinstance(con, Deflection):
        case = s.ev.static.cases.index(con.load_case)
        col = s.ev.static.labels.index((con.element, con.axis))
        d = np.abs(s.deflections[:, case, col])
        return _holds(units.to_mm(con.limit_m - d), units.to_mm(con.limit_m), tol, "mm")
    if isinstance(con, Compliance):
        work = s.work[:, s.ev.static.cases.index(con.load_case)]
        return _holds(units.to_n_mm(con.limit_j - work), units.to_n_mm(con.limit_j), tol,
                      "N.mm")
    if isinstance(con, DsrMax):
        a = s.idle[0]
        return _holds(con.limit_mm_s2 - a, con.limit_mm_s2, tol, "mm/s^2")
    if isinstance(con, RateRatio):  # each sample's own rates: the part as built
        a, b = np.array(con.rows(s.ev.dp)).T
        ratio = (s.draws.rates[:, a] / s.draws.rates[:, b]).max(axis=1)
        return _holds(con.max_ratio - ratio, con.max_ratio, tol, "")
    if isinstance(con, Rotation):
        u = s.displacements[:, s.ev.static.cases.index(con.load_case)]
        theta = u @ s.ev.system.placement[con.body][3:].T
        angle, limit = units.to_deg(np.linalg.norm(theta, axis=1)), units.to_deg(con.limit_rad)
        return _holds(limit - angle, limit, tol, "deg")
    raise TypeError(f"no batched evaluation of {type(con).__name__}")


def _unidentified(ok, rel, found, limit) -> tuple[np.ndarray, np.ndarray]:
    """No mode carries the label: violated, margin −1 (as optim.constraints._unidentified)."""
    return ok & found, np.where(found, rel, -1.0 / max(abs(limit), 1.0))


# --------------------------------------------------------------------------- chunk tasks


def idle_speeds(problem) -> list[float]:
    """The speeds DSR and mount forces are evaluated at: the grid of the dsr_band objective's
    bands (`model.conditions`, SOLVER_STEP apart, when every band condition has the file's
    forces), else idle ± tolerances.idle_rpm_band at most SOLVER_STEP apart (both ends and
    the nominal included), else the idle."""
    from mountopt.model.conditions import SOLVER_STEP, band_conditions, band_grid

    ex = problem.spec.excitation
    if ex is None:
        return []
    design = problem.spec.design
    if design is not None and "dsr_band" in design.objective:
        conditions = band_conditions(problem)
        if all(c.excitation is problem.inputs.excitation for c in conditions):
            return sorted({float(r) for c in conditions for r in band_grid(c.rpm, SOLVER_STEP)})
    band = problem.tolerances.idle_rpm_band if problem.tolerances else 0.0
    if not band:
        return [float(ex.idle_rpm)]
    half = band_grid((ex.idle_rpm, ex.idle_rpm + band), SOLVER_STEP)
    return sorted({float(r) for r in np.concatenate([2 * ex.idle_rpm - half, half])})


def chunk_spec(problem, k, geometry, seed: int, chunk: int, size: int) -> dict:
    """The plain-data task of one chunk (the parsed problem file and the design in SI)."""
    return {"problem": problem.raw, "file": str(problem.path), "k": [float(x) for x in k],
            "geometry": None if not geometry else {n: [float(x) for x in v]
                                                   for n, v in geometry.items()},
            "seed": int(seed), "chunk": int(chunk), "size": int(size)}


_CONTEXTS: dict = {}


def _context(spec: dict):
    """(evaluator, tolerances) of a task's problem and design, built once per process."""
    key = repr((spec["file"], spec["problem"], spec["k"], spec["geometry"]))
    hit = _CONTEXTS.get(key)
    if hit is None:
        from mountopt.model.problem import from_dict
        from mountopt.optim.design import design_problem

        problem = from_dict(spec["problem"], spec["file"])
        dp = design_problem(problem)
        geometry = None if spec["geometry"] is None else {
            n: np.asarray(v) for n, v in spec["geometry"].items()}
        ev = SampleEvaluator(dp, np.asarray(spec["k"]), geometry, rpm=idle_speeds(problem))
        hit = (ev, problem.tolerances)
        _CONTEXTS.clear()  # one problem at a time
        _CONTEXTS[key] = hit
    return hit


def run_chunk(spec: dict) -> dict:
    """One chunk of samples: pass/fail, counts and worst samples per constraint, frequencies
    and DSR per sample (plain arrays)."""
    ev, tol = _context(spec)
    d = draw(tol, ev.nominal, spec["size"], chunk_rng(spec["seed"], spec["chunk"]))
    batch = ev.evaluate(d)
    worst = batch.margin.argmin(axis=0)
    factors = d.factors(ev.nominal)
    return {"chunk": spec["chunk"], "passed": batch.passed,
            "violations": (~batch.satisfied).sum(axis=0),
            "worst_margin": batch.margin[worst, np.arange(len(worst))],
            "worst_factors": factors[worst], "frequencies": batch.frequencies,
            "dsr": batch.dsr, "force_peak": batch.force_peak}


# ------------------------------------------------------------------------------ results


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # at 0 or n successes an end is exactly 0 or 1 (centre = half there)
    return (0.0 if successes == 0 else centre - half), (1.0 if successes == n else centre + half)


def samples_for_half_width(p: float, half_width: float, z: float = Z95) -> int:
    """The least n whose Wilson interval at observed proportion p has half-width ≤ half_width
    (bisection; at p = 0 or 1 the interval still has width z²/(n + z²))."""
    def half(n):
        denom = 1 + z * z / n
        return z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))

    lo, hi = 1, 2
    while half(hi) > half_width:
        lo, hi = hi, hi * 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if half(mid) <= half_width else (mid, hi)
    return hi


@dataclass(frozen=True)
class YieldEstimate:
    passed: int
    samples: int
    low: float
    high: float

    @property
    def value(self) -> float:
        return self.passed / self.samples

    def samples_needed(self, half_width: float) -> int:
        return samples_for_half_width(self.value, half_width)

    def to_dict(self) -> dict:
        return {"passed": self.passed, "samples": self.samples, "yield": self.value,
                "wilson_95": [self.low, self.high]}


@dataclass(frozen=True)
class Corner:
    """A corner of the tolerance box: each factor at its low (−1) or high (+1) end."""

    ends: tuple[tuple[str, int], ...]  # (factor name, ±1) of the toleranced factors
    margin: float  # relative, as SampleBatch.margin
    satisfied: bool

    def to_dict(self) -> dict:
        return {"ends": {n: e for n, e in self.ends}, "margin": self.margin,
                "satisfied": self.satisfied}


@dataclass(frozen=True)
class ConstraintRobustness:
    name: str
    violations: int
    samples: int
    nominal_margin: float
    worst_sampled_margin: float
    worst_sampled_factors: tuple[tuple[str, float], ...]  # toleranced factors only
    worst_corner: Corner
    corner_method: str

    @property
    def violation_probability(self) -> float:
        return self.violations / self.samples

    def to_dict(self) -> dict:
        return {"name": self.name, "violations": self.violations,
                "violation_probability": self.violation_probability,
                "nominal_margin": self.nominal_margin,
                "worst_sampled_margin": self.worst_sampled_margin,
                "worst_sampled_factors": dict(self.worst_sampled_factors),
                "worst_corner": self.worst_corner.to_dict(), "corner_method": self.corner_method}


@dataclass(frozen=True)
class ModeSpread:
    label: str
    nominal_hz: float
    p5: float
    p50: float
    p95: float
    low: float
    high: float
    unidentified: int

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Elasticities:
    """∂ln f_i/∂ln k_p at the nominal design (mass-normalised φ_i, λ_i = ω_i²):
    k_p (b_pᵀφ_i)² / (2λ_i), from ∂λ_i/∂k_p = (b_pᵀφ_i)² (K = Σ_p k_p b_p b_pᵀ)."""

    modes: tuple[str, ...]  # body DOF labels, as identified at the nominal design
    frequencies_hz: tuple[float, ...]
    rates: tuple[str, ...]  # '<element>.<axis>'
    values: tuple[tuple[float, ...], ...]  # [mode][rate]

    def to_dict(self) -> dict:
        return {"modes": list(self.modes), "frequencies_hz": list(self.frequencies_hz),
                "rates": list(self.rates), "values": [list(r) for r in self.values],
                "sum_over_all_rates": [float(sum(r)) for r in self.values]}


@dataclass(frozen=True)
class RobustResult:
    samples: int
    seed: int
    chunk_samples: int
    speeds_rpm: tuple[float, ...]
    tolerances: Tolerances
    yield_estimate: YieldEstimate
    constraints: tuple[ConstraintRobustness, ...]
    modes: tuple[ModeSpread, ...]
    dsr_percentiles: tuple[float, float, float] | None  # 5/50/95 mm/s², worst over speeds
    force_peak_percentiles: tuple[float, float, float] | None
    elasticities: Elasticities
    notes: tuple[str, ...]

    def to_dict(self) -> dict:
        pct = (lambda v: None if v is None else dict(zip(("p5", "p50", "p95"), v,  # noqa: E731
                                                          strict=True)))
        return {"samples": self.samples, "seed": self.seed, "chunk_samples": self.chunk_samples,
                "speeds_rpm": list(self.speeds_rpm), "tolerances": self.tolerances.to_dict(),
                "yield": self.yield_estimate.to_dict(),
                "constraints": [c.to_dict() for c in self.constraints],
                "modes": [m.to_dict() for m in self.modes],
                "dsr_mm_s2": pct(self.dsr_percentiles),
                "mount_force_peak_n": pct(self.force_peak_percentiles),
                "elasticities": self.elasticities.to_dict(), "notes": list(self.notes)}


@dataclass(frozen=True)
class MonteCarloRun:
    """The result and the per-sample arrays (frequencies for histograms, pass/fail)."""

    result: RobustResult
    passed: np.ndarray  # (N,) bool
    frequencies: np.ndarray  # (N, labels) Hz
    labels: tuple[str, ...]
    dsr: np.ndarray | None


# ------------------------------------------------------------------------------- driver


def run_monte_carlo(dp: DesignProblem, k, geometry=None, *, samples: int, seed: int,
                    executor=None, chunk_samples: int = CHUNK_SAMPLES) -> MonteCarloRun:
    """The Monte Carlo of design k (and geometry) over the problem's tolerances. The chunk
    tasks rebuild the problem from `dp.problem.raw` (the parsed file), so `dp` must be the
    problem as loaded. `executor` (an object with `map(task, specs)`, see mountopt.executor)
    runs the chunks; None runs them here."""
    problem = dp.problem
    tol = problem.tolerances
    if tol is None:
        raise problem.error("tolerances", "(missing)",
                            "expected a `tolerances:` section (rates_percent, elements, "
                            "correlation, bodies, idle_rpm_band) for the Monte Carlo")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    specs = [chunk_spec(problem, k, geometry, seed, i, n)
             for i, n in enumerate(chunk_sizes(samples, chunk_samples))]
    # built here first: forked workers inherit it, and the corners and elasticities use it
    ev, tol = _context(specs[0])
    parts = executor.map(run_chunk, specs) if executor is not None else \
        [run_chunk(s) for s in specs]
    parts = sorted(parts, key=lambda p: p["chunk"])
    return _aggregate(ev, tol, parts, samples, seed, chunk_samples)


def factor_names(ev: SampleEvaluator) -> list[str]:
    """Names of the columns of Draws.factors."""
    rates = [f"{e}.{LOCAL_AXES[j]}" for e, j in rate_basis(ev.system)[1]]
    return rates + [f"{b}.mass" for b in ev.body_names] + [f"{b}.inertia" for b in ev.body_names]


def _aggregate(ev, tol, parts, samples, seed, chunk) -> MonteCarloRun:
    passed = np.concatenate([p["passed"] for p in parts])
    freqs = np.concatenate([p["frequencies"] for p in parts])
    dsr = None if parts[0]["dsr"] is None else np.concatenate([p["dsr"] for p in parts])
    force = None if parts[0]["force_peak"] is None else \
        np.concatenate([p["force_peak"] for p in parts])
    violations = np.sum([p["violations"] for p in parts], axis=0)
    margins = np.array([p["worst_margin"] for p in parts])  # (chunks, constraints)
    which = margins.argmin(axis=0)
    names = factor_names(ev)
    half = np.concatenate([tol.rates, tol.masses, tol.inertias])
    nominal = ev.evaluate(_nominal_draws(ev, 1))
    corners, method = worst_corners(ev, tol)
    constraints = []
    for c, con in enumerate(ev.constraints):
        worst = parts[which[c]]["worst_factors"][c]
        constraints.append(ConstraintRobustness(
            con.name, int(violations[c]), samples, float(nominal.margin[0, c]),
            float(margins[which[c], c]),
            tuple((n, float(f)) for n, f, t in zip(names, worst, half, strict=True) if t > 0),
            corners[c], method))
    modes = []
    for j, label in enumerate(ev.labels):
        f = freqs[:, j]
        ok = f[~np.isnan(f)]
        p5, p50, p95 = (np.percentile(ok, [5, 50, 95]).tolist() if ok.size
                        else [math.nan] * 3)
        modes.append(ModeSpread(label, float(nominal.frequencies[0, j]), p5, p50, p95,
                                float(ok.min()) if ok.size else math.nan,
                                float(ok.max()) if ok.size else math.nan,
                                int(np.isnan(f).sum())))
    pct = (lambda v: None if v is None else tuple(np.percentile(v, [5, 50, 95]).tolist()))  # noqa: E731
    y = YieldEstimate(int(passed.sum()), samples, *wilson_interval(int(passed.sum()), samples))
    notes = [f"distribution: uniform over ±tol per factor, correlation {tol.correlation}",
             f"worst corners: {method}",
             "margins are relative: margin / max(|limit|, 1) (1 µm floor for mm), as the "
             "verification tolerance reads them"]
    if len(ev.rpm) > 1:
        notes.append(f"DSR and mount forces: the worst over {len(ev.rpm)} speeds "
                     f"{ev.rpm[0]:g}–{ev.rpm[-1]:g} rpm (the band objective's bands, or idle "
                     "± band, ends and nominal included); the isolation band stays at the "
                     "nominal idle; with the file's forces (a condition's own forces are not "
                     "sampled)")
    result = RobustResult(samples, seed, chunk, ev.rpm, tol, y, tuple(constraints),
                          tuple(modes), pct(dsr), pct(force), elasticities(ev), tuple(notes))
    return MonteCarloRun(result, passed, freqs, tuple(ev.labels), dsr)


def _nominal_draws(ev: SampleEvaluator, n: int) -> Draws:
    b = len(ev.body_names)
    return Draws(np.tile(ev.nominal, (n, 1)), np.ones((n, b)), np.ones((n, b)))


# ------------------------------------------------------------------------------- corners


def corner_dimensions(tol: Tolerances) -> list[tuple[str, np.ndarray]]:
    """The independent toleranced factors: (name, column mask over Draws.factors columns)."""
    n_rates, n_bodies = len(tol.rate_tol), len(tol.body_names)
    width = n_rates + 2 * n_bodies
    dims = []
    if tol.correlation == "per_element":
        groups = tol.element_index
        names = list(dict.fromkeys(e for e, _ in tol.rate_labels))
        for g, name in enumerate(names):
            cols = np.zeros(width, dtype=bool)
            cols[:n_rates] = (groups == g) & (tol.rates > 0)
            if cols.any():
                dims.append((name, cols))
    else:
        for p in tol.toleranced_rates:
            cols = np.zeros(width, dtype=bool)
            cols[p] = True
            e, j = tol.rate_labels[p]
            dims.append((f"{e}.{LOCAL_AXES[j]}", cols))
    for b, name in enumerate(tol.body_names):
        for offset, what, t in ((n_rates, "mass", tol.masses), (n_rates + n_bodies, "inertia",
                                                                  tol.inertias)):
            if t[b] > 0:
                cols = np.zeros(width, dtype=bool)
                cols[offset + b] = True
                dims.append((f"{name}.{what}", cols))
    return dims


def _corner_draws(ev, tol, ends: np.ndarray, dims) -> Draws:
    """Draws at points whose toleranced factors sit at ends (N, dims) ∈ {−1, 0, +1}."""
    half = np.concatenate([tol.rates, tol.masses, tol.inertias])
    u = np.zeros((len(ends), len(half)))
    for d, (_, cols) in enumerate(dims):
        u[:, cols] = ends[:, d:d + 1]
    factors = 1 + half * u
    n_rates, b = len(tol.rates), len(tol.body_names)
    return Draws(ev.nominal * factors[:, :n_rates], factors[:, n_rates:n_rates + b],
                 factors[:, n_rates + b:])


def worst_corners(ev: SampleEvaluator, tol: Tolerances) -> tuple[list[Corner], str]:
    """The worst corner of the tolerance box per constraint: all 2^m corners for m ≤
    MAX_CORNER_DIMS independent factors; otherwise, per constraint, the corner that puts each
    factor at the end worse for it one at a time (2m evaluations, then that corner)."""
    dims = corner_dimensions(tol)
    m = len(dims)
    names = [n for n, _ in dims]
    if m == 0:
        batch = ev.evaluate(_nominal_draws(ev, 1))
        return [Corner((), float(batch.margin[0, c]), bool(batch.satisfied[0, c]))
                for c in range(len(ev.constraints))], "no toleranced factor: the nominal design"
    if m <= MAX_CORNER_DIMS:
        ends = np.array(list(itertools.product((-1.0, 1.0), repeat=m)))
        method = f"all 2^{m} = {len(ends)} corners evaluated"
        batch = ev.evaluate(_corner_draws(ev, tol, ends, dims))
        best = batch.margin.argmin(axis=0)
        return [Corner(tuple(zip(names, ends[i].astype(int).tolist(), strict=True)),
                       float(batch.margin[i, c]), bool(batch.satisfied[i, c]))
                for c, i in enumerate(best)], method
    one = np.vstack([-np.eye(m), np.eye(m)])
    batch = ev.evaluate(_corner_draws(ev, tol, one, dims))
    low, high = batch.margin[:m], batch.margin[m:]  # (m, constraints)
    ends = np.where(low < high, -1.0, 1.0).T  # (constraints, m): the worse end per factor
    unique, index = np.unique(ends, axis=0, return_inverse=True)
    at = ev.evaluate(_corner_draws(ev, tol, unique, dims))
    method = (f"{m} factors (2^{m} corners too many): per constraint, each factor at its worse "
              f"end one at a time ({2 * m} evaluations), then that corner ({len(unique)} "
              "distinct corners); the worst sample is reported beside it")
    return [Corner(tuple(zip(names, unique[index[c]].astype(int).tolist(), strict=True)),
                   float(at.margin[index[c], c]), bool(at.satisfied[index[c], c]))
            for c in range(len(ev.constraints))], method


# --------------------------------------------------------------------------- elasticities


def elasticities(ev: SampleEvaluator) -> Elasticities:
    """∂ln f/∂ln k of the body's modes (as identified at the nominal design) to every rate."""
    system = ev.system
    basis, labels = rate_basis(system)
    if ev.dynamic:  # implicit derivatives of the self-consistent frequencies
        modes = self_consistent_modes(system).modes
        grad = frequency_gradient(system, modes)  # element → (modes, 3) Hz per N/m
        df = np.hstack([grad[e.name] for e in system.elements])  # (modes, 3E)
        values = df * ev.nominal[None, :] / modes.frequencies_hz[:, None]
    else:
        modes = solve_modes(system)
        values = frequency_elasticities(modes.eigenvalues, modes.shapes, basis, ev.nominal)
    ident = identify(system, modes, ev.body)
    order = [lab for lab in ev.labels if lab in ident]
    return Elasticities(tuple(order), tuple(float(modes.frequencies_hz[ident[lab]])
                                            for lab in order),
                        tuple(f"{e}.{LOCAL_AXES[j]}" for e, j in labels),
                        tuple(tuple(values[ident[lab]].tolist()) for lab in order))


def frequency_elasticities(eigenvalues, shapes, basis, rates) -> np.ndarray:
    """(modes, rates) ∂ln f_i/∂ln k_p = k_p (b_pᵀφ_i)² / (2λ_i), φ mass-normalised columns."""
    proj = basis.T @ shapes  # (rates, modes): b_pᵀφ_i
    return (np.asarray(rates)[:, None] * proj**2 / (2 * np.asarray(eigenvalues))).T


# ------------------------------------------------------------------ per-sample reference


def sample_problem(ev: SampleEvaluator, rates, mass_factor, inertia_factor):
    """The design's Problem at one sample (rates N/m, body factors), for the plain model."""
    from mountopt.model.system import System

    system = ev.system
    bodies = [dataclasses.replace(b, mass=b.mass * float(mf), inertia=tuple(
        tuple(x * float(jf) for x in row) for row in b.inertia))
        for b, mf, jf in zip(system.bodies, mass_factor, inertia_factor, strict=True)]
    elements = [dataclasses.replace(e, rates=tuple(float(x) for x in rates[3 * i:3 * i + 3]))
                for i, e in enumerate(system.elements)]
    return dataclasses.replace(ev.problem, system=System(tuple(bodies), tuple(elements),
                                                         system.name, system.meta))


def reference_pass(ev: SampleEvaluator, rates, mass_factor, inertia_factor) -> bool:
    """Does one sample meet every declared constraint, by `optim.verify.verify` on the plain
    numpy model? With several idle speeds the DSR limit is verified at each of them."""
    from mountopt.optim.verify import verify

    problem = sample_problem(ev, rates, mass_factor, inertia_factor)
    dp = ev.dp
    fixed = dataclasses.replace(dp, problem=problem, base_rates=np.asarray(rates, dtype=float),
                                rate_map=np.zeros((len(rates), len(dp.variables))))
    ok = verify(fixed, dp.baseline, constraints=ev.constraints, tol=ev.tol).satisfied
    dsr = [c for c in ev.constraints if isinstance(c, DsrMax)]
    ex = problem.spec.excitation
    for rpm in ev.rpm if dsr and len(ev.rpm) > 1 else ():
        spec = problem.spec.model_copy(update={"excitation": ex.model_copy(
            update={"idle_rpm": rpm})})
        at = dataclasses.replace(fixed, problem=dataclasses.replace(problem, spec=spec))
        ok = ok and verify(at, dp.baseline, constraints=dsr, tol=ev.tol).satisfied
    return bool(ok)
