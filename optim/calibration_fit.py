"""Fit a problem's calibration parameters to measured modes: weighted least squares, or MAP
with the parameters' Gaussian priors, within the bounds.

Residuals: (f_model − f_measured) / σ per paired mode, σ the measured std_hz, or the measured
frequency itself when no std is given (relative errors: the scatter is then estimated from the
residual); a prior adds (θ − mean) / std. An FRF point adds (y − value) / std; a transfer FRF
(accelerance, mobility, receptance) value·ln(y / value) / std, the same to first order at the
fit but bounded where a lightly damped peak passes a line. Positive quantities are fitted in
ln θ (rates, mass, inertia), coordinates in θ / (upper − lower); the Jacobian is exact for the
modes (model.sensitivity), central differences for FRF points. scipy's bounded trust-region
least squares (`trf`) runs from the file's values; with FRF points, when the residual there is
not small, again from the fit to the modes alone (FRF misfits have local minima that the
modes' basin avoids); and, when the residual is still not small, from further seeded starts
spread over the box: the lowest cost wins. Shapes, where measured, pair modes by MAC; the
pairing is redone at the optimum, and the fit repeated if it changed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from mountopt.model.calibration_parameters import Parameter, apply, derivatives
from mountopt.model.dynamic_modes import system_modes
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.model.frf_points import model_values
from mountopt.model.measurements import Measurements
from mountopt.model.problem import Problem
from mountopt.model.sensitivity import eigenvalue_sensitivities, frequency_sensitivities
from mountopt.optim.mode_pairing import Pairing, pair_modes

SMALL_CHI2 = 3.0  # reduced χ² at or below this (stds given): the fit explains the data
SMALL_RELATIVE = 1e-3  # rms relative residual at or below this (no stds): likewise
TOL = 1e-14  # ftol, xtol, gtol of least_squares: noise-free data is met to round-off
PAIRING_ROUNDS = 3
FRF_STEP = 1e-5  # central-difference step in p (relative 1e-5 for ln θ): error O(h²) ~ 1e-10
STOP_REASONS = {-1: "the problem is improper (least_squares status -1)",
                0: "the evaluation limit was reached",
                1: "the gradient vanished (gtol)",
                2: "the cost stopped decreasing (ftol)",
                3: "the step became negligible (xtol)",
                4: "the cost stopped decreasing and the step became negligible (ftol, xtol)"}


@dataclass(frozen=True)
class Evaluation:
    """The model at one parameter point, paired to the measurements."""

    values: np.ndarray  # file units
    model_hz: np.ndarray  # all model frequencies, sorted
    paired_hz: np.ndarray  # per measured mode
    frf_model: np.ndarray  # per measured FRF point, in its unit
    residuals: np.ndarray  # weighted: modes, FRF points, then priors
    jacobian: np.ndarray  # ∂residuals/∂p (p: the fitted coordinates)


@dataclass(frozen=True)
class FitRun:
    start: np.ndarray
    values: np.ndarray
    cost: float
    status: int
    evaluations: int


@dataclass(frozen=True)
class CalibrationFit:
    parameters: tuple[Parameter, ...]
    start: np.ndarray
    values: np.ndarray
    evaluation: Evaluation
    pairing: Pairing
    sigma_hz: np.ndarray  # the weights' σ per measured mode
    stds_given: bool
    runs: tuple[FitRun, ...]
    best_run: int
    converged: bool
    stop: str
    small_residual: bool

    @property
    def cost(self) -> float:
        return float(self.evaluation.residuals @ self.evaluation.residuals)


class Model:
    """Residuals and their exact Jacobian as functions of the fitted coordinates p."""

    def __init__(self, problem: Problem, pars: tuple[Parameter, ...], measured: Measurements):
        self.problem, self.pars, self.measured = problem, pars, measured
        f = measured.frequencies_hz
        self.stds_given = measured.has_stds
        self.sigma = np.array([m.std_hz for m in measured.modes], dtype=float) \
            if self.stds_given else f.copy()
        self.log = np.array([p.log for p in pars])
        self.width = np.array([p.upper - p.lower for p in pars])
        self.priors = [(i, p.prior) for i, p in enumerate(pars) if p.prior is not None]
        self.frf_value = np.array([q.value for q in measured.frf], dtype=float)
        self.frf_std = np.array([q.std for q in measured.frf], dtype=float)
        # transfer FRFs in log magnitude (a resonance passing a line changes |H| by orders of
        # magnitude: the linear misfit has local minima a fitted peak cannot climb out of)
        self.frf_log = np.array([q.transfer for q in measured.frf], dtype=bool)
        self.pairing: Pairing | None = None

    # coordinates ------------------------------------------------------------------------
    def to_p(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        return np.where(self.log, np.log(np.where(self.log, theta, 1.0)), theta / self.width)

    def to_theta(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return np.where(self.log, np.exp(np.where(self.log, p, 0.0)), p * self.width)

    def bounds_p(self) -> tuple[np.ndarray, np.ndarray]:
        lo = self.to_p([p.lower for p in self.pars])
        hi = self.to_p([p.upper for p in self.pars])
        return lo, hi

    # the model ---------------------------------------------------------------------------
    def modes(self, theta):
        """The system at theta and its modes: self-consistent with frequency-dependent rates
        (each mode at the rates of its own frequency, as a test measures it)."""
        system = apply(self.problem, self.pars, theta)
        return system, system_modes(system)

    def pair(self, theta) -> Pairing:
        system, modes = self.modes(theta)
        shapes = [self.measured.shape_rows(j, system.dof_labels)
                  for j in range(len(self.measured.modes))]
        return pair_modes(self.measured.frequencies_hz, shapes, np.asarray(modes.shapes))

    def evaluate(self, p) -> Evaluation:
        theta = self.to_theta(p)
        system, modes = self.modes(theta)
        idx = np.array(self.pairing.model)
        f_all = modes.frequencies_hz
        chain = np.where(self.log, theta, self.width)  # ∂θ/∂p
        if has_dynamic(system):
            df_dp = self.dynamic_frequency_jacobian(p, idx)
        else:
            lam_d = eigenvalue_sensitivities(np.asarray(modes.shapes)[:, idx],
                                             np.asarray(modes.eigenvalues)[idx],
                                             derivatives(self.problem, self.pars, system, theta))
            df_dp = frequency_sensitivities(f_all[idx], lam_d) * chain
        res = [(f_all[idx] - self.measured.frequencies_hz) / self.sigma]
        jac = [df_dp / self.sigma[:, None]]
        y = np.zeros(0)
        if self.frf_std.size:
            y = model_values(self.problem, system, self.measured.frf)
            res.append(self.frf_residuals(y))
            jac.append(self.frf_jacobian(p, y) / self.frf_std[:, None])
        for i, (mean, std) in self.priors:
            res.append(np.array([(theta[i] - mean) / std]))
            row = np.zeros((1, len(self.pars)))
            row[0, i] = chain[i] / std
            jac.append(row)
        return Evaluation(theta, f_all, f_all[idx], y, np.concatenate(res), np.vstack(jac))

    def dynamic_frequency_jacobian(self, p, idx) -> np.ndarray:
        """∂f/∂p of the paired self-consistent frequencies, by central differences in the
        fitted coordinates (FRF_STEP, as the FRF points): the eigenvalue sensitivities above
        hold for one K, and each self-consistent mode has its own K(f)."""
        p = np.asarray(p, dtype=float)
        cols = []
        for k in range(len(p)):
            step = np.zeros(len(p))
            step[k] = FRF_STEP
            hi = self.modes(self.to_theta(p + step))[1].frequencies_hz[idx]
            lo = self.modes(self.to_theta(p - step))[1].frequencies_hz[idx]
            cols.append((hi - lo) / (2 * FRF_STEP))
        return np.column_stack(cols)

    def frf_values(self, p) -> np.ndarray:
        theta = self.to_theta(p)
        return model_values(self.problem, apply(self.problem, self.pars, theta),
                            self.measured.frf)

    def frf_residuals(self, y) -> np.ndarray:
        """(y − value)/std; a transfer FRF's value·ln(y/value)/std, the same to first order
        at y = value (so its std and weight are the linear ones) but bounded by a log."""
        v, s = self.frf_value, self.frf_std
        return np.where(self.frf_log, v * np.log(np.where(self.frf_log, y, 1.0) / v),
                        y - v) / s

    def frf_jacobian(self, p, y=None) -> np.ndarray:
        """∂y/∂p of the FRF points' model values, by central differences (given y, the
        values at p: ∂ of the residuals' numerators, value·∂ln y for transfer FRFs)."""
        p = np.asarray(p, dtype=float)
        cols = []
        for k in range(len(p)):
            step = np.zeros(len(p))
            step[k] = FRF_STEP
            cols.append((self.frf_values(p + step) - self.frf_values(p - step))
                        / (2 * FRF_STEP))
        jac = np.column_stack(cols)
        if y is None:
            return jac
        return np.where(self.frf_log[:, None], jac * (self.frf_value / y)[:, None], jac)


def fit(problem: Problem, pars: tuple[Parameter, ...], measured: Measurements, *,
        starts: int = 8, seed: int = 0) -> CalibrationFit:
    """The best fit of `pars` to `measured` (see the module doc); `starts` further starts at
    most, drawn with `seed`, when the fit from the file's values leaves a residual. Each start
    pairs the modes afresh (by MAC where shapes are measured, at the start's values)."""
    model = Model(problem, pars, measured)
    start = np.array([p.start for p in pars])
    results = [_paired_run(model, start)]
    if measured.frf and not _small(model, results[0][0]):
        # FRF lines near lightly damped peaks make the misfit multi-modal: start again from
        # the fit to the modes alone, which is near the right basin when the modes are
        modes_only = Model(problem, pars, replace(measured, frf=()))
        stage = _paired_run(modes_only, start)[0].values
        results.append(_paired_run(model, stage))
    if not _small(model, min((r for r, _ in results), key=lambda r: r.cost)):
        lo, hi = model.bounds_p()
        rng = np.random.default_rng(seed)
        for _k in range(starts):
            results.append(_paired_run(model, model.to_theta(rng.uniform(lo, hi))))
    runs = tuple(r for r, _ in results)
    best = int(np.argmin([r.cost for r in runs]))
    run, model.pairing = results[best]
    evaluation = model.evaluate(model.to_p(run.values))
    return CalibrationFit(pars, start, run.values, evaluation, model.pairing, model.sigma,
                          model.stds_given, runs, best, run.status > 0,
                          STOP_REASONS.get(run.status, f"least_squares status {run.status}"),
                          _small(model, run))


def _paired_run(model: Model, theta0: np.ndarray) -> tuple[FitRun, Pairing]:
    """A fit from theta0 with the modes paired there; paired again at its optimum (and the
    fit repeated from there) while the pairing changes, a few rounds at most. Returns the run
    and the pairing at its optimum (its MAC values there)."""
    model.pairing = model.pair(theta0)
    p0 = model.to_p(theta0)
    for _ in range(PAIRING_ROUNDS):
        run = _run(model, p0)
        pairing = model.pair(run.values)
        same = pairing.model == model.pairing.model
        model.pairing = pairing
        if same:
            break
        p0 = model.to_p(run.values)
    run = FitRun(theta0, run.values, run.cost, run.status, run.evaluations)
    return run, model.pairing


def _run(model: Model, p0: np.ndarray) -> FitRun:
    from scipy.optimize import least_squares

    lo, hi = model.bounds_p()
    p0 = np.clip(p0, lo, hi)
    cache: dict = {}

    def evaluation(p):
        key = p.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = model.evaluate(p)
        return cache[key]

    sol = least_squares(lambda p: evaluation(p).residuals, p0,
                        jac=lambda p: evaluation(p).jacobian, bounds=(lo, hi), method="trf",
                        xtol=TOL, ftol=TOL, gtol=TOL, max_nfev=200 * (len(p0) + 1))
    return FitRun(model.to_theta(p0), model.to_theta(sol.x), float(2 * sol.cost),
                  int(sol.status), int(sol.nfev))


def _small(model: Model, run: FitRun) -> bool:
    m = model.measured.count
    if model.stds_given:
        return run.cost / m <= SMALL_CHI2
    return np.sqrt(run.cost / m) <= SMALL_RELATIVE
