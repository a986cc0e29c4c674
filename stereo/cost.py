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
    zero, one, tiny = np.float32(0.0), np.float32(1.0), np.float32(1e-12)
    top = np.float32(2.0) * scale
    for r in range(rows):
        for c in range(width):
            if not candidate[r, c]:
                out[r, c] = invalid_cost
            elif flat[r, c]:
                out[r, c] = np.uint16(scale)
            else:
                m2 = mean2[r, c]
                variance = max(square2[r, c] - m2 * m2, zero)
                covariance = cross[r, c] - mean1[r, c] * m2
                s1 = std1[r, c]
                zncc = covariance / np.sqrt(max(s1 * s1 * variance, tiny))
                value = np.rint(scale * (one - min(max(zncc, -one), one)))
                out[r, c] = np.uint16(min(max(value, zero), top))
