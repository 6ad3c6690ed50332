"""The global stage of the search: many cheap local searches on the plain numpy model, whose best
distinct designs seed IPOPT.

Why (docs/search.md): inside one side case of the band the DSR objective has dozens of local
optima (near-cancellations of the idle response, with most rates on their bounds), and IPOPT on
the eigenpair formulation cannot leave the case it starts in, so a multistart of IPOPT per case
needs hundreds of solves. Here each case gets local searches from the 8 axis patterns and a few
Sobol points, holding its modes on their sides in sorted order (so modes may cross on the way),
then basin hopping from its best; with exact first derivatives one evaluation gives every
gradient, so this costs a small fraction of a finite-difference multistart. IPOPT then polishes
each case's best in the side case it lies in, and the numpy verification judges every result.

Smooth model. With the positions fixed, K(k) = B diag(r(k)) Bᵀ with element rates r = r₀ + R k:
- eigenvalues: ∂λⱼ/∂r_p = (b_pᵀφⱼ)² (φ mass-normalised), so every mode's gradient is one
  product (Bᵀ Φ)²;
- the idle response: Z x = F with Z = B diag(r(1 + iη)) Bᵀ − ω²M + iωC, s = rowᵀx, and
  ∂s/∂r_p = −(1 + iη_p)(b_pᵀ y)(b_pᵀ x) with y = Z⁻¹ row (Z is complex symmetric), one extra
  solve per order;
- static deflections: K_s u = F with K_s = B diag(σ∘r) Bᵀ (σ the static ratios), d = Bᵀu and
  ∂d/∂r_p = −σ_p (K_s⁻¹ b_p)(b_pᵀ u).
The variables are x = ln k (rates span 20–480 N/mm; log scaling is what every start sees).

Constraints, each a margin ≥ 0 relative to its limit as the verification's: the band on
every mode the excited body dominates (decided at each evaluation, as `verify` decides it),
as the distance beyond the nearer edge or, in a side case, beyond the edge of its side (the
`below` lowest body modes below the band, the others above); a window on the mode that
carries its label by kinetic energy (as `verify` decides it), followed by shape from accepted
iterate to accepted iterate through near-ties of KEF (`optim.mode_tracking`), so two coupled
modes cannot hand a label back and forth between two evaluations; deflection limits on ±d;
compliance and the DSR limit on their values.

Objective terms: dsr_idle, mount_force_sum (each mount's force amplitude, whose gradient has a
direct part through the mount's own rate and one through the response: Bᵀ Z⁻¹ B, one solve
with Bᵀ as right-hand sides), rate_deviation.

Rate-ratio limits as ln max − ln rᵃ + ln rᵇ (linear in ln r); body rotations of a load case
as (limit² − θᵀθ)/limit², θ = G u.

What it does not cover (the stage is then skipped and says why): geometry variables, a modal
damping ratio, decoupling/separation constraints, and the other objective terms.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np
from mountopt.model import units
from mountopt.model.modal import solve_modes
from mountopt.optim.constraints import (
    Band,
    Compliance,
    Constraint,
    Deflection,
    DsrMax,
    RateRatio,
    Rotation,
    Window,
)
from mountopt.optim.design import DesignProblem, identify
from mountopt.optim.mode_tracking import STICKY_KEF, ModeTracker

STARTS = 48  # Sobol starts over all side cases (at least MIN_STARTS per case), after the
MIN_STARTS = 8  # 8 axis patterns of each case
HOPS = 12  # basin-hopping restarts from each case's best
CHAIN_RATIO = 4.0  # cases whose best is within this × the best of all get the hops
HOP = 0.3  # their perturbation, uniform in ln k (±35 % of each rate)
PATTERN_END = 0.85  # an axis pattern puts each rate this far (in ln k) towards its chosen end
SEED = 1  # not the IPOPT multistart's seed: the two stages sample the box differently
MAX_ITER = 100  # SLSQP iterations per local search (IPOPT polishes what it ends at)
FTOL = 1e-8  # SLSQP's objective tolerance
CONFIRM_ITER = 500  # ... and its iterations for the last run from each case's best
OBJECTIVE_TERMS = ("dsr_idle", "dsr_band", "mount_force_sum", "rate_deviation")
EXCHANGE_ROUNDS = 3  # grid points added at the fine band-worst's speed, at most, per case best
EXCHANGE_RTOL = 1e-3  # ... when the fine value exceeds the grid's by more than this
SUPPORTED = (Band, Window, Deflection, Compliance, DsrMax, RateRatio, Rotation)


def unsupported(dp: DesignProblem, constraints: list[Constraint]) -> str | None:
    """Why the smooth model cannot represent this problem (None: it can)."""
    if dp.geometry:
        return "mount positions or angles are design variables"
    if any(e.dynamic is not None for e in dp.system.elements):
        return ("dynamic (frequency-dependent) rates: its smooth model has one K for all "
                "modes, and a self-consistent mode has its own K(f)")
    if dp.problem.inputs.damping.modal_ratio:
        return "a modal damping ratio is declared"
    other = sorted({type(c).__name__ for c in constraints if not isinstance(c, SUPPORTED)})
    if other:
        return f"constraints of kind {', '.join(other)} have no smooth model here"
    terms = sorted(t for t, w in dp.spec.weights.items() if w and t not in OBJECTIVE_TERMS)
    if terms:
        return f"objective terms {', '.join(terms)} have no smooth model here"
    return None


class SmoothModel:
    """Objective and constraint margins of a design, with their gradients in x = ln k."""

    def __init__(self, dp: DesignProblem, constraints: list[Constraint], refs: dict,
                 sticky: float = STICKY_KEF):
        from mountopt.model.system import rate_basis

        self.dp, self.constraints, self.refs = dp, constraints, refs
        system = dp.system
        self.system = system
        self.basis, labels = rate_basis(system)
        self.rate_map = np.asarray(dp.rate_map, dtype=float)
        self.mass = system.mass_matrix()
        self.body = dp.body
        self.terms = {t: w for t, w in dp.spec.weights.items() if w}
        self._idle = None
        if {"dsr_idle", "mount_force_sum"} & set(self.terms) or any(
                isinstance(c, DsrMax) for c in constraints):
            self._idle = _IdleTerms(dp, forces="mount_force_sum" in self.terms)
        self.band = _BandTerms(dp) if "dsr_band" in self.terms else None
        if any(isinstance(c, (Deflection, Compliance, Rotation)) for c in constraints):
            from mountopt.model.loads import load_vectors, static_ratios

            ratio = static_ratios(dp.problem)
            self.static_ratio = np.array([ratio[e] for e, _ in labels], dtype=float)
            self.loads = load_vectors(dp.problem)
            self.columns = {lab: p for p, lab in enumerate(labels)}
        # every deflection limit at once: (load case, rate column, limit mm) in arrays
        limits = [c for c in constraints if isinstance(c, Deflection)]
        self._deflections = limits and (
            [c.load_case for c in limits],
            np.array([self.columns[(c.element, c.axis)] for c in limits], dtype=int),
            np.array([units.to_mm(c.limit_m) for c in limits]))
        self._deflection_rows = {case: np.array([i for i, c in enumerate(limits)
                                                 if c.load_case == case], dtype=int)
                                 for case in dict.fromkeys(c.load_case for c in limits)}
        self._cache: tuple | None = None
        self.evaluations = 0
        self.below: int | None = None  # the side case the band margins hold (local_search)
        labelled = any(isinstance(c, Window) for c in constraints)
        self.tracker = ModeTracker(system, self.body, sticky) if labelled else None
        self._state = None

    # the SLSQP callbacks: one evaluation serves all four
    def fun(self, x):
        return self._at(x)[0]

    def jac(self, x):
        return self._at(x)[1]

    def cons(self, x):
        return self._at(x)[2]

    def cons_jac(self, x):
        return self._at(x)[3]

    def _at(self, x):
        x = np.asarray(x, dtype=float)
        if self._cache is None or self._cache[0] != self.below or \
                not np.array_equal(self._cache[1], x):
            if self.band is None:
                values = self.evaluate(np.exp(x))
            else:
                values = self._epigraph(x[:-1], x[-1])
            self._cache = (self.below, x.copy(), *values, self._state)
        return self._cache[2:6]

    def _epigraph(self, x, tau):
        """The band term as an epigraph: a variable τ = ln(band-worst / baseline's) held
        above ln(a_i / ref) at every grid speed i (the max itself is not smooth); the
        objective has w·e^τ in the place of the term, or τ itself when it is the only term
        (the same minimiser, and a scale-free one)."""
        f, df, g, dg = self.evaluate(np.exp(x))
        a, da = self._state.band
        ref, w = self.refs["dsr_band"], self.terms["dsr_band"]
        rest = len(self.terms) > 1
        fun = f + w * np.exp(tau) if rest else tau
        dfun = np.append(df, w * np.exp(tau) if rest else 1.0)
        a = np.maximum(a, 1e-300)
        rows = tau - np.log(a / ref)
        drows = np.hstack([-da / a[:, None], np.ones((len(a), 1))])
        g = np.concatenate([g, rows])
        dg = np.vstack([np.hstack([dg, np.zeros((len(dg), 1))]), drows])
        return fun, dfun, g, dg

    def exchange(self, k) -> bool:
        """The exchange step of the band term: where the fine band-worst of design k
        (`model.conditions`) exceeds the largest DSR on the solver's grid by more than
        EXCHANGE_RTOL, hold the epigraph at that speed too. True if a speed was added."""
        if self.band is None:
            return False
        from mountopt.model.conditions import band_worst
        from mountopt.optim.verify import design_problem_at

        self.evaluate(k)
        grid_top = float(np.max(self._state.band[0]))
        fine = band_worst(design_problem_at(self.dp, k))
        added = False
        for c in fine.per_condition:
            if c.dsr_mm_s2 > grid_top * (1 + EXCHANGE_RTOL):
                added = self.band.add(c.condition, c.rpm) or added
        return added

    def epigraph_start(self, x) -> np.ndarray:
        """x (ln k) with τ appended at the grid's band-worst of that design (or x alone
        without a band term)."""
        if self.band is None:
            return x
        self.evaluate(np.exp(x))
        a, _ = self._state.band
        return np.append(x, np.log(max(float(np.max(a)), 1e-300) / self.refs["dsr_band"]))

    def start_tracking(self, k) -> None:
        """A local search begins at k: the window labels are decided there by kinetic energy
        (as the verification decides them), then followed by shape."""
        if self.tracker is not None:
            self.tracker.start(solve_modes(self.system, stiffness=self.dp.stiffness(k)))

    def accept(self, x) -> None:
        """SLSQP accepted the iterate x: its labelled mode shapes become the references."""
        if self.tracker is not None:
            self._at(x)
            state = self._cache[6]
            self.tracker.accept(state.modes.shapes, state.identity)

    def evaluate(self, k: np.ndarray):
        """(objective, its gradient, margins, their Jacobian), gradients in ln k."""
        self.evaluations += 1
        r = self.dp.base_rates + self.rate_map @ k
        dr_dx = self.rate_map * k  # ∂r/∂ln k
        modes = _Modes(self, (self.basis * r) @ self.basis.T)
        proj = self.basis.T @ modes.shapes  # b_pᵀ φⱼ
        dlam = (proj**2).T @ dr_dx  # (modes, variables)
        state = self._state = _State(self, k, r, dr_dx, modes, dlam)
        f, df = self._objective(state)
        rows = [self._margins(c, state) for c in self.constraints
                if not isinstance(c, Deflection)]
        if self._deflections:
            rows.append(self._deflection_margins(state))
        g = np.concatenate([v for v, _ in rows]) if rows else np.zeros(0)
        dg = np.vstack([d for _, d in rows]) if rows else np.zeros((0, len(k)))
        return f, df, g, dg

    def _objective(self, s: _State):
        total, grad = 0.0, np.zeros(len(s.k))
        for term, w in self.terms.items():
            if term == "dsr_idle":
                a, da = s.dsr
                ref = self.refs[term]
                total, grad = total + w * a / ref, grad + w * da / ref
            elif term == "dsr_band":  # the epigraph variable carries it (`_epigraph`)
                continue
            elif term == "mount_force_sum":
                F, dF = s.idle["forces"]
                total += w * float(F.sum()) / self.refs[term]
                grad = grad + w * dF.sum(axis=0) / self.refs[term]
            elif term == "rate_deviation":
                base = self.dp.baseline
                dev = (s.k - base) / base
                n = max(len(base), 1)
                total += w * float(dev @ dev) / n / self.refs[term]
                grad = grad + w * 2 * dev * s.k / base / n / self.refs[term]
        return total, grad

    def _deflection_margins(self, s: _State):
        """limit ∓ d ≥ 0 (mm, relative to the limit) for every deflection limit."""
        cases, cols, lim = self._deflections
        d = np.empty(len(cols))
        dd = np.empty((len(cols), len(s.k)))
        for case, rows in self._deflection_rows.items():
            bu, dbu = s.deflections(case)
            d[rows], dd[rows] = bu[cols[rows]], dbu[cols[rows]]
        d, dd = units.to_mm(d), units.to_mm(dd)
        scale = np.maximum(lim, 1e-3)
        return (np.concatenate([(lim - d) / scale, (lim + d) / scale]),
                np.vstack([-dd / scale[:, None], dd / scale[:, None]]))

    def _margins(self, c: Constraint, s: _State):
        if isinstance(c, Band):
            engine = s.modes.of_body(c.body)
            f, df = s.frequencies
            lo, hi = c.lo_hz, c.hi_hz
            if self.below is None:  # each mode on its nearer side, as the verification
                below = f < 0.5 * (lo + hi)
            else:  # the side case: the `below` lowest body modes below the band
                below = np.zeros(len(f), dtype=bool)
                below[np.flatnonzero(engine)[:self.below]] = True
            g = np.where(below, (lo - f) / lo, (f - hi) / hi)
            dg = np.where(below[:, None], -df / lo, df / hi)
            return np.where(engine, g, 1.0), np.where(engine[:, None], dg, 0.0)
        if isinstance(c, Window):
            j = s.identity.get(c.label)
            if j is None:  # unidentified: violated, as the verification counts it (as many
                rows = 1 + int(np.isfinite(c.hi_hz))  # rows as found: SLSQP's count is fixed)
                return -np.ones(rows), np.zeros((rows, len(s.k)))
            f, df = s.frequencies
            out = [((f[j] - c.lo_hz) / max(c.lo_hz, 1.0), df[j] / max(c.lo_hz, 1.0))]
            if np.isfinite(c.hi_hz):
                out.append(((c.hi_hz - f[j]) / max(c.hi_hz, 1.0), -df[j] / max(c.hi_hz, 1.0)))
            return np.array([v for v, _ in out]), np.vstack([d for _, d in out])
        if isinstance(c, Compliance):
            w, dw = s.work(c.load_case)
            lim = units.to_n_mm(c.limit_j)
            scale = max(abs(lim), 1.0)
            return np.array([(lim - units.to_n_mm(w)) / scale]), -units.to_n_mm(dw)[None] / scale
        if isinstance(c, DsrMax):
            a, da = s.dsr
            scale = max(c.limit_mm_s2, 1.0)
            return np.array([(c.limit_mm_s2 - a) / scale]), -da[None] / scale
        if isinstance(c, RateRatio):  # ln max − ln rᵃ + ln rᵇ ≥ 0: linear in ln r
            a, b = np.array(c.rows(self.dp)).T
            r, dr = s.r, s.dr_dx
            return (np.log(c.max_ratio) - np.log(r[a]) + np.log(r[b]),
                    -dr[a] / r[a][:, None] + dr[b] / r[b][:, None])
        if isinstance(c, Rotation):  # (limit² − θᵀθ) / limit²
            theta, dtheta = s.rotation(c.load_case, c.body)
            lim2 = c.limit_rad**2
            return np.array([(lim2 - theta @ theta) / lim2]), (-2 * theta @ dtheta / lim2)[None]
        raise TypeError(f"no smooth model of {type(c).__name__}")


class _Modes:
    """Sorted eigenpairs (mass-normalised) and which body each mode's kinetic energy is mostly
    in: what the band needs, without `model.modal`'s naming and canonical bases (the
    verification recomputes those)."""

    def __init__(self, model: SmoothModel, stiffness: np.ndarray):
        import scipy.linalg

        self.model, self.stiffness = model, stiffness
        self.eigenvalues, self.shapes = scipy.linalg.eigh(stiffness, model.mass)

    def of_body(self, body: str) -> np.ndarray:
        """(modes,) bool: the modes whose largest body share of kinetic energy is `body`'s
        (ties to the body declared first, as `model.modal`)."""
        m = self.model
        energy = self.shapes * (m.mass @ self.shapes)
        shares = np.array([energy[s].sum(axis=0) for s in m.system.body_slices.values()])
        names = list(m.system.body_slices)
        top = shares.max(axis=0, keepdims=True)
        dominant = np.argmax(shares >= top - 1e-9 * np.maximum(np.abs(top), 1.0), axis=0)
        return dominant == names.index(body)


class _State:
    """One design's modes and what the margins ask of it, each computed on first use."""

    def __init__(self, model: SmoothModel, k, r, dr_dx, modes, dlam):
        self.model, self.k, self.r, self.dr_dx, self.modes, self.dlam = (
            model, k, r, dr_dx, modes, dlam)
        self._freq = self._dsr = self._static = self._ident = self._band = None

    @property
    def frequencies(self):
        if self._freq is None:
            lam = np.maximum(self.modes.eigenvalues, 1e-300)
            f = np.sqrt(lam) / (2 * np.pi)
            self._freq = (f, self.dlam / (8 * np.pi**2 * f)[:, None])
        return self._freq

    @property
    def identity(self) -> dict[str, int]:
        """label → mode: followed by shape from the last accepted iterate (optim.mode_tracking),
        or by kinetic energy when no search is under way."""
        if self._ident is None:
            m = self.model
            if m.tracker is not None and m.tracker.reference:
                shapes = self.modes.shapes
                kef = 100 * shapes * (m.mass @ shapes)
                self._ident = m.tracker.labels(kef, shapes,
                                               np.flatnonzero(self.modes.of_body(m.body)))
            else:
                full = solve_modes(m.system, stiffness=self.modes.stiffness)
                self._ident = identify(m.system, full, m.body)
        return self._ident

    @property
    def idle(self) -> dict:
        if self._dsr is None:
            self._dsr = self.model._idle.at(self.r, self.dr_dx)
        return self._dsr

    @property
    def band(self):
        """(a (grid speeds,) mm/s², ∂a/∂ln k) of the band term's grid."""
        if self._band is None:
            self._band = self.model.band.at(self.r, self.dr_dx)
        return self._band

    @property
    def dsr(self):
        if "dsr" not in self.idle:
            raise self.model.dp.problem.error(
                "dsr", "(missing)", "a DSR objective or limit needs a `dsr` section (body, "
                "point_mm, direction)")
        return self.idle["dsr"]

    def _solve_static(self):
        """K_s⁻¹ of this design applied to every rate's map (BᵀK_s⁻¹B) and each case's u."""
        if self._static is None:
            m = self.model
            ks = (m.basis * (m.static_ratio * self.r)) @ m.basis.T
            cases = list(m.loads)
            rhs = np.column_stack([m.basis] + [m.loads[c] for c in cases])
            sol = np.linalg.solve(ks, rhs)
            nb = m.basis.shape[1]
            u = {c: sol[:, nb + i] for i, c in enumerate(cases)}
            self._static = (m.basis.T @ sol[:, :nb], u, {})
        return self._static

    def deflections(self, case: str):
        """(Bᵀu, ∂(Bᵀu)/∂ln k) of one load case: every element deflection and its gradient."""
        m = self.model
        btkb, u, done = self._solve_static()
        if case not in done:
            bu = m.basis.T @ u[case]
            done[case] = (bu, (-btkb * (m.static_ratio * bu)[None, :]) @ self.dr_dx)
        return done[case]

    def rotation(self, case: str, body: str):
        """(θ, ∂θ/∂ln k) of a body in one load case: θ = G u (G its rotation rows of the
        placement), ∂θ/∂r_p = −σ_p (G K_s⁻¹ b_p)(b_pᵀ u), with G K_s⁻¹ from one solve."""
        m = self.model
        _, u, _ = self._solve_static()
        g = m.system.placement[body][3:]
        ks = (m.basis * (m.static_ratio * self.r)) @ m.basis.T
        gkb = np.linalg.solve(ks, g.T).T @ m.basis  # K_s symmetric: (K_s⁻¹Gᵀ)ᵀ = G K_s⁻¹
        bu = m.basis.T @ u[case]
        return g @ u[case], (-gkb * (m.static_ratio * bu)[None, :]) @ self.dr_dx

    def work(self, case: str):
        m = self.model
        _, u, _ = self._solve_static()
        bu = m.basis.T @ u[case]
        return float(m.loads[case] @ u[case]), (-(m.static_ratio * bu**2)) @ self.dr_dx


class _IdleTerms:
    """The idle response's DSR acceleration (mm/s², root-sum-square over the orders, direct
    solve as `model.response.dsr_idle`) and mount force amplitudes (N per mount, over its axes
    and the orders, as `optim.objective`), with their gradients in the element rates."""

    def __init__(self, dp: DesignProblem, forces: bool):
        from mountopt.model.batch_response import BatchIdle

        self.b = BatchIdle(dp.problem, [dp.problem.spec.excitation.idle_rpm])
        self.basis = dp.basis
        self.forces = forces
        cols = self.b.mount_columns
        self.mount_of = np.array([self.b.mounts.index(self.b.labels[p][0]) for p in cols])

    def at(self, r: np.ndarray, dr_dx: np.ndarray) -> dict:
        """{"dsr": (a, ∂a/∂ln k)} with a `dsr` point, {"forces": (F (mounts,), ∂F/∂ln k)}
        when asked for."""
        b, basis = self.b, self.basis
        n = b.n
        complex_rates = r * (1 + 1j * b.eta)
        z0 = (complex_rates @ b.vec_basis).reshape(n, n)
        cols = b.mount_columns
        a2, da2 = 0.0, np.zeros(len(r))
        f2 = np.zeros(len(b.mounts))
        df2 = np.zeros((len(b.mounts), len(r)))
        for w, f in b.terms[0]:
            z = z0 - w * w * b.mass + 1j * w * b.viscous
            rhs = [f[:, None]]
            if b.row is not None:
                rhs.append(b.row[:, None])
            if self.forces:
                rhs.append(basis)
            sol = np.linalg.solve(z, np.hstack(rhs))
            x = sol[:, 0]
            bx = basis.T @ x  # every element deflection b_pᵀx
            dx_factor = (1 + 1j * b.eta) * bx  # ∂x/∂r_q = −Z⁻¹ b_q · this_q
            if b.row is not None:
                s_ = b.row @ x
                ds = -(basis.T @ sol[:, 1]) * dx_factor
                a2 += w**4 * abs(s_) ** 2
                da2 += w**4 * 2 * np.real(np.conj(s_) * ds)
            if self.forces:
                zinv_b = sol[:, -basis.shape[1]:]
                g = basis[:, cols].T @ zinv_b  # b_pᵀ Z⁻¹ b_q, p a mount rate
                stiff = complex_rates[cols] + 1j * w * b.dampers[cols]
                fp = stiff * bx[cols]
                dfp = -(stiff[:, None] * g) * dx_factor[None, :]
                dfp[np.arange(len(cols)), cols] += (1 + 1j * b.eta[cols]) * bx[cols]
                np.add.at(f2, self.mount_of, np.abs(fp) ** 2)
                np.add.at(df2, self.mount_of, 2 * np.real(np.conj(fp)[:, None] * dfp))
        out = {}
        if b.row is not None:
            a = np.sqrt(a2)
            da = da2 / (2 * a) if a > 0 else da2 * 0.0
            out["dsr"] = (units.to_mm_s2(a), units.to_mm_s2(da @ dr_dx))
        if self.forces:
            F = np.sqrt(f2)
            dF = df2 / (2 * np.maximum(F, 1e-300))[:, None]
            out["forces"] = (F, dF @ dr_dx)
        return out


class _BandTerms:
    """The DSR acceleration (mm/s², RSS over the orders at each speed) on the grid of every
    band condition (`model.conditions`, SOLVER_STEP apart), with its gradient in the element
    rates: the adjoint of `_IdleTerms`, all (speed, order) solves stacked in one call."""

    def __init__(self, dp: DesignProblem):
        from mountopt.model.conditions import SOLVER_STEP, band_conditions, band_grid

        self.dp, self.basis = dp, dp.basis
        self.conditions = band_conditions(dp.problem)
        self.points = [(c, float(r)) for c in self.conditions
                       for r in band_grid(c.rpm, SOLVER_STEP)]
        self._stack()

    def add(self, condition: str, rpm: float) -> bool:
        """Hold the epigraph at one more speed (the exchange step); False if it is held."""
        c = next(c for c in self.conditions if c.name == condition)
        if any(p[0] is c and abs(p[1] - rpm) < 1e-6 for p in self.points):
            return False
        self.points.append((c, float(rpm)))
        self._stack()
        return True

    def _stack(self):
        from mountopt.model.batch_response import BatchIdle
        from mountopt.model.conditions import condition_problem

        by_condition: dict = {}
        for c, r in self.points:
            by_condition.setdefault(c.name, (c, []))[1].append(r)
        omegas, forces, point = [], [], []
        i = 0
        for c, speeds in by_condition.values():
            b = BatchIdle(condition_problem(self.dp.problem, c), speeds)
            for terms in b.terms:
                for w, f in terms:
                    omegas.append(w)
                    forces.append(f)
                    point.append(i)
                i += 1
        self.b = b  # the matrices are the system's: the same for every condition
        self.omega = np.array(omegas)
        self.force = np.array(forces)  # (solves, n)
        self.point = np.array(point)  # the grid point of each solve
        self.n_points = i

    def at(self, r: np.ndarray, dr_dx: np.ndarray):
        b, basis = self.b, self.basis
        n = b.n
        z0 = ((r * (1 + 1j * b.eta)) @ b.vec_basis).reshape(n, n)
        w = self.omega[:, None, None]
        z = z0[None] - w**2 * b.mass[None] + 1j * w * b.viscous[None]
        rhs = np.stack([self.force, np.broadcast_to(b.row, self.force.shape)], axis=2)
        sol = np.linalg.solve(z, rhs)  # Z is complex symmetric: y = Z⁻¹ row is the adjoint
        x, y = sol[:, :, 0], sol[:, :, 1]
        s_ = x @ b.row
        ds = -(y @ basis) * (1 + 1j * b.eta) * (x @ basis)  # (solves, rates)
        w4 = self.omega**4
        a2 = np.bincount(self.point, w4 * np.abs(s_) ** 2, self.n_points)
        da2 = np.zeros((self.n_points, len(r)))
        np.add.at(da2, self.point, (w4 * 2)[:, None] * np.real(np.conj(s_)[:, None] * ds))
        a = np.sqrt(a2)
        da = da2 / (2 * np.maximum(a, 1e-300))[:, None]
        return units.to_mm_s2(a), units.to_mm_s2(da @ dr_dx)


@dataclass(frozen=True)
class SlsqpEnd:
    """SLSQP's last word on a candidate: converged to a KKT point (and verified), its message
    and iterations."""

    converged: bool
    message: str
    iterations: int


@dataclass(frozen=True)
class Candidate:
    """The best verified design of one side case after its chain: rates (N/m), numpy objective,
    the case (body modes below the band; None: no band case) and the hops that improved it."""

    k: np.ndarray
    objective: float
    below: int | None = None
    improvements: int | None = 0  # None: no hops (its case was too far behind)
    verified: bool = True  # False: no search in its case ended verified; the least violating
    slsqp: SlsqpEnd | None = None  # how SLSQP ended at it (verified candidates)


@dataclass(frozen=True)
class GlobalStage:
    """What the global stage did: local searches and how many ended at a verified design, the
    basin-hopping restarts, model evaluations, the time, and each case's best (best first)."""

    applicable: bool
    reason: str = ""
    starts: int = 0
    verified: int = 0
    hops: int = 0
    evaluations: int = 0
    wall_time_s: float = 0.0
    candidates: tuple[Candidate, ...] = field(default_factory=tuple)
    passes: int = 1  # 2 with windows: labels followed by shape, then re-decided (`run`)

    def report_lines(self) -> list[str]:
        """Plain lines for the printed and written reports."""
        if not self.applicable:
            return [f"global stage not run: {self.reason} (the IPOPT multistart runs instead)"]
        twice = (" in two passes (window labels followed by shape, then re-decided by KEF "
                 "at every design)" if self.passes == 2 else "")
        out = [f"global stage: {self.starts} local searches on the numpy model ({self.verified} "
               f"ended verified){twice}, {self.hops} basin-hopping restarts, "
               f"{self.wall_time_s:.1f} s; each case's best polished by IPOPT"]
        for c in self.candidates:
            case = "nearer sides" if c.below is None else f"{c.below} below the band"
            hops = ("no hops (too far behind)" if c.improvements is None
                    else f"{c.improvements} improving hop(s)")
            state = "" if c.verified else ", not verified (least violating end)"
            out.append(f"  {case}: {c.objective:.6g}, {hops}{state}")
        return out

    def to_dict(self) -> dict:
        return {"applicable": self.applicable, "reason": self.reason,
                "method": (f"SLSQP on the numpy model with exact gradients: per side case the "
                           f"8 axis patterns and {STARTS} scrambled Sobol points (seed {SEED}; "
                           f"at least {MIN_STARTS} per case), "
                           f"the declared start, then {HOPS} basin-hopping restarts (±{HOP:g} "
                           "in ln k) from each case's best" if self.applicable else "not run"),
                "passes": self.passes,
                "local_searches": self.starts, "verified": self.verified, "hops": self.hops,
                "evaluations": self.evaluations, "wall_time_s": self.wall_time_s,
                "case_bests": [{"below": c.below, "objective": c.objective,
                                "verified": c.verified, "improving_hops": c.improvements,
                                "slsqp": None if c.slsqp is None else {
                                    "converged": c.slsqp.converged, "message": c.slsqp.message,
                                    "iterations": c.slsqp.iterations}}
                               for c in self.candidates],
                "note": (f"basin hopping only in the cases whose best is within {CHAIN_RATIO:g} × "
                         "the best of all (improving_hops null: none ran): a heuristic, not a "
                         "proof that the others hold no better design")}


def local_search(model: SmoothModel, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 below: int | None = None, *, result: bool = False,
                 max_iter: int | None = None):
    """One SLSQP run from x0 in the log box (with `below` engine modes held below the band, or
    each on its nearer side when None); returns its end point (clipped to the box), with
    result=True also scipy's OptimizeResult."""
    from scipy.optimize import minimize

    model.below = below
    model.start_tracking(np.exp(x0))
    bounds = list(zip(lo, hi, strict=True))
    with np.errstate(all="ignore"):
        z0 = model.epigraph_start(np.asarray(x0, dtype=float))
        if len(z0) > len(x0):
            bounds.append((None, None))  # τ, the epigraph variable of the band term
        res = minimize(model.fun, z0, jac=model.jac, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "ineq", "fun": model.cons, "jac": model.cons_jac}],
                       options={"maxiter": max_iter or MAX_ITER, "ftol": FTOL},
                       callback=model.accept)
    x = np.clip(res.x[:len(x0)], lo, hi)
    return (x, res) if result else x


def axis_patterns(dp: DesignProblem, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """Starts (ln k) with every rate of one local axis near the soft or the stiff end of its
    box, each of the 2³ choices: a mount system's best designs sit mostly on rate bounds, and
    rates along the same axis tend to go the same way (the paper case's best design is stiff
    fore-aft and soft laterally and vertically, a corner no Sobol point came near)."""
    axes = [name.rsplit(".", 1)[-1] for name in dp.names]
    out = []
    for stiff in itertools.product((False, True), repeat=3):
        side = dict(zip("uvw", stiff, strict=True))
        u = np.array([PATTERN_END if side.get(a) else 1 - PATTERN_END for a in axes])
        out.append(lo + u * (hi - lo))
    return out


def band_counts(constraints: list[Constraint], cases, f_ref: float) -> list[int | None]:
    """The side cases as counts of body modes below the one band (each IPOPT case's bounds
    that end at or below the band's lower edge); [None] without exactly one band."""
    bands = [c for c in constraints if isinstance(c, Band)]
    if len(bands) != 1 or not cases:
        return [None]
    edge = (bands[0].lo_hz / f_ref) ** 2 * (1 + 1e-12)
    counts = {sum(1 for _, hi in c.mu_bounds.values() if hi <= edge) for c in cases}
    return sorted(counts)


def _worth_a_chain(value: float, top: float | None) -> bool:
    return top is None or value <= CHAIN_RATIO * max(top, 0.0) or top <= 0 and value <= top


def run(dp: DesignProblem, constraints: list[Constraint], refs: dict, box, verifier, *,
        counts: list[int | None] = (None,), starts: int = STARTS, hops: int = HOPS,
        workers: int = 1, seed: int = SEED) -> GlobalStage:
    """The global stage over the rate box (lo, hi) in N/m: in every side case (`counts`: how
    many body modes lie below the band), local searches from the axis patterns and
    max(MIN_STARTS, starts / cases) Sobol points, plus one from the declared start with each
    mode on its nearer side; then a chain of `hops` perturbed restarts from each case's best
    (monotonic basin hopping).
    With windows it runs twice: the window labels followed by shape (optim.mode_tracking),
    then re-decided by kinetic energy at every design (the verification's rule, STICKY 0),
    each case keeping the better verified best. Following by shape keeps a label on its mode
    through a search; but a better design can sit where two strongly coupled modes share a
    DOF's energy and the assignment hands the label to the other one, which a followed label
    never reaches (limits_windows_08: 0.00495 followed, 0.00422 re-decided; docs/search.md).
    verifier(k) -> (satisfied, objective, relative violation): the numpy verification that
    decides which end points count. Returns each case's best verified design, best first."""
    why = unsupported(dp, constraints)
    if why:
        return GlobalStage(False, why)
    args = (dp, constraints, refs, box, verifier, counts, starts, hops, workers, seed)
    followed = _run(*args, sticky=STICKY_KEF)
    if not any(isinstance(c, Window) for c in constraints):
        return followed
    return _merged(followed, _run(*args, sticky=0.0))


def _merged(a: GlobalStage, b: GlobalStage) -> GlobalStage:
    """Both passes' work, and per side case the better best: a verified one before an
    unverified (least violating) one, then the lower objective."""
    best: dict = {}
    for c in a.candidates + b.candidates:
        key = (not c.verified, c.objective)
        if c.below not in best or key < (not best[c.below].verified, best[c.below].objective):
            best[c.below] = c
    candidates = sorted(best.values(), key=lambda c: (not c.verified, c.objective))
    return GlobalStage(True, "", a.starts + b.starts, a.verified + b.verified, a.hops + b.hops,
                       a.evaluations + b.evaluations, a.wall_time_s + b.wall_time_s,
                       tuple(candidates), passes=2)


def _run(dp, constraints, refs, box, verifier, counts, starts, hops, workers, seed, *,
         sticky: float) -> GlobalStage:
    """One pass of the global stage (`run`), window labels kept with `sticky`."""
    from mountopt.optim import multistart, parallel

    t0 = time.perf_counter()
    model = SmoothModel(dp, constraints, refs, sticky)
    lo, hi = np.log(box[0]), np.log(np.maximum(box[1], box[0]))
    x_start = np.log(np.clip(dp.start, box[0], box[1]))
    per_case = max(MIN_STARTS, -(-starts // len(counts)))  # ceil: every case the same
    tasks = [(None, x_start)] + [
        (m, x0) for i, m in enumerate(counts)
        for x0 in axis_patterns(dp, lo, hi) + list(np.log(multistart.starts(
            *box, per_case, seed=seed + i)))]

    def search(task):
        m, x0 = task
        before = model.evaluations
        k = np.exp(local_search(model, x0, lo, hi, m))
        ok, value, violation = verifier(k)
        return m, k, ok, value, violation, model.evaluations - before

    n = parallel.workers(len(tasks), workers)
    ends = list(parallel.ordered_map(search, tasks, n))
    best: dict = {}
    for m, k, ok, value, _, _ in ends:
        if ok and (m not in best or value < best[m][1]):
            best[m] = (k, value)
    # a case where no search ended verified still hands IPOPT its least violating end (IPOPT's
    # phase of restoring feasibility is better at the last small violations than SLSQP)
    closest: dict = {}
    for m, k, _ok, value, violation, _ in ends:
        if m not in best and (m not in closest or violation < closest[m][2]):
            closest[m] = (k, value, violation)
    rng = np.random.default_rng(seed)
    top = min((v for _, v in best.values()), default=None)
    chains = [(m, k, v, rng.integers(2**32)) for m, (k, v) in best.items()]
    # hops only where a case's best is within CHAIN_RATIO × the best of all (a heuristic: a
    # case that far behind after its 16 searches is left at its best, and the result says so)
    chains = [c for c in chains if _worth_a_chain(c[2], top)]
    left = {m: best[m] for m in best if m not in {c[0] for c in chains}}

    def chain(item):
        m, k, value, chain_seed = item
        r = np.random.default_rng(chain_seed)
        x, evals, improved = np.log(k), 0, 0
        for _ in range(hops):
            before = model.evaluations
            trial = np.exp(local_search(model, np.clip(x + r.uniform(-HOP, HOP, len(x)), lo, hi),
                                        lo, hi, m))
            evals += model.evaluations - before
            ok, v, _ = verifier(trial)
            if ok and v < value * (1 - 1e-9):
                x, value, improved = np.log(trial), v, improved + 1
        return m, np.exp(x), value, evals, improved

    done = list(parallel.ordered_map(chain, chains, parallel.workers(len(chains), workers)))
    done += [(m, k, v, 0, None) for m, (k, v) in left.items()]

    def confirm(item):
        """SLSQP once more from a case's best: its own word on whether that is a KKT point
        (the candidate then stands as a solver's optimum if IPOPT's polish does not beat it)."""
        m, k, value, evals, improved = item
        for _ in range(EXCHANGE_ROUNDS + 1):
            x, res = local_search(model, np.log(k), lo, hi, m, result=True,
                                  max_iter=CONFIRM_ITER)
            ok, v, _ = verifier(np.exp(x))
            if ok and v <= value * (1 + 1e-9):
                k, value = np.exp(x), v
            if not model.exchange(k):
                break
        return Candidate(k, float(value), m, improved, True,
                         SlsqpEnd(bool(res.success and ok), str(res.message), int(res.nit)))

    candidates = sorted(parallel.ordered_map(confirm, done, parallel.workers(len(done), workers)),
                        key=lambda c: c.objective)
    candidates += [Candidate(k, float(v), m, None, False) for m, (k, v, _) in closest.items()]
    return GlobalStage(True, "", len(tasks), sum(1 for e in ends if e[2]), hops * len(chains),
                       sum(e[5] for e in ends) + sum(d[3] for d in done),
                       time.perf_counter() - t0, tuple(candidates))
