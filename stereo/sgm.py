r"""Semi-global aggregation of a cost volume (Hirschmueller 2008) and winner-take-all.

For each path direction ``r`` the aggregated cost is, pixel after pixel along ``r``,

.. math::  L_r(p, d) = C(p, d) + \min\big(L_r(p - r, d),\ L_r(p - r, d \pm 1) + P_1,\
           \min_k L_r(p - r, k) + P_2\big) - \min_k L_r(p - r, k),

with ``L_r(p, d) = C(p, d)`` where ``p - r`` is outside the image, and ``S = sum_r L_r``. The
volumes are ``(H, W, D)``; :func:`stereo.cost.cost_volume` stores its volume label-major (the
``(H, W, D)`` view of a ``(D, H, W)`` array) and :func:`aggregate` returns its sum so.
Everything stays uint16: ``L_r <= C_max + P_2`` and 8 of them fit (checked by
:class:`stereo.tolerances.MatcherOptions`).

:func:`aggregate` runs all paths in two compiled calls (:func:`_along`), as OpenCV's
``MODE_HH`` does: the vertical and diagonal paths row after row of the ``(D, H, W)`` planes,
the horizontal ones on the planes' transposes. Subtracting ``min_k L_r(p - r, k)`` from the
kept line first, the step is ``C + min(L', P_2, min(L'_{d-1}, L'_{d+1}) + P_1)``, one loop
over a whole line of pixels per label, in 16-bit lanes (the label axis' ends padded by a
value above any cost). The old form, one sweep per path with the labels innermost
(:func:`_sweep`, :func:`path_cost`), kept about four 64-bit lanes busy on a loop of 33
labels: on a 300 x 800 x 33 volume the 8 paths took 0.13-0.18 s CPU that way, 0.04-0.05 s
now, with the same integers (``tests/stereo/test_sgm.py``; it stays the reference, and the
fallback where ``max C + P_1 + P_2`` reaches 16384, which the matcher's options never do).
:func:`winner` has a label-major form too (:func:`_winners_planes`).

Why compiled: the recursion is sequential along the path; NumPy steps per column took
1.05 s CPU for all 8 paths of a random 300 x 800 x 100 volume. Compiled with numba's
``error_model="numpy"`` (a division by zero is inf, not an exception check per division).
``tests/stereo/test_sgm.py`` checks every path against the recursion evaluated pixel by pixel
in plain Python.
"""

from __future__ import annotations

import cv2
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


#: The label axis' two ends in :func:`_along`'s buffers: above any normalised path cost, so that
#: the edge labels see one neighbour only (and ``_EDGE + P1`` still fits an int16).
_EDGE = 16384


@numba.njit(nogil=True, error_model="numpy", inline="always")
def _row(cost, n, previous, current, offset, p1, p2, out, first):  # pragma: no cover - compiled
    """One path's step into line ``n`` of a label-major ``(D, N, M)`` volume, all its pixels and labels.

    ``previous`` ``(D + 2, M + 2)``: the line before's ``L_r - min_k L_r`` (its own minimum
    taken off, so that ``min L + P2`` is ``P2``), the predecessor of pixel ``m`` at column
    ``m + offset`` (padded: 0 there where the path starts; rows 0 and ``D + 1`` are
    :data:`_EDGE`). ``L_r = C + min(L', P2, min(L'_{d-1}, L'_{d+1}) + P1)`` into ``current``
    ``(D + 2, M + 2)`` and added into ``out[:, n]`` (set when ``first``). uint16 throughout,
    truncated at every step so that it vectorises in 16-bit lanes (the caller checks that
    nothing can wrap).
    """
    depth, _, size = cost.shape
    for d in range(depth):
        for m in range(size):
            j = m + offset
            lower = min(previous[d, j], previous[d + 2, j])
            value = np.uint16(cost[d, n, m] + min(min(previous[d + 1, j], p2), np.uint16(lower + p1)))
            current[d + 1, m + 1] = value
            if first:
                out[d, n, m] = value
            else:
                out[d, n, m] = np.uint16(out[d, n, m] + value)


@numba.njit(nogil=True, error_model="numpy", inline="always")
def _normalise(current, previous, low):  # pragma: no cover - compiled
    """``previous = current - min_k current`` per pixel (real labels and columns only), ``low`` ``(M,)`` scratch."""
    rows, columns = current.shape
    size = columns - 2
    for m in range(size):
        low[m] = current[1, m + 1]
    for d in range(2, rows - 1):
        for m in range(size):
            low[m] = min(low[m], current[d, m + 1])
    for d in range(1, rows - 1):
        for m in range(size):
            previous[d, m + 1] = np.uint16(current[d, m + 1] - low[m])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _along(cost, p1, p2, diagonals, out, accumulate):  # pragma: no cover - compiled
    """The paths along axis 1 of a label-major ``(D, N, M)`` volume, both ways, summed into ``out`` ``(D, N, M)``.

    Each way: the straight path, and with ``diagonals`` the two that also step one pixel along
    axis 2. ``out`` is set (``accumulate`` False) or added to. Line after line, every label and
    pixel of a line in one loop over the pixels (:func:`_row`).
    """
    depth, count, size = cost.shape
    p1, p2 = np.uint16(p1), np.uint16(p2)
    paths = 3 if diagonals else 1
    previous = np.zeros((paths, depth + 2, size + 2), np.uint16)
    current = np.zeros((paths, depth + 2, size + 2), np.uint16)
    low = np.empty(size, np.uint16)
    for sign in (1, -1):
        previous[:] = 0
        previous[:, 0, :] = _EDGE
        previous[:, depth + 1, :] = _EDGE
        for i in range(count):
            n = i if sign > 0 else count - 1 - i
            _row(cost, n, previous[0], current[0], 1, p1, p2, out, sign > 0 and not accumulate)
            if diagonals:  # the predecessor of m at m - 1 (offset 0 in the padded line) and at m + 1
                _row(cost, n, previous[1], current[1], 0, p1, p2, out, False)
                _row(cost, n, previous[2], current[2], 2, p1, p2, out, False)
            for k in range(paths):
                _normalise(current[k], previous[k], low)


def _label_major(volume: np.ndarray) -> np.ndarray:
    """The ``(D, H, W)`` C-contiguous array behind an ``(H, W, D)`` volume (a view when it is stored so)."""
    return np.ascontiguousarray(volume.transpose(2, 0, 1))


def aggregate(cost: np.ndarray, p1: int, p2: int, paths: int = 8) -> np.ndarray:
    """``S = sum_r L_r`` over the first ``paths`` of :data:`DIRECTIONS`, ``(H, W, D)`` uint16.

    Stored label-major (the ``(H, W, D)`` view of a ``(D, H, W)`` array, as
    :func:`stereo.cost.cost_volume` gives its volume; any layout is accepted). All paths in
    two compiled calls (:func:`_along`): the vertical and diagonal paths row after row on
    the ``(D, H, W)`` planes, the horizontal ones on their transposes ``(D, W, H)``; each
    step of a path is then one loop over a whole line of pixels for each label, in 16-bit
    lanes. The same integers as :func:`path_cost` summed (``tests/stereo/test_sgm.py``),
    where ``max C + P1 + P2 < 16384`` (always, for :class:`stereo.tolerances.MatcherOptions`);
    otherwise the paths one by one (:func:`path_cost`).
    """
    if cost.dtype != np.uint16 or cost.ndim != 3:
        raise ValueError(f"cost: expected an (H, W, D) uint16 volume, got {cost.dtype} {cost.shape}")
    if paths not in (4, 8):
        raise ValueError(f"paths: expected 4 or 8, got {paths}")
    height, width, depth = cost.shape
    p1, p2 = int(p1), int(p2)
    if cost.size == 0 or min(p1, p2) < 0 or int(cost.max()) + p1 + p2 >= _EDGE:
        total = np.zeros(cost.shape, dtype=np.uint16)
        for direction in DIRECTIONS[:paths]:
            path_cost(cost, direction, p1, p2, out=total)
        return total
    planes = _label_major(cost)
    total = np.empty((depth, height, width), np.uint16)
    block = min(height, HORIZONTAL_ROWS)  # the horizontal paths a block of rows at a time: small transposes
    across = np.empty((depth, width, block), np.uint16)
    horizontal = np.empty_like(across)
    for top in range(0, height, block):
        rows = min(block, height - top)
        if rows < block:  # the last, partial block in C-contiguous arrays of its own, so _along compiles once
            across = np.empty((depth, width, rows), np.uint16)
            horizontal = np.empty_like(across)
        part, out = across[:, :, :rows], horizontal[:, :, :rows]
        for d in range(depth):
            cv2.transpose(planes[d, top : top + rows], dst=part[d])
        _along(part, p1, p2, False, out, False)
        for d in range(depth):
            cv2.transpose(out[d], dst=total[d, top : top + rows])
    del across, horizontal
    _along(planes, p1, p2, paths == 8, total, True)
    return total.transpose(1, 2, 0)


#: Rows per block of :func:`aggregate`'s horizontal paths (their transposed copies: two
#: ``(D, W, 16)`` uint16 arrays, 7 MB at fig4a's first pass, instead of two whole volumes;
#: 16, 32 and 64 rows took the same time).
HORIZONTAL_ROWS = 16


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


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _winners_planes(values, invalid, label, confidence, best, interior):  # pragma: no cover - compiled
    """:func:`_winners_uint16` for a label-major ``(D, N)`` aggregate and mask: the pixels innermost.

    In blocks of :data:`WINNER_BLOCK` pixels (kept in cache over the labels): the minimum, the
    first label at it, the second best outside its neighbours, label after label with the
    pixels innermost (they vectorise); then per pixel the same parabola and confidence as
    :func:`_winners_uint16` (the same integers, the same float64 operations).
    """
    depth, count = values.shape
    blocked = np.uint16(65535)
    size = WINNER_BLOCK
    lowest = np.empty(size, np.uint16)
    first = np.empty(size, np.int32)
    second = np.empty(size, np.uint16)
    for start in range(0, count, size):
        block = min(size, count - start)
        lowest[:] = blocked
        second[:] = blocked
        first[:] = 0
        for d in range(depth):  # every operand loaded before the selects: they vectorise
            row, skip = values[d, start : start + block], invalid[d, start : start + block]
            for i in range(block):
                value, masked = row[i], skip[i]
                lowest[i] = min(lowest[i], blocked if masked else value)
        for d in range(depth - 1, -1, -1):  # the first label at the minimum: the last one written going down
            row, skip = values[d, start : start + block], invalid[d, start : start + block]
            for i in range(block):
                value, masked, low, here = row[i], skip[i], lowest[i], first[i]
                first[i] = np.int32(d) if (blocked if masked else value) == low else here
        for d in range(depth):
            row, skip = values[d, start : start + block], invalid[d, start : start + block]
            for i in range(block):
                value, masked, near, low = row[i], skip[i], np.int32(d) - first[i], second[i]
                second[i] = min(low, blocked if masked or (near >= -1 and near <= 1) else value)
        for i in range(block):
            n = start + i
            if lowest[i] == blocked:
                best[n] = 0
                label[n], confidence[n], interior[n] = np.nan, 0.0, False
                continue
            k = first[i]
            best[n] = k
            s_best = np.float64(lowest[i])
            lower = np.inf
            if k > 0 and not invalid[k - 1, n] and values[k - 1, n] != blocked:
                lower = np.float64(values[k - 1, n])
            upper = np.inf
            if k < depth - 1 and not invalid[k + 1, n] and values[k + 1, n] != blocked:
                upper = np.float64(values[k + 1, n])
            label[n], interior[n] = _parabola(k, lower, s_best, upper)
            if second[i] != blocked and second[i] > 0:
                confidence[n] = min(max(1.0 - s_best / np.float64(second[i]), 0.0), 1.0)
            else:
                confidence[n] = 1.0


#: Pixels per block of :func:`_winners_planes`.
WINNER_BLOCK = 1024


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
    if invalid is not None and invalid.shape != total.shape:
        raise ValueError(f"invalid: expected shape {total.shape}, got {invalid.shape}")
    count = height * width
    label = np.empty(count, np.float64)
    confidence = np.empty(count, np.float64)
    best = np.empty(count, np.int64)
    interior = np.empty(count, np.bool_)
    shape = (height, width)
    if total.dtype == np.uint16 and total.transpose(2, 0, 1).flags.c_contiguous:  # label-major (aggregate's)
        mask = np.zeros(total.shape, dtype=bool) if invalid is None else np.asarray(invalid, dtype=bool)
        planes, mask = _label_major(total).reshape(depth, count), _label_major(mask).reshape(depth, count)
        _winners_planes(planes, mask, label, confidence, best, interior)
    else:
        if np.issubdtype(total.dtype, np.integer):
            values = np.ascontiguousarray(total, dtype=np.uint16)
            blocked = float(np.iinfo(np.uint16).max)  # above any aggregate (MatcherOptions checks the bound)
        else:
            values = np.ascontiguousarray(total, dtype=np.float64)
            blocked = np.inf
        if invalid is None:
            invalid = np.zeros(total.shape, dtype=bool)
        flat_values, flat_invalid = values.reshape(count, depth), np.ascontiguousarray(invalid).reshape(count, depth)
        if values.dtype == np.uint16:
            _winners_uint16(flat_values, flat_invalid, label, confidence, best, interior)
        else:
            _winners(flat_values, flat_invalid, blocked, label, confidence, best, interior)
    return (
        label.reshape(shape),
        confidence.astype(np.float32).reshape(shape),
        best.reshape(shape),
        interior.reshape(shape),
    )
