r"""A repair of the slanted answers beside depth edges, with windows guided by the current depths.

After the slanted-window search (:mod:`stereo.patchmatch`) of both directions, the pixels the
left-right check leaves out lie mostly beside depth edges (docs/stereo-matcher.md, "What it
reaches": on fig4a-multiscale 6.0 of the 13.4 missing points within 3 px of an edge, the far
side of a depth edge 39.6 % complete). There a 7 x 7 window straddles two surfaces, and the
nearer one's texture takes the window over (foreground fattening). Intensity-weighted
windows cannot tell the surfaces apart on a grey-on-grey room; the answers already found can.

Here each such pixel of camera ``a`` (not valid, within ``pm_repair_radius`` px of a depth
edge of the current answers) is searched again, with a window whose samples are *masked by
the current answers*: a sample ``q`` of the window counts for the hypothesis
``u_b(u_a + i, v_a + j) = U + A i + B j`` only where the current answer at ``q`` agrees with the
plane there within ``pm_repair_agree_px`` px of camera ``b`` (or where ``q`` has no answer), so
that a hypothesis of the far surface is scored on the far surface's samples and not on the
nearer one's. The hypotheses are the pixel's own answer, the planes of the nearest valid
answers in the 8 directions within ``pm_repair_reach`` px (the surfaces on either side of the
edge), carried to the pixel, the planes of the scanned neighbours being repaired, and random
changes of the best, halving (as :mod:`stereo.patchmatch`); last, ``U`` is polished by a
parabola. A window needs at least ``pm_repair_min_fraction`` of its samples inside camera
``a`` to count, and its camera-``a`` samples must not be flat. The answers are kept under the
same rules as the search's (the centre and its neighbours one ``label_step`` either side
candidates, 5 of 8 neighbours on the plane) and a cost at most ``pm_repair_cost_ratio`` times
the lower quartile of the repair's own costs at a grid of the direction's valid answers, and
both directions' repaired answers are left-right checked as the default's are
(:func:`stereo.matcher.left_right`); ``pm_repair_rounds`` rounds, each guided by the last.
Options: :class:`stereo.tolerances.MatcherOptions` (``pm_repair`` and the ``pm_repair_*``
fields). Off by default: on fig4a-multiscale +1.0 point of completeness at +0.2 points of
bad-1, but the analytic plane's "nothing guessed" bound broken (docs/stereo-matcher.md,
"Tried on 2026-12-21 (eleventh session)").
"""

from __future__ import annotations

import time
from functools import partial

import numba
import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.tolerances import TOL

from . import matcher
from .patchmatch import NO_COST, SLOPE_U, SLOPE_V, _flat_everywhere, _sample_row
from .resample import Curves, CurveTable, _candidate, _table_point
from .tolerances import MATCHER, PM_COST_FLOOR, MatcherOptions

#: Every ``TYPICAL_STRIDE``-th row and column of a direction's valid answers is searched as a
#: target to find the repair's typical good cost (the lower quartile; ``pm_repair_cost_ratio``).
TYPICAL_STRIDE = 8
#: The polish of ``U``: a parabola through the costs this far either side, in turn (px).
POLISH = (0.25,)


def _grown(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` grown by ``radius`` px (a square)."""
    import cv2

    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0


def edge_pixels(u: np.ndarray, jump: float, radius: int) -> np.ndarray:
    """``(H, W)`` bool: within ``radius`` px (Chebyshev) of a depth edge of the answers ``u`` (NaN: none).

    An edge is where the second difference of ``u`` along a row or a column exceeds ``jump``
    px (a plane's is 0, a step's is the step), as :func:`stereo.truth.region_map` finds the
    truth's edges; pixels without an answer are not edges.
    """
    height, width = u.shape
    edge = np.zeros((height, width), dtype=bool)
    with np.errstate(invalid="ignore"):
        for axis in (0, 1):
            if u.shape[axis] < 3:
                continue
            broken = np.abs(np.diff(u, 2, axis=axis)) > jump
            pad = [(0, 0), (0, 0)]
            pad[axis] = (1, 1)
            edge |= np.pad(broken, pad, constant_values=False)
    return _grown(edge, radius) if radius > 0 else edge


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _slopes(u, slope_u, slope_v):  # pragma: no cover - compiled
    """``A = du/dc``, ``B = du/dr`` of the answers ``u`` per pixel, from the side that continues the surface.

    Where both one-sided differences agree within 0.5 px, their mean; else the side whose next
    difference agrees best with it (the other side is across an edge); one side only: that;
    none: ``A`` 1, ``B`` 0. Clipped to :data:`stereo.patchmatch.SLOPE_U`, ``SLOPE_V``.
    """
    height, width = u.shape
    for r in range(height):
        for c in range(width):
            for axis in range(2):
                values = np.full(5, np.nan)
                for k in range(-2, 3):
                    rr, cc = (r + k, c) if axis == 0 else (r, c + k)
                    if 0 <= rr < height and 0 <= cc < width:
                        values[k + 2] = u[rr, cc]
                left, right = values[2] - values[1], values[3] - values[2]
                left2, right2 = values[1] - values[0], values[4] - values[3]
                if abs(left) < np.inf and abs(right) < np.inf:
                    if abs(left - right) <= 0.5:
                        slope = 0.5 * (left + right)
                    else:
                        error_left = abs(left - left2) if abs(left2) < np.inf else np.inf
                        error_right = abs(right - right2) if abs(right2) < np.inf else np.inf
                        slope = left if error_left < error_right else right
                elif abs(left) < np.inf:
                    slope = left
                elif abs(right) < np.inf:
                    slope = right
                else:
                    slope = 0.0 if axis == 0 else 1.0
                if axis == 0:
                    slope_v[r, c] = min(max(slope, -SLOPE_V), SLOPE_V)
                else:
                    slope_u[r, c] = min(max(slope, SLOPE_U[0]), SLOPE_U[1])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _guided_cost(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, flat_std, guide, agree_px, min_fraction, r, c, u0, slope_u, slope_v,
):  # fmt: skip  # pragma: no cover - compiled
    """``1 - ZNCC`` of pixel ``(r, c)``'s window under the plane, over the samples ``guide`` agrees with.

    A sample ``q`` counts where ``guide[q]`` (the current answer's column in camera ``b``) is NaN
    or within ``agree_px`` of the plane's column there; the centre must be a candidate (as
    :func:`stereo.patchmatch._window_cost`'s), the counted samples real points on image ``b``
    and at least ``min_fraction`` of the window's samples inside camera ``a`` (and 3), camera
    ``a``'s samples not flat (``flat_std``). :data:`stereo.patchmatch.NO_COST` where none.
    """
    height, width = gray_a.shape
    height_b, width_b = gray_b.shape
    if not -0.5 <= u0 <= width2 - 0.5:
        return NO_COST
    if not 0.0 <= u0 / spacing - g_min <= frames.shape[0] - 1.0:
        return NO_COST
    sr = s[r]
    d1 = np.empty(3)
    for q in range(3):
        d1[q] = k1[c, q] + sr * j1[c, q]
    depth1, depth2, v2, ok = _table_point(
        frames, g_min, spacing, u0, t1[c], d1, np.sqrt(1.0 + sr * sr), f2, p_v2, parallel_tol
    )
    if not _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):
        return NO_COST
    total = 0
    for j in range(-radius, radius + 1):
        for i in range(-radius, radius + 1):
            if 0 <= r + j < height and 0 <= c + i < width:
                total += 1
    need = max(3, int(np.ceil(min_fraction * total)))
    n = 0
    sa = sb = saa = sbb = sab = 0.0
    for j in range(-radius, radius + 1):
        rr = r + j
        if rr < 0 or rr >= height:
            continue
        srr = s[rr]
        norm = np.sqrt(1.0 + srr * srr)
        for i in range(-radius, radius + 1):
            cc = c + i
            if cc < 0 or cc >= width:
                continue
            x = u0 + slope_u * i + slope_v * j
            g = guide[rr, cc]
            if g == g and abs(g - x) > agree_px:  # the sample belongs to another surface
                continue
            if not (0.0 <= x <= width_b - 1.0 and -0.5 <= x <= width2 - 0.5):
                continue
            position = x / spacing - g_min
            if not 0.0 <= position <= frames.shape[0] - 1.0:
                continue
            y, real = _sample_row(
                frames, position, t1[cc, 0], t1[cc, 1], t1[cc, 2], k1[cc, 0] + srr * j1[cc, 0],
                k1[cc, 1] + srr * j1[cc, 1], k1[cc, 2] + srr * j1[cc, 2], norm, f2, p_v2, parallel_tol,
            )  # fmt: skip
            if not (real and 0.0 <= y <= height_b - 1.0):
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
    if n < need:
        return NO_COST
    var_a = saa / n - (sa / n) ** 2
    var_b = sbb / n - (sb / n) ** 2
    if var_a < flat_std * flat_std or var_b <= 1e-12:
        return NO_COST
    return 1.0 - (sab / n - sa * sb / (n * n)) / np.sqrt(var_a * var_b)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _repair_search(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, flat_std, guide, agree_px, min_fraction, start_u, start_a, start_b, valid, targets, reach, search_px,
    search_slope, scans, seed, polish, u, a, b, cost,
):  # fmt: skip  # pragma: no cover - compiled
    """The guided search at the ``targets`` (``(N, 2)`` rows and columns, in scan order), into ``u, a, b, cost``.

    ``start_u, start_a, start_b`` ``(H, W)``: the current answers' planes (NaN ``u``: none);
    ``valid``: the answers whose planes are offered to the targets beside them. ``u, a, b,
    cost`` ``(H, W)``: filled at the targets (NaN ``u`` and :data:`NO_COST` where nothing
    scored); ``u`` also tells the scans which neighbours are targets (finite) already.
    """
    np.random.seed(seed)
    height, width = guide.shape
    args = (gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max,
            parallel_tol, radius, flat_std, guide, agree_px, min_fraction)  # fmt: skip
    count = targets.shape[0]
    is_target = np.zeros((height, width), dtype=np.bool_)
    for k in range(count):
        is_target[targets[k, 0], targets[k, 1]] = True
    for scan in range(scans):
        forward = scan % 2 == 0
        direction = 1 if forward else -1
        for kk in range(count):
            k = kk if forward else count - 1 - kk
            r, c = targets[k, 0], targets[k, 1]
            if scan == 0:
                best_u, best_a, best_b, best = np.nan, 1.0, 0.0, NO_COST
                if start_u[r, c] == start_u[r, c]:
                    best_u, best_a, best_b = start_u[r, c], start_a[r, c], start_b[r, c]
                    best = _guided_cost(*args, r, c, best_u, best_a, best_b)
                # the nearest valid answer in each of the 8 directions: the surfaces on either side
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        if dr == 0 and dc == 0:
                            continue
                        for step in range(1, reach + 1):
                            nr, nc = r + step * dr, c + step * dc
                            if nr < 0 or nr >= height or nc < 0 or nc >= width:
                                break
                            if valid[nr, nc] and start_u[nr, nc] == start_u[nr, nc]:
                                u0 = start_u[nr, nc] - start_a[nr, nc] * (nc - c) - start_b[nr, nc] * (nr - r)
                                trial = _guided_cost(*args, r, c, u0, start_a[nr, nc], start_b[nr, nc])
                                if trial < best:
                                    best_u, best_a, best_b, best = u0, start_a[nr, nc], start_b[nr, nc], trial
                                break
            else:
                best_u, best_a, best_b, best = u[r, c], a[r, c], b[r, c], cost[r, c]
            # the scanned neighbours being repaired
            for dr, dc in ((0, -direction), (-direction, 0)):
                nr, nc = r + dr, c + dc
                if nr < 0 or nr >= height or nc < 0 or nc >= width or not is_target[nr, nc]:
                    continue
                if not u[nr, nc] == u[nr, nc] or not cost[nr, nc] < NO_COST:
                    continue
                u0 = u[nr, nc] - a[nr, nc] * dc - b[nr, nc] * dr
                if u0 == best_u and a[nr, nc] == best_a and b[nr, nc] == best_b:
                    continue
                trial = _guided_cost(*args, r, c, u0, a[nr, nc], b[nr, nc])
                if trial < best:
                    best_u, best_a, best_b, best = u0, a[nr, nc], b[nr, nc], trial
            # random changes of the best, halving
            size_u, size_slope = search_px, search_slope
            while size_u >= 0.05:
                u0 = best_u + size_u * (2.0 * np.random.random() - 1.0)
                a0 = min(max(best_a + size_slope * (2.0 * np.random.random() - 1.0), SLOPE_U[0]), SLOPE_U[1])
                b0 = min(max(best_b + size_slope * (2.0 * np.random.random() - 1.0), -SLOPE_V), SLOPE_V)
                if best < NO_COST:
                    trial = _guided_cost(*args, r, c, u0, a0, b0)
                    if trial < best:
                        best_u, best_a, best_b, best = u0, a0, b0, trial
                size_u *= 0.5
                size_slope *= 0.5
            u[r, c], a[r, c], b[r, c], cost[r, c] = best_u, best_a, best_b, best
    # polish U: a parabola through the costs a half and an eighth of a pixel either side
    for k in range(count):
        r, c = targets[k, 0], targets[k, 1]
        if not cost[r, c] < NO_COST:
            continue
        for h in polish:
            u0, a0, b0 = u[r, c], a[r, c], b[r, c]
            below = _guided_cost(*args, r, c, u0 - h, a0, b0)
            above = _guided_cost(*args, r, c, u0 + h, a0, b0)
            best, best_u = cost[r, c], u0
            if below < best:
                best, best_u = below, u0 - h
            if above < best:
                best, best_u = above, u0 + h
            curvature = below - 2.0 * cost[r, c] + above
            if below < NO_COST and above < NO_COST and curvature > 0:
                shift = min(max(0.5 * h * (below - above) / curvature, -h), h)
                trial = _guided_cost(*args, r, c, u0 + shift, a0, b0)
                if trial < best:
                    best, best_u = trial, u0 + shift
            u[r, c], cost[r, c] = best_u, best


def _kernel_args(gray_a, gray_b, cam_a, cam_b, depth_range, guide, options):
    """The leading arguments of :func:`_guided_cost` (camera ``b``'s frames over all its columns), and the curves."""
    curves = Curves(cam_a, cam_b, depth_range)
    low, high = -0.5 - curves.columns.max(), cam_b.width - 0.5 - curves.columns.min()
    table = CurveTable(curves, low - 1.0, high + 1.0, options.table_spacing)
    z_min, z_max = depth_range
    args = (
        np.ascontiguousarray(gray_a, dtype=np.float32), np.ascontiguousarray(gray_b, dtype=np.float32),
        table.frames, float(table.g_min), table.spacing, curves.t1, curves.j1, curves.k1, curves.s[:, 0],
        float(cam_b.f), float(cam_b.p_v), float(cam_b.height), float(cam_b.width), float(z_min), float(z_max),
        TOL.parallel, int(options.window) // 2, float(options.flat_std), np.ascontiguousarray(guide, dtype=np.float64),
        float(options.pm_repair_agree_px), float(options.pm_repair_min_fraction),
    )  # fmt: skip
    return args, curves, table


def window_cost(gray_a, gray_b, cam_a, cam_b, depth_range, guide, r, c, u0, slope_u, slope_v, options=MATCHER) -> float:
    """:func:`_guided_cost` of pixel ``(r, c)`` under the plane ``(u0, slope_u, slope_v)``, guided by ``guide``."""
    args, _, _ = _kernel_args(gray_a, gray_b, cam_a, cam_b, depth_range, guide, options)
    return float(_guided_cost(*args, int(r), int(c), float(u0), float(slope_u), float(slope_v)))


def guided_search(
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    current: np.ndarray,
    valid: np.ndarray,
    targets: np.ndarray,
    options: MatcherOptions = MATCHER,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The guided search of camera ``a`` in camera ``b`` at the ``targets`` (``(H_a, W)`` bool).

    ``current`` ``(H_a, W)``: the current answers' columns in camera ``b`` (NaN: none), which
    guide every window and give the hypotheses; ``valid``: those whose planes are offered.
    Returns ``u, v, cost, slope_u, slope_v`` ``(H_a, W)``: at the targets the kept hypothesis
    (``u``, ``v`` NaN where none scored or it is at the edge of the search, as
    :func:`stereo.patchmatch.patchmatch`'s), NaN / :data:`NO_COST` elsewhere.
    """
    height, width = gray_a.shape
    for name, array in (("current", current), ("valid", valid), ("targets", targets)):
        if np.shape(array) != (height, width):
            raise ValueError(f"{name}: expected shape {(height, width)} (camera a's pixels), got {np.shape(array)}")
    current = np.ascontiguousarray(current, dtype=np.float64)
    start_a, start_b = np.empty((height, width)), np.empty((height, width))
    _slopes(current, start_a, start_b)
    args, curves, table = _kernel_args(gray_a, gray_b, cam_a, cam_b, depth_range, current, options)
    u = np.full((height, width), np.nan)
    a, b = np.full((height, width), np.nan), np.full((height, width), np.nan)
    cost = np.full((height, width), NO_COST)
    where = np.argwhere(np.asarray(targets, dtype=bool)).astype(np.int64)  # row-major: the scan order
    _repair_search(
        *args, current, start_a, start_b, np.asarray(valid, dtype=np.bool_), where, int(options.pm_repair_reach),
        float(options.pm_search_px) / 2, float(options.pm_search_slope) / 2, int(options.pm_repair_scans),
        int(options.pm_seed) + 1, POLISH, u, a, b, cost,
    )  # fmt: skip
    scored = cost < NO_COST
    offset = np.where(scored, u - curves.columns[None, :], 0.0)
    step = float(options.label_step)
    scored &= table.uncut(offset - step) & table.uncut(offset + step)
    v = np.where(scored, table.at(offset).v2, np.nan)
    u[~scored], a[~scored], b[~scored] = np.nan, np.nan, np.nan
    return u, v, cost.astype(np.float32), a, b


def _one_direction(one_way, valid, gray_a, gray_b, cam_a, cam_b, depth_range, options, typical=None, near=None):
    """One direction's repair: ``(repaired OneWay, targets, typical cost, repaired pixels)`` (:func:`repair`).

    ``typical``: the direction's typical good cost of the repair's windows (None: found here,
    the lower quartile of the guided search at a grid of the valid answers). ``near``: only
    targets there (None: every target); a window flat everywhere is never a target.
    """
    start, cpu = time.perf_counter(), time.thread_time()
    current = np.where(one_way.found, one_way.u, np.nan)
    targets = ~valid & edge_pixels(current, options.pm_repair_jump_px, int(options.pm_repair_radius))
    targets &= ~_flat_everywhere(np.ascontiguousarray(gray_a, dtype=np.float32), int(options.window) // 2, 1,
                                 float(options.flat_std))  # fmt: skip
    if near is not None:
        targets &= near
    if typical is None:
        sample = np.zeros(valid.shape, dtype=bool)
        sample[::TYPICAL_STRIDE, ::TYPICAL_STRIDE] = True
        sample &= valid & np.isfinite(current)
        _, _, costs, _, _ = guided_search(gray_a, gray_b, cam_a, cam_b, depth_range, current, valid, sample, options)
        good = costs[sample][costs[sample] < NO_COST]
        typical = max(float(np.percentile(good, 25.0)), PM_COST_FLOOR) if good.size else PM_COST_FLOOR
    u, v, cost, slope_u, slope_v = guided_search(
        gray_a, gray_b, cam_a, cam_b, depth_range, current, valid, targets, options
    )
    found = np.isfinite(u) & np.isfinite(v)
    found[found] &= cam_b.on_detector(v[found]) & cam_b.in_time(u[found])
    # 5 of 8 neighbours on the plane, among the repaired answers and the current ones around them
    merged = np.where(found, u, current)
    found &= matcher.coherent(merged, slope_u, slope_v) >= options.pm_min_support
    found &= cost <= options.pm_repair_cost_ratio * typical
    u_out = np.where(found, u, one_way.u)
    v_out = np.where(found, v, one_way.v)
    confidence = np.where(found, np.clip(1.0 - cost, 0.0, 1.0), one_way.confidence).astype(np.float32)
    seconds = dict(one_way.seconds, repair=time.perf_counter() - start, repair_cpu=time.thread_time() - cpu)
    repaired = matcher.OneWay(u_out, v_out, one_way.found | found, confidence, one_way.flat, one_way.labels, seconds, 1)
    return repaired, targets, typical, found


def after_slanted(
    forward, backward, forward_s, backward_s, chosen, valid, gray1, gray2, cam1, cam2, depth_range, options, pool=None
):
    """:func:`stereo.matcher._with_slanted`'s answer with the repair: ``(chosen', valid')``.

    ``forward``, ``backward``: the last pass's answers; ``forward_s``, ``backward_s``: the
    slanted search's; ``chosen``, ``valid``: the forward answers and validity the default
    gives (the slanted answer where it passes the check or the pass's does not). Camera 2's
    answers are chosen the same way; both directions are repaired (:func:`repair`), and a
    pixel not valid before is valid where its repaired answer passes the check.
    """
    scale = options.lr_scale_max, options.lr_scale_agree
    tolerance = options.lr_tolerance
    valid_b = matcher.left_right(backward, forward, tolerance, *scale)
    valid_bs = matcher.left_right(backward_s, forward_s, tolerance, *scale)
    take = valid_bs | ~valid_b
    chosen_b = matcher.OneWay(
        np.where(take, backward_s.u, backward.u),
        np.where(take, backward_s.v, backward.v),
        np.where(take, backward_s.found, backward.found),
        np.where(take, backward_s.confidence, backward.confidence),
        backward.flat,
        backward.labels,
        backward_s.seconds,
        1,
    )
    repaired, added, _ = repair(
        chosen, chosen_b, valid, valid_b | valid_bs, gray1, gray2, cam1, cam2, depth_range, options, pool
    )
    out = matcher.OneWay(
        np.where(added, repaired.u, chosen.u),
        np.where(added, repaired.v, chosen.v),
        chosen.found | added,
        np.where(added, repaired.confidence, chosen.confidence),
        chosen.flat,
        chosen.labels,
        repaired.seconds,
        1,
    )
    return out, valid | added


def repair(
    forward, backward, valid_forward, valid_backward, gray1, gray2, cam1, cam2, depth_range, options=MATCHER, pool=None
):
    """Both directions' answers repaired beside depth edges, and the left-right check of the result.

    ``forward``, ``backward``: the current answers (:class:`stereo.matcher.OneWay`, full
    resolution) of camera 1 in 2 and 2 in 1; ``valid_forward``, ``valid_backward``: which of
    them pass the check now. ``pm_repair_rounds`` rounds, each guided by the answers of the
    one before and (after the first) only near what it changed. Returns ``(forward', added,
    last)``: the forward answers with the repaired ones in place, the pixels not valid before
    whose repaired answer passes the same left-right check (``lr_tolerance``, the coarser
    image's pixels) against the repaired backward answers (``(H1, W)`` bool), and the last
    round's :func:`_one_direction` results of both directions.
    """
    scale = options.lr_scale_max, options.lr_scale_agree
    current, now, typical = (forward, backward), (valid_forward, valid_backward), (None, None)
    near = (None, None)
    for _ in range(int(options.pm_repair_rounds)):
        repaired_forward, repaired_backward = matcher._both(
            pool,
            partial(_one_direction, current[0], now[0], gray1, gray2, cam1, cam2, depth_range, options, typical[0],
                    near[0]),
            partial(_one_direction, current[1], now[1], gray2, gray1, cam2, cam1, depth_range, options, typical[1],
                    near[1]),
        )  # fmt: skip
        typical = repaired_forward[2], repaired_backward[2]
        previous = now
        current = repaired_forward[0], repaired_backward[0]
        passed = (
            matcher.left_right(current[0], current[1], options.lr_tolerance, *scale),
            matcher.left_right(current[1], current[0], options.lr_tolerance, *scale),
        )
        now = valid_forward | passed[0], valid_backward | passed[1]
        # the next round only where a window or a neighbour's plane changed: near a repaired answer or a new valid one
        reach = int(options.pm_repair_reach)
        near = tuple(
            _grown(repaired[3] | (valid & ~before), reach)
            for repaired, valid, before in zip((repaired_forward, repaired_backward), now, previous, strict=True)
        )
    return current[0], passed[0] & ~valid_forward, (repaired_forward, repaired_backward)
