"""The modal assurance criterion between measured and model mode shapes.

MAC(a, b) = |aᵀb|² / ((aᵀa)(bᵀb)), 1 for shapes that are multiples of each other, 0 for
orthogonal ones (Allemang and Brown 1982). A measured shape gives a few DOFs: the model's
shape is compared over those DOFs only.
"""

from __future__ import annotations

import numpy as np


def mac(a: np.ndarray, b: np.ndarray) -> float:
    den = float(a @ a) * float(b @ b)
    return float((a @ b) ** 2 / den) if den > 0 else 0.0


def mac_matrix(measured: list, model_shapes: np.ndarray) -> np.ndarray:
    """(measured × model modes) MAC over the DOFs each measured shape gives; `measured` holds
    (rows, values) per measured mode, or None for one without a shape (a NaN row)."""
    out = np.full((len(measured), model_shapes.shape[1]), np.nan)
    for i, shape in enumerate(measured):
        if shape is None:
            continue
        rows, values = shape
        for j in range(model_shapes.shape[1]):
            out[i, j] = mac(values, model_shapes[rows, j])
    return out
