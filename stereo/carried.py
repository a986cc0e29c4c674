r"""The carried-back check: a slanted answer that failed the left-right check, confirmed in the other camera.

The left-right check (:func:`stereo.matcher.left_right`) asks camera 2's own answer at a
pixel's landing to come back home. Where camera 2 sees a surface compressed (the far wall
behind the cylinder of Fig. 4) or beside a depth edge, camera 2's window is ambiguous and its
answer often wrong, and a right answer of camera 1 fails the check for camera 2's mistake
(docs/stereo-matcher.md, "The carried-back check"). Here such an answer is asked instead
whether camera 2 *could* have given it back: its plane is carried to camera 2's pixel ``q``
nearest the landing, inverted through the local map of both coordinates (the plane's column
slopes and the exact curve rows of its neighbours, Eq. 14),

.. math::

    \begin{pmatrix} du_2 \\ dv_2 \end{pmatrix} = J \begin{pmatrix} du_1 \\ dv_1 \end{pmatrix},
    \quad J = \begin{pmatrix} A & B \\ \partial v_2 / \partial u_1 & \partial v_2 / \partial v_1 \end{pmatrix},
    \qquad A' = \frac{J_{22}}{\det J}, \quad B' = -\frac{B}{\det J},

and camera 2's window at ``q`` is scored under the carried plane ``u_1 = U' + A' i + B' j``
(the search's own window cost, :func:`stereo.patchmatch.window_costs`). The answer is confirmed
where

- camera 2 cannot tell the carried plane from its own answer: ``carried <= carry_margin *
  own + ref``;
- the carried window matches as well as the pair's good matches do: ``carried <= carry_bound
  * ref``;
- the answer is a distinct minimum along its curve in camera 1: its cost rises by at least
  ``carry_distinct * ref`` ``carry_shift`` px either side (an answer along a straight edge
  parallel to the search, or on a near-flat window, fits anywhere near it and is never
  confirmed);

and, last, where camera 2 does not see another surface in front of it there: no valid answer
lands on one of the 3 x 3 pixels around the landing's more than ``carry_hidden`` nearer camera 2 (:func:`hidden`: a
carried answer beside a depth edge is often the background that the foreground hides from
camera 2, matched because the window is mostly background);

with ``ref`` the lower tenth of camera 1's window costs (:data:`stereo.tolerances.CARRY_REFERENCE`,
at least :data:`stereo.tolerances.PM_COST_FLOOR`; ``1 - ZNCC``): the pair's best matches,
0.015-0.02 on the multiscale rooms and 0.001 on the noiseless analytic plane, whose accidental
fits (0.03-0.2) are then far above the bound while part of the pair has its truth in the
depth range. Where almost none has, the lower tenth is those fits' own cost and some are
confirmed (docs/stereo-matcher.md: 10.5 -> 11.1 % of the plane's out-of-range pixels called
valid with the range cut to 3.0 .. 4.8 m).

Parameters: :class:`stereo.tolerances.MatcherOptions` (``carry_*``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushbroom import PushbroomCamera

from .patchmatch import NO_COST, SLOPE_U, SLOPE_V, search_table, window_costs
from .resample import CurveTable
from .tolerances import CARRY_REFERENCE, MATCHER, PM_COST_FLOOR, MatcherOptions


@dataclass(frozen=True)
class Planes:
    """The slanted search's answer at each pixel of camera ``a``: ``(H_a, W)`` arrays.

    Attributes
    ----------
    searched : bool      the one-way answer here is the search's own (it counts, :func:`stereo.matcher.slanted`)
    slope_u, slope_v : float64   its plane's ``A = du_b/du_a``, ``B = du_b/dv_a``; NaN where the search
                         has no answer (none scored, or the answer is at the edge of the search)
    cost : float32       ``1 - ZNCC`` of the search's kept hypothesis, whether or not it counts (also
                         at the edge of the search); :data:`stereo.patchmatch.NO_COST` where none scored
    """

    searched: np.ndarray
    slope_u: np.ndarray
    slope_v: np.ndarray
    cost: np.ndarray


def plane_rows(
    table: CurveTable, u: np.ndarray, slope_u: np.ndarray, slope_v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(dv_b/du_a, dv_b/dv_a)`` ``(H, W)`` along each pixel's plane, from the exact curve rows at its neighbours.

    Pixel ``(r, c)``'s plane puts its neighbour ``(r + j, c + i)`` at column ``u + slope_u i +
    slope_v j`` of camera ``b``; that neighbour's own curve row there (Eq. 14, ``table``) is where
    the plane puts it in ``v``. Central differences of the four neighbours' rows, one-sided (with
    the pixel's own row) where a neighbour is off the image or not a candidate; NaN where
    neither side has one. ``u`` NaN: NaN.
    """
    height, width = u.shape
    columns = np.arange(width, dtype=np.float64)[None, :]
    centre = _rows_at(table, u - columns)

    def neighbour(di: int, dj: int) -> np.ndarray:
        # neighbour (r + dj, c + di) evaluated at pixel (r, c)'s plane, then moved back to (r, c)
        target = u + slope_u * di + slope_v * dj - (columns + di)
        here_r = slice(max(-dj, 0), height - max(dj, 0))
        here_c = slice(max(-di, 0), width - max(di, 0))
        there_r = slice(max(dj, 0), height - max(-dj, 0))
        there_c = slice(max(di, 0), width - max(-di, 0))
        delta = np.full((height, width), np.nan)
        delta[there_r, there_c] = target[here_r, here_c]
        rows = _rows_at(table, delta)
        back = np.full((height, width), np.nan)
        back[here_r, here_c] = rows[there_r, there_c]
        return back

    def difference(plus, minus):
        central = 0.5 * (plus - minus)
        return np.where(np.isfinite(central), central, np.where(np.isfinite(plus), plus - centre, centre - minus))

    return difference(neighbour(1, 0), neighbour(-1, 0)), difference(neighbour(0, 1), neighbour(0, -1))


def _rows_at(table: CurveTable, delta: np.ndarray) -> np.ndarray:
    """Curve rows ``v_b`` at offsets ``delta`` ``(H, W)``; NaN where ``delta`` is NaN or the point is no candidate."""
    finite = np.isfinite(delta)
    points = table.at(np.where(finite, delta, table.delta_range[0]))
    return np.where(finite & points.candidate, points.v2, np.nan)


def inverse_planes(
    rows: np.ndarray,
    cols: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    slope_u: np.ndarray,
    slope_v: np.ndarray,
    dv_du: np.ndarray,
    dv_dv: np.ndarray,
    shape_b: tuple[int, int],
) -> tuple[np.ndarray, ...]:
    """Camera ``a``'s answers carried to camera ``b``'s pixel nearest each landing, as camera ``b`` planes.

    ``rows, cols`` ``(N,)``: camera ``a``'s pixels; ``u, v``: their landings in camera ``b``;
    ``slope_u, slope_v, dv_du, dv_dv``: the local map's Jacobian ``J`` (module docstring).
    Returns ``(rows_b, cols_b, back_u, slope_u_b, slope_v_b, ok)`` ``(N,)``: camera ``b``'s pixel
    ``q`` (the rounded landing) and the plane ``u_a = back_u + slope_u_b i + slope_v_b j`` around
    it: ``back_u`` the column of camera ``a`` that ``q`` maps back to (first order, through
    ``J``'s inverse), the slopes ``J``'s inverse clipped to those the search may hold
    (:data:`stereo.patchmatch.SLOPE_U`, ``SLOPE_V``: a surface compressed 10x or more stays at
    10); ``ok``: ``J`` finite, ``det J > 0`` and ``slope_u_b > 0`` (the map keeps its orientation:
    no folded window) and ``q`` inside camera ``b``. Where not ``ok``: ``q = (0, 0)``,
    ``back_u`` 0, slopes 1 and 0 (placeholders, never scored by :func:`confirmed`).
    """
    height_b, width_b = shape_b
    det = slope_u * dv_dv - slope_v * dv_du
    q_c, q_r = np.rint(u), np.rint(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = np.isfinite(det) & (det > 0) & (q_c >= 0) & (q_c <= width_b - 1) & (q_r >= 0) & (q_r <= height_b - 1)
        det = np.where(ok, det, 1.0)
        inverse_u, inverse_v = dv_dv / det, -slope_v / det
        ok &= inverse_u > 0
    back_u = cols + inverse_u * (q_c - u) + inverse_v * (q_r - v)
    inverse_u, inverse_v = np.clip(inverse_u, *SLOPE_U), np.clip(inverse_v, -SLOPE_V, SLOPE_V)
    q_r, q_c = np.where(ok, q_r, 0).astype(np.int64), np.where(ok, q_c, 0).astype(np.int64)
    return q_r, q_c, np.where(ok, back_u, 0.0), np.where(ok, inverse_u, 1.0), np.where(ok, inverse_v, 0.0), ok


def reference_cost(cost: np.ndarray) -> float:
    """The pair's good-match cost: the lower :data:`CARRY_REFERENCE` percentile of the scored ``cost``.

    At least :data:`PM_COST_FLOOR` (a noiseless pair keeps its bounds above rounding).
    """
    scored = cost[cost < NO_COST]
    if scored.size == 0:
        return PM_COST_FLOOR
    return max(float(np.percentile(scored, CARRY_REFERENCE)), PM_COST_FLOOR)


def confirmed(
    u: np.ndarray,
    v: np.ndarray,
    planes_a: Planes | None,
    planes_b: Planes | None,
    candidates: np.ndarray,
    gray_a: np.ndarray,
    gray_b: np.ndarray,
    cam_a: PushbroomCamera,
    cam_b: PushbroomCamera,
    depth_range: tuple[float, float],
    options: MatcherOptions = MATCHER,
) -> np.ndarray:
    """``(H_a, W)`` bool: the ``candidates`` whose slanted answer camera ``b`` confirms (module docstring).

    ``u, v`` ``(H_a, W)``: camera ``a``'s answers in camera ``b``; ``planes_a``, ``planes_b``:
    both directions' searches (:class:`Planes`; None, where a direction had nothing to search:
    nothing confirmed); ``candidates`` ``(H_a, W)`` bool, only pixels whose answer is the
    search's own (``planes_a.searched``) are considered. ``depth_range``: metres of camera
    ``a``'s ``z_k`` (the matcher searches both directions with one range).

    Camera ``b``'s own cost at ``q`` is its search's kept hypothesis's (``planes_b.cost``, whether
    that answer counts or not); where it scored none (:data:`NO_COST`) the margin test holds for
    any cost and ``carry_bound`` alone decides. The distinct-minimum test needs the window scored
    at least one side (a centre ``carry_shift`` px off that is no candidate, or a window with too
    few samples, has no cost and is no evidence).
    """
    out = np.zeros(u.shape, dtype=bool)
    if options.carry_margin <= 0 or planes_a is None or planes_b is None:
        return out
    candidates = candidates & planes_a.searched & np.isfinite(u) & np.isfinite(v) & np.isfinite(planes_a.slope_u)
    if not candidates.any():
        return out
    ref = reference_cost(planes_a.cost)
    rows, cols = np.nonzero(candidates)
    count = rows.shape[0]
    plane_u, plane_a, plane_b = u[candidates], planes_a.slope_u[candidates], planes_a.slope_v[candidates]
    curves_table = search_table(cam_a, cam_b, depth_range, options)
    # the answer is a distinct minimum along its curve in camera a: its cost and carry_shift px either side, one call
    shift = float(options.carry_shift)
    costs = window_costs(
        gray_a, gray_b, cam_a, cam_b, depth_range, np.tile(rows, 3), np.tile(cols, 3),
        np.concatenate([plane_u, plane_u - shift, plane_u + shift]), np.tile(plane_a, 3), np.tile(plane_b, 3),
        options, curves_table,
    )  # fmt: skip
    own_a, beside = costs[:count], np.minimum(costs[count : 2 * count], costs[2 * count :])
    distinct = (own_a < NO_COST) & (beside < NO_COST) & (beside - own_a >= options.carry_distinct * ref)
    # the plane carried to camera b's pixel nearest the landing
    dv_du, dv_dv = plane_rows(curves_table[1], np.where(candidates, u, np.nan), planes_a.slope_u, planes_a.slope_v)
    q_r, q_c, back_u, back_a, back_b, ok = inverse_planes(
        rows, cols, plane_u, v[candidates], plane_a, plane_b, dv_du[candidates], dv_dv[candidates], np.shape(gray_b)
    )
    carried = np.full(count, NO_COST)
    ok &= distinct
    if ok.any():
        carried[ok] = window_costs(
            gray_b, gray_a, cam_b, cam_a, depth_range, q_r[ok], q_c[ok], back_u[ok], back_a[ok], back_b[ok], options
        )
    own_b = planes_b.cost[q_r, q_c].astype(np.float64)
    keep = ok & (carried < NO_COST) & (carried <= options.carry_margin * own_b + ref)
    keep &= carried <= options.carry_bound * ref
    out[rows[keep], cols[keep]] = True
    return out


def hidden(
    table: CurveTable,
    u: np.ndarray,
    v: np.ndarray,
    valid: np.ndarray,
    added: np.ndarray,
    shape_b: tuple[int, int],
    fraction: float,
) -> np.ndarray:
    """``(H_a, W)`` bool: the ``added`` answers that camera ``b`` sees behind a ``valid`` one (occluded in ``b``).

    ``table``: the curves of camera ``a``'s pixels in camera ``b`` (:func:`stereo.patchmatch.search_table`);
    ``u, v`` ``(H_a, W)``: every pixel's answer in camera ``b``; ``valid``, ``added`` ``(H_a, W)`` bool.
    Each answer's point has a depth ``z_k`` in camera ``b`` (``depth2``, Eq. 16, from ``table``).
    An added answer is hidden where a valid answer's landing rounds to one of the 3 x 3 pixels
    of camera ``b`` around its own landing's and that point is nearer camera ``b`` than
    ``(1 - fraction)`` times its own: camera ``b`` sees that surface there. Points of one surface
    that camera ``b`` sees compressed land together at nearly one depth and hide none of each
    other. ``fraction`` 1: none hidden.
    """
    out = np.zeros(np.shape(u), dtype=bool)
    if fraction >= 1 or not added.any() or not valid.any():
        return out
    height_b, width_b = shape_b
    columns = np.arange(np.shape(u)[1], dtype=np.float64)[None, :]
    known = (valid | added) & np.isfinite(u) & np.isfinite(v)
    points = table.at(np.where(known, u - columns, table.delta_range[0]))
    known &= points.candidate & np.isfinite(points.depth2)
    with np.errstate(invalid="ignore"):  # camera b's pixels -0.5 .. W - 0.5 (a candidate's landing), its edges included
        known &= (v >= -0.5) & (v <= height_b - 0.5) & (u >= -0.5) & (u <= width_b - 0.5)
    q_r = np.clip(np.floor(np.where(known, v, 0.0) + 0.5), 0, height_b - 1).astype(np.int64)
    q_c = np.clip(np.floor(np.where(known, u, 0.0) + 0.5), 0, width_b - 1).astype(np.int64)
    # the nearest valid point at each of camera b's pixels, then over its 3 x 3 (padded by one)
    front = np.full((height_b + 2, width_b + 2), np.inf)
    seen = known & valid
    np.minimum.at(front, (q_r[seen] + 1, q_c[seen] + 1), points.depth2[seen])
    near = np.full((height_b, width_b), np.inf)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            np.minimum(near, front[dr : dr + height_b, dc : dc + width_b], out=near)
    tested = known & added
    out[tested] = near[q_r[tested], q_c[tested]] < (1.0 - fraction) * points.depth2[tested]
    return out
