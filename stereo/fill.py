"""Compiled loops of the matcher's local plane fit (:func:`stereo.matcher._normalised_convolution`).

The weighted sums, the 3 x 3 normal equations solved by Cramer's rule and the interpolation of
the coarse fits back to every pixel: the same float64 operations, in the same order, as the
NumPy expressions they replace (bitwise the same results: ``tests/stereo/test_matcher.py``),
one pass over the pixels each instead of about 60 ``(H, W)`` temporaries. On fig4a at
800 x 300 the smoothing of the refinement passes' centres took 1.2-1.9 s CPU per
:func:`stereo.matcher.match` in those temporaries (cProfile).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def plane_terms(offset, weight, sigma, out):  # pragma: no cover - compiled
    """The 9 weighted sums' integrands into ``out`` ``(9, H, W)`` float64, pixel coordinates per ``sigma``.

    ``w, w f, w x, w y, w x^2, w x y, w y^2, w f x, w f y`` with ``x = column / sigma``,
    ``y = row / sigma``, ``w`` = ``weight``, ``f`` = ``offset``.
    """
    height, width = offset.shape
    for r in range(height):
        y = np.float64(r) / sigma
        for c in range(width):
            x = np.float64(c) / sigma
            w = weight[r, c]
            weighted = w * offset[r, c]
            out[0, r, c] = w
            out[1, r, c] = weighted
            out[2, r, c] = w * x
            out[3, r, c] = w * y
            out[4, r, c] = w * (x * x)
            out[5, r, c] = w * x * y
            out[6, r, c] = w * (y * y)
            out[7, r, c] = weighted * x
            out[8, r, c] = weighted * y


@numba.njit(cache=True, nogil=True, error_model="numpy")
def plane_solve(blurred, x0, y0, level, slope_x, slope_y):  # pragma: no cover - compiled
    """The plane ``a + b (x - x0) + c (y - y0)`` of each pixel from its 9 blurred sums ``(9, H, W)``.

    ``x0``, ``y0`` ``(H, W)``: the pixel's own coordinates per sigma. ``level`` (``a``; the
    weighted mean where the system is ill-posed, NaN where the weight sum is at most 1e-3),
    ``slope_x``, ``slope_y`` (0 where ill-posed) into the ``(H, W)`` outputs.
    """
    height, width = level.shape
    for r in range(height):
        for c in range(width):
            total, f0 = blurred[0, r, c], blurred[1, r, c]
            mx, my, mxx = blurred[2, r, c], blurred[3, r, c], blurred[4, r, c]
            mxy, myy = blurred[5, r, c], blurred[6, r, c]
            fx, fy = blurred[7, r, c], blurred[8, r, c]
            x, y = x0[r, c], y0[r, c]
            mean = f0 / total if total > 1e-3 else np.nan
            sx, sy = mx - x * total, my - y * total
            sxx = mxx - 2.0 * x * mx + x * x * total
            syy = myy - 2.0 * y * my + y * y * total
            sxy = mxy - x * my - y * mx + x * y * total
            tx, ty = fx - x * f0, fy - y * f0
            c00, c01, c02 = sxx * syy - sxy * sxy, sxy * sy - sx * syy, sx * sxy - sxx * sy
            c11, c12, c22 = total * syy - sy * sy, sx * sy - total * sxy, total * sxx - sx * sx
            determinant = total * c00 + sx * c01 + sy * c02
            posed = total > 1e-3 and abs(determinant) > 1e-6 * math.pow(max(total, 1e-12), 3.0)
            if posed:
                level[r, c] = (f0 * c00 + tx * c01 + ty * c02) / determinant
                slope_x[r, c] = (f0 * c01 + tx * c11 + ty * c12) / determinant
                slope_y[r, c] = (f0 * c02 + tx * c12 + ty * c22) / determinant
            else:
                level[r, c], slope_x[r, c], slope_y[r, c] = mean, 0.0, 0.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def plane_interpolate(
    level, slope_x, slope_y, total, rows, columns, sigma, v_lower, v_upper, v_fraction, u_lower, u_upper, u_fraction,
    estimate, sums,
):  # fmt: skip  # pragma: no cover - compiled
    """Every pixel from the plane fits of its (up to) four coarse-grid neighbours, weighted bilinearly.

    The coarse ``(h, w)`` fits (``level``, ``slope_x``, ``slope_y``, the weight sum ``total``,
    the grid's coordinates per sigma ``rows``, ``columns``); per output row the neighbours
    ``v_lower``, ``v_upper`` and the upper one's weight ``v_fraction`` (``u_*`` per column).
    Each neighbour's plane evaluated at the pixel; neighbours without a finite value or
    weight left out; ``estimate`` (NaN where the known weights sum to at most 0.999) and the
    interpolated weight sums ``sums`` into the ``(H, W)`` outputs.
    """
    height, width = estimate.shape
    for r in range(height):
        for c in range(width):
            value_sum, weight_sum, total_sum = 0.0, 0.0, 0.0
            for i in range(2):
                gv = v_lower[r] if i == 0 else v_upper[r]
                wv = 1.0 - v_fraction[r] if i == 0 else v_fraction[r]
                for j in range(2):
                    gu = u_lower[c] if j == 0 else u_upper[c]
                    wu = 1.0 - u_fraction[c] if j == 0 else u_fraction[c]
                    share = wv * wu
                    dx = (np.float64(c) - columns[gv, gu] * sigma) / sigma
                    dy = (np.float64(r) - rows[gv, gu] * sigma) / sigma
                    value = level[gv, gu] + slope_x[gv, gu] * dx + slope_y[gv, gu] * dy
                    known = np.isfinite(value) and share > 0
                    value_sum += share * value if known else 0.0
                    weight_sum += share if known else 0.0
                    total_sum += share * total[gv, gu]
            estimate[r, c] = value_sum / weight_sum if weight_sum > 0.999 else np.nan
            sums[r, c] = total_sum
