"""stereo.fill (the compiled plane fit of stereo.matcher._normalised_convolution) against its NumPy expressions."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stereo.matcher import _neighbours, _normalised_convolution


def numpy_plane_fit(offset, weight, sigma, order):
    """The NumPy form the compiled loops replaced (stereo.matcher before #19's speed-up), kept as the reference."""
    height, width = offset.shape
    factor = max(1, int(sigma // 4))
    weight = weight.astype(np.float64)
    weighted = weight * offset.astype(np.float64)
    terms = [weight, weighted]
    rows = columns = None
    if order == 1:
        rows, columns = np.mgrid[0:height, 0:width].astype(np.float64) / sigma
        terms += [weight * columns, weight * rows, weight * columns**2, weight * columns * rows, weight * rows**2]
        terms += [weighted * columns, weighted * rows]
    small = (-(-width // factor), -(-height // factor))
    if factor > 1:
        terms = [cv2.resize(t, small, interpolation=cv2.INTER_AREA) for t in terms]
        rows = (factor * np.arange(small[1])[:, None] + (factor - 1) / 2) / sigma * np.ones((1, small[0]))
        columns = (factor * np.arange(small[0])[None, :] + (factor - 1) / 2) / sigma * np.ones((small[1], 1))
    blurred = [cv2.GaussianBlur(t, (0, 0), sigma / factor, borderType=cv2.BORDER_REFLECT) for t in terms]
    total, f0 = blurred[0], blurred[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.where(total > 1e-3, f0 / total, np.nan)
    slope_x, slope_y = np.zeros(level.shape), np.zeros(level.shape)
    if order == 1:
        mx, my, mxx, mxy, myy, fx, fy = blurred[2:]
        x0, y0 = columns, rows
        sx, sy = mx - x0 * total, my - y0 * total
        sxx = mxx - 2 * x0 * mx + x0**2 * total
        syy = myy - 2 * y0 * my + y0**2 * total
        sxy = mxy - x0 * my - y0 * mx + x0 * y0 * total
        tx, ty = fx - x0 * f0, fy - y0 * f0
        c00, c01, c02 = sxx * syy - sxy * sxy, sxy * sy - sx * syy, sx * sxy - sxx * sy
        c11, c12, c22 = total * syy - sy * sy, sx * sy - total * sxy, total * sxx - sx * sx
        determinant = total * c00 + sx * c01 + sy * c02
        posed = (total > 1e-3) & (np.abs(determinant) > 1e-6 * np.maximum(total, 1e-12) ** 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.where(posed, (f0 * c00 + tx * c01 + ty * c02) / determinant, level)
            slope_x = np.where(posed, (f0 * c01 + tx * c11 + ty * c12) / determinant, 0.0)
            slope_y = np.where(posed, (f0 * c02 + tx * c12 + ty * c22) / determinant, 0.0)
    if factor == 1:
        return level, total
    position_v = np.clip((np.arange(height) - (factor - 1) / 2) / factor, 0, small[1] - 1)
    position_u = np.clip((np.arange(width) - (factor - 1) / 2) / factor, 0, small[0] - 1)
    estimate, weights, sums = np.zeros((height, width)), np.zeros((height, width)), np.zeros((height, width))
    for v_index, v_weight in _neighbours(position_v, small[1]):
        for u_index, u_weight in _neighbours(position_u, small[0]):
            share = v_weight[:, None] * u_weight[None, :]
            grid = np.ix_(v_index, u_index)
            dx = (np.arange(width)[None, :] - columns[grid] * sigma) / sigma
            dy = (np.arange(height)[:, None] - rows[grid] * sigma) / sigma
            value = level[grid] + slope_x[grid] * dx + slope_y[grid] * dy
            known = np.isfinite(value) & (share > 0)
            estimate += np.where(known, share * value, 0.0)
            weights += np.where(known, share, 0.0)
            sums += share * total[grid]
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = np.where(weights > 0.999, estimate / weights, np.nan)
    return estimate, sums


@pytest.mark.parametrize("shape", [(41, 67), (6, 9)])
@pytest.mark.parametrize("density", [0.8, 0.05])
def test_the_compiled_plane_fit_is_bitwise_the_numpy_one(shape, density):
    rng = np.random.default_rng(int(100 * density) + shape[0])
    weight = (rng.random(shape) < density).astype(np.float64)
    rows, columns = np.mgrid[0 : shape[0], 0 : shape[1]]
    offset = np.where(weight > 0, 0.3 * columns - 1.7 * rows + rng.normal(0, 2, shape), 0.0)
    for sigma in (2.0, 5.04, 8.0, 13.0, 64.0):  # blocks of 1, 1, 2, 3 and 16 pixels
        for order in (0, 1):
            expected = numpy_plane_fit(offset, weight, sigma, order)
            for a, b in zip(_normalised_convolution(offset, weight, sigma, order), expected, strict=True):
                assert np.array_equal(a, b, equal_nan=True), (sigma, order)
