"""The search range: a depth range, the candidate columns it gives, and the matcher's labels.

* :func:`depth_range` - the default depth range ``(z_min, z_max)`` of a pair (metres, ``z_k``
  of camera 1) from sparse matches: ORB and SIFT keypoints of both images matched by OpenCV,
  kept where they lie on the epipolar curve of their camera-1 point (Eq. 14, within
  ``sparse_curve_px``), triangulated by Eq. 11, the percentiles of their depths widened by the
  margin. Never from the ground truth.
* :func:`column_range` - per camera-1 pixel, the columns ``u2`` of camera 2 whose curve point
  is a candidate for that depth range (``(H1, W)`` lo, hi; NaN where there is none).
* :func:`base_columns` - a smooth base column of camera 2 per camera-1 column, and
  :func:`labels` - the label set ``d`` (``u2 = base + d``) covering every pixel's range, one
  label per ``label_step`` pixels.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from core.colour import srgb_from_linear
from pushbroom import PushbroomCamera, curve_at, structure_from_correspondence

from .pair import StereoError, StereoPair
from .resample import Curves, CurveTable
from .tolerances import MATCHER, MatcherOptions

logger = logging.getLogger(__package__)


def _gray8(gray_linear: np.ndarray) -> np.ndarray:
    return np.round(255.0 * srgb_from_linear(gray_linear)).astype(np.uint8)


def sparse_matches(pair: StereoPair, options: MatcherOptions = MATCHER) -> np.ndarray:
    """ORB and SIFT matches of the pair on their epipolar curves: ``(N, 4)`` float64 ``u1, v1, u2, v2`` px.

    ORB: mutual best Hamming matches (``crossCheck``); SIFT: Lowe's ratio test. Both kept where
    ``|v2 - curve(u1, v1; u2)|`` is at most ``options.sparse_curve_px`` and the curve point is
    real (not fake structure).
    """
    images = [_gray8(pair.gray(k)) for k in (0, 1)]
    p1, p2 = [np.zeros((0, 2))], [np.zeros((0, 2))]
    orb = cv2.ORB_create(nfeatures=options.orb_features)
    (keys1, desc1), (keys2, desc2) = (orb.detectAndCompute(image, None) for image in images)
    if desc1 is not None and desc2 is not None:
        for m in cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(desc1, desc2):
            p1.append(np.array([keys1[m.queryIdx].pt]))
            p2.append(np.array([keys2[m.trainIdx].pt]))
    sift = cv2.SIFT_create(nfeatures=options.orb_features)
    (keys1, desc1), (keys2, desc2) = (sift.detectAndCompute(image, None) for image in images)
    if desc1 is not None and desc2 is not None and len(desc2) >= 2:
        for pair_ in cv2.BFMatcher(cv2.NORM_L2).knnMatch(desc1, desc2, k=2):
            if len(pair_) == 2 and pair_[0].distance < options.sift_ratio * pair_[1].distance:
                p1.append(np.array([keys1[pair_[0].queryIdx].pt]))
                p2.append(np.array([keys2[pair_[0].trainIdx].pt]))
    p1, p2 = np.concatenate(p1).astype(np.float64), np.concatenate(p2).astype(np.float64)
    if not len(p1):
        return np.zeros((0, 4))
    cam1, cam2 = pair.cameras
    v_curve, fake = curve_at(cam1, cam2, p1[:, 0], p1[:, 1], p2[:, 0])
    keep = ~fake & (np.abs(p2[:, 1] - v_curve) <= options.sparse_curve_px)
    return np.column_stack([p1[keep], p2[keep]])


def depth_range(pair: StereoPair, options: MatcherOptions = MATCHER) -> tuple[float, float]:
    """The default depth range ``(z_min, z_max)`` of camera 1 (metres) from sparse matches.

    Raises
    ------
    StereoError
        when fewer than ``options.min_sparse_matches`` matches survive (pass a depth range).
    """
    matches = sparse_matches(pair, options)
    cam1, cam2 = pair.cameras
    depths = np.zeros(0)
    if len(matches):
        result = structure_from_correspondence(cam1, cam2, *matches.T)
        real = ~result.degenerate & (result.depth1 > 0) & (result.depth2 > 0)
        depths = result.depth1[real]
    if len(depths) < options.min_sparse_matches:
        raise StereoError(
            f"{pair.folder}: depth_range: only {len(depths)} sparse matches on the epipolar curves "
            f"(need {options.min_sparse_matches}); give the depth range (--depth-range Z_MIN Z_MAX)"
        )
    low, high = np.percentile(depths, options.depth_percentiles)
    z_min, z_max = float(low) / options.depth_margins[0], float(high) * options.depth_margins[1]
    logger.info(f"stereo: {pair.name}: depth range {z_min:.3g} .. {z_max:.3g} m from {len(depths)} sparse matches")
    return z_min, z_max


def check_depth_range(value, where: str = "depth_range") -> tuple[float, float]:
    """``(z_min, z_max)`` as floats with ``0 < z_min < z_max`` finite; StereoError otherwise."""
    try:
        z_min, z_max = (float(x) for x in value)
    except (TypeError, ValueError):
        raise StereoError(f"{where}: expected (z_min, z_max) in metres, got {value!r}") from None
    if not (np.isfinite(z_min) and np.isfinite(z_max) and 0 < z_min < z_max):
        raise StereoError(f"{where}: expected 0 < z_min < z_max (metres), got ({z_min}, {z_max})")
    return z_min, z_max


def camera_column_range(
    cam1: PushbroomCamera,
    cam2: PushbroomCamera,
    depth_range,
    step: float = MATCHER.range_step,
    rows=None,
    columns=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per camera-1 pixel, the lowest and highest column ``u2`` of camera 2 with a candidate.

    The curves are sampled every ``step`` pixels over all of camera 2's columns
    (``u2 = u1 + d`` for ``d`` in ``[-W, W]``, camera 2's frames from a
    :class:`stereo.resample.CurveTable`); the range is widened by ``step`` on both sides (the
    first and last candidate lie within a step of a sample). ``(H1, W)`` float64 (``(R,
    W)`` for a subset ``rows`` of camera 1's rows, ``(H1, C)`` for a subset ``columns``), NaN
    where no sample is a candidate.
    """
    curves = Curves(cam1, cam2, check_depth_range(depth_range), rows, columns)
    width = cam2.width
    offsets = np.arange(-cam1.width, width + step, step)
    table = CurveTable(curves, offsets.min(), offsets.max(), MATCHER.table_spacing)
    lo, hi = table.column_range(offsets)
    found = np.isfinite(lo)
    lo = np.where(found, np.maximum(lo - step, -0.5), np.nan)
    hi = np.where(found, np.minimum(hi + step, width - 0.5), np.nan)
    return lo, hi


def column_range(
    pair: StereoPair, depth_range=None, options: MatcherOptions = MATCHER
) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` ``(H1, W)`` float64: the candidate columns ``u2`` of each camera-1 pixel.

    ``depth_range`` None: :func:`depth_range` of the pair (sparse matches).
    """
    if depth_range is None:
        depth_range = globals()["depth_range"](pair, options)
    return camera_column_range(*pair.cameras, depth_range, options.range_step)


def base_columns(lo: np.ndarray, hi: np.ndarray, degree: int = 3, columns=None, width: int | None = None) -> np.ndarray:
    """A smooth base column ``b(u1)`` of camera 2 per camera-1 column: ``(W,)`` float64, pixels.

    The per-column median of the candidate ranges' middles ``(lo + hi) / 2``, fitted by a
    polynomial of ``degree`` in ``u1``. Labels are offsets from it (``u2 = b(u1) + d``), so that
    image 2 resampled at one label is stretched along ``u`` as the pair's motion stretches it
    (a camera 2 that turns faster sees a column of camera 1 over fewer columns), and the label
    count is the widest column's range, not the whole image's. ``columns`` ``(C,)``: the
    camera-1 columns of ``lo``'s columns (default ``0 .. C - 1``), ``width`` the image's (the
    polynomial's ``u1`` is scaled by it; default ``C``).
    """
    count = lo.shape[1]
    columns = np.arange(count, dtype=np.float64) if columns is None else np.asarray(columns, dtype=np.float64)
    width = count if width is None else int(width)
    if not np.isfinite(lo).any():
        raise StereoError("labels: no pixel of camera 1 has a candidate in camera 2 for this depth range")
    known_columns = np.isfinite(lo).any(axis=0)
    middle = np.full(count, np.nan)
    middle[known_columns] = np.nanmedian(0.5 * (lo[:, known_columns] + hi[:, known_columns]), axis=0)
    known = np.isfinite(middle)
    if known.sum() <= degree:
        return columns + float(np.nanmedian(middle - columns))
    scaled = 2.0 * columns / max(width - 1, 1) - 1.0
    coefficients = np.polynomial.polynomial.polyfit(scaled[known], middle[known], degree)
    return np.polynomial.polynomial.polyval(scaled, coefficients)


def labels(lo: np.ndarray, hi: np.ndarray, step: float = 1.0, base: np.ndarray | None = None) -> np.ndarray:
    """The labels ``d`` (pixels, ``u2 = base(u1) + d``) covering every pixel's ``[lo, hi]``: ``(D,)`` float64.

    ``lo``, ``hi`` are ``(H, W)`` (:func:`column_range`); ``base`` ``(W,)`` (default ``u1``, so
    ``u2 = u1 + d``); the labels run over multiples of ``step`` from the lowest ``lo - base`` to
    the highest ``hi - base``.
    """
    base = np.arange(lo.shape[1], dtype=np.float64) if base is None else np.asarray(base, dtype=np.float64)
    if base.shape != (lo.shape[1],):
        raise ValueError(f"base: expected one column per column of lo, ({lo.shape[1]},), got {base.shape}")
    if not np.isfinite(lo).any():
        raise StereoError("labels: no pixel of camera 1 has a candidate in camera 2 for this depth range")
    d_lo = np.nanmin(lo - base[None, :])
    d_hi = np.nanmax(hi - base[None, :])
    first, last = np.floor(d_lo / step), np.ceil(d_hi / step)
    return np.arange(first, last + 1) * step
