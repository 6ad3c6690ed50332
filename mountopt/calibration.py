"""`mountopt.calibrate`: fit a problem's `calibration.parameters` to measured modes.

The fit (optim.calibration_fit) and what it determines (optim.identifiability) become the
payload of `mountopt calibrate --json`; the calibrated problem file is written from the
user's file (mountopt.calibrated_file) and verified by loading its text as any command
would and re-running the plain numpy modal analysis on it. Nothing here prints.

Status: calibrated (converged, verified, every parameter determined), unidentifiable (some
direction of the parameters changes no measured quantity: the values along it are the
start's, not the data's), poorly_determined (no such direction, but some std exceeds the value
itself, or a coordinate's bounds: the data leave it practically free), poor_fit (rms frequency
error above 10 % after the fit: wrong unit, pairing or bounds; or, with stds given, χ²/m above
optim.calibration_fit.SMALL_CHI2: the fit leaves the measurements, FRF points included, off by
more than their stds), not_converged, not_verified.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from mountopt.analysis import as_problem
from mountopt.results import CalibrationResult, plain

RAD_PER_HZ = 2 * np.pi
RAD_S_BAND = 0.25  # measured/model within 2π·(1 ± this): the frequencies look like rad/s
FAR_RELATIVE = 0.10  # rms relative residual above this after the fit: the model is not near
VERIFY_RTOL = 1e-6  # the written file's frequencies vs the fit's (6 decimals written)
# its FRF points: near a resonance a response amplifies the 6-decimal rounding of the rates
FRF_VERIFY_RTOL = 1e-5
SCALE_SHARE = 0.999  # the common-scale direction lies in the null space at least this much
MAX_STARTS = 1000


class Calibration(NamedTuple):
    """The result and what it was computed from (the report's plots use them)."""

    result: CalibrationResult
    fit: object  # optim.calibration_fit.CalibrationFit
    identifiability: object  # optim.identifiability.Identifiability


def calibrate(problem, measured, *, starts: int = 8, seed: int = 0,
              posterior_tolerances: bool = False, tolerance_sigmas: float = 3.0
              ) -> CalibrationResult:
    """Fit `problem`'s `calibration.parameters` (a Problem or anything `mountopt.load`
    takes) to `measured` (the path of a measurement file, YAML or CSV, or its data as a
    dict). `starts`: further seeded starts when the fit from the file's values leaves a
    residual. With `posterior_tolerances`, calibrated.yaml's `tolerances:` carries
    ± `tolerance_sigmas` × std of each calibrated rate, mass and inertia factor."""
    return calibration(problem, measured, starts=starts, seed=seed,
                       posterior_tolerances=posterior_tolerances,
                       tolerance_sigmas=tolerance_sigmas).result


def calibration(problem, measured, *, starts: int = 8, seed: int = 0,
                posterior_tolerances: bool = False, tolerance_sigmas: float = 3.0
                ) -> Calibration:
    from mountopt.model.calibration_parameters import parameters
    from mountopt.optim.calibration_fit import fit as run_fit
    from mountopt.optim.identifiability import identifiability

    problem = as_problem(problem)
    check_options(starts, seed, tolerance_sigmas)
    pars = parameters(problem)
    meas = _measurements(measured, problem)
    warnings = _before_fit(problem, pars, meas)
    fit = run_fit(problem, pars, meas, starts=starts, seed=seed)
    ev = fit.evaluation
    ident = identifiability(ev.jacobian, ev.residuals, meas.count, fit.stds_given)
    rows = _parameter_rows(pars, fit, ident)
    unident = _null_directions(pars, fit.values, ident)
    tol = _posterior_tolerances(pars, rows, tolerance_sigmas, warnings) \
        if posterior_tolerances else None
    text, verification = _calibrated_text(problem, pars, fit, meas, tol, tolerance_sigmas)
    warnings += _after_fit(meas, fit, unident, ident, rows)
    vague = _poorly_determined(rows)
    if vague and not unident:
        warnings.append(f"poorly determined: {', '.join(vague)} (std above {POOR_STD:g} × the "
                        "value, or above the width of its bounds for a coordinate): the data "
                        "do not fix it; add measurements or priors")
    status = ("not_converged" if not fit.converged else
              "not_verified" if not verification["verified"] else
              "poor_fit" if _poor_fit(meas, fit) else
              "unidentifiable" if unident else
              "poorly_determined" if _poorly_determined(rows) else "calibrated")
    if status == "poor_fit":
        warnings.append("poor fit: the parameters' stds assume a model that explains the "
                        "data to their stds; here it does not, so the stds understate the "
                        "uncertainty (a value can be many std from the truth): fix the model "
                        "or the data before using them (or --posterior-tolerances)")
    payload = {
        "problem": problem.name, "file": str(problem.path), "measured_file": meas.file,
        "status": status, "stop": fit.stop, "parameters": rows,
        "pairs": _pairs(problem, fit, meas), "residuals": _residuals(fit, meas),
        "frf_residuals": _frf_residuals(problem, fit, meas),
        "correlation": {"names": [p.name for p in pars],
                        "matrix": _nan_to_none(ident.correlation)},
        "unidentifiable": unident, "fit": _fit_summary(fit, ident, meas),
        "verification": verification, "warnings": warnings,
        "tolerances": tol, "mac_matrix": None if not meas.has_shapes else
        _nan_to_none(fit.pairing.matrix),
    }
    result = CalibrationResult.from_dict(plain(payload))
    result = CalibrationResult(**{**result.__dict__, "calibrated_yaml": text})
    return Calibration(result, fit, ident)


# ------------------------------------------------------------------------------ inputs


def check_options(starts, seed, sigmas, source: str = "(options)",
                  name=lambda option: option) -> None:
    """The fit's options, each named as the caller names it (`--starts` on the command
    line)."""
    from mountopt import arguments
    from mountopt.model.problem import ProblemError

    arguments.whole(name("starts"), starts, source=source)
    arguments.whole(name("seed"), seed, source=source)
    arguments.real(name("tolerance_sigmas"), sigmas, source=source)
    if not 0 <= starts <= MAX_STARTS:
        raise ProblemError(source, name("starts"), starts,
                           f"expected a whole number from 0 to {MAX_STARTS}")
    if not 0 <= seed < 2**63:
        raise ProblemError(source, name("seed"), seed, "expected a whole number from 0 to "
                           "2^63 - 1")
    if not 0 < sigmas <= 10:
        raise ProblemError(source, name("tolerance_sigmas"), sigmas,
                           "expected a number of standard deviations above 0, at most 10")


def _measurements(measured, problem):
    from mountopt.model.measurements import (
        Measurements,
        load_measurements,
        measurements_from_dict,
    )

    if isinstance(measured, Measurements):
        return measured
    if isinstance(measured, dict):  # a `uff:` file relative to the working directory
        return measurements_from_dict(measured, problem, folder=Path.cwd())
    if isinstance(measured, (str, Path)):
        return load_measurements(measured, problem)
    raise TypeError(f"mountopt.calibrate: measured is a {type(measured).__name__}; expected "
                    "the path of a measurement file (YAML, CSV or a universal file) or its "
                    "data as a dict")


def _before_fit(problem, pars, meas) -> list[str]:
    from mountopt.model.calibration_parameters import apply
    from mountopt.model.dynamic_modes import system_modes as solve_modes

    warnings = list(meas.notes)
    n_prior = sum(p.prior is not None for p in pars)
    if meas.count + n_prior < len(pars):
        warnings.append(f"{meas.file}: {_measured_words(meas)} for {len(pars)} "
                        "parameters: underdetermined; the directions the data cannot fix are "
                        "reported under `unidentifiable` (add measurements, priors, or fewer "
                        "parameters)")
    f_model = solve_modes(apply(problem, pars, [p.start for p in pars])).frequencies_hz
    ratio = float(np.median(np.sort(meas.frequencies_hz) / f_model[:len(meas.modes)]))
    if abs(ratio / RAD_PER_HZ - 1) < RAD_S_BAND:
        warnings.append(f"{meas.file}: modes[*].frequency_hz: the measured frequencies are "
                        f"{ratio:.2f} × the model's (2π = 6.28): were they written in rad/s? "
                        "frequency_hz is in Hz (divide rad/s by 2π)")
    return warnings


# ----------------------------------------------------------------------------- results


def _std_in_unit(par, value: float, std_p: float) -> float | None:
    if not np.isfinite(std_p):
        return None
    return float(value * std_p if par.log else (par.upper - par.lower) * std_p)


POOR_STD = 1.0  # a std above this × the value (a coordinate: × its bounds' width): not fixed


def _poorly_determined(rows: list[dict]) -> list[str]:
    """Parameters whose std is as large as the value itself (a coordinate or a signed inertia
    entry: as its box): the Gauss–Newton matrix is not singular, but the data leave them
    practically free."""
    out = []
    for r in rows:
        if r["std"] is None:
            continue
        relative = r["lower"] > 0 and r["unit"] != "mm"  # as CalibrationParameter.log
        scale = abs(r["value"]) if relative else r["upper"] - r["lower"]
        if r["std"] > POOR_STD * scale:
            out.append(r["name"])
    return out


def _parameter_rows(pars, fit, ident) -> list[dict]:
    rows = []
    for i, par in enumerate(pars):
        value = float(fit.values[i])
        std = _std_in_unit(par, value, ident.std_p[i])
        span = par.upper - par.lower
        at_bound = min(value - par.lower, par.upper - value) <= 1e-9 * max(span, abs(value))
        rows.append({"name": par.name, "value": value, "start": par.start, "std": std,
                     "std_percent": None if std is None or value == 0 else
                     100 * std / abs(value), "unit": par.unit, "lower": par.lower,
                     "upper": par.upper, "at_bound": bool(at_bound), "key": par.key,
                     "prior": None if par.prior is None else
                     {"mean": par.prior[0], "std": par.prior[1]}})
    return rows


def _scale_direction(pars, values) -> np.ndarray:
    """∂p/∂ln c when every rate, mass and inertia is multiplied by c: frequencies and mode
    shapes do not change along it (K and M scale together)."""
    out = np.zeros(len(pars))
    for i, (par, value) in enumerate(zip(pars, values, strict=True)):
        if par.kind in ("rate", "mass", "inertia", "inertia_entry"):
            out[i] = 1.0 if par.log else value / (par.upper - par.lower)
    return out


def _null_directions(pars, values, ident) -> list[dict]:
    from mountopt.optim.identifiability import null_space_share, shown_components

    names = [p.name for p in pars]
    coord = "ln" if all(p.log for p in pars) else "fitted coordinate (ln θ, or θ/(upper − lower))"
    out = []
    scale = _scale_direction(pars, values)
    if null_space_share(scale, ident.null_directions) >= SCALE_SHARE:
        moved = [p.name for p, s in zip(pars, scale, strict=True) if s]
        out.append({"kind": "common_scale", "direction": shown_components(
            scale / np.linalg.norm(scale), names),
            "note": "multiplying " + ", ".join(moved) + " by one factor changes no frequency "
            "(K and M scale together; every rate and the body's mass and inertia are "
            "parameters): frequencies determine only their ratios (k/m). Fix the scale with "
            "a measured mass, a prior, or a rate that is not a parameter"})
        # the remaining null directions, orthogonal to the scale direction
        rest = ident.null_directions - np.outer(ident.null_directions @ scale, scale) \
            / (scale @ scale)
        u, s, _ = np.linalg.svd(rest.T, full_matrices=False)
        null = u[:, s > 1e-8].T
    else:
        null = ident.null_directions
    for v in null:
        out.append({"kind": "null_direction", "direction": shown_components(v, names),
                    "note": f"moving the parameters along this direction (in {coord}) changes "
                    "no measured quantity at first order; only combinations orthogonal to it "
                    "are determined"})
    return out


def _pairs(problem, fit, meas) -> list[dict]:
    """Each measured mode's model mode (1-based, by frequency) with its frequency after the
    fit and at the file's values (the same pairing)."""
    from mountopt.model.calibration_parameters import apply
    from mountopt.model.dynamic_modes import system_modes as solve_modes

    p = fit.pairing
    start = solve_modes(apply(problem, fit.parameters, fit.start)).frequencies_hz
    return [{"measured": i, "measured_hz": m.frequency_hz, "model_mode": p.model[i] + 1,
             "model_hz": float(fit.evaluation.paired_hz[i]),
             "start_hz": float(start[p.model[i]]), "by": p.by[i], "mac": p.mac[i]}
            for i, m in enumerate(meas.modes)]


def _residuals(fit, meas) -> list[dict]:
    ev = fit.evaluation
    out = []
    for i, m in enumerate(meas.modes):
        err = float(ev.paired_hz[i] - m.frequency_hz)
        out.append({"measured": i, "measured_hz": m.frequency_hz,
                    "model_hz": float(ev.paired_hz[i]), "error_hz": err,
                    "error_percent": 100 * err / m.frequency_hz, "std_hz": m.std_hz,
                    "weighted": float(ev.residuals[i])})
    return out


def _frf_residuals(problem, fit, meas) -> list[dict]:
    """Each measured FRF point against the model after the fit and at the file's values."""
    from mountopt.model.calibration_parameters import apply
    from mountopt.model.frf_points import model_values

    if not meas.frf:
        return []
    start = model_values(problem, apply(problem, fit.parameters, fit.start), meas.frf)
    n = len(meas.modes)
    out = []
    for i, (point, y) in enumerate(zip(meas.frf, fit.evaluation.frf_model, strict=True)):
        err = float(y - point.value)
        out.append({"measured": i, **point.to_dict(), "model": float(y),
                    "start": float(start[i]), "error": err,
                    "error_percent": 100 * err / point.value,
                    "weighted": float(fit.evaluation.residuals[n + i])})
    return out


def _measured_words(meas) -> str:
    words = f"{len(meas.modes)} measured modes"
    n = len(meas.frf)
    return words + (f" and {n} FRF point" + "s" * (n > 1) if n else "")


def _fit_summary(fit, ident, meas) -> dict:
    runs = fit.runs
    best = runs[fit.best_run].values
    same = sum(bool(np.allclose(r.values, best, rtol=1e-4)) for r in runs)
    m = meas.count
    return {"method": "MAP (priors)" if any(p.prior for p in fit.parameters)
            else "weighted least squares",
            "coordinates": "ln θ for positive quantities, θ/(upper − lower) for coordinates",
            "weights": "1/std_hz" if fit.stds_given else
            "1/measured frequency (relative errors; scale from the residual)",
            "cost": fit.cost, "chi2_per_measurement": fit.cost / m,
            "small_residual": fit.small_residual, "scale": ident.scale,
            "scale_source": ident.scale_source, "measurements": m,
            "modes": len(meas.modes), "frf_points": len(meas.frf),
            "frf_jacobian": "central differences in the fitted coordinates" if meas.frf
            else None,
            "parameters": len(fit.parameters),
            "singular_values": ident.singular_values.tolist(),
            "starts": {"run": len(runs), "best": fit.best_run,
                       "reached_best": same,
                       "note": "start 0 is the file's values; with FRF points, when its "
                       "residual is not small, start 1 is the fit to the modes alone; further "
                       "seeded starts run only when the residual is still not small"},
            "evaluations": sum(r.evaluations for r in runs)}


def _posterior_tolerances(pars, rows, sigmas: float, warnings: list[str]) -> dict:
    """± sigmas × std (percent) per calibrated rate, mass and inertia factor."""
    from mountopt.calibrated_file import MAX_TOLERANCE_PERCENT

    out: dict = {"elements": {}, "bodies": {}}
    for par, row in zip(pars, rows, strict=True):
        if par.kind not in ("rate", "mass", "inertia"):
            warnings.append(f"{par.name}: a {par.kind} has no entry under `tolerances:` "
                            "(rates, masses and the inertia factor do); its std is reported "
                            "only")
            continue
        if row["std_percent"] is None:
            warnings.append(f"{par.name}: undetermined by the data: no posterior tolerance "
                            "written")
            continue
        pct = sigmas * row["std_percent"]
        if pct > MAX_TOLERANCE_PERCENT:
            warnings.append(f"{par.name}: ± {pct:.3g} % ({sigmas:g} std) capped at "
                            f"{MAX_TOLERANCE_PERCENT:g} % (tolerances stay below 100 %)")
            pct = MAX_TOLERANCE_PERCENT
        if par.kind == "rate":
            axis = "uvw"[par.index[0]]
            out["elements"].setdefault(par.target, {})[axis] = round(pct, 6)
        else:
            key = "mass_percent" if par.kind == "mass" else "inertia_percent"
            out["bodies"].setdefault(par.target, {})[key] = round(pct, 6)
    return {k: v for k, v in out.items() if v}


def _calibrated_text(problem, pars, fit, meas, tol, sigmas) -> tuple[str, dict]:
    """calibrated.yaml's text, and its verification: the text loaded as a problem file and
    its modes solved by the plain numpy model."""
    from mountopt.calibrated_file import calibrated_file
    from mountopt.model.dynamic_modes import system_modes as solve_modes
    from mountopt.model.problem import from_dict, parse_yaml

    header = (f"Calibrated by `mountopt calibrate` to {meas.file} ({_measured_words(meas)}): "
              f"{', '.join(p.name for p in pars)}.")
    if tol:
        header += (f"\nPosterior as tolerances: ± {sigmas:g} std of each calibrated rate, mass "
                   "and inertia factor (uniform over the box; correlations not kept: the box "
                   "of the marginals holds the correlated posterior, conservatively); a "
                   "larger declared tolerance is kept.")
    text, _changes = calibrated_file(problem, pars, fit.values, header, tol)
    written = from_dict(parse_yaml(text, "calibrated.yaml"), "calibrated.yaml")
    f_all = solve_modes(written.system).frequencies_hz
    paired = f_all[list(fit.pairing.model)]
    fitted = fit.evaluation.paired_hz
    rel = float(np.max(np.abs(paired - fitted) / fitted))
    out = {"model_hz": paired.tolist(), "note": "calibrated.yaml loaded as a problem file and "
           "its modes solved by the plain numpy model, against the fitted frequencies"}
    if meas.frf:
        from mountopt.model.frf_points import model_values

        y = model_values(written, written.system, meas.frf)
        frf_rel = float(np.max(np.abs(y - fit.evaluation.frf_model) / fit.evaluation.frf_model))
        out.update(frf_model=y.tolist(), frf_max_relative_difference=frf_rel,
                   frf_tolerance=FRF_VERIFY_RTOL,
                   note=out["note"] + "; its FRF points by the numpy forced response")
        ok = rel <= VERIFY_RTOL and frf_rel <= FRF_VERIFY_RTOL
    else:
        ok = rel <= VERIFY_RTOL
    return text, {"verified": ok, "max_relative_difference": rel, "tolerance": VERIFY_RTOL,
                  **out}


def _after_fit(meas, fit, unident, ident, rows) -> list[str]:
    out = []
    if not np.isfinite(ident.scale):
        out.append(f"{meas.file}: no std_hz and no more modes than parameters: the scatter "
                   "cannot be estimated from the residual, so no parameter gets a std (give "
                   "std_hz, or measure more modes)")
    for row in rows:
        if row["at_bound"]:
            out.append(f"{row['name']}: at its bound ({row['value']:g} {row['unit']}): the "
                       "data pull it further; its std assumes an interior optimum (widen the "
                       "bounds, or check the pairing)")
    from mountopt.optim.calibration_fit import SMALL_CHI2

    if fit.stds_given and not fit.small_residual:
        out.append(f"{meas.file}: the best fit leaves χ²/m = {fit.cost / meas.count:.3g} "
                   f"(above {SMALL_CHI2:g}): it does not explain the measurements to their "
                   "stds (a local minimum: try more --starts; or a model error, or stds too "
                   "small)")
    rms = _rms_relative(meas, fit)
    if rms > FAR_RELATIVE:
        out.append(f"{meas.file}: the model cannot get near the measured frequencies (rms "
                   f"error {100 * rms:.3g} % after the fit): check their unit (Hz), the "
                   "pairing and the parameters' bounds")
    if unident:
        out.append("some parameter combinations are not determined by the measurements: see "
                   "`unidentifiable`")
    return out


def _poor_fit(meas, fit) -> bool:
    """The fit does not explain the data: the frequencies are far off (a unit or pairing
    slip), or, with stds given, χ²/m is above SMALL_CHI2 (measured FRF points off their
    model by more than their stds count too, which the frequency error alone does not see)."""
    return _rms_relative(meas, fit) > FAR_RELATIVE or (fit.stds_given and
                                                       not fit.small_residual)


def _rms_relative(meas, fit) -> float:
    rel = fit.evaluation.paired_hz / meas.frequencies_hz - 1
    return float(np.sqrt(np.mean(rel**2)))


def _nan_to_none(a) -> list:
    return [[None if not np.isfinite(x) else float(x) for x in row] for row in np.asarray(a)]
