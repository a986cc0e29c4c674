"""The curve matcher: dense correspondence of a pushbroom pair along its exact epipolar curves.

For each pixel ``(u1, v1)`` of camera 1 the candidates are the points of its epipolar curve in
camera 2 at the columns ``u2 = u1 + d`` over the labels ``d`` (:mod:`stereo.labels`, from a
depth range), with ``v2`` from Eq. 14 (:mod:`stereo.resample`); fake structure, points off the
detector or the time range and depths outside the range are never candidates. The cost is a
windowed ZNCC (:mod:`stereo.cost`), aggregated semi-globally over 8 (or 4) paths
(:mod:`stereo.sgm`), the winner refined to a fraction of a label by a parabola; ``v2`` of the
refined ``u2`` is the curve's (the curve table, within 1e-4 px of :func:`pushbroom.curve_at`).
The same is run from camera 2 to camera 1.
The first pass is coarse (every other row and column, ``first_stride``); refinement
passes then search a few labels either side of the pass before's left-right-checked matches,
smoothed and filled by a local plane (:func:`smooth_offsets`), at every pixel, so that image 2
resampled at one label follows the surface's slant across the window. Last, slanted windows
(:func:`slanted`, :mod:`stereo.patchmatch`: a plane per pixel, searched in place and spread
from neighbour to neighbour) repair where the smoothed estimate could not follow the surface;
a pixel is valid where the last pass's or the slanted answer passes the left-right check
(:func:`_with_slanted`), or where camera 2's window, under the slanted answer's plane carried
back to it, matches as well as camera 2's own answer there (:mod:`stereo.carried`: the check
failed on camera 2's mistake, not camera 1's). A pixel whose final match does not come
back within ``lr_tolerance`` pixels (of the coarser image, where one camera sees the
surface compressed: :func:`left_right`) and is not so confirmed is invalid (occluded or
mismatched), as is a pixel without candidates or whose best label is the edge of its search:
invalid pixels are marked, never guessed. Parameters: :class:`stereo.tolerances.MatcherOptions`
(docs/stereo-matcher.md).

The two directions of each pass are independent until their left-right check, so
:func:`match` runs them on two threads where it may (``jobs``): the compiled steps release
the GIL, and the answer is the same bit for bit (each thread seeds its own generator).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial

import cv2
import numpy as np

from core import machine
from pushbroom import PushbroomCamera

from . import labels as label_range
from .carried import Planes, confirmed, hidden
from .cost import cost_volume
from .estimate import Estimate
from .pair import StereoPair
from .patchmatch import patchmatch, search_table
from .resample import Curves, CurveTable
from .sgm import aggregate, winner
from .tolerances import MATCHER, PM_COST_FLOOR, MatcherOptions

logger = logging.getLogger(__package__)


@dataclass(frozen=True)
class OneWay:
    """A one-directional match from camera ``a`` to camera ``b``: ``(H_a / stride, W / stride)`` arrays.

    The grid is camera ``a``'s pixels ``(stride i, stride j)``: every pixel at ``stride`` 1,
    every other row and column in the coarse first pass. ``u``, ``v``: the match in camera
    ``b`` (its full-resolution pixels; NaN where none); ``found``: a candidate won;
    ``confidence`` in [0, 1]; ``flat``: textureless window; ``labels``: how many labels;
    ``seconds``: time per stage; ``planes``: the slanted search's answers behind ``u``
    (:func:`slanted`; None for a pass's own match).
    """

    u: np.ndarray
    v: np.ndarray
    found: np.ndarray
    confidence: np.ndarray
    flat: np.ndarray
    labels: int
    seconds: dict
    stride: int = 1
    planes: Planes | None = None

    @property
    def columns(self) -> np.ndarray:
        """``(1, W / stride)`` float64: camera ``a``'s column of each grid column."""
        return (self.stride * np.arange(self.u.shape[1], dtype=np.float64))[None, :]


def _nothing(shape, seconds, stride) -> OneWay:
    nothing = np.full(shape, np.nan)
    empty = np.zeros(shape, bool)
    return OneWay(nothing, nothing, empty, np.zeros(shape, np.float32), empty, 0, seconds, stride)


def _decimated(gray: np.ndarray, stride: int) -> np.ndarray:
    """``gray`` low-passed for sampling every ``stride``-th pixel (Gaussian, sigma ``stride / 2``)."""
    if stride == 1:
        return gray
    return cv2.GaussianBlur(gray, (0, 0), 0.5 * stride, borderType=cv2.BORDER_REFLECT)


def match_one_way(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    options: MatcherOptions = MATCHER,
    around: np.ndarray | None = None,
    stride: int = 1,
) -> OneWay:
    """Match every pixel of camera ``a`` along its curve in camera ``b`` (no left-right check).

    ``gray_a`` ``(H_a, W)``, ``gray_b`` ``(H_b, W)`` float32 luminance; ``depth_range`` in metres
    of camera ``a``'s ``z_k``. ``around`` None: the whole range, labels ``u_b = base(u_a) + d``
    with one base column per column (:func:`stereo.labels.base_columns`). ``around`` ``(H_a,
    W)``: an earlier estimate of ``u_b - u_a`` per pixel (finite everywhere); the labels are
    ``u_b = u_a + around + l step`` for ``|l| <= refine_radius``, so that image ``b`` resampled
    at one label follows the estimated surface (its slant) across the window.

    ``stride`` > 1 (only without ``around``): match every ``stride``-th row and column of
    camera ``a`` only, both images low-passed first (:func:`_decimated`), labels ``stride``
    times ``first_label_step`` apart and the window ``stride`` times wider in pixels of ``a``:
    the coarse first pass, ``stride**3`` times fewer cells, whose job is to land within
    ``refine_radius`` of the truth.
    """
    seconds = {}
    start = time.perf_counter()
    if around is not None and stride != 1:
        raise ValueError(f"stride: a refinement (around given) runs at every pixel, got stride {stride}")
    gray_a, gray_b = _decimated(gray_a, stride), _decimated(gray_b, stride)
    gray_a = np.ascontiguousarray(gray_a[::stride, ::stride])
    height, width = gray_a.shape
    step = options.label_step if around is not None else options.first_label_step * stride
    columns = (stride * np.arange(width, dtype=np.float64))[None, :]
    grid_rows = stride * np.arange(height, dtype=np.float64)
    curves = Curves(cam_a, cam_b, depth_range, rows=grid_rows, columns=columns[0])
    if around is None:
        # every range_rows-th row and the last: the label set only needs the extremes, which
        # change smoothly with the row (the margin of a step covers the rows in between)
        full_height = cam_a.height
        rows = np.unique(np.r_[np.arange(0, full_height, options.range_rows), full_height - 1])
        lo, hi = label_range.camera_column_range(cam_a, cam_b, depth_range, options.range_step, rows, columns[0])
        if not np.isfinite(lo).any():  # nothing to search: every pixel invalid, none guessed
            logger.warning(
                f"stereo: no pixel has a candidate for the depth range {depth_range[0]:.3g} .. {depth_range[1]:.3g} m"
            )
            return _nothing((height, width), seconds, stride)
        base = label_range.base_columns(lo, hi, columns=columns[0], width=cam_a.width)
        labels = label_range.labels(lo, hi, step, base)
        count = len(labels)
        offset = base - columns[0]  # u2 = u_a + offset + d
        table = CurveTable(curves, offset.min() + labels[0], offset.max() + labels[-1], options.table_spacing)

        def points_at(index):
            return table.at(offset + labels[index])  # one offset per column

        def column_of(label):
            return base[None, :] + labels[0] + label * step

    else:
        radius = int(options.refine_radius)
        centre = np.asarray(around, dtype=np.float64)
        table = CurveTable(curves, centre.min() - radius * step, centre.max() + radius * step, options.table_spacing)

        points_at = table.sweep(centre, step, -radius, 2 * radius + 1)  # label index -> its curve points

        def column_of(label):
            return columns + centre + (label - radius) * step

        count = 2 * radius + 1
    seconds["labels"] = time.perf_counter() - start
    start = time.perf_counter()
    cost, flat = cost_volume(gray_a, gray_b, points_at, count, options)
    seconds["cost"] = time.perf_counter() - start
    start = time.perf_counter()
    invalid = cost == options.invalid_cost
    total = aggregate(cost, options.p1, options.p2, options.paths)
    del cost
    seconds["sgm"] = time.perf_counter() - start
    start = time.perf_counter()
    label, confidence, best, interior = winner(total, invalid)
    del total, invalid
    edge = np.isfinite(label) & ~interior
    if edge.any():  # beside a label whose curve point is no real point, nothing is cut off
        interior = interior | _uncut_both_sides(table, column_of, columns, best, edge, count)
    found = np.isfinite(label) & interior
    u = np.where(found, column_of(np.where(found, label, 0.0)), np.nan)
    v = np.full(u.shape, np.nan)
    if found.any():  # v of the refined u from the curve table (within 1e-4 px of pushbroom.curve_at)
        at = table.at(np.where(found, u - columns, table.delta_range[0]))
        v = np.where(found & (at.depth1 > 0) & (at.depth2 > 0), at.v2, np.nan)
    found &= np.isfinite(v) & cam_b.on_detector(v) & cam_b.in_time(u)
    u[~found], v[~found] = np.nan, np.nan
    seconds["winner"] = time.perf_counter() - start
    return OneWay(u, v, found, np.where(found, confidence, 0.0).astype(np.float32), flat, count, seconds, stride)


def _normalised_convolution(offset, weight, sigma: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian-weighted local fit of ``offset`` where ``weight`` is 1: ``(estimate, weight sum)``, ``(H, W)`` float64.

    ``order`` 0: the weighted mean (Knutsson's normalised convolution); 1: the weighted
    least-squares plane ``a + b x + c y`` about each pixel, evaluated there, so that a slanted
    surface (fig4a's floor: the offset changes by up to 2 px a row) is filled into a hole as a
    slant, not as the mean of its rim. Where the plane is ill-posed (the weights on a line, or
    too few) the mean is used. NaN where the weight sum is below 1e-3. For ``sigma`` above 4 px
    the weighted sums are averaged over ``sigma / 4``-pixel blocks first and the fit made on
    that grid (a Gaussian that wide does not see the blocks), then interpolated back. The plane's
    sums, its solution and the interpolation are compiled loops (:mod:`stereo.fill`, the same
    operations as the NumPy expressions of the mean's case, bitwise the same results).
    """
    from . import fill  # the compiled loops (imported here: this function is their only user)

    height, width = offset.shape
    factor = max(1, int(sigma // 4))
    weight = weight.astype(np.float64)
    small = (-(-width // factor), -(-height // factor))
    if order == 1:
        terms = np.empty((9, height, width))
        fill.plane_terms(np.asarray(offset, dtype=np.float64), weight, float(sigma), terms)
    else:
        terms = np.stack([weight, weight * offset.astype(np.float64)])
    if factor > 1:  # block means (INTER_AREA), the grid's own coordinates below
        terms = np.stack([cv2.resize(t, small, interpolation=cv2.INTER_AREA) for t in terms])
        rows = (factor * np.arange(small[1])[:, None] + (factor - 1) / 2) / sigma * np.ones((1, small[0]))
        columns = (factor * np.arange(small[0])[None, :] + (factor - 1) / 2) / sigma * np.ones((small[1], 1))
    elif order == 1:
        rows, columns = np.mgrid[0:height, 0:width].astype(np.float64) / sigma
    blurred = np.stack([cv2.GaussianBlur(t, (0, 0), sigma / factor, borderType=cv2.BORDER_REFLECT) for t in terms])
    total, f0 = blurred[0], blurred[1]
    if order == 1:
        level, slope_x, slope_y = (np.empty(total.shape) for _ in range(3))
        fill.plane_solve(blurred, columns, rows, level, slope_x, slope_y)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.where(total > 1e-3, f0 / total, np.nan)  # the weighted mean
        slope_x, slope_y = np.zeros(level.shape), np.zeros(level.shape)
    if factor == 1:
        return level, total
    # every pixel from the fits of its (up to) four grid neighbours, each fit's plane evaluated at the
    # pixel, weighted bilinearly: a plane is reproduced exactly, to the image's edges
    position_v = np.clip((np.arange(height) - (factor - 1) / 2) / factor, 0, small[1] - 1)
    position_u = np.clip((np.arange(width) - (factor - 1) / 2) / factor, 0, small[0] - 1)
    (v_lower, v_weight), (v_upper, v_fraction) = _neighbours(position_v, small[1])
    (u_lower, u_weight), (u_upper, u_fraction) = _neighbours(position_u, small[0])
    estimate, sums = np.empty((height, width)), np.empty((height, width))
    fill.plane_interpolate(
        level, slope_x, slope_y, total, rows, columns, float(sigma), v_lower, v_upper, v_fraction, u_lower, u_upper,
        u_fraction, estimate, sums,
    )  # fmt: skip
    return estimate, sums


def _neighbours(position: np.ndarray, size: int):
    """The two neighbours on a grid of ``size`` of fractional ``position`` (in ``[0, size - 1]``), linear weights."""
    lower = np.minimum(np.floor(position).astype(np.int64), size - 1)
    upper = np.minimum(lower + 1, size - 1)
    fraction = np.where(upper > lower, position - lower, 0.0)
    yield lower, 1.0 - fraction
    yield upper, fraction


def smooth_offsets(
    one_way: OneWay, valid: np.ndarray, sigma: float, shape: tuple[int, int], order: int = 1
) -> np.ndarray | None:
    """``u - u_a`` of the valid grid pixels smoothed and filled in at every pixel of camera ``a``.

    ``valid`` ``(H_a / stride, W / stride)`` bool; ``shape`` ``(H_a, W)``: camera ``a``'s
    pixels. A local fit under a Gaussian of standard deviation ``sigma`` pixels (of camera
    ``a``; :func:`_normalised_convolution` of ``order`` 0, the mean, or 1, the plane), then of
    4, 16, ... times that where the neighbourhood had no valid pixel, the median of all at
    last, every value clipped to the valid offsets' range; on a coarse grid, interpolated
    bilinearly to every pixel. ``(H_a, W)`` float64, finite; None if no pixel is valid.
    """
    if not valid.any():
        return None
    stride = one_way.stride
    height, width = valid.shape
    offset = np.where(valid, one_way.u - one_way.columns, 0.0)
    weight = valid.astype(np.float64)
    result = np.full((height, width), np.nan)
    scale = float(sigma) / stride
    while np.isnan(result).any() and scale < 4 * max(height, width):
        estimate, _ = _normalised_convolution(offset, weight, scale, order)
        fill = np.isnan(result) & np.isfinite(estimate)
        result[fill] = estimate[fill]
        scale *= 4
    result[np.isnan(result)] = float(np.median(offset[valid]))
    result = np.clip(result, offset[valid].min(), offset[valid].max())
    if stride == 1:
        return result
    rows, columns = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float32) / stride
    return cv2.remap(
        result.astype(np.float32), columns, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    ).astype(np.float64)


def _uncut_both_sides(
    table: CurveTable, column_of, columns, best: np.ndarray, where: np.ndarray, count: int
) -> np.ndarray:
    """``(H, W)`` bool: at ``where``, labels ``best - 1`` and ``best + 1`` cut nothing off (:meth:`CurveTable.uncut`).

    A winner next to a label that is not a candidate is the edge of the search and no match,
    unless that label's curve point is no real point: right beyond the far depth bound where
    the offset has saturated with depth (a turning pair: the whole depth range within a few
    columns of camera 2), the next label is already past infinity, and nothing lies beyond.
    A label outside the ``count`` searched is cut off wherever its curve point is real.
    """
    uncut = where.copy()
    for side in (-1, 1):
        label = best + side
        delta = np.where(where, column_of(np.where(where, label, 0)) - columns, table.delta_range[0])
        uncut &= table.uncut(delta, searched=(label >= 0) & (label < count))
    return uncut


def left_right(
    forward: OneWay, backward: OneWay, tolerance: float, scale_max: float = 1.0, scale_agree: float = 1.5
) -> np.ndarray:
    """Forward-grid bool: the backward match, interpolated at the forward match, comes back home.

    The backward ``(u, v)`` maps (on the backward grid, every ``backward.stride``-th pixel) are
    sampled bilinearly at each forward match ``(u_b, v_b)`` (all four neighbours must have a
    backward match); the pixel passes when that lands within ``tolerance`` pixels of where it
    started, measured in the coarser image's pixels: where the surface is ``F`` times
    compressed in camera ``b`` (the forward map's slope ``|du_b/du_a| = 1/F`` and the backward
    map's ``|du_a/du_b| = F`` at the landing agree within a factor ``scale_agree``; their
    geometric mean is ``F``), one pixel of ``b`` spans ``F`` of ``a``, and the tolerance in
    ``a``'s pixels is ``tolerance * min(F, scale_max)`` (``scale_max`` 1: in ``a``'s pixels
    everywhere). The two slopes must agree because an occlusion looks like a compression to
    the forward map: the pixels hidden in ``b`` all land near the occluding edge (a flat
    forward map). Inside a wide hidden band the backward map is not compressed there and the
    two disagree; at the band's edges, and across a band only a few pixels wide, the backward
    map's jump (one central difference) can look like the same compression, and those pixels
    may pass: the occluded pixels called valid rise by 1.2-4.4 points on the shipped pairs
    (docs/stereo-matcher.md).
    """
    height, width = forward.u.shape
    rows = forward.stride * np.arange(height, dtype=np.float64)[:, None]
    columns = forward.columns
    map_u = (np.nan_to_num(forward.u, nan=-10.0) / backward.stride).astype(np.float32)
    map_v = (np.nan_to_num(forward.v, nan=-10.0) / backward.stride).astype(np.float32)

    def sample(image):
        return cv2.remap(image.astype(np.float32), map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    whole = sample(backward.found) >= 1.0 - 1e-6
    back_u = sample(np.nan_to_num(backward.u))
    back_v = sample(np.nan_to_num(backward.v))
    if scale_max > 1.0:
        with np.errstate(invalid="ignore", divide="ignore"):
            stretch = forward.stride / np.abs(np.gradient(forward.u, axis=1))  # 1 / |du_b/du_a|
            back_slope = np.gradient(backward.u, axis=1) / backward.stride  # du_a/du_b
            back_stretch = np.abs(sample(np.nan_to_num(back_slope, nan=1.0)))
            agree = np.abs(np.log(stretch / back_stretch)) <= np.log(scale_agree)
            scale = np.where(agree, np.clip(np.sqrt(stretch * back_stretch), 1.0, scale_max), 1.0)
        tolerance = tolerance * np.where(np.isfinite(scale), scale, 1.0)
    return forward.found & whole & (np.hypot(back_u - columns, back_v - rows) <= tolerance)


def slanted(
    one_way: OneWay,
    checked: np.ndarray,
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    options: MatcherOptions = MATCHER,
    settled: np.ndarray | None = None,
) -> OneWay:
    """A refinement pass's matches improved by slanted windows (:func:`stereo.patchmatch.patchmatch`).

    ``one_way`` is a full-resolution pass (``stride`` 1) of camera ``a`` in camera ``b`` and
    ``checked`` ``(H_a, W)`` its left-right-checked pixels. Each pixel starts at its own match
    (where it has one; elsewhere at the checked matches smoothed and filled,
    :func:`smooth_offsets` at ``final_sigma``), with the slopes of that smoothed field; the
    answer is the search's (``settled`` pixels only take a neighbour's better plane:
    :func:`stereo.patchmatch.patchmatch`), except where it cannot score a window (flat in camera ``a``, too
    few candidate samples): there the pass's own match stays, with its confidence. Elsewhere
    ``confidence`` is the ZNCC of the kept window, clipped to [0, 1]. ``planes``: the search's
    answers (:class:`stereo.carried.Planes`; ``searched`` where the answer in ``u`` is the search's).
    """
    start = time.perf_counter()
    if one_way.stride != 1:
        raise ValueError(f"one_way: expected a full-resolution pass (stride 1), got stride {one_way.stride}")
    centre = smooth_offsets(one_way, checked, options.final_sigma, gray_a.shape, options.fill_order)
    if centre is None:
        return one_way
    columns = np.arange(gray_a.shape[1], dtype=np.float64)[None, :]
    start_u = np.where(one_way.found, one_way.u, columns + centre)
    slope_v, slope_u = np.gradient(centre)
    slopes = (1.0 + slope_u, slope_v)
    u, v, cost, slope_u, slope_v = patchmatch(
        gray_a, gray_b, cam_a, cam_b, depth_range, start_u, slopes, options, settled
    )
    found = np.isfinite(u) & np.isfinite(v) & (coherent(u, slope_u, slope_v) >= options.pm_min_support)
    found[found] &= cam_b.on_detector(v[found]) & cam_b.in_time(u[found])
    found &= matches_as_well(cost, found, options.pm_cost_ratio)
    planes = Planes(found.copy(), slope_u, slope_v, cost)
    # a window the search cannot score (flat in camera a: no ZNCC) keeps the pass's own match,
    # which SGM carried in from its neighbours
    kept = ~found & one_way.found
    u, v = np.where(kept, one_way.u, u), np.where(kept, one_way.v, v)
    confidence = np.where(found, np.clip(1.0 - cost, 0.0, 1.0), np.where(kept, one_way.confidence, 0.0))
    found |= kept
    u[~found], v[~found] = np.nan, np.nan
    confidence = confidence.astype(np.float32)
    seconds = dict(one_way.seconds, slanted=time.perf_counter() - start)
    return OneWay(u, v, found, confidence, one_way.flat, one_way.labels, seconds, 1, planes)


def matches_as_well(cost: np.ndarray, found: np.ndarray, ratio: float) -> np.ndarray:
    """``(H, W)`` bool: ``found`` answers whose cost is at most ``ratio`` times the pair's typical good cost.

    The typical good cost is the lower quartile of ``cost`` over ``found`` (``1 - ZNCC`` of the
    slanted windows, :func:`stereo.patchmatch.patchmatch`), at least
    :data:`stereo.tolerances.PM_COST_FLOOR`: a direction's windows match as well as the
    render's noise and aliasing allow (0.0011 on the analytic plane, 0.007-0.04 on the
    rendered rooms), and an accidental fit of a smooth texture by a plane with three free
    parameters matches worse than that (0.03-0.2 on the analytic plane, whose true matches
    cost 0.0004). A relative bound, so that one value serves a noiseless synthetic pair and a
    rendered one. ``ratio`` inf: every ``found`` answer.
    """
    if not np.isfinite(ratio) or not found.any():
        return found.copy()
    typical = max(float(np.percentile(cost[found], 25.0)), PM_COST_FLOOR)
    return found & (cost <= ratio * typical)


def coherent(u: np.ndarray, slope_u: np.ndarray, slope_v: np.ndarray, tolerance: float = 0.5) -> np.ndarray:
    """How many of a pixel's 8 neighbours lie on its plane: ``(H, W)`` int, 0 where ``u`` is NaN.

    A neighbour at ``(dr, dc)`` agrees when its own ``u`` is within ``tolerance`` px of the
    pixel's plane there, ``u + slope_u dc + slope_v dr``. A slanted window that matched by
    accident (a folded or steep plane on a texture it happens to fit) stands alone; a surface's
    windows agree with their neighbours.
    """
    height, width = u.shape
    padded = np.pad(u, 1, constant_values=np.nan)
    count = np.zeros((height, width), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                neighbour = padded[1 + dr : 1 + dr + height, 1 + dc : 1 + dc + width]
                count += np.abs(neighbour - (u + slope_u * dc + slope_v * dr)) <= tolerance
    return count


def _both(pool: ThreadPoolExecutor | None, first, second):
    """``(first(), second())``: on ``pool``'s two threads at once, or one after the other without one."""
    if pool is None:
        return first(), second()
    later = pool.submit(second)
    return first(), later.result()


def default_jobs() -> int:
    """Threads :func:`match` uses by default: 2 (one per direction) where this process may use 2 cores, else 1."""
    return 2 if machine.usable_cores() >= 2 else 1


def _with_slanted(
    forward, backward, valid, gray1, gray2, cam1, cam2, depth_range, options, pool=None
) -> tuple[OneWay, np.ndarray]:
    """The last refinement pass and its slanted-window repair (:func:`slanted`), each left-right checked.

    ``valid``: the pass's own check at ``lr_tolerance``. Both directions are searched, the
    pass's checked pixels settled (:func:`stereo.patchmatch.patchmatch`); a pixel is valid when
    either answer passes the same check, the slanted one taken where both do, or, where
    neither does, when camera 2 confirms the slanted answer carried back
    (:func:`stereo.carried.confirmed`; ``carry_margin`` 0: not) and camera 2 sees no nearer
    valid answer there (:func:`stereo.carried.hidden`, ``carry_hidden``). Returns the forward
    ``OneWay`` of the chosen answers and the validity, ``(H1, W)``.
    """
    scale = options.lr_scale_max, options.lr_scale_agree
    tolerance = options.base_lr_tolerance
    checked = left_right(forward, backward, tolerance, *scale), left_right(backward, forward, tolerance, *scale)
    settled = valid, left_right(backward, forward, options.lr_tolerance, *scale)
    forward_s, backward_s = _both(
        pool,
        partial(slanted, forward, checked[0], gray1, gray2, cam1, cam2, depth_range, options, settled[0]),
        partial(slanted, backward, checked[1], gray2, gray1, cam2, cam1, depth_range, options, settled[1]),
    )
    valid_s = left_right(forward_s, backward_s, options.lr_tolerance, *scale)
    take = valid_s | ~valid
    start = time.perf_counter()
    carried = confirmed(
        forward_s.u, forward_s.v, forward_s.planes, backward_s.planes, ~(valid | valid_s), gray1, gray2, cam1, cam2,
        depth_range, options,
    )  # fmt: skip
    chosen_u, chosen_v = np.where(take, forward_s.u, forward.u), np.where(take, forward_s.v, forward.v)
    if carried.any():
        table = search_table(cam1, cam2, depth_range, options)[1]
        carried &= ~hidden(table, chosen_u, chosen_v, valid | valid_s, carried, gray2.shape, options.carry_hidden)
    seconds = dict(forward_s.seconds, carried=time.perf_counter() - start)
    chosen = OneWay(
        chosen_u,
        chosen_v,
        np.where(take, forward_s.found, forward.found),
        np.where(take, forward_s.confidence, forward.confidence),
        forward.flat,
        forward.labels,
        seconds,
        1,
    )
    return chosen, valid | valid_s | carried


def match(
    pair: StereoPair, *, depth_range=None, options: MatcherOptions | None = None, jobs: int | None = None
) -> Estimate:
    """The curve matcher on ``pair``: an :class:`Estimate` per pixel of camera 1.

    ``depth_range``: ``(z_min, z_max)`` metres of camera 1's ``z_k``; None: from the pair's
    sparse matches (:func:`stereo.labels.depth_range`), never from the ground truth.
    ``options``: :class:`MatcherOptions` (None: :data:`stereo.tolerances.MATCHER`).
    ``jobs``: 2 runs the two directions of each pass on two threads, 1 one after the other
    (the same answer, bit for bit; the same CPU time, 1.3-1.5x less wall on two free cores);
    None: :func:`default_jobs`.
    """
    options = MATCHER if options is None else options
    jobs = default_jobs() if jobs is None else jobs
    if jobs not in (1, 2):
        raise ValueError(f"jobs: expected 1 or 2 (one thread per direction), got {jobs!r}")
    if jobs == 1:
        return _match(pair, depth_range, options, None)
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="stereo-backward") as pool:
        return _match(pair, depth_range, options, pool)


def _match(pair: StereoPair, depth_range, options: MatcherOptions, pool: ThreadPoolExecutor | None) -> Estimate:
    """:func:`match`, the directions of each pass on ``pool``'s thread and this one (None: this one)."""
    if depth_range is None:
        depth_range = label_range.depth_range(pair, options)
    depth_range = label_range.check_depth_range(depth_range)
    cam1, cam2 = pair.cameras
    gray1, gray2 = pair.gray(0), pair.gray(1)
    start = time.perf_counter()
    stride = options.first_stride
    forward, backward = _both(
        pool,
        partial(match_one_way, gray1, gray2, cam1, cam2, depth_range, options, stride=stride),
        partial(match_one_way, gray2, gray1, cam2, cam1, depth_range, options, stride=stride),
    )
    labels = [forward.labels, backward.labels]

    def progress(number):
        logger.info(
            f"stereo: {pair.name}: pass {number} of {1 + options.refine_passes}: {forward.labels} + "
            f"{backward.labels} labels, {time.perf_counter() - start:.1f} s so far"
        )

    progress(1)
    scale = options.lr_scale_max, options.lr_scale_agree
    for number in range(2, 2 + options.refine_passes):
        tolerance = options.base_lr_tolerance
        checked = left_right(forward, backward, tolerance, *scale), left_right(backward, forward, tolerance, *scale)
        sigma = options.refine_sigma(number - 2)
        around_forward, around_backward = _both(
            pool,
            partial(smooth_offsets, forward, checked[0], sigma, gray1.shape, options.fill_order),
            partial(smooth_offsets, backward, checked[1], sigma, gray2.shape, options.fill_order),
        )
        if around_forward is None or around_backward is None:
            break
        forward, backward = _both(
            pool,
            partial(match_one_way, gray1, gray2, cam1, cam2, depth_range, options, around_forward),
            partial(match_one_way, gray2, gray1, cam2, cam1, depth_range, options, around_backward),
        )
        labels += [forward.labels, backward.labels]
        progress(number)
    valid = left_right(forward, backward, options.lr_tolerance, *scale)
    if options.pm_iterations > 0 and forward.stride == 1 and backward.stride == 1:
        forward, valid = _with_slanted(forward, backward, valid, gray1, gray2, cam1, cam2, depth_range, options, pool)
        logger.info(
            f"stereo: {pair.name}: slanted windows, {options.pm_iterations} scans, "
            f"{time.perf_counter() - start:.1f} s so far"
        )
    valid &= forward.confidence >= options.min_confidence
    confidence = np.where(valid, forward.confidence, 0.0).astype(np.float32)
    logger.info(
        f"stereo: {pair.name}: curve matcher {pair.shape[0]} x {pair.shape[1]}, labels per pass {labels}, "
        f"depth {depth_range[0]:.3g} .. {depth_range[1]:.3g} m, "
        f"{100 * valid.mean():.1f} % valid, {time.perf_counter() - start:.1f} s"
    )
    return Estimate(np.where(valid, forward.u, np.nan), np.where(valid, forward.v, np.nan), valid, confidence)
