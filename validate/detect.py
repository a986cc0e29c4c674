r"""Find each feature's marker in a panorama by its hue: id from the colour, sub-pixel centroid.

This is independent of the sidecar's answer: it reads only the pixels and the markers'
*looks* (their colours), never the stored positions.

Method, per marker colour ``m`` (linear RGB):

1. Seeds: pixels whose hue is within ``hue_tolerance`` of ``m``'s hue, with saturation
   ``(max - min) / max`` above ``min_saturation`` and value above ``min_value``, all of the
   sRGB-encoded colour (the palette's hues are evenly spaced there, not in linear RGB). The scene's
   environment is low in saturation (docs/INTERFACES.md), so only markers seed.
2. Each 8-connected group of seeds is one blob; its support is the group grown by
   ``grow`` pixels (the antialiased rim, where the marker covers part of the pixel).
3. Coverage ``alpha`` of each support pixel, in linear RGB (antialiasing averages radiance):
   the pixel is ``alpha m + (1 - alpha) b``. Taking out the grey component (``C(x) = x -
   mean(x)``) removes the brightness of the low-saturation background, and ``b``'s remaining
   chroma is estimated as the median over a ring around the support, so
   ``alpha = C(c - b) . C(m - b) / |C(m - b)|^2``, clipped to ``[0, 1]``.
4. The centroid is the ``alpha``-weighted mean of the pixel centres ``(u, v) = (col, row)``
   (CONVENTIONS: pixel centres at integers).

A marker sphere's image is not a disc under multiperspective projection, but its centroid
is its centre's projection to well under 0.1 px at the sizes used (docs/INTERFACES.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from core.colour import srgb_from_linear
from scenes.hues import (
    HUE_TOLERANCE_FRACTION,
    MAX_HUE_TOLERANCE,
    SEED_MIN_SATURATION,
    SEED_MIN_VALUE,
    hsv_of,
    hue_distance,
)

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Detection:
    """One blob of one marker colour in one panorama.

    Attributes
    ----------
    feature_id : int        id of the feature whose marker has this colour
    u, v : float            centroid, pixels (column, row; pixel centres at integers)
    area : float            sum of coverage, pixels (a marker's image area)
    seeds : int             number of fully-coloured seed pixels
    touches_border : bool   the support reaches the image edge: the marker may be cut off
    """

    feature_id: int
    u: float
    v: float
    area: float
    seeds: int
    touches_border: bool


def hue_degrees(rgb: np.ndarray) -> np.ndarray:
    """Hue in degrees ``[0, 360)`` of RGB ``(..., 3)`` (the HSV hexcone; grey gives 0: :func:`scenes.hues.hsv_of`)."""
    return hsv_of(rgb)[0]


def _chroma(x: np.ndarray) -> np.ndarray:
    return x - x.mean(axis=-1, keepdims=True)


def detect_markers(
    linear: np.ndarray,
    markers: Sequence[tuple[int, ArrayLike]],
    *,
    hue_tolerance: float | None = None,
    min_saturation: float = SEED_MIN_SATURATION,
    min_value: float = SEED_MIN_VALUE,
    grow: int = 1,
    min_seeds: int = 1,
) -> list[Detection]:
    """Every blob of every marker colour in a linear RGB panorama.

    Parameters
    ----------
    linear : (H, W, 3) float
        Linear RGB in ``[0, 1]`` (``validate.images.read_panorama``'s second value).
    markers : sequence of (feature_id, rgb)
        Each feature's marker colour, linear RGB ``(3,)``, fully saturated. Colours of
        different features must differ in hue.
    hue_tolerance : float, optional
        Degrees; default: 0.4 x the smallest hue difference between two markers, at most 20.
    min_saturation, min_value : float
        Seed thresholds (HSV saturation, value) on the sRGB-encoded image (defaults: 0.6, 0.2,
        :mod:`scenes.hues`, which measures a scene's colours against them to choose hues).
    grow : int
        Pixels by which a seed group is grown to take in its antialiased rim.
    min_seeds : int
        Blobs with fewer seed pixels are ignored.

    Returns
    -------
    list of Detection
        Sorted by feature id, then by ``u``. A feature may have 0 blobs (not visible) or
        more than 1 (seen twice by a turning camera, or split by an occluder).
    """
    linear = np.asarray(linear, dtype=np.float64)
    if linear.ndim != 3 or linear.shape[2] != 3:
        raise ValueError(f"linear: expected an (H, W, 3) RGB image, got shape {linear.shape}")
    markers = [(int(feature_id), np.asarray(rgb, dtype=np.float64)) for feature_id, rgb in markers]
    for feature_id, rgb in markers:
        if rgb.shape != (3,) or np.ptp(rgb) <= 0:
            raise ValueError(f"markers: feature {feature_id}: expected a saturated RGB colour (3,), got {rgb.tolist()}")
    hues = np.array([hue_degrees(srgb_from_linear(rgb)) for _, rgb in markers])
    separations = [hue_distance(hues[a], hues[b]) for a in range(len(hues)) for b in range(a + 1, len(hues))]
    if separations and min(separations) <= 0:
        raise ValueError(f"markers: two markers share a hue ({hues.tolist()} degrees): ids would be ambiguous")
    if hue_tolerance is None:
        hue_tolerance = min([MAX_HUE_TOLERANCE] + [HUE_TOLERANCE_FRACTION * s for s in separations])
    elif not hue_tolerance > 0:
        raise ValueError(f"hue_tolerance: expected degrees > 0, got {hue_tolerance!r}")

    height, width = linear.shape[:2]
    pixel_hue, saturation, top = hsv_of(srgb_from_linear(linear))  # the rule scenes.hues measures scenes with
    saturated = (saturation >= min_saturation) & (top >= min_value)
    kernel = np.ones((3, 3), np.uint8)
    rows, cols = np.mgrid[0:height, 0:width]
    chroma = _chroma(linear)
    detections = []
    for (feature_id, rgb), hue in zip(markers, hues, strict=True):
        seeds = (saturated & (hue_distance(pixel_hue, hue) <= hue_tolerance)).astype(np.uint8)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(seeds, connectivity=8)
        for label in range(1, count):
            n_seeds = int(stats[label, cv2.CC_STAT_AREA])
            if n_seeds < min_seeds:
                continue
            # Work in a window around the blob: support (grown) and a ring beyond it.
            x0, y0 = stats[label, cv2.CC_STAT_LEFT], stats[label, cv2.CC_STAT_TOP]
            x1 = x0 + stats[label, cv2.CC_STAT_WIDTH]
            y1 = y0 + stats[label, cv2.CC_STAT_HEIGHT]
            pad = grow + 3
            wx0, wy0 = max(0, x0 - pad), max(0, y0 - pad)
            wx1, wy1 = min(width, x1 + pad), min(height, y1 + pad)
            blob = (labels[wy0:wy1, wx0:wx1] == label).astype(np.uint8)
            support = cv2.dilate(blob, kernel, iterations=grow).astype(bool)
            ring = cv2.dilate(blob, kernel, iterations=grow + 2).astype(bool) & ~support
            window = chroma[wy0:wy1, wx0:wx1]
            background = np.median(window[ring], axis=0) if np.any(ring) else np.zeros(3)
            direction = _chroma(rgb) - background
            alpha = (window - background) @ direction / float(direction @ direction)
            alpha = np.where(support, np.clip(alpha, 0.0, 1.0), 0.0)
            area = float(alpha.sum())
            if area <= 0:
                continue
            u = float((alpha * cols[wy0:wy1, wx0:wx1]).sum() / area)
            v = float((alpha * rows[wy0:wy1, wx0:wx1]).sum() / area)
            touches = bool(
                (support[:, 0].any() and wx0 == 0)
                or (support[:, -1].any() and wx1 == width)
                or (support[0, :].any() and wy0 == 0)
                or (support[-1, :].any() and wy1 == height)
            )
            detections.append(Detection(feature_id, u, v, area, n_seeds, touches))
    detections.sort(key=lambda d: (d.feature_id, d.u))
    return detections
