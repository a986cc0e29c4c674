r"""The matching cost: windowed ZNCC between camera 1 and image 2 resampled along the curves.

For label ``d`` every camera-1 pixel's curve point ``(u2, v2)`` at that label (``u2 = b + d``,
``b`` a base column per column or per pixel, :mod:`stereo.matcher`) is sampled from image 2
(:func:`stereo.resample.warp`), which gives an image ``J_d`` aligned with camera 1; the cost of
``(v1, u1, d)`` is the zero-mean normalised cross-correlation of the ``w x w`` windows of
``I_1`` and ``J_d`` around ``(u1, v1)`` (box filters, ``cv2.boxFilter``),

.. math::  C = \mathrm{round}\big(s\,(1 - \mathrm{ZNCC})\big) \in [0, 2 s],

``s = cost_scale``; the window compares the neighbours at the same label, i.e. it assumes the
surface keeps its offset from the base over the window (the plane-sweep assumption; a
per-pixel base from an earlier pass makes that the surface's own slant). Census
(``options.cost = "census"``: Hamming distance of :func:`census` transforms, scaled to the same
range) is the alternative. A label that is
not a candidate (fake structure, off camera 2's detector or time range, outside the depth
range) costs ``invalid_cost``. A camera-1 window flatter than ``flat_std`` has no defined ZNCC:
every candidate there costs ``cost_scale`` (neutral) and SGM fills it in from the neighbours.
The volume is ``(H1, W, D)`` uint16 (2 bytes per cell), stored label-major: the view of the
``(D, H1, W)`` array it is computed in, which :mod:`stereo.sgm` reads as it is (no transposed copy).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numba
import numpy as np

from .resample import CurvePoints, warp
from .tolerances import MATCHER, MatcherOptions


def _box(image: np.ndarray, window: int) -> np.ndarray:
    return cv2.boxFilter(image, cv2.CV_32F, (window, window), normalize=True, borderType=cv2.BORDER_REFLECT)


def window_std(gray: np.ndarray, window: int) -> np.ndarray:
    """Standard deviation of ``gray`` over the ``window x window`` window of each pixel, ``(H, W)`` float32."""
    mean = _box(gray, window)
    return np.sqrt(np.maximum(_box(gray * gray, window) - mean * mean, 0.0))


def census(gray: np.ndarray, window: int, stride: int = 1) -> np.ndarray:
    """Census transform: one bit per window sample brighter than the centre, ``(H, W)`` uint64.

    The samples are the ``window x window`` grid at ``stride`` pixels around each pixel (centre
    excluded, at most 64 bits; borders replicated).
    """
    half = (window // 2) * stride
    padded = np.pad(gray, half, mode="edge")
    height, width = gray.shape
    centre = gray
    bits = np.zeros((height, width), dtype=np.uint64)
    bit = 0
    for dy in range(-half, half + 1, stride):
        for dx in range(-half, half + 1, stride):
            if dy == 0 and dx == 0:
                continue
            sample = padded[half + dy : half + dy + height, half + dx : half + dx + width]
            bits |= (sample > centre).astype(np.uint64) << np.uint64(bit)
            bit += 1
    return bits


def cost_volume(
    gray1: np.ndarray,
    gray2: np.ndarray,
    points_at: Callable[[int], CurvePoints],
    count: int,
    options: MatcherOptions = MATCHER,
) -> tuple[np.ndarray, np.ndarray]:
    """The matching cost of every camera-1 pixel at every label.

    Parameters
    ----------
    gray1 : (H1, W) float32     camera 1's luminance
    gray2 : (H2, W2) float32    camera 2's luminance
    points_at : label index -> CurvePoints   the curve points of every pixel at that label
                                (:meth:`stereo.resample.Curves.at`, :meth:`CurveTable.at`)
    count : int                 the number of labels ``D``

    Returns
    -------
    cost : (H1, W, D) uint16    (label-major: ``cost.transpose(2, 0, 1)`` is C-contiguous)
    flat : (H1, W) bool         textureless camera-1 windows (neutral cost)
    """
    window = int(options.window)
    gray1 = np.ascontiguousarray(gray1, dtype=np.float32)
    gray2 = np.ascontiguousarray(gray2, dtype=np.float32)
    mean1 = _box(gray1, window)
    std1 = np.sqrt(np.maximum(_box(gray1 * gray1, window) - mean1 * mean1, 0.0))
    flat = std1 < options.flat_std
    height, width = gray1.shape
    cost = np.empty((count, height, width), dtype=np.uint16)
    scale = float(options.cost_scale)
    if options.cost == "census":
        census1 = census(gray1, options.census_window, options.census_stride)
        bits = options.census_window**2 - 1
    map_u = np.empty((height, width), dtype=np.float32)
    map_v = np.empty((height, width), dtype=np.float32)
    product = np.empty((height, width), dtype=np.float32)
    ring, sums = np.empty((3, window, width)), np.empty((3, width))
    for index in range(count):
        points = points_at(index)
        if options.cost == "census":
            warped = warp(gray2, points.u2, points.v2)
            distance = np.bitwise_count(census1 ^ census(warped, options.census_window, options.census_stride))
            value = np.rint(distance.astype(np.float32) * np.float32(2 * scale / bits))
            value[flat] = scale
            value[~points.candidate] = options.invalid_cost
            cost[index] = value
            continue
        # ZNCC: the maps, the three box filters, then the cost in one compiled pass (what
        # the NumPy expressions of the ZNCC did, in the same float32 operations and order)
        _maps(np.broadcast_to(points.u2, (height, width)), points.v2, map_u, map_v)
        warped = cv2.remap(gray2, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if window >= FUSED_WINDOW:  # the products, box sums and ZNCC in one pass (bitwise the same)
            _zncc_fused(
                gray1, warped, mean1, std1, flat, points.candidate, window, np.float32(scale),
                np.uint16(options.invalid_cost), cost[index], ring, sums,
            )  # fmt: skip
            continue
        mean2 = _box(warped, window)
        square2 = _box(cv2.multiply(warped, warped, dst=product), window)
        cross = _box(cv2.multiply(gray1, warped, dst=product), window)
        _zncc_cost(
            mean1, std1, mean2, square2, cross, flat, points.candidate, np.float32(scale),
            np.uint16(options.invalid_cost), cost[index],
        )  # fmt: skip
    return cost.transpose(1, 2, 0), flat  # label-major storage (stereo.sgm reads it so)


@numba.njit(cache=True, nogil=True)
def _maps(u2, v2, map_u, map_v):  # pragma: no cover - compiled
    """:func:`stereo.resample.warp`'s ``cv2.remap`` maps: float32 ``u2``, ``v2``, -1 where either is not finite."""
    rows, width = map_u.shape
    for r in range(rows):
        for c in range(width):
            u, v = u2[r, c], v2[r, c]
            if np.isfinite(u) and np.isfinite(v):
                map_u[r, c], map_v[r, c] = np.float32(u), np.float32(v)
            else:
                map_u[r, c], map_v[r, c] = np.float32(-1.0), np.float32(-1.0)


@numba.njit(cache=True, nogil=True)
def _zncc_cost(mean1, std1, mean2, square2, cross, flat, candidate, scale, invalid_cost, out):  # pragma: no cover
    """One label's ZNCC cost from the box-filtered moments, into ``out`` ``(H1, W)`` uint16.

    ``round(scale (1 - ZNCC))`` in float32, the variance of image 2's window and the
    correlation's denominator clamped as before (``>= 0``, ``>= 1e-12``); ``scale`` where the
    camera-1 window is flat, ``invalid_cost`` where the label is not a candidate.
    """
    rows, width = out.shape
    for r in range(rows):
        for c in range(width):
            if not candidate[r, c]:
                out[r, c] = invalid_cost
            elif flat[r, c]:
                out[r, c] = np.uint16(scale)
            else:
                out[r, c] = _zncc_value(mean1[r, c], std1[r, c], mean2[r, c], square2[r, c], cross[r, c], scale)


@numba.njit(cache=True, nogil=True, inline="always")
def _zncc_value(m1, s1, m2, square2, cross, scale):  # pragma: no cover - compiled
    """``round(scale (1 - ZNCC))`` of one window from its moments, float32, as uint16."""
    zero, one, tiny = np.float32(0.0), np.float32(1.0), np.float32(1e-12)
    variance = max(square2 - m2 * m2, zero)
    covariance = cross - m1 * m2
    zncc = covariance / np.sqrt(max(s1 * s1 * variance, tiny))
    value = np.rint(scale * (one - min(max(zncc, -one), one)))
    return np.uint16(min(max(value, zero), np.float32(2.0) * scale))


#: The smallest window :func:`_zncc_fused` serves: from 7 on ``cv2.boxFilter`` sums a row by a
#: running sum (3 and 5: a direct sum of the window, not reproduced here).
FUSED_WINDOW = 7


@numba.njit(cache=True, nogil=True)
def _reflect(i, n):  # pragma: no cover - compiled
    """``cv2.BORDER_REFLECT``'s index (``fedcba|abcdefgh|hgfedcb``) of ``i`` in ``0 .. n - 1``."""
    if n == 1:
        return 0
    while i < 0 or i >= n:
        i = -i - 1 if i < 0 else 2 * n - i - 1
    return i


@numba.njit(cache=True, nogil=True)
def _row_sums(gray1, warped, row, half, ring, slot, extended):  # pragma: no cover - compiled
    """The window's row sums of ``J``, ``J^2``, ``I J`` along image row ``row`` into ``ring[:, slot]``.

    As ``cv2.boxFilter`` sums a float32 row (its ``RowSum``): in float64 over the
    border-reflected row (``extended`` ``(3, W + window - 1)`` float32 scratch), the first
    window summed, then ``s += S[i + w] - S[i]``; the products in float32 as ``cv2.multiply``
    forms them.
    """
    width = warped.shape[1]
    window = 2 * half + 1
    for i in range(width + window - 1):
        j = _reflect(i - half, width)
        w = warped[row, j]
        extended[0, i], extended[1, i], extended[2, i] = w, w * w, gray1[row, j] * w
    a, b, c = 0.0, 0.0, 0.0
    for i in range(window):
        a += np.float64(extended[0, i])
        b += np.float64(extended[1, i])
        c += np.float64(extended[2, i])
    ring[0, slot, 0], ring[1, slot, 0], ring[2, slot, 0] = a, b, c
    for i in range(width - 1):
        a += np.float64(extended[0, i + window]) - np.float64(extended[0, i])
        b += np.float64(extended[1, i + window]) - np.float64(extended[1, i])
        c += np.float64(extended[2, i + window]) - np.float64(extended[2, i])
        ring[0, slot, i + 1], ring[1, slot, i + 1], ring[2, slot, i + 1] = a, b, c


@numba.njit(cache=True, nogil=True)
def _zncc_fused(
    gray1, warped, mean1, std1, flat, candidate, window, scale, invalid_cost, out, ring, sums
):  # pragma: no cover - compiled
    """One label's ZNCC cost into ``out`` ``(H1, W)``: ``cv2.multiply``, three ``cv2.boxFilter``, :func:`_zncc_cost`.

    The box sums as ``cv2.boxFilter`` (normalised, ``BORDER_REFLECT``) forms them for a
    window of at least 7: row sums (:func:`_row_sums`), then down the columns a running
    float64 sum over a ring of the last ``window`` rows' sums (``s0 = SUM + new``, the mean
    ``float32(s0 / w^2)``, ``SUM = s0 - oldest``: its ``ColumnSum``), so the moments are bitwise
    the filter's (``tests/stereo/test_cost.py``) and the cost is :func:`_zncc_value`'s. One
    pass over the image, no ``(H, W)`` temporaries. ``ring`` ``(3, window, W)``, ``sums``
    ``(3, W)`` float64 scratch.
    """
    height, width = warped.shape
    half = window // 2
    factor = 1.0 / (window * window)
    extended = np.empty((3, width + window - 1), np.float32)
    sums[:] = 0.0
    for t in range(window - 1):  # the rows above the first one's window, and its first rows
        _row_sums(gray1, warped, _reflect(t - half, height), half, ring, t % window, extended)
        for k in range(3):
            for i in range(width):
                sums[k, i] += ring[k, t % window, i]
    for r in range(height):
        t = r + window - 1
        new, old = t % window, (t + 1) % window
        _row_sums(gray1, warped, _reflect(t - half, height), half, ring, new, extended)
        for i in range(width):
            s0 = sums[0, i] + ring[0, new, i]
            s1 = sums[1, i] + ring[1, new, i]
            s2 = sums[2, i] + ring[2, new, i]
            sums[0, i], sums[1, i], sums[2, i] = s0 - ring[0, old, i], s1 - ring[1, old, i], s2 - ring[2, old, i]
            m2, square2, cross = np.float32(s0 * factor), np.float32(s1 * factor), np.float32(s2 * factor)
            value = _zncc_value(mean1[r, i], std1[r, i], m2, square2, cross, scale)
            value = np.uint16(scale) if flat[r, i] else value
            out[r, i] = value if candidate[r, i] else invalid_cost
