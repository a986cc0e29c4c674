"""The curve matcher: dense correspondence of a pushbroom pair along its exact epipolar curves.

For each pixel ``(u1, v1)`` of camera 1 the candidates are the points of its epipolar curve in
camera 2 at the columns ``u2 = u1 + d`` over the labels ``d`` (:mod:`stereo.labels`, from a
depth range), with ``v2`` from Eq. 14 (:mod:`stereo.resample`); fake structure, points off the
detector or the time range and depths outside the range are never candidates. The cost is a
windowed ZNCC (:mod:`stereo.cost`), aggregated semi-globally over 8 (or 4) paths
(:mod:`stereo.sgm`), the winner refined to a fraction of a label by a parabola; ``v2`` of the
refined ``u2`` is the curve's (:func:`pushbroom.curve_at`). The same is run from camera 2 to
camera 1, and a pixel whose match does not come back within ``lr_tolerance`` pixels is
invalid (occluded or mismatched), as is a pixel without candidates: invalid pixels are marked,
never guessed. Parameters: :class:`stereo.tolerances.MatcherOptions` (docs/stereo-matcher.md).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from pushbroom import PushbroomCamera, curve_at

from . import labels as label_range
from .cost import cost_volume
from .estimate import Estimate
from .pair import StereoPair
from .resample import Curves
from .sgm import aggregate, winner
from .tolerances import MATCHER, MatcherOptions

logger = logging.getLogger(__package__)


@dataclass(frozen=True)
class OneWay:
    """A one-directional match from camera ``a`` to camera ``b``: ``(H_a, W)`` arrays.

    ``u``, ``v``: the match in camera ``b`` (NaN where none); ``found``: a candidate won;
    ``confidence`` in [0, 1]; ``flat``: textureless window; ``labels``: the label set; ``seconds``.
    """

    u: np.ndarray
    v: np.ndarray
    found: np.ndarray
    confidence: np.ndarray
    flat: np.ndarray
    labels: np.ndarray
    seconds: dict


def match_one_way(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    options: MatcherOptions = MATCHER,
) -> OneWay:
    """Match every pixel of camera ``a`` along its curve in camera ``b`` (no left-right check).

    ``gray_a`` ``(H_a, W)``, ``gray_b`` ``(H_b, W)`` float32 luminance; ``depth_range`` in metres
    of camera ``a``'s ``z_k``.
    """
    seconds = {}
    start = time.perf_counter()
    lo, hi = label_range.camera_column_range(cam_a, cam_b, depth_range, options.range_step)
    height, width = gray_a.shape
    if not np.isfinite(lo).any():  # nothing to search: every pixel invalid, none guessed
        logger.warning(
            f"stereo: no pixel has a candidate for the depth range {depth_range[0]:.3g} .. {depth_range[1]:.3g} m"
        )
        nothing = np.full((height, width), np.nan)
        return OneWay(
            nothing,
            nothing,
            np.zeros((height, width), bool),
            np.zeros((height, width), np.float32),
            np.zeros((height, width), bool),
            np.zeros(0),
            {},
        )
    base = label_range.base_columns(lo, hi)
    labels = label_range.labels(lo, hi, options.label_step, base)
    seconds["labels"] = time.perf_counter() - start
    start = time.perf_counter()
    curves = Curves(cam_a, cam_b, depth_range)
    cost, flat = cost_volume(gray_a, gray_b, curves, labels, options, base)
    seconds["cost"] = time.perf_counter() - start
    start = time.perf_counter()
    total = aggregate(cost, options.p1, options.p2, options.paths)
    seconds["sgm"] = time.perf_counter() - start
    start = time.perf_counter()
    invalid = cost == options.invalid_cost
    del cost
    label, confidence, _ = winner(total, invalid)
    del total, invalid
    found = np.isfinite(label)
    step = options.label_step
    d = labels[0] + np.where(found, label, 0.0) * step
    rows, columns = np.mgrid[0:height, 0:width].astype(np.float64)
    u = np.where(found, base[None, :] + d, np.nan)
    v = np.full(u.shape, np.nan)
    if found.any():
        v_curve, fake = curve_at(cam_a, cam_b, columns[found], rows[found], u[found])
        v[found] = np.where(fake, np.nan, v_curve)
    found &= np.isfinite(v) & cam_b.on_detector(v) & cam_b.in_time(u)
    u[~found], v[~found] = np.nan, np.nan
    seconds["winner"] = time.perf_counter() - start
    return OneWay(u, v, found, np.where(found, confidence, 0.0).astype(np.float32), flat, labels, seconds)


def left_right(forward: OneWay, backward: OneWay, tolerance: float) -> np.ndarray:
    """``(H1, W)`` bool: the camera 2 -> 1 match at the (nearest pixel of the) forward match returns home."""
    height, width = forward.u.shape
    rows, columns = np.mgrid[0:height, 0:width]
    ok = forward.found.copy()
    r2 = np.clip(np.rint(np.nan_to_num(forward.v)), 0, backward.u.shape[0] - 1).astype(int)
    c2 = np.clip(np.rint(np.nan_to_num(forward.u)), 0, backward.u.shape[1] - 1).astype(int)
    back_u, back_v = backward.u[r2, c2], backward.v[r2, c2]
    with np.errstate(invalid="ignore"):
        ok &= backward.found[r2, c2] & (np.hypot(back_u - columns, back_v - rows) <= tolerance)
    return ok


def match(pair: StereoPair, *, depth_range=None, options: MatcherOptions | None = None) -> Estimate:
    """The curve matcher on ``pair``: an :class:`Estimate` per pixel of camera 1.

    ``depth_range``: ``(z_min, z_max)`` metres of camera 1's ``z_k``; None: from the pair's
    sparse matches (:func:`stereo.labels.depth_range`), never from the ground truth.
    ``options``: :class:`MatcherOptions` (None: :data:`stereo.tolerances.MATCHER`).
    """
    options = MATCHER if options is None else options
    if depth_range is None:
        depth_range = label_range.depth_range(pair, options)
    depth_range = label_range.check_depth_range(depth_range)
    cam1, cam2 = pair.cameras
    gray1, gray2 = pair.gray(0), pair.gray(1)
    start = time.perf_counter()
    forward = match_one_way(gray1, gray2, cam1, cam2, depth_range, options)
    backward = match_one_way(gray2, gray1, cam2, cam1, depth_range, options)
    valid = left_right(forward, backward, options.lr_tolerance)
    valid &= forward.confidence >= options.min_confidence
    confidence = np.where(valid, forward.confidence, 0.0).astype(np.float32)
    logger.info(
        f"stereo: {pair.name}: curve matcher {pair.shape[0]} x {pair.shape[1]}, {len(forward.labels)} + "
        f"{len(backward.labels)} labels, depth {depth_range[0]:.3g} .. {depth_range[1]:.3g} m, "
        f"{100 * valid.mean():.1f} % valid, {time.perf_counter() - start:.1f} s"
    )
    return Estimate(np.where(valid, forward.u, np.nan), np.where(valid, forward.v, np.nan), valid, confidence)
