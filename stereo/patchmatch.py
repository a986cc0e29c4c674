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

import numba
import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.tolerances import TOL

from .resample import Curves, CurveTable, _candidate, _ray_direction, _table_point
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
    curves = Curves(cam_a, cam_b, depth_range)
    # camera b's frames over all its columns (a hypothesis may travel anywhere in time)
    low, high = -0.5 - curves.columns.max(), cam_b.width - 0.5 - curves.columns.min()
    table = CurveTable(curves, low - 1.0, high + 1.0, options.table_spacing)
    u = np.ascontiguousarray(start_u, dtype=np.float64).copy()
    a = np.clip(np.asarray(start_slope[0], dtype=np.float64), *SLOPE_U)
    b = np.clip(np.asarray(start_slope[1], dtype=np.float64), -SLOPE_V, SLOPE_V)
    cost = np.empty((height, width), dtype=np.float64)
    settled = np.zeros((height, width), dtype=np.bool_) if settled is None else np.asarray(settled, dtype=np.bool_)
    if settled.shape != (height, width):
        raise ValueError(f"settled: expected shape {(height, width)} (camera a's pixels), got {settled.shape}")
    z_min, z_max = depth_range
    _search(
        np.ascontiguousarray(gray_a, dtype=np.float32), np.ascontiguousarray(gray_b, dtype=np.float32),
        table.frames, float(table.g_min), table.spacing, curves.t1, curves.j1, curves.k1, curves.s[:, 0],
        float(cam_b.f), float(cam_b.p_v), float(cam_b.height), float(cam_b.width), float(z_min), float(z_max),
        TOL.parallel, int(options.window) // 2, int(options.pm_sample_step), float(options.flat_std),
        int(options.pm_iterations), float(options.pm_search_px), float(options.pm_search_slope), int(options.pm_seed),
        settled, u, a, b, cost,
    )  # fmt: skip
    # the answer's row and the edge test from the same table, as the passes read theirs
    offset = u - curves.columns[None, :]  # finite: the start is, and every kept hypothesis
    step = float(options.label_step)
    interior = table.at(offset - step).candidate & table.at(offset + step).candidate
    scored = (cost < NO_COST) & interior
    v = np.where(scored, table.at(offset).v2, np.nan)
    u[~scored], a[~scored], b[~scored] = np.nan, np.nan, np.nan
    return u, v, cost.astype(np.float32), a, b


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
    """
    height, width = gray_a.shape
    # the centre must be a candidate
    if not (-0.5 <= u0 <= width2 - 0.5 and _in_table(frames, g_min, spacing, u0)):
        return 2.0
    _ray_direction(k1, j1, c, s[r], d1)
    norm = np.sqrt(1.0 + s[r] * s[r])
    depth1, depth2, v2, ok = _table_point(frames, g_min, spacing, u0, t1[c], d1, norm, f2, p_v2, parallel_tol)
    if not _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):
        return 2.0
    n = 0
    sa = sb = saa = sbb = sab = 0.0
    total = 0
    for j in range(-radius, radius + 1, step):
        rr = r + j
        if rr < 0 or rr >= height:
            continue
        norm = np.sqrt(1.0 + s[rr] * s[rr])
        for i in range(-radius, radius + 1, step):
            cc = c + i
            if cc < 0 or cc >= width:
                continue
            total += 1
            x = u0 + slope_u * i + slope_v * j
            if not (-0.5 <= x <= width2 - 0.5 and _in_table(frames, g_min, spacing, x)):
                continue
            _ray_direction(k1, j1, cc, s[rr], d1)
            depth1, depth2, y, ok = _table_point(frames, g_min, spacing, x, t1[cc], d1, norm, f2, p_v2, parallel_tol)
            if not (ok and depth1 > 0 and depth2 > 0):
                continue
            value_b = _bilinear(gray_b, x, y)
            if value_b != value_b:  # NaN: off image b
                continue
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
def _search(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, iterations, search_px, search_slope, seed, settled, u, a, b, cost,
):  # fmt: skip  # pragma: no cover - compiled
    """PatchMatch in place on the hypotheses ``u, a, b`` (``(H, W)``), their costs into ``cost``."""
    np.random.seed(seed)
    height, width = u.shape
    d1 = np.empty(3)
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
    for r in range(height):
        for c in range(width):
            cost[r, c] = _cost(gray_a, gray_b, *args, r, c, u[r, c], a[r, c], b[r, c], d1)
    for iteration in range(iterations):
        forward = iteration % 2 == 0
        direction = 1 if forward else -1
        for rr in range(height):
            r = rr if forward else height - 1 - rr
            for cc in range(width):
                c = cc if forward else width - 1 - cc
                # the scanned neighbours' planes, carried to this pixel
                for dr, dc in ((0, -direction), (-direction, 0)):
                    nr, nc = r + dr, c + dc
                    if nr < 0 or nr >= height or nc < 0 or nc >= width:
                        continue
                    u0 = u[nr, nc] - a[nr, nc] * dc - b[nr, nc] * dr
                    trial = _cost(gray_a, gray_b, *args, r, c, u0, a[nr, nc], b[nr, nc], d1)
                    if trial < cost[r, c]:
                        u[r, c], a[r, c], b[r, c], cost[r, c] = u0, a[nr, nc], b[nr, nc], trial
                # random perturbations of its own, halving (none for a settled pixel)
                size_u, size_slope = (0.0, 0.0) if settled[r, c] else (search_px, search_slope)
                while size_u >= 0.05:
                    u0 = u[r, c] + size_u * (2.0 * np.random.random() - 1.0)
                    a0 = a[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    b0 = b[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    a0 = min(max(a0, SLOPE_U[0]), SLOPE_U[1])
                    b0 = min(max(b0, -SLOPE_V), SLOPE_V)
                    trial = _cost(gray_a, gray_b, *args, r, c, u0, a0, b0, d1)
                    if trial < cost[r, c]:
                        u[r, c], a[r, c], b[r, c], cost[r, c] = u0, a0, b0, trial
                    size_u *= 0.5
                    size_slope *= 0.5
    # polish U: a parabola through the costs a half and an eighth of a pixel either side
    for r in range(height if iterations > 0 else 0):
        for c in range(width):
            if settled[r, c] or not cost[r, c] < 2.0:
                continue
            for h in (0.5, 0.125):
                u0, a0, b0 = u[r, c], a[r, c], b[r, c]
                below = _cost(gray_a, gray_b, *args, r, c, u0 - h, a0, b0, d1)
                above = _cost(gray_a, gray_b, *args, r, c, u0 + h, a0, b0, d1)
                best, best_u = cost[r, c], u0
                if below < best:
                    best, best_u = below, u0 - h
                if above < best:
                    best, best_u = above, u0 + h
                curvature = below - 2.0 * cost[r, c] + above
                if below < 2.0 and above < 2.0 and curvature > 0:
                    shift = min(max(0.5 * h * (below - above) / curvature, -h), h)
                    trial = _cost(gray_a, gray_b, *args, r, c, u0 + shift, a0, b0, d1)
                    if trial < best:
                        best, best_u = trial, u0 + shift
                u[r, c], cost[r, c] = best_u, best
