"""Central differences: the one way ``validate/`` takes first-order derivatives of the geometry.

The error bounds of the checks (structure from detections, Table 1 rows, the epipolar
distance's noise gain) propagate the detection noise through ``pushbroom`` functions to
first order; each needs ``d function / d x_c`` for the image coordinates ``x_c``.

>>> import numpy as np
>>> central_difference(lambda x: x[:, 0] * x[:, 1], np.array([[2.0, 3.0]]), 1e-3).round(9).tolist()
[[3.0], [2.0]]
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def central_difference(function: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: float) -> np.ndarray:
    """``d function / d x_c`` at each of ``N`` points, for every coordinate ``c``.

    Parameters
    ----------
    function : callable, ``(N, C) -> (N, ...)``
        Evaluated at ``x`` shifted by ``+-step`` along one coordinate at a time.
    x : (N, C) float
        The points, one row each (for example ``(u1, v1, u2, v2)`` in pixels).
    step : float
        The half-width of the difference, in the unit of ``x``.

    Returns
    -------
    (C, N, ...) float
        ``(function(x + step e_c) - function(x - step e_c)) / (2 step)``.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"x: expected shape (N, C), got {x.shape}")
    derivatives = []
    for column in range(x.shape[1]):
        shift = np.zeros(x.shape[1])
        shift[column] = step
        derivatives.append((np.asarray(function(x + shift)) - np.asarray(function(x - shift))) / (2 * step))
    return np.stack(derivatives)
