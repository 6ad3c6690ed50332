"""Which model mode each measured mode is: by MAC where shapes are measured, else by order.

Measured modes with shapes are assigned one-to-one to the model modes that maximise their total
MAC (the assignment problem, scipy's linear_sum_assignment); the others take the remaining
model modes in frequency order (the k-th lowest unshaped measured mode ↔ the k-th lowest
remaining model mode), which is how a test without shapes is read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model.mac import mac_matrix


@dataclass(frozen=True)
class Pairing:
    model: tuple[int, ...]  # per measured mode, the model mode index (sorted by frequency)
    mac: tuple[float | None, ...]  # per measured mode, its MAC with that mode (None: no shape)
    by: tuple[str, ...]  # "mac" or "order"
    matrix: np.ndarray  # measured × model MAC (NaN rows without shape)


def pair_modes(measured_hz: np.ndarray, shapes: list, model_shapes: np.ndarray) -> Pairing:
    from scipy.optimize import linear_sum_assignment

    n_meas, n_model = len(measured_hz), model_shapes.shape[1]
    matrix = mac_matrix(shapes, model_shapes)
    model = [-1] * n_meas
    shaped = [i for i in range(n_meas) if shapes[i] is not None]
    if shaped:
        rows, cols = linear_sum_assignment(-matrix[shaped])
        for r, c in zip(rows, cols, strict=True):
            model[shaped[r]] = int(c)
    free = [j for j in range(n_model) if j not in model]
    unshaped = sorted((i for i in range(n_meas) if shapes[i] is None),
                      key=lambda i: measured_hz[i])
    for i, j in zip(unshaped, free, strict=False):
        model[i] = j
    macs = tuple(None if shapes[i] is None else float(matrix[i, model[i]])
                 for i in range(n_meas))
    by = tuple("order" if shapes[i] is None else "mac" for i in range(n_meas))
    return Pairing(tuple(model), macs, by, matrix)
