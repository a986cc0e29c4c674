r"""Semi-global aggregation of a cost volume (Hirschmueller 2008) and winner-take-all.

For each path direction ``r`` the aggregated cost is, pixel after pixel along ``r``,

.. math::  L_r(p, d) = C(p, d) + \min\big(L_r(p - r, d),\ L_r(p - r, d \pm 1) + P_1,\
           \min_k L_r(p - r, k) + P_2\big) - \min_k L_r(p - r, k),

with ``L_r(p, d) = C(p, d)`` where ``p - r`` is outside the image, and ``S = sum_r L_r``. The
label axis is the last one (``(H, W, D)``, contiguous). Each path is one compiled sweep
(numba, :func:`_sweep`): columns in the order of ``du`` (rows in the order of ``dv`` for the
vertical paths), the previous column's (row's) ``L_r`` and its minimum kept in a buffer, the
label loop innermost and contiguous. Everything stays uint16: ``L_r <= C_max + P_2`` and 8 of
them fit (checked by :class:`stereo.tolerances.MatcherOptions`). The memory is the cost volume
and the sum, two ``(H, W, D)`` uint16 arrays, plus two ``(H, D)`` (``(W, D)``) buffers.

Why compiled: the recursion is sequential along the path and a NumPy step per column costs
about ten array operations on an ``(H, D)`` slice: on a random 300 x 800 x 100 volume the
NumPy sweeps of all 8 paths took 1.05 s CPU, these take 0.30 s (0.72 s against 0.15-0.20 s
at 33 labels, the refinement's), with bitwise equal results. Compiled with numba's
``error_model="numpy"`` (a division by zero is inf, not an exception check per division).
``tests/stereo/test_sgm.py`` checks every path against the recursion evaluated pixel by pixel
in plain Python.
"""

from __future__ import annotations

import numba
import numpy as np

#: The path directions ``(dv, du)``: 4 paths, then the 4 diagonals.
DIRECTIONS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _step(cell, row, low, p1, p2, here):  # pragma: no cover - compiled
    """One recursion step: ``here = C + min(L, L -+ 1 + P1, min L + P2) - min L``; returns ``min here``."""
    depth = cell.shape[0]
    jump = low + p2
    if depth == 1:
        here[0] = np.int32(cell[0]) + min(row[0], jump) - low
    else:
        last = depth - 1
        here[0] = np.int32(cell[0]) + min(min(row[0], jump), row[1] + p1) - low
        here[last] = np.int32(cell[last]) + min(min(row[last], jump), row[last - 1] + p1) - low
        lowest = min(here[0], here[last])
        for d in range(1, last):  # no branch: it vectorises, the minimum with it
            value = np.int32(cell[d]) + min(min(row[d], jump), min(row[d - 1], row[d + 1]) + p1) - low
            here[d] = value
            lowest = min(lowest, value)
        return lowest
    return here[0]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _start(cell, here):  # pragma: no cover - compiled
    """The first pixel of a path: ``here = C``; returns ``min here``."""
    lowest = np.int32(cell[0])
    for d in range(cell.shape[0]):
        here[d] = np.int32(cell[d])
        lowest = min(lowest, here[d])
    return lowest


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _put(here, out, accumulate):  # pragma: no cover - compiled
    if accumulate:
        for d in range(here.shape[0]):
            out[d] += np.uint16(here[d])
    else:
        for d in range(here.shape[0]):
            out[d] = np.uint16(here[d])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sweep(cost, dv, du, p1, p2, out, accumulate):  # pragma: no cover - compiled
    """``L_r`` of direction ``(dv, du)`` into ``out`` (added when ``accumulate``).

    Memory order throughout: a horizontal path (``dv = 0``) runs along each row; every other
    path runs row after row in the order of ``dv``, the predecessor of ``(v, u)`` being
    ``(v - dv, u - du)`` in the row before (kept with its minimum in a buffer).
    """
    height, width, depth = cost.shape
    p1, p2 = np.int32(p1), np.int32(p2)
    if dv == 0:
        previous = np.zeros(depth, np.int32)
        current = np.zeros(depth, np.int32)
        for v in range(height):
            low = np.int32(0)
            for n in range(width):
                u = n if du > 0 else width - 1 - n
                if n == 0:
                    low = _start(cost[v, u], current)
                else:
                    low = _step(cost[v, u], previous, low, p1, p2, current)
                _put(current, out[v, u], accumulate)
                previous, current = current, previous
        return
    previous = np.zeros((width, depth), np.int32)
    current = np.zeros((width, depth), np.int32)
    previous_min = np.zeros(width, np.int32)
    current_min = np.zeros(width, np.int32)
    for n in range(height):
        v = n if dv > 0 else height - 1 - n
        for u in range(width):
            j = u - du
            if n == 0 or j < 0 or j >= width:  # the path starts here
                current_min[u] = _start(cost[v, u], current[u])
            else:
                current_min[u] = _step(cost[v, u], previous[j], previous_min[j], p1, p2, current[u])
            _put(current[u], out[v, u], accumulate)
        previous, current = current, previous
        previous_min, current_min = current_min, previous_min


def _check(cost: np.ndarray) -> np.ndarray:
    if cost.dtype != np.uint16 or cost.ndim != 3:
        raise ValueError(f"cost: expected an (H, W, D) uint16 volume, got {cost.dtype} {cost.shape}")
    return np.ascontiguousarray(cost)


def path_cost(cost: np.ndarray, direction: tuple[int, int], p1: int, p2: int, out: np.ndarray | None = None):
    """``L_r`` of one direction ``(dv, du)`` for a ``(H, W, D)`` uint16 volume.

    With ``out`` given (``(H, W, D)`` uint16, contiguous), ``L_r`` is *added* into it (the
    aggregation) and ``out`` is returned; otherwise a new ``(H, W, D)`` uint16 array holds ``L_r``.
    """
    cost = _check(cost)
    dv, du = (int(c) for c in direction)
    if (dv, du) not in DIRECTIONS:
        raise ValueError(f"direction: expected one of {DIRECTIONS}, got {direction}")
    accumulate = out is not None
    if out is None:
        out = np.zeros(cost.shape, dtype=np.uint16)
    elif out.shape != cost.shape or out.dtype != np.uint16 or not out.flags.c_contiguous:
        raise ValueError(f"out: expected a contiguous {cost.shape} uint16 array, got {out.dtype} {out.shape}")
    _sweep(cost, dv, du, int(p1), int(p2), out, accumulate)
    return out


def aggregate(cost: np.ndarray, p1: int, p2: int, paths: int = 8) -> np.ndarray:
    """``S = sum_r L_r`` over the first ``paths`` of :data:`DIRECTIONS`, ``(H, W, D)`` uint16."""
    cost = _check(cost)
    total = np.zeros(cost.shape, dtype=np.uint16)
    for direction in DIRECTIONS[:paths]:
        path_cost(cost, direction, p1, p2, out=total)
    return total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _parabola(k, lower, s_best, upper):  # pragma: no cover - compiled
    """``(label, interior)`` of best label ``k``: the parabola's vertex through its neighbours' costs.

    ``lower``, ``upper``: the costs at ``k - 1``, ``k + 1`` (inf: none, the edge of the search);
    the vertex is clipped to half a label; without both neighbours the label is ``k``, not interior.
    """
    inside = np.isfinite(lower) and np.isfinite(upper)
    offset = 0.0
    curvature = lower - 2.0 * s_best + upper
    if inside and curvature > 0:
        offset = min(max(0.5 * (lower - upper) / curvature, -0.5), 0.5)
    return k + offset, inside


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _winners(values, invalid, blocked, label, confidence, best, interior):  # pragma: no cover - compiled
    """Per pixel of ``(N, D)`` ``values``: what :func:`winner` documents, into the ``(N,)`` outputs."""
    count, depth = values.shape
    for n in range(count):
        row, skip = values[n], invalid[n]
        k, s_best = 0, np.inf
        for d in range(depth):  # the first smallest, as argmin
            value = np.inf if skip[d] or row[d] == blocked else np.float64(row[d])
            if value < s_best:
                k, s_best = d, value
        best[n] = k
        if not np.isfinite(s_best):
            label[n], confidence[n], interior[n] = np.nan, 0.0, False
            continue
        lower = np.inf if k == 0 or skip[k - 1] or row[k - 1] == blocked else np.float64(row[k - 1])
        upper = np.inf if k == depth - 1 or skip[k + 1] or row[k + 1] == blocked else np.float64(row[k + 1])
        label[n], interior[n] = _parabola(k, lower, s_best, upper)
        s_second = np.inf
        for d in range(depth):
            if abs(d - k) > 1 and not skip[d] and row[d] != blocked and row[d] < s_second:
                s_second = np.float64(row[d])
        if np.isfinite(s_second) and s_second > 0:
            confidence[n] = min(max(1.0 - s_best / s_second, 0.0), 1.0)
        else:
            confidence[n] = 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _winners_uint16(values, invalid, label, confidence, best, interior):  # pragma: no cover - compiled
    """:func:`_winners` for a uint16 aggregate (65535 not a candidate), in uint16 minima that vectorise.

    A non-candidate is 65535 (above any aggregate); the best is the first label at the minimum
    (as argmin), the second best the minimum outside the best's neighbours: the same labels,
    parabolas and confidences as :func:`_winners`.
    """
    count, depth = values.shape
    blocked = np.uint16(65535)
    masked = np.empty(depth, np.uint16)
    for n in range(count):
        lowest = blocked
        for d in range(depth):
            value = blocked if invalid[n, d] else values[n, d]
            masked[d] = value
            lowest = min(lowest, value)
        if lowest == blocked:
            best[n] = 0
            label[n], confidence[n], interior[n] = np.nan, 0.0, False
            continue
        k = 0
        while masked[k] != lowest:
            k += 1
        best[n] = k
        s_best = np.float64(lowest)
        lower = np.inf if k == 0 or masked[k - 1] == blocked else np.float64(masked[k - 1])
        upper = np.inf if k == depth - 1 or masked[k + 1] == blocked else np.float64(masked[k + 1])
        label[n], interior[n] = _parabola(k, lower, s_best, upper)
        second = blocked
        for d in range(0, max(k - 1, 0)):
            second = min(second, masked[d])
        for d in range(k + 2, depth):
            second = min(second, masked[d])
        if second != blocked and second > 0:
            confidence[n] = min(max(1.0 - s_best / np.float64(second), 0.0), 1.0)
        else:
            confidence[n] = 1.0


def winner(
    total: np.ndarray, invalid: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Winner-take-all with sub-label parabola refinement and a confidence.

    Parameters
    ----------
    total : (H, W, D) aggregated cost (uint16: :func:`aggregate`; float for tests)
    invalid : (H, W, D) bool or None   labels that are not candidates (never chosen as best,
        never used for the parabola or as the second best; in a uint16 volume the value 65535,
        above any aggregate, is not a candidate either)

    Returns
    -------
    label : (H, W) float64   the refined label index: the winner plus the vertex of the parabola
        through it and its two neighbours (at most half a label; NaN where no label is a candidate)
    confidence : (H, W) float32 in [0, 1]   ``1 - S_best / S_second``, the second best taken
        outside the best label's two neighbours (1 where there is no second, 0 where no label
        is a candidate)
    best : (H, W) int64      the integer winner (the first smallest)
    interior : (H, W) bool   both neighbours of the winner are candidates: a true minimum, not
        the edge of the search (a winner at the edge may be a match outside it)
    """
    if total.ndim != 3:
        raise ValueError(f"total: expected an (H, W, D) volume, got shape {total.shape}")
    height, width, depth = total.shape
    if np.issubdtype(total.dtype, np.integer):
        values = np.ascontiguousarray(total, dtype=np.uint16)
        blocked = float(np.iinfo(np.uint16).max)  # above any aggregate (MatcherOptions checks the bound)
    else:
        values = np.ascontiguousarray(total, dtype=np.float64)
        blocked = np.inf
    if invalid is None:
        invalid = np.zeros(total.shape, dtype=bool)
    elif invalid.shape != total.shape:
        raise ValueError(f"invalid: expected shape {total.shape}, got {invalid.shape}")
    count = height * width
    label = np.empty(count, np.float64)
    confidence = np.empty(count, np.float64)
    best = np.empty(count, np.int64)
    interior = np.empty(count, np.bool_)
    flat_values, flat_invalid = values.reshape(count, depth), np.ascontiguousarray(invalid).reshape(count, depth)
    if values.dtype == np.uint16:
        _winners_uint16(flat_values, flat_invalid, label, confidence, best, interior)
    else:
        _winners(flat_values, flat_invalid, blocked, label, confidence, best, interior)
    shape = (height, width)
    return (
        label.reshape(shape),
        confidence.astype(np.float32).reshape(shape),
        best.reshape(shape),
        interior.reshape(shape),
    )
