r"""Slanted windows along the curves: PatchMatch stereo's plane per pixel, for the curve matcher's last step.

The refinement passes of :mod:`stereo.matcher` warp image 2 by a *smoothed* estimate, so a
window follows a slant only where the smoothing has it already; across a depth step, and on a
surface the first pass missed (a wall that camera 2 sees five times compressed), the smoothed
estimate is wrong and so is every window there (docs/stereo-matcher.md). Here each pixel
``(u1, v1)`` of camera ``a`` carries its own hypothesis: a plane in camera ``b``'s column,

.. math::  u_b(u_1 + i, v_1 + j) = U + A\,i + B\,j \qquad (|i|, |j| \le r),

and each window sample's row ``v_b`` is its own epipolar curve's at that column (Eq. 14 by
:func:`stereo.resample._table_point`), so the window is warped exactly by the hypothesis, in
``u`` and ``v``, and nothing off the curves is ever sampled. The cost is ``1 - ZNCC`` of the
window in camera ``a`` against image ``b`` sampled bilinearly there. As in Bleyer, Rhemann and
Rother's PatchMatch stereo (BMVC 2011), the hypotheses are improved in place by scanning the
image (even iterations from the top left, odd from the bottom right): each pixel tries its two
scanned neighbours' planes, carried to it, then random perturbations of its own, halving in
size; a hypothesis is kept only when its cost is lower. The start is the refinement's answer,
so the search only has to repair where that failed; propagation carries a surface's plane
across the region the window could not find alone. Last, each pixel's ``U`` is polished by a
parabola through the costs half a pixel, then an eighth, either side (the random steps alone
leave it ~0.08 px off on the analytic plane).

The state is deterministic (numba's generator seeded per run). A hypothesis whose centre is
not a candidate (fake structure, off camera ``b``'s detector or time range, outside the depth
range) is never accepted; window samples that are not candidates are left out, and a window
with fewer than half its samples, or flatter than ``flat_std`` in camera ``a``, has no cost.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.tolerances import TOL

from .resample import Curves, CurveTable
from .tolerances import MATCHER, MatcherOptions

#: The cost of a hypothesis that cannot be scored (no candidate centre, too few samples, flat).
NO_COST = 2.0
#: The slopes a hypothesis may have: ``A = du_b/du_a`` in this range (positive: camera ``b``
#: sees a surface in the same column order, never folded; at most 10x compressed or stretched),
#: ``|B| = |du_b/dv_a|`` at most this (the near floor of fig4a: up to 2 px a row). A slanted
#: window with free slopes finds accidental matches: on the analytic plane with the depth range
#: cut below the truth, folded windows (``A`` down to -1.2) passed the left-right check 17 px off.
SLOPE_U = (0.1, 10.0)
SLOPE_V = 4.0
#: The exact curve rows a pixel keeps for its window samples (``options.pm_row_error`` > 0,
#: :func:`_knot_row`): at camera ``b``'s whole columns this many either side of its current
#: match, recomputed when the match moves more than half of it away.
KNOT_HALF = 16


def patchmatch(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    start_u: np.ndarray,
    start_slope: tuple[np.ndarray, np.ndarray],
    options: MatcherOptions = MATCHER,
    settled: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel slanted-window matches of camera ``a`` in camera ``b``, improved from a start.

    Parameters
    ----------
    gray_a : (H_a, W) float32, gray_b : (H_b, W_b) float32   linear luminance
    depth_range : (z_min, z_max) metres of camera ``a``'s ``z_k``
    start_u : (H_a, W) float64   the starting ``U`` (camera ``b`` columns), finite everywhere
    start_slope : ((H_a, W), (H_a, W)) float64   the starting ``A = du_b/du_a``, ``B = du_b/dv_a``
        (clipped to :data:`SLOPE_U`, :data:`SLOPE_V`, as every hypothesis is)
    options : ``window`` (odd), ``flat_std``, ``pm_iterations``, ``pm_search_px``,
        ``pm_search_slope``, ``pm_sample_step``, ``pm_seed``, ``label_step``
    settled : (H_a, W) bool or None   pixels whose start is trusted (left-right checked): they
        skip the random perturbations and the polish, and still take a neighbour's plane that
        scores better and give theirs (None: none settled)

    Returns
    -------
    u : (H_a, W) float64   ``U`` of the kept hypothesis (camera ``b`` column), NaN where none
                           scored, and where it is at the edge of the search (``U`` one
                           ``label_step`` either side is not a candidate: pressed against the
                           depth range or the detector, as a winner at the edge label of
                           :mod:`stereo.sgm` is not a match)
    v : (H_a, W) float64   its curve row ``v_b`` (Eq. 14), NaN where none
    cost : (H_a, W) float32   ``1 - ZNCC`` in [0, 2]; :data:`NO_COST` where none
    slope_u, slope_v : (H_a, W) float64   ``A``, ``B`` of the kept hypothesis, NaN where none
    """
    height, width = gray_a.shape
    for name, array in (("start_u", start_u), ("start_slope[0]", start_slope[0]), ("start_slope[1]", start_slope[1])):
        if np.shape(array) != (height, width):
            raise ValueError(f"{name}: expected shape {(height, width)} (camera a's pixels), got {np.shape(array)}")
        if not np.isfinite(array).all():
            raise ValueError(f"{name}: expected finite values everywhere")
    curves, table = search_table(cam_a, cam_b, depth_range, options)
    u = np.ascontiguousarray(start_u, dtype=np.float64).copy()
    a = np.clip(np.asarray(start_slope[0], dtype=np.float64), *SLOPE_U)
    b = np.clip(np.asarray(start_slope[1], dtype=np.float64), -SLOPE_V, SLOPE_V)
    cost = np.empty((height, width), dtype=np.float64)
    settled = np.zeros((height, width), dtype=np.bool_) if settled is None else np.asarray(settled, dtype=np.bool_)
    if settled.shape != (height, width):
        raise ValueError(f"settled: expected shape {(height, width)} (camera a's pixels), got {settled.shape}")
    # each pixel's exact curve rows at camera b's whole columns around its match (pm_row_error 0: none)
    knots = np.empty((height, width, 2 * KNOT_HALF + 1) if options.pm_row_error > 0 else (1, 1, 0), dtype=np.float32)
    knot_base = np.empty((height, width) if options.pm_row_error > 0 else (1, 1), dtype=np.float64)
    # image b in float64: the same values, converted once here instead of at each of a window
    # sample's four bilinear reads (each is multiplied by a float64 weight: the same arithmetic)
    _search_rows(
        np.ascontiguousarray(gray_a, dtype=np.float32),
        np.asarray(gray_b, dtype=np.float32).astype(np.float64),
        *_window_args(curves, table, cam_b, depth_range, options),
        int(options.pm_iterations), float(options.pm_search_px), float(options.pm_search_slope), int(options.pm_seed),
        settled, u, a, b, cost, float(options.pm_row_error), knots, knot_base, bool(options.pm_skip_idle),
    )  # fmt: skip
    # the answer's row and the edge test from the same table, as the passes read theirs
    offset = u - curves.columns[None, :]  # finite: the start is, and every kept hypothesis
    step = float(options.label_step)
    interior = table.uncut(offset - step) & table.uncut(offset + step)
    scored = (cost < NO_COST) & interior
    v = np.where(scored, table.at(offset).v2, np.nan)
    u[~scored], a[~scored], b[~scored] = np.nan, np.nan, np.nan
    return u, v, cost.astype(np.float32), a, b


def search_table(
    cam_a: PushbroomCamera, cam_b: PushbroomCamera, depth_range: tuple[float, float], options: MatcherOptions = MATCHER
) -> tuple[Curves, CurveTable]:
    """The curves of camera ``a``'s pixels and their table over all of camera ``b``'s columns.

    All of them: a hypothesis may travel anywhere in time.
    """
    curves = Curves(cam_a, cam_b, depth_range)
    low, high = -0.5 - curves.columns.max(), cam_b.width - 0.5 - curves.columns.min()
    return curves, CurveTable(curves, low - 1.0, high + 1.0, options.table_spacing)


def _window_args(curves: Curves, table: CurveTable, cam_b: PushbroomCamera, depth_range, options: MatcherOptions):
    """The compiled window cost's arguments after the two images (:func:`_window_cost`: ``frames`` .. ``flat_std``)."""
    z_min, z_max = depth_range
    return (
        table.frames, float(table.g_min), table.spacing, curves.t1, curves.j1, curves.k1, curves.s[:, 0],
        float(cam_b.f), float(cam_b.p_v), float(cam_b.height), float(cam_b.width), float(z_min), float(z_max),
        TOL.parallel, int(options.window) // 2, int(options.pm_sample_step), float(options.flat_std),
    )  # fmt: skip


def window_costs(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    rows: np.ndarray,
    cols: np.ndarray,
    u: np.ndarray,
    slope_u: np.ndarray,
    slope_v: np.ndarray,
    options: MatcherOptions = MATCHER,
    table: tuple[Curves, CurveTable] | None = None,
) -> np.ndarray:
    """The search's window cost of camera ``a``'s pixels ``(rows, cols)`` under given planes, every sample's row exact.

    Parameters
    ----------
    gray_a : (H_a, W) float32, gray_b : (H_b, W_b) float32   linear luminance
    depth_range : (z_min, z_max) metres of camera ``a``'s ``z_k``
    rows, cols : (N,) int   camera ``a``'s pixels
    u, slope_u, slope_v : (N,) float64   each pixel's plane ``u_b = u + slope_u i + slope_v j``
        (``slope_u`` = ``A = du_b/du_a``, ``slope_v`` = ``B = du_b/dv_a``; taken as given, not clipped)
    options : ``window``, ``pm_sample_step``, ``flat_std``, ``table_spacing``
    table : :func:`search_table`'s ``(curves, table)`` of these cameras, range and options, or
        None: made here

    Returns
    -------
    (N,) float64   ``1 - ZNCC`` of each window along the exact curves, :data:`NO_COST` where none
    (the centre not a candidate, under half the samples, flat), as :func:`patchmatch` scores a
    hypothesis with ``pm_row_error`` 0.
    """
    rows, cols = np.asarray(rows, dtype=np.int64).ravel(), np.asarray(cols, dtype=np.int64).ravel()
    u, slope_u, slope_v = (np.asarray(x, dtype=np.float64).ravel() for x in (u, slope_u, slope_v))
    count = rows.shape[0]
    for name, array in (("cols", cols), ("u", u), ("slope_u", slope_u), ("slope_v", slope_v)):
        if array.shape != (count,):
            raise ValueError(f"{name}: expected shape {(count,)} (one per pixel of rows), got {array.shape}")
    height, width = np.shape(gray_a)
    if count and not (rows.min() >= 0 and rows.max() < height and cols.min() >= 0 and cols.max() < width):
        raise ValueError(
            f"rows, cols: expected pixels of camera a's {height} x {width} image, got rows "
            f"{rows.min()}..{rows.max()} and columns {cols.min()}..{cols.max()}"
        )
    curves, table = search_table(cam_a, cam_b, depth_range, options) if table is None else table
    out = np.empty(count, dtype=np.float64)
    _costs_at(
        np.ascontiguousarray(gray_a, dtype=np.float32),
        np.asarray(gray_b, dtype=np.float32).astype(np.float64),
        _window_args(curves, table, cam_b, depth_range, options),
        rows, cols, u, slope_u, slope_v, out,
    )  # fmt: skip
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _in_table(frames, g_min, spacing, x):  # pragma: no cover - compiled
    """Column ``x`` of camera ``b`` lies inside the table of its frames (never extrapolated)."""
    position = x / spacing - g_min
    return 0.0 <= position <= frames.shape[0] - 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _bilinear(image, x, y):  # pragma: no cover - compiled
    """``image`` at column ``x``, row ``y`` (pixel centres at integers); NaN outside."""
    height, width = image.shape
    if not (0.0 <= x <= width - 1.0 and 0.0 <= y <= height - 1.0):
        return np.nan
    x0, y0 = min(int(x), width - 2), min(int(y), height - 2)
    fx, fy = x - x0, y - y0
    top = (1.0 - fx) * image[y0, x0] + fx * image[y0, x0 + 1]
    bottom = (1.0 - fx) * image[y0 + 1, x0] + fx * image[y0 + 1, x0 + 1]
    return (1.0 - fy) * top + fy * bottom


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _cost(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, r, c, u0, slope_u, slope_v, d1,
):  # fmt: skip  # pragma: no cover - compiled
    """``1 - ZNCC`` of pixel ``(r, c)``'s window under the plane ``u_b = u0 + slope_u i + slope_v j``.

    :data:`NO_COST` (2) where none: the centre not a candidate, under half the samples, flat.
    :func:`_window_cost` (``d1``, a scratch ``(3,)`` array, is no longer used: kept for callers).
    """
    return _window_cost(
        gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max,
        parallel_tol, radius, step, flat_std, r, c, u0, slope_u, slope_v, _reciprocal(spacing),
        np.empty((1, 1, 0), dtype=np.float32), np.empty((1, 1)),
    )  # fmt: skip


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _reciprocal(spacing):  # pragma: no cover - compiled
    """``1 / spacing`` where ``x * (1 / spacing)`` is ``x / spacing`` bit for bit (a power of two), else 0."""
    mantissa, _ = math.frexp(spacing)
    return 1.0 / spacing if mantissa == 0.5 else 0.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sample_row(frames, position, t10, t11, t12, d10, d11, d12, norm, f2, p_v2, parallel_tol):  # pragma: no cover
    """``(v2, ok)`` of :func:`stereo.resample._table_point` at table position ``position``, for a window sample.

    The same arithmetic in the same order (bit for bit), stopping as soon as the point is not
    real: ``ok`` False where the ray is parallel to the view plane, ``depth1 <= 0`` or ``depth2 <= 0``.
    """
    last = frames.shape[0] - 2
    lower = min(max(int(np.floor(position)), 0), last)
    fraction = min(max(position - lower, 0.0), 1.0)
    a, b = fraction, 1.0 - fraction
    upper = lower + 1
    o0 = t10 - (b * frames[lower, 9] + a * frames[upper, 9])
    o1 = t11 - (b * frames[lower, 10] + a * frames[upper, 10])
    o2 = t12 - (b * frames[lower, 11] + a * frames[upper, 11])
    f0 = b * frames[lower, 0] + a * frames[upper, 0]
    f1 = b * frames[lower, 1] + a * frames[upper, 1]
    f2_ = b * frames[lower, 2] + a * frames[upper, 2]
    denominator = f0 * d10 + f1 * d11 + f2_ * d12  # i2 . d1
    if not abs(denominator) > parallel_tol * norm:
        return np.nan, False
    depth1 = -(f0 * o0 + f1 * o1 + f2_ * o2) / denominator
    if not depth1 > 0:
        return np.nan, False
    f6 = b * frames[lower, 6] + a * frames[upper, 6]
    f7 = b * frames[lower, 7] + a * frames[upper, 7]
    f8 = b * frames[lower, 8] + a * frames[upper, 8]
    depth2 = f6 * o0 + f7 * o1 + f8 * o2 + depth1 * (f6 * d10 + f7 * d11 + f8 * d12)  # Eq. 16
    if not depth2 > 0:
        return np.nan, False
    f3 = b * frames[lower, 3] + a * frames[upper, 3]
    f4 = b * frames[lower, 4] + a * frames[upper, 4]
    f5 = b * frames[lower, 5] + a * frames[upper, 5]
    y2 = f3 * o0 + f4 * o1 + f5 * o2 + depth1 * (f3 * d10 + f4 * d11 + f5 * d12)  # Eq. 15
    return f2 * y2 / depth2 + p_v2, True  # Eq. 14


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _exact_row(
    frames, g_min, spacing, inverse, width2, x, t10, t11, t12, d10, d11, d12, norm, f2, p_v2, parallel_tol
):  # fmt: skip  # pragma: no cover - compiled
    """The exact curve row (:func:`_sample_row`) at camera ``b``'s column ``x``; NaN off its columns or the table.

    The table position is ``x * inverse`` where that is ``x / spacing`` exactly (``inverse``
    from :func:`_reciprocal`; 0: divide).
    """
    if not -0.5 <= x <= width2 - 0.5:
        return np.nan
    position = (x * inverse if inverse > 0 else x / spacing) - g_min
    if not 0.0 <= position <= frames.shape[0] - 1.0:
        return np.nan
    row, _ = _sample_row(frames, position, t10, t11, t12, d10, d11, d12, norm, f2, p_v2, parallel_tol)
    return row


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _window_cost(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, r, c, u0, slope_u, slope_v, inverse, knots, knot_base,
):  # fmt: skip  # pragma: no cover - compiled
    """:func:`_cost` with its work cut (docs/stereo-matcher.md, "Speed"); bit for bit where ``knots`` is empty.

    The centre's test is :func:`stereo.resample._table_point` and :func:`stereo.resample._candidate`
    inlined; a window sample's row is :func:`_sample_row` (which stops at the first failed
    test), its table position ``x * inverse`` where that is ``x / spacing`` exactly
    (``inverse`` from :func:`_reciprocal`; 0: divide), and :func:`_bilinear` inlined. The
    window gives up (:data:`NO_COST`) as soon as so many samples are missing that fewer than
    half can remain, which is where it would have ended anyway.

    ``knots`` ``(H, W, M)`` (``M`` 0: none) and ``knot_base`` ``(H, W)``: each pixel's rows of
    :func:`_knot_row`; a sample between two trusted knots of its pixel takes the row
    interpolated linearly between them, between two that are not real none (not real), and
    the exact row otherwise.
    """
    height, width = gray_a.shape
    height_b, width_b = gray_b.shape
    entries = frames.shape[0]
    last_knot = knots.shape[2] - 1.0  # -1: no knots
    # the centre must be a candidate
    if not -0.5 <= u0 <= width2 - 0.5:
        return 2.0
    position = (u0 * inverse if inverse > 0 else u0 / spacing) - g_min
    if not 0.0 <= position <= entries - 1.0:
        return 2.0
    sr = s[r]
    norm = np.sqrt(1.0 + sr * sr)
    last = entries - 2
    lower = min(max(int(np.floor(position)), 0), last)
    fraction = min(max(position - lower, 0.0), 1.0)
    fa, fb = fraction, 1.0 - fraction
    upper = lower + 1
    d10, d11, d12 = k1[c, 0] + sr * j1[c, 0], k1[c, 1] + sr * j1[c, 1], k1[c, 2] + sr * j1[c, 2]
    o0 = t1[c, 0] - (fb * frames[lower, 9] + fa * frames[upper, 9])
    o1 = t1[c, 1] - (fb * frames[lower, 10] + fa * frames[upper, 10])
    o2 = t1[c, 2] - (fb * frames[lower, 11] + fa * frames[upper, 11])
    e0 = fb * frames[lower, 0] + fa * frames[upper, 0]
    e1 = fb * frames[lower, 1] + fa * frames[upper, 1]
    e2 = fb * frames[lower, 2] + fa * frames[upper, 2]
    denominator = e0 * d10 + e1 * d11 + e2 * d12  # i2 . d1
    if not abs(denominator) > parallel_tol * norm:
        return 2.0
    e3, e4, e5 = (fb * frames[lower, 3] + fa * frames[upper, 3], fb * frames[lower, 4] + fa * frames[upper, 4],
                  fb * frames[lower, 5] + fa * frames[upper, 5])  # fmt: skip
    e6, e7, e8 = (fb * frames[lower, 6] + fa * frames[upper, 6], fb * frames[lower, 7] + fa * frames[upper, 7],
                  fb * frames[lower, 8] + fa * frames[upper, 8])  # fmt: skip
    depth1 = -(e0 * o0 + e1 * o1 + e2 * o2) / denominator
    y2 = e3 * o0 + e4 * o1 + e5 * o2 + depth1 * (e3 * d10 + e4 * d11 + e5 * d12)  # Eq. 15
    depth2 = e6 * o0 + e7 * o1 + e8 * o2 + depth1 * (e6 * d10 + e7 * d11 + e8 * d12)  # Eq. 16
    v2 = f2 * y2 / depth2 + p_v2 if depth2 != 0 else np.nan  # Eq. 14
    if not (depth1 > 0 and depth2 > 0 and -0.5 <= v2 <= height2 - 0.5 and z_min <= depth1 <= z_max):
        return 2.0
    # the samples inside camera a: the window's size
    rows = columns = 0
    for j in range(-radius, radius + 1, step):
        rows += 1 if 0 <= r + j < height else 0
        columns += 1 if 0 <= c + j < width else 0
    total = rows * columns
    n = missed = 0
    sa = sb = saa = sbb = sab = 0.0
    for j in range(-radius, radius + 1, step):
        rr = r + j
        if rr < 0 or rr >= height:
            continue
        srr = s[rr]
        norm = np.sqrt(1.0 + srr * srr)
        for i in range(-radius, radius + 1, step):
            cc = c + i
            if cc < 0 or cc >= width:
                continue
            x = u0 + slope_u * i + slope_v * j
            y = np.nan
            exact = True
            if last_knot > 0:
                offset = x - knot_base[rr, cc]
                if 0.0 <= offset < last_knot:
                    k = int(offset)
                    lo, hi = knots[rr, cc, k], knots[rr, cc, k + 1]
                    if abs(lo) < np.inf and abs(hi) < np.inf:  # both trusted
                        y, exact = lo + (offset - k) * (hi - lo), False
                    elif lo != lo and hi != hi:  # both not real
                        exact = False
            if exact:
                y = _exact_row(
                    frames, g_min, spacing, inverse, width2, x, t1[cc, 0], t1[cc, 1], t1[cc, 2],
                    k1[cc, 0] + srr * j1[cc, 0], k1[cc, 1] + srr * j1[cc, 1], k1[cc, 2] + srr * j1[cc, 2], norm, f2,
                    p_v2, parallel_tol,
                )  # fmt: skip
            if not (0.0 <= x <= width_b - 1.0 and 0.0 <= y <= height_b - 1.0):  # not real, or off image b
                missed += 1
                if 2 * (total - missed) < total:
                    return 2.0
                continue
            x0, y0 = min(int(x), width_b - 2), min(int(y), height_b - 2)
            fx, fy = x - x0, y - y0
            top = (1.0 - fx) * gray_b[y0, x0] + fx * gray_b[y0, x0 + 1]
            bottom = (1.0 - fx) * gray_b[y0 + 1, x0] + fx * gray_b[y0 + 1, x0 + 1]
            value_b = (1.0 - fy) * top + fy * bottom
            value_a = gray_a[rr, cc]
            n += 1
            sa += value_a
            sb += value_b
            saa += value_a * value_a
            sbb += value_b * value_b
            sab += value_a * value_b
    if 2 * n < total or n < 3:
        return 2.0
    var_a = saa / n - (sa / n) ** 2
    var_b = sbb / n - (sb / n) ** 2
    if var_a < flat_std * flat_std or var_b <= 1e-12:
        return 2.0
    return 1.0 - (sab / n - sa * sb / (n * n)) / np.sqrt(var_a * var_b)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _costs_at(gray_a, gray_b, args, rows, cols, u, slope_u, slope_v, out):  # pragma: no cover - compiled
    """:func:`window_costs`' loop: :func:`_cost` of each pixel's plane (every row exact, no knots)."""
    scratch = np.empty(3)
    for n in range(rows.shape[0]):
        out[n] = _cost(gray_a, gray_b, *args, rows[n], cols[n], u[n], slope_u[n], slope_v[n], scratch)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _knot_row(
    frames, g_min, spacing, inverse, t1, j1, k1, s, f2, p_v2, width2, parallel_tol, row_error, r, c, centre, knots,
    knot_base,
):  # fmt: skip  # pragma: no cover - compiled
    """Pixel ``(r, c)``'s exact curve rows at camera ``b``'s whole columns around ``centre``, into ``knots[r, c]``.

    Knot ``k`` is the row (:func:`_sample_row`) at column ``knot_base[r, c] + k``, ``knot_base``
    ``floor(centre) - KNOT_HALF``: NaN where the point is not real or off the table, +inf where
    the linear interpolation next to it is not trusted, i.e. the rows' second difference there
    exceeds ``8 row_error`` (the error of a linear interpolation between rows 1 px apart is
    ``v'' / 8``) or cannot be taken (a neighbour not real).
    """
    count = knots.shape[2]
    first = np.floor(centre) - KNOT_HALF
    knot_base[r, c] = first
    sr = s[r]
    norm = np.sqrt(1.0 + sr * sr)
    d10, d11, d12 = k1[c, 0] + sr * j1[c, 0], k1[c, 1] + sr * j1[c, 1], k1[c, 2] + sr * j1[c, 2]
    before = current = np.nan
    for k in range(-1, count + 1):
        row = _exact_row(
            frames, g_min, spacing, inverse, width2, first + k, t1[c, 0], t1[c, 1], t1[c, 2], d10, d11, d12, norm, f2,
            p_v2, parallel_tol,
        )  # fmt: skip
        if k >= 1:  # knot k - 1 has both its neighbours now
            second = before - 2.0 * current + row
            trusted = abs(second) <= 8.0 * row_error
            knots[r, c, k - 1] = current if trusted else (np.nan if current != current else np.inf)
        before, current = current, row


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _flat_everywhere(gray_a, radius, step, flat_std):  # pragma: no cover - compiled
    """``(H, W)`` bool: pixels whose window is flat (:func:`_cost`'s test) under every hypothesis.

    A window that scores keeps ``n >= N / 2`` of its ``N`` samples inside camera ``a``, and the
    variance of a subset is at most ``N / n`` times the whole set's (the subset's mean squared
    deviation from the whole set's mean is at least its variance): at most twice. The window's
    sums of squares are of float32 products, each within ``2^-24 value^2``: a pixel with
    ``2 var + 2^-22 max value^2 < flat_std^2`` has no cost, whatever the hypothesis.
    """
    height, width = gray_a.shape
    flat = np.zeros((height, width), dtype=np.bool_)
    for r in range(height):
        for c in range(width):
            m = 0
            sa = saa = top = 0.0
            for j in range(-radius, radius + 1, step):
                rr = r + j
                if rr < 0 or rr >= height:
                    continue
                for i in range(-radius, radius + 1, step):
                    cc = c + i
                    if cc < 0 or cc >= width:
                        continue
                    value = np.float64(gray_a[rr, cc])
                    m += 1
                    sa += value
                    saa += value * value
                    top = max(top, value * value)
            mean = sa / m
            flat[r, c] = 2.0 * max(saa / m - mean * mean, 0.0) + 2.0**-22 * top < flat_std * flat_std
    return flat


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _search(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, iterations, search_px, search_slope, seed, settled, u, a, b, cost,
):  # fmt: skip  # pragma: no cover - compiled
    """:func:`_search_rows` with every window sample's row exact (``pm_row_error`` 0)."""
    _search_rows(
        gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
        radius, step, flat_std, iterations, search_px, search_slope, seed, settled, u, a, b, cost, 0.0,
        np.empty((1, 1, 0), dtype=np.float32), np.empty((1, 1)), False,
    )  # fmt: skip


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _try(
    gray_a, gray_b, args, knot_args, rows_args, r, c, u0, a0, b0, u, a, b, cost, changing, skip_idle, rows
):  # fmt: skip  # pragma: no cover - compiled
    """Score the hypothesis ``(u0, a0, b0)`` at pixel ``(r, c)`` and keep it where it costs less than the kept one.

    Kept: into ``u, a, b, cost``, marked in ``changing`` (``skip_idle``), and (``rows``) its
    knot rows (:func:`_knot_row`) made again around it when it lies more than ``KNOT_HALF / 2``
    px from their centre. ``args``, ``knot_args``, ``rows_args``: :func:`_search_rows`'s
    arguments of :func:`_window_cost` and :func:`_knot_row`.
    """
    trial = _window_cost(gray_a, gray_b, *args, r, c, u0, a0, b0, *rows_args)
    if not trial < cost[r, c]:
        return
    u[r, c], a[r, c], b[r, c], cost[r, c] = u0, a0, b0, trial
    if skip_idle:
        changing[r, c] = True
    _, knots, knot_base = rows_args  # (inverse, knots, knot_base): _search_rows' rows_args
    if rows and abs(u0 - knot_base[r, c] - KNOT_HALF) > 0.5 * KNOT_HALF:
        _knot_row(*knot_args, r, c, u0, knots, knot_base)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _search_rows(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, iterations, search_px, search_slope, seed, settled, u, a, b, cost, row_error, knots,
    knot_base, skip_idle,
):  # fmt: skip  # pragma: no cover - compiled
    """PatchMatch in place on the hypotheses ``u, a, b`` (``(H, W)``), their costs into ``cost``.

    ``row_error`` > 0 (``knots`` ``(H, W, 2 KNOT_HALF + 1)``, ``knot_base`` ``(H, W)``, scratch):
    the window samples' rows from each pixel's :func:`_knot_row`, made around its start and
    again whenever its hypothesis moves more than ``KNOT_HALF / 2`` px from their centre; 0
    (``knots`` with no knots): every row exact. ``skip_idle``: from the second scan, a pixel
    whose hypothesis changed neither in the last scan nor yet in this one scores none of its
    random trials (still drawn). With ``row_error`` 0 and ``skip_idle`` False (:func:`_search`):

    Bit for bit the search of every trial through :func:`_cost`, skipping the trials whose cost
    cannot be kept (docs/stereo-matcher.md, "Speed"): every trial of a pixel flat under every
    hypothesis (:func:`_flat_everywhere`; its random draws are still drawn, so the other pixels'
    are unchanged), and a neighbour's plane that is the pixel's own already (same cost: not lower).
    """
    np.random.seed(seed)
    height, width = u.shape
    inverse = _reciprocal(spacing)
    flat = _flat_everywhere(gray_a, radius, step, flat_std)
    rows = row_error > 0
    knot_args = (frames, g_min, spacing, inverse, t1, j1, k1, s, f2, p_v2, width2, parallel_tol, row_error)
    for r in range(height if rows else 0):
        for c in range(width):
            _knot_row(*knot_args, r, c, u[r, c], knots, knot_base)
    args = (
        frames,
        g_min,
        spacing,
        t1,
        j1,
        k1,
        s,
        f2,
        p_v2,
        height2,
        width2,
        z_min,
        z_max,
        parallel_tol,
        radius,
        step,
        flat_std,
    )
    rows_args = (inverse, knots, knot_base)
    for r in range(height):
        for c in range(width):
            cost[r, c] = (
                2.0 if flat[r, c] else _window_cost(gray_a, gray_b, *args, r, c, u[r, c], a[r, c], b[r, c], *rows_args)
            )
    # which pixels' hypotheses changed in the last scan and in this one (skip_idle)
    changed = np.ones((height, width) if skip_idle else (1, 1), dtype=np.bool_)
    changing = np.zeros_like(changed)
    for iteration in range(iterations):
        if skip_idle and iteration > 0:
            changed, changing = changing, changed
            changing[:] = False
        forward = iteration % 2 == 0
        direction = 1 if forward else -1
        for rr in range(height):
            r = rr if forward else height - 1 - rr
            for cc in range(width):
                c = cc if forward else width - 1 - cc
                # the scanned neighbours' planes, carried to this pixel
                for dr, dc in ((0, -direction), (-direction, 0)):
                    nr, nc = r + dr, c + dc
                    if flat[r, c] or nr < 0 or nr >= height or nc < 0 or nc >= width:
                        continue
                    u0 = u[nr, nc] - a[nr, nc] * dc - b[nr, nc] * dr
                    if u0 == u[r, c] and a[nr, nc] == a[r, c] and b[nr, nc] == b[r, c]:
                        continue  # its own plane already
                    _try(gray_a, gray_b, args, knot_args, rows_args, r, c, u0, a[nr, nc], b[nr, nc], u, a, b, cost,
                         changing, skip_idle, rows)  # fmt: skip
                # random perturbations of its own, halving (none for a settled pixel)
                size_u, size_slope = (0.0, 0.0) if settled[r, c] else (search_px, search_slope)
                idle = skip_idle and not (changed[r, c] or changing[r, c])
                while size_u >= 0.05:
                    u0 = u[r, c] + size_u * (2.0 * np.random.random() - 1.0)
                    a0 = a[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    b0 = b[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    a0 = min(max(a0, SLOPE_U[0]), SLOPE_U[1])
                    b0 = min(max(b0, -SLOPE_V), SLOPE_V)
                    if not (flat[r, c] or idle):
                        _try(gray_a, gray_b, args, knot_args, rows_args, r, c, u0, a0, b0, u, a, b, cost, changing,
                             skip_idle, rows)  # fmt: skip
                    size_u *= 0.5
                    size_slope *= 0.5
    # polish U: a parabola through the costs a half and an eighth of a pixel either side
    for r in range(height if iterations > 0 else 0):
        for c in range(width):
            if settled[r, c] or not cost[r, c] < 2.0:
                continue
            for h in (0.5, 0.125):
                u0, a0, b0 = u[r, c], a[r, c], b[r, c]
                below = _window_cost(gray_a, gray_b, *args, r, c, u0 - h, a0, b0, *rows_args)
                above = _window_cost(gray_a, gray_b, *args, r, c, u0 + h, a0, b0, *rows_args)
                best, best_u = cost[r, c], u0
                if below < best:
                    best, best_u = below, u0 - h
                if above < best:
                    best, best_u = above, u0 + h
                curvature = below - 2.0 * cost[r, c] + above
                if below < 2.0 and above < 2.0 and curvature > 0:
                    shift = min(max(0.5 * h * (below - above) / curvature, -h), h)
                    trial = _window_cost(gray_a, gray_b, *args, r, c, u0 + shift, a0, b0, *rows_args)
                    if trial < best:
                        best, best_u = trial, u0 + shift
                u[r, c], cost[r, c] = best_u, best
