"""What a calibration determines: the covariance of the fitted parameters from the
Gauss–Newton Hessian JᵀJ at the optimum (the Fisher information of Gaussian measurement
errors), and the directions the data cannot see.

J is the weighted residuals' Jacobian in the fitted coordinates p (ln θ for positive
quantities). Its singular value decomposition J = U S Vᵀ gives Cov(p) = s² V S⁻² Vᵀ, s² = 1
when the measurement stds are given, else the residual variance χ²/(m − n) (relative errors).
A direction of V whose singular value is below NULL_RTOL × the largest (or missing, with fewer
residuals than parameters) changes no residual at first order: it is unidentifiable. A
parameter with a component along such a direction has no finite std (reported as None);
the combinations orthogonal to them are what the data determine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NULL_RTOL = 1e-6  # singular value / largest below this: a null direction
COMPONENT_TOL = 1e-3  # a parameter's share of a null direction above this: undetermined
SHOWN_SHARE = 0.05  # components of a null direction shown: |v_i| ≥ this × the largest


@dataclass(frozen=True)
class Identifiability:
    std_p: np.ndarray  # std of each fitted coordinate, NaN when undetermined
    covariance_p: np.ndarray  # over the determined directions (pseudo-inverse)
    correlation: np.ndarray  # NaN rows/columns for undetermined parameters
    singular_values: np.ndarray
    null_directions: np.ndarray  # (k × n): unit vectors in p
    scale: float  # s: the std of a unit weighted residual
    scale_source: str  # "measurement std" or "residual"


def identifiability(jacobian: np.ndarray, residuals: np.ndarray, n_measured: int,
                    stds_given: bool) -> Identifiability:
    m, n = jacobian.shape
    _u, s, vt = np.linalg.svd(jacobian, full_matrices=True)
    s_full = np.zeros(n)
    s_full[:len(s)] = s
    null = s_full <= NULL_RTOL * max(s_full.max(), 1e-300)
    v_det, s_det = vt[~null], s_full[~null]
    dof = m - int((~null).sum())
    if stds_given:
        scale, source = 1.0, "measurement std"
    elif dof > 0:
        scale, source = float(np.sqrt(residuals @ residuals / dof)), "residual"
    else:
        scale, source = float("nan"), "residual (none left: as many residuals as parameters)"
    cov = scale**2 * (v_det.T / s_det**2) @ v_det
    undetermined = np.linalg.norm(vt[null], axis=0) > COMPONENT_TOL if null.any() \
        else np.zeros(n, dtype=bool)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    std[undetermined] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr[undetermined, :] = np.nan
    corr[:, undetermined] = np.nan
    return Identifiability(std, cov, corr, s_full, vt[null], scale, source)


def null_space_share(direction: np.ndarray, null_directions: np.ndarray) -> float:
    """|projection of `direction` on the null space| / |direction| (1: it lies in it)."""
    norm = np.linalg.norm(direction)
    if norm == 0 or len(null_directions) == 0:
        return 0.0
    return float(np.linalg.norm(null_directions @ direction) / norm)


def shown_components(direction: np.ndarray, names) -> dict[str, float]:
    """The direction's notable components, largest first, sign fixed (largest positive)."""
    big = np.abs(direction).max()
    sign = 1.0 if direction[np.argmax(np.abs(direction))] > 0 else -1.0
    order = np.argsort(-np.abs(direction))
    return {names[i]: round(float(sign * direction[i]), 4) for i in order
            if abs(direction[i]) >= SHOWN_SHARE * big}
