r"""Semi-global aggregation of a cost volume (Hirschmueller 2008) and winner-take-all.

For each path direction ``r`` the aggregated cost is, pixel after pixel along ``r``,

.. math::  L_r(p, d) = C(p, d) + \min\big(L_r(p - r, d),\ L_r(p - r, d \pm 1) + P_1,\
           \min_k L_r(p - r, k) + P_2\big) - \min_k L_r(p - r, k),

with ``L_r(p, d) = C(p, d)`` where ``p - r`` is outside the image, and ``S = sum_r L_r``. The
label axis is the last one (``(H, W, D)``). Each path is a sweep over columns (or rows for the
vertical paths) with one vectorised ``(H, D)`` (``(W, D)``) step per column (row); a diagonal
path reads the previous column shifted by one row. Everything stays uint16: ``L_r <= C_max +
P_2`` and 8 of them fit (checked by :class:`stereo.tolerances.MatcherOptions`). The memory is
the cost volume and the sum, two ``(H, W, D)`` uint16 arrays, plus one ``(H, D)`` slice per step.
"""

from __future__ import annotations

import numpy as np

#: The path directions ``(dv, du)``: 4 paths, then the 4 diagonals.
DIRECTIONS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _step(cost: np.ndarray, previous: np.ndarray, p1: int, p2: int) -> np.ndarray:
    """One recursion step: ``(..., D)`` cost and previous ``L`` -> ``L`` (uint16)."""
    low = previous.min(axis=-1, keepdims=True)
    best = np.minimum(previous, low + p2)
    np.minimum(best[..., 1:], previous[..., :-1] + p1, out=best[..., 1:])
    np.minimum(best[..., :-1], previous[..., 1:] + p1, out=best[..., :-1])
    best -= low
    best += cost
    return best


def path_cost(cost: np.ndarray, direction: tuple[int, int], p1: int, p2: int, out: np.ndarray | None = None):
    """``L_r`` of one direction ``(dv, du)`` for a ``(H, W, D)`` uint16 volume.

    With ``out`` given, ``L_r`` is *added* into it (the aggregation) and ``out`` is returned;
    otherwise a new ``(H, W, D)`` uint16 array holds ``L_r``.
    """
    dv, du = direction
    height, width, _ = cost.shape
    accumulate = out is not None
    if out is None:
        out = np.zeros(cost.shape, dtype=np.uint16)

    def put(index, value):
        if accumulate:
            out[index] += value
        else:
            out[index] = value

    if du == 0:  # vertical: sweep rows, (W, D) slices
        rows = range(height) if dv > 0 else range(height - 1, -1, -1)
        previous = None
        for v in rows:
            current = cost[v].copy() if previous is None else _step(cost[v], previous, p1, p2)
            put((v,), current)
            previous = current
        return out
    columns = range(width) if du > 0 else range(width - 1, -1, -1)
    previous = None
    zero = np.zeros((1, cost.shape[2]), dtype=np.uint16)
    for u in columns:
        if previous is None:
            current = cost[:, u].copy()
        else:
            if dv > 0:  # the predecessor of row v is row v - 1 of the previous column
                shifted = np.concatenate([zero, previous[:-1]])
            elif dv < 0:
                shifted = np.concatenate([previous[1:], zero])
            else:
                shifted = previous
            current = _step(cost[:, u], shifted, p1, p2)
        put((slice(None), u), current)
        previous = current
    return out


def aggregate(cost: np.ndarray, p1: int, p2: int, paths: int = 8) -> np.ndarray:
    """``S = sum_r L_r`` over the first ``paths`` of :data:`DIRECTIONS`, ``(H, W, D)`` uint16."""
    if cost.dtype != np.uint16 or cost.ndim != 3:
        raise ValueError(f"cost: expected an (H, W, D) uint16 volume, got {cost.dtype} {cost.shape}")
    total = np.zeros(cost.shape, dtype=np.uint16)
    for direction in DIRECTIONS[:paths]:
        path_cost(cost, direction, p1, p2, out=total)
    return total


def winner(
    total: np.ndarray, invalid: np.ndarray | None = None, overwrite: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Winner-take-all with sub-label parabola refinement and a confidence.

    Parameters
    ----------
    total : (H, W, D) aggregated cost (uint16: :func:`aggregate`; float for tests)
    invalid : (H, W, D) bool or None   labels that are not candidates (never chosen as best,
        never used for the parabola or as the second best)
    overwrite : bool   ``total`` may be used as scratch space (saves a copy of the volume)

    Returns
    -------
    label : (H, W) float64   the refined label index (NaN where no label is a candidate)
    confidence : (H, W) float32 in [0, 1]   ``1 - S_best / S_second``, the second best taken
        outside the best label's two neighbours (1 where there is no second, 0 where no label
        is a candidate)
    best : (H, W) int64      the integer winner
    interior : (H, W) bool   both neighbours of the winner are candidates: a true minimum, not
        the edge of the search (a winner at the edge may be a match outside it)
    """
    if np.issubdtype(total.dtype, np.integer):
        values = total if overwrite else total.copy()
        blocked = np.iinfo(values.dtype).max  # above any aggregate (MatcherOptions checks the bound)
    else:
        values = total.astype(np.float64)
        blocked = np.inf
    if invalid is not None:
        values[invalid] = blocked
    best = np.argmin(values, axis=-1)
    depth = values.shape[-1]

    def at(index):
        taken = np.take_along_axis(values, index[..., None], axis=-1)[..., 0].astype(np.float64)
        return np.where(taken == blocked, np.inf, taken)

    s_best = at(best)
    lower, upper = at(np.maximum(best - 1, 0)), at(np.minimum(best + 1, depth - 1))
    inside = (best > 0) & (best < depth - 1) & np.isfinite(lower) & np.isfinite(upper)
    with np.errstate(divide="ignore", invalid="ignore"):
        curvature = lower - 2 * s_best + upper
        offset = np.where(inside & (curvature > 0), 0.5 * (lower - upper) / curvature, 0.0)
    offset = np.clip(np.nan_to_num(offset), -0.5, 0.5)
    label = np.where(np.isfinite(s_best), best + offset, np.nan)
    for shift in (-1, 0, 1):
        np.put_along_axis(values, np.clip(best + shift, 0, depth - 1)[..., None], blocked, axis=-1)
    s_second = values.min(axis=-1).astype(np.float64)
    s_second = np.where(s_second == blocked, np.inf, s_second)
    with np.errstate(divide="ignore", invalid="ignore"):
        confidence = np.where(np.isfinite(s_second) & (s_second > 0), 1.0 - s_best / s_second, 1.0)
    confidence = np.where(np.isfinite(s_best), confidence, 0.0)
    confidence = np.clip(np.nan_to_num(confidence, nan=0.0), 0.0, 1.0).astype(np.float32)
    return label, confidence, best, inside
