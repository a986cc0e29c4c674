r"""Image 2 along the epipolar curves of camera 1's pixels, one candidate column offset at a time.

A *label* ``d`` (pixels) names, for every pixel ``(u1, v1)`` of camera 1, the point of its
epipolar curve in camera 2 at column ``u2 = u1 + d``: ``v2`` from Eqs. 14-16 (camera 1's view
ray at ``u1`` meets camera 2's view plane at ``u2`` at depth ``z_k1 = lambda``),

.. math::  \lambda = \frac{-i_2 \cdot (t_1 - t_2)}{i_2 \cdot d_1}, \quad
           y_2 = j_2 \cdot (t_1 - t_2) + \lambda\, j_2 \cdot d_1, \quad
           z_2 = k_2 \cdot (t_1 - t_2) + \lambda\, k_2 \cdot d_1, \quad v_2 = f_2 y_2 / z_2 + p_{v2},

with ``d1 = k1 + s j1``, ``s = (v1 - p_v1) / f1``: the same equations as
:func:`pushbroom.epipolar_curve` (a test checks they agree to 1e-9 px). Written here in the
form that is linear in ``s`` (every dot product is ``a + s b`` with ``a, b`` per column), so that
one label over the whole image costs a few ``(H, W)`` array operations instead of one
``(H, D)`` curve evaluation per column (25 ms each at 300 x 410).

A candidate is *real* (``depth1 > 0``, ``depth2 > 0``, not parallel: fake structure is never a
candidate), on camera 2's detector (``-0.5 <= v2 <= H2 - 0.5``) and in its time range
(``-0.5 <= u2 <= W - 0.5``), and, when a depth range is given, ``z_min <= depth1 <= z_max``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.tolerances import TOL


@dataclass(frozen=True)
class CurvePoints:
    """The curve points of every camera-1 pixel at one label: ``(H1, W)`` arrays.

    Attributes
    ----------
    u2 : (W,) or (H1, W) float64   candidate column (``base + d``), pixels
    v2 : (H1, W) float64    Eq. 14, pixels; NaN where parallel
    depth1, depth2 : (H1, W) float64   ``z_k`` of the curve point in camera 1 / camera 2, metres
                   (None from a :class:`LabelSweep`, which keeps only ``v2`` and the test)
    candidate : (H1, W) bool   real, on the detector, in time, in the depth range
    """

    u2: np.ndarray
    v2: np.ndarray
    depth1: np.ndarray
    depth2: np.ndarray
    candidate: np.ndarray


@dataclass(frozen=True)
class LabelSweep:
    """The curve points of camera 1's pixels at ``count`` labels, from :meth:`CurveTable.sweep`.

    Calling it with a label index gives that label's :class:`CurvePoints` (``depth1``,
    ``depth2`` None: not kept): ``u2 = columns + (centre + (first + index) step)``, ``columns``
    ``(1, C)``, ``centre`` ``(R, C)`` float64 (:meth:`CurveTable.sweep`);
    ``v2`` ``(count, R, C)`` float32 (NaN where parallel); ``candidate`` ``(count, R, C)`` bool.
    """

    columns: np.ndarray
    centre: np.ndarray
    step: float
    first: int
    v2: np.ndarray
    candidate: np.ndarray

    def __call__(self, index: int) -> CurvePoints:
        u2 = self.columns + (self.centre + (self.first + index) * self.step)
        return CurvePoints(u2, self.v2[index], None, None, self.candidate[index])


class Curves:
    """The epipolar curves of all pixels of camera 1 in camera 2, evaluated one label at a time.

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera    (camera 1: the pixels; camera 2: where they are searched)
    depth_range : (z_min, z_max) metres or None   candidates outside it are not candidates
    rows : (R,) or None   the camera-1 rows evaluated (default all ``H1``; a subset for a quick scan)
    columns : (C,) or None   the camera-1 columns evaluated (default all ``W``; every other one for
        the matcher's coarse first pass). Every array below is ``(R, C)``.
    """

    def __init__(self, cam1: PushbroomCamera, cam2: PushbroomCamera, depth_range=None, rows=None, columns=None):
        self.cam1, self.cam2 = cam1, cam2
        self.depth_range = None if depth_range is None else (float(depth_range[0]), float(depth_range[1]))
        self.rows = np.arange(cam1.height, dtype=np.float64) if rows is None else np.asarray(rows, dtype=np.float64)
        self.columns = (
            np.arange(cam1.width, dtype=np.float64) if columns is None else np.asarray(columns, dtype=np.float64)
        )
        self.s = ((self.rows - cam1.p_v) / cam1.f)[:, None]  # (R, 1)
        rotation1, t1 = cam1.frames(self.columns)  # (W, 3, 3), (W, 3)
        # contiguous (C, 3) copies: the compiled loops index them per pixel
        self.t1 = np.ascontiguousarray(t1)
        self.j1, self.k1 = np.ascontiguousarray(rotation1[:, 1, :]), np.ascontiguousarray(rotation1[:, 2, :])
        self.ray_norm = np.sqrt(1.0 + self.s**2)  # |d1| (j, k orthonormal)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), len(self.columns)

    def at(self, d: float, base: np.ndarray | None = None) -> CurvePoints:
        """The curve point of every camera-1 pixel at column ``u2 = base + d`` of camera 2.

        ``base`` pixels: ``(C,)`` one column per camera-1 column (default ``u1``,
        :func:`stereo.labels.base_columns`), or ``(H1, W)`` one per pixel (a refinement around
        an earlier estimate, ``(R, C)``); ``CurvePoints.u2`` has the shape of ``base``.
        """
        u2 = (self.columns if base is None else np.asarray(base, dtype=np.float64)) + float(d)
        rotation2, t2 = self.cam2.frames(u2)
        i2, j2, k2 = rotation2[..., 0, :], rotation2[..., 1, :], rotation2[..., 2, :]
        offset = self.t1 - t2  # (W, 3) or (H, W, 3)
        if u2.ndim == 1:

            def dot(a, b):
                return np.einsum("wc,wc->w", a, b)[None, :]  # (1, W)

        else:

            def dot(a, b):
                return np.einsum("hwc,hwc->hw", a, np.broadcast_to(b, a.shape))  # (H, W)

        s = self.s
        denominator = dot(i2, self.k1) + s * dot(i2, self.j1)  # i2 . d1, (H, W)
        parallel = np.abs(denominator) <= TOL.parallel * self.ray_norm
        with np.errstate(divide="ignore", invalid="ignore"):
            depth1 = np.where(parallel, np.nan, -dot(i2, offset) / denominator)
            y2 = dot(j2, offset) + depth1 * (dot(j2, self.k1) + s * dot(j2, self.j1))  # Eq. 15
            depth2 = dot(k2, offset) + depth1 * (dot(k2, self.k1) + s * dot(k2, self.j1))  # Eq. 16
            v2 = self.cam2.f * y2 / depth2 + self.cam2.p_v  # Eq. 14
            candidate = ~parallel & (depth1 > 0) & (depth2 > 0) & self.cam2.on_detector(v2)
            candidate &= self.cam2.in_time(u2 if u2.ndim == 2 else u2[None, :])
            if self.depth_range is not None:
                candidate &= (depth1 >= self.depth_range[0]) & (depth1 <= self.depth_range[1])
        return CurvePoints(u2, v2, depth1, depth2, candidate)


class CurveTable:
    """The curves of camera 1's pixels at columns ``u2 = u1 + delta`` for any offsets ``delta``.

    Camera 2's frames (``i2, j2, k2, t2``) are tabulated once on a grid of ``spacing`` pixels
    of ``u2`` covering ``u1 + delta`` (one ``frames`` call, ``(G, 12)``: small enough to stay in
    cache) and interpolated linearly in ``u2``; every dot product of the equations above is
    linear in them, so this is the same as interpolating the curve's coefficients. Any map of
    per-pixel offsets is then one gather and a few ``(H1, W)`` operations (:meth:`at`): how a
    refinement searches around a per-pixel estimate. The frames are smooth in time, so the
    interpolation error is ``spacing^2 / 8`` times their second derivative: at a quarter
    pixel, well under 1e-4 px in ``v2`` on the shipped pairs (a test bounds it).

    Parameters
    ----------
    curves : Curves
    delta_min, delta_max : float, px   the offsets covered
    spacing : float, px                the grid of the table
    """

    def __init__(self, curves: Curves, delta_min: float, delta_max: float, spacing: float = 0.25):
        self.curves, self.spacing = curves, float(spacing)
        self.g_min = int(np.floor((curves.columns.min() + float(delta_min)) / self.spacing))
        self.g_max = int(np.ceil((curves.columns.max() + float(delta_max)) / self.spacing)) + 1
        self.delta_range = (float(delta_min), float(delta_max))
        rotation2, t2 = curves.cam2.frames(np.arange(self.g_min, self.g_max + 1) * self.spacing)
        # (G, 12): i2 (3), j2 (3), k2 (3), t2 (3) of each entry, the two entries of a lookup contiguous
        self.frames = np.ascontiguousarray(np.concatenate([rotation2.reshape(-1, 9), t2], axis=1))

    def at(self, delta: np.ndarray) -> CurvePoints:
        """The curve points at ``u2 = u1 + delta`` for a ``(R, C)`` map of offsets ``delta`` (pixels).

        ``delta`` may also be ``(C,)``, one offset per column (the first pass's labels): then
        camera 2's frame is interpolated once per column and the curve's coefficients are
        linear in ``s`` (:func:`_column_points`), the same equations regrouped (equal to the
        per-pixel evaluation to rounding, 1e-12 px); ``CurvePoints.u2`` is then ``(C,)``.
        Offsets outside ``[delta_min, delta_max]`` are not candidates. One compiled pass over the
        pixels (:func:`_table_points`): the interpolation, Eqs. 14-16 and the candidate test,
        without ``(12, R, C)`` temporaries.
        """
        curves, cam2 = self.curves, self.curves.cam2
        delta = np.asarray(delta, dtype=np.float64)
        per_column = delta.shape == curves.shape[1:]
        if delta.shape != curves.shape and not per_column:
            raise ValueError(f"delta: expected shape {curves.shape} or {curves.shape[1:]}, got {delta.shape}")
        z_range = (-np.inf, np.inf) if curves.depth_range is None else curves.depth_range
        shape = curves.shape
        v2, depth1, depth2 = (np.empty(shape) for _ in range(3))
        candidate = np.empty(shape, dtype=np.bool_)
        kernel = _column_points if per_column else _table_points
        kernel(
            self.frames, float(self.g_min), self.spacing, curves.columns, curves.t1, curves.j1, curves.k1,
            curves.s[:, 0], np.ascontiguousarray(delta), self.delta_range[0], self.delta_range[1], float(cam2.f),
            float(cam2.p_v), float(cam2.height), float(cam2.width), float(z_range[0]), float(z_range[1]),
            TOL.parallel, v2, depth1, depth2, candidate,
        )  # fmt: skip
        u2 = curves.columns + delta if per_column else curves.columns[None, :] + delta
        return CurvePoints(u2, v2, depth1, depth2, candidate)

    def uncut(self, delta: np.ndarray, searched: np.ndarray | bool = True) -> np.ndarray:
        """``(R, C)`` bool: a winner beside the offsets ``delta`` is not cut off by the search there.

        True where the curve point at ``u2 = u1 + delta`` is a candidate that was searched
        (``searched``: the label lies in the searched set), or is no real point at
        all (``depth1`` or ``depth2`` not positive: the curve has passed through infinity, as it
        does right beyond the far bound where the offset has saturated with depth, on turning
        pairs). False where it is a real point the search left out (beyond the depth range, off
        camera 2's detector or time range) or lies outside the table's offsets: a winner there
        may be the edge of a minimum outside the search.
        """
        delta = np.asarray(delta, dtype=np.float64)
        points = self.at(delta)
        inside = (delta >= self.delta_range[0]) & (delta <= self.delta_range[1])
        with np.errstate(invalid="ignore"):
            real = (points.depth1 > 0) & (points.depth2 > 0)
        return (points.candidate & searched) | (inside & ~real)

    def sweep(self, centre: np.ndarray, step: float, first: int, count: int) -> LabelSweep:
        """The curve points of ``count`` labels ``u2 = u1 + centre + (first + l) step``, ``l = 0 .. count - 1``.

        ``centre`` ``(R, C)`` pixels. What :meth:`at` gives for ``centre + (first + l) step``, but computed
        column by column with camera 2's frames reduced once per column to the nine
        coefficients of the curve (:func:`_sweep_points`; the dot products of Eqs. 14-16 with
        the column's ray are linear in the frames, so interpolating them is interpolating the
        frames: equal to :meth:`at` to rounding, 1e-12 px), every label of a pixel in one loop.
        Kept: ``v2`` (float32: what ``cv2.remap`` reads) and the candidate test, ``(count, R,
        C)``, 5 bytes a cell (:class:`LabelSweep`).
        """
        curves, cam2 = self.curves, self.curves.cam2
        centre = np.ascontiguousarray(centre, dtype=np.float64)
        if centre.shape != curves.shape:
            raise ValueError(f"centre: expected shape {curves.shape}, got {centre.shape}")
        z_range = (-np.inf, np.inf) if curves.depth_range is None else curves.depth_range
        count = int(count)
        if not step > 0 or count < 1:
            raise ValueError(f"sweep: expected step > 0 and count >= 1, got step {step}, count {count}")
        v2 = np.empty((count, *curves.shape), dtype=np.float32)
        candidate = np.empty((count, *curves.shape), dtype=np.bool_)
        _sweep_points(
            self.frames, float(self.g_min), self.spacing, curves.columns, curves.t1, curves.j1, curves.k1,
            curves.s[:, 0], centre, float(step), int(first), self.delta_range[0], self.delta_range[1], float(cam2.f),
            float(cam2.p_v), float(cam2.height), float(cam2.width), float(z_range[0]), float(z_range[1]),
            TOL.parallel, v2, candidate,
        )  # fmt: skip
        return LabelSweep(curves.columns[None, :], centre, float(step), int(first), v2, candidate)

    def column_range(self, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per pixel, the lowest and highest candidate ``u2 = u1 + d`` over the offsets ``d``: ``(R, C)``.

        ``offsets`` ``(K,)`` pixels, inside ``[delta_min, delta_max]``; inf / -inf where none is a
        candidate. The same candidate test as :meth:`at`, one compiled pass (:func:`_table_range`);
        a pixel in which no offset is a candidate is looked at between them (:func:`_narrow_range`:
        where its whole depth range spans less than a step, on turning pairs).
        """
        curves, cam2 = self.curves, self.curves.cam2
        offsets = np.asarray(offsets, dtype=np.float64)
        if offsets.min() < self.delta_range[0] or offsets.max() > self.delta_range[1]:
            raise ValueError(f"offsets: expected inside {self.delta_range}, got {offsets.min()} .. {offsets.max()}")
        z_range = (-np.inf, np.inf) if curves.depth_range is None else curves.depth_range
        lo, hi = np.empty(curves.shape), np.empty(curves.shape)
        args = (
            self.frames, float(self.g_min), self.spacing, curves.columns, curves.t1, curves.j1, curves.k1,
            curves.s[:, 0], offsets, float(cam2.f), float(cam2.p_v), float(cam2.height), float(cam2.width),
            float(z_range[0]), float(z_range[1]), TOL.parallel,
        )  # fmt: skip
        _table_range(*args, lo, hi)
        rows, columns = np.nonzero(~np.isfinite(lo))  # no offset a candidate: a stretch between two?
        if len(rows):
            _narrow_range(*args, rows, columns, lo, hi)
        return lo, hi


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _table_point(frames, g_min, spacing, u2, t1, d1, norm, f2, p_v2, parallel_tol):  # pragma: no cover - compiled
    """``(depth1, depth2, v2, ok)`` of camera 1's ray ``d1`` from ``t1`` at column ``u2`` of camera 2.

    Camera 2's frames interpolated linearly in the ``(G, 12)`` table; Eqs. 14-16 as in
    :meth:`Curves.at`. ``ok`` False: the ray is parallel to the view plane (or the table is NaN).
    Every element is indexed as a scalar (a row view ``frames[lower]`` is an array object per
    pixel, reference-counted: it made this four times slower).
    """
    last = frames.shape[0] - 2
    position = u2 / spacing - g_min
    lower = min(max(int(np.floor(position)), 0), last)
    fraction = min(max(position - lower, 0.0), 1.0)
    a, b = fraction, 1.0 - fraction
    upper = lower + 1
    d10, d11, d12 = d1[0], d1[1], d1[2]
    o0 = t1[0] - (b * frames[lower, 9] + a * frames[upper, 9])
    o1 = t1[1] - (b * frames[lower, 10] + a * frames[upper, 10])
    o2 = t1[2] - (b * frames[lower, 11] + a * frames[upper, 11])
    f0, f1, f2_ = (b * frames[lower, 0] + a * frames[upper, 0], b * frames[lower, 1] + a * frames[upper, 1],
                   b * frames[lower, 2] + a * frames[upper, 2])  # fmt: skip
    denominator = f0 * d10 + f1 * d11 + f2_ * d12  # i2 . d1
    if not abs(denominator) > parallel_tol * norm:
        return np.nan, np.nan, np.nan, False
    f3, f4, f5 = (b * frames[lower, 3] + a * frames[upper, 3], b * frames[lower, 4] + a * frames[upper, 4],
                  b * frames[lower, 5] + a * frames[upper, 5])  # fmt: skip
    f6, f7, f8 = (b * frames[lower, 6] + a * frames[upper, 6], b * frames[lower, 7] + a * frames[upper, 7],
                  b * frames[lower, 8] + a * frames[upper, 8])  # fmt: skip
    depth1 = -(f0 * o0 + f1 * o1 + f2_ * o2) / denominator
    y2 = f3 * o0 + f4 * o1 + f5 * o2 + depth1 * (f3 * d10 + f4 * d11 + f5 * d12)  # Eq. 15
    depth2 = f6 * o0 + f7 * o1 + f8 * o2 + depth1 * (f6 * d10 + f7 * d11 + f8 * d12)  # Eq. 16
    v2 = f2 * y2 / depth2 + p_v2 if depth2 != 0 else np.nan  # Eq. 14
    return depth1, depth2, v2, True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _ray_direction(k1, j1, c, s, d1):  # pragma: no cover - compiled
    """``d1 = k1 + s j1`` of camera-1 column ``c`` (the view ray of Eq. 14's row ``s``), into ``d1``."""
    for q in range(3):
        d1[q] = k1[c, q] + s * j1[c, q]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):  # pragma: no cover - compiled
    """A curve point of :func:`_table_point` is a candidate: real, on camera 2's detector, in the depth range.

    The column's own tests (in time, inside the table's offsets) are the caller's.
    """
    return ok and depth1 > 0 and depth2 > 0 and -0.5 <= v2 <= height2 - 0.5 and z_min <= depth1 <= z_max


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _table_points(
    frames, g_min, spacing, columns, t1, j1, k1, s, delta, delta_lo, delta_hi, f2, p_v2, height2, width2,
    z_min, z_max, parallel_tol, v2_out, depth1_out, depth2_out, candidate_out,
):  # fmt: skip  # pragma: no cover - compiled
    """:meth:`CurveTable.at` per pixel: the curve point at ``u2 = u1 + delta`` and its candidate test."""
    rows, width = delta.shape
    d1 = np.empty(3)
    for r in range(rows):
        norm = np.sqrt(1.0 + s[r] * s[r])
        for c in range(width):
            _ray_direction(k1, j1, c, s[r], d1)
            d = delta[r, c]
            u2 = columns[c] + d
            depth1, depth2, v2, ok = _table_point(frames, g_min, spacing, u2, t1[c], d1, norm, f2, p_v2, parallel_tol)
            v2_out[r, c], depth1_out[r, c], depth2_out[r, c] = v2, depth1, depth2
            candidate_out[r, c] = (
                delta_lo <= d <= delta_hi
                and -0.5 <= u2 <= width2 - 0.5
                and _candidate(depth1, depth2, v2, ok, height2, z_min, z_max)
            )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _coefficients(frames, g_min, spacing, u2, t1, j1, k1, c, out):  # pragma: no cover - compiled
    """The nine coefficients of camera-1 column ``c``'s curve at column ``u2`` of camera 2, into ``out``.

    Camera 2's frame interpolated as in :func:`_table_point`; ``out`` = ``i2 . k1, i2 . j1,
    i2 . o, j2 . k1, j2 . j1, j2 . o, k2 . k1, k2 . j1, k2 . o`` with ``o = t1 - t2``: a pixel
    of row ``s`` then has ``i2 . d1 = out[0] + s out[1]`` and so on (:func:`_curve_point`).
    """
    last = frames.shape[0] - 2
    position = u2 / spacing - g_min
    lower = min(max(int(np.floor(position)), 0), last)
    fraction = min(max(position - lower, 0.0), 1.0)
    _grid_coefficients(frames, lower, fraction, t1, j1, k1, c, out)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _grid_coefficients(frames, lower, fraction, t1, j1, k1, c, out):  # pragma: no cover - compiled
    """:func:`_coefficients` of the frame ``(1 - fraction) frames[lower] + fraction frames[lower + 1]``."""
    a, b = fraction, 1.0 - fraction
    upper = lower + 1
    o0 = t1[c, 0] - (b * frames[lower, 9] + a * frames[upper, 9])
    o1 = t1[c, 1] - (b * frames[lower, 10] + a * frames[upper, 10])
    o2 = t1[c, 2] - (b * frames[lower, 11] + a * frames[upper, 11])
    for axis in range(3):  # i2, j2, k2
        e0 = b * frames[lower, 3 * axis] + a * frames[upper, 3 * axis]
        e1 = b * frames[lower, 3 * axis + 1] + a * frames[upper, 3 * axis + 1]
        e2 = b * frames[lower, 3 * axis + 2] + a * frames[upper, 3 * axis + 2]
        out[3 * axis] = e0 * k1[c, 0] + e1 * k1[c, 1] + e2 * k1[c, 2]
        out[3 * axis + 1] = e0 * j1[c, 0] + e1 * j1[c, 1] + e2 * j1[c, 2]
        out[3 * axis + 2] = e0 * o0 + e1 * o1 + e2 * o2


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _curve_point(q0, q1, q2, q3, q4, q5, q6, q7, q8, s, norm, f2, p_v2, parallel_tol):  # pragma: no cover
    """``(depth1, depth2, v2, ok)`` from a column's coefficients (:func:`_coefficients`) at row ``s``."""
    denominator = q0 + s * q1  # i2 . d1
    if not abs(denominator) > parallel_tol * norm:
        return np.nan, np.nan, np.nan, False
    depth1 = -q2 / denominator
    y2 = q5 + depth1 * (q3 + s * q4)  # Eq. 15
    depth2 = q8 + depth1 * (q6 + s * q7)  # Eq. 16
    v2 = f2 * y2 / depth2 + p_v2 if depth2 != 0 else np.nan  # Eq. 14
    return depth1, depth2, v2, True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _column_points(
    frames, g_min, spacing, columns, t1, j1, k1, s, delta, delta_lo, delta_hi, f2, p_v2, height2, width2,
    z_min, z_max, parallel_tol, v2_out, depth1_out, depth2_out, candidate_out,
):  # fmt: skip  # pragma: no cover - compiled
    """:meth:`CurveTable.at` for ``(C,)`` offsets: the coefficients once per column, then each row.

    The rows' loop over the columns is :func:`_curve_point` and :func:`_candidate` written with
    selects instead of branches, on the coefficients stored per coefficient (``(9, C)``): it
    vectorises.
    """
    rows, width = v2_out.shape
    q = np.empty((9, width))
    column = np.empty(9)
    column_ok = np.empty(width, dtype=np.bool_)
    for c in range(width):
        u2 = columns[c] + delta[c]
        _coefficients(frames, g_min, spacing, u2, t1, j1, k1, c, column)
        for k in range(9):
            q[k, c] = column[k]
        column_ok[c] = delta_lo <= delta[c] <= delta_hi and -0.5 <= u2 <= width2 - 0.5
    for r in range(rows):
        sr = s[r]
        limit = parallel_tol * np.sqrt(1.0 + sr * sr)
        for c in range(width):
            denominator = q[0, c] + sr * q[1, c]  # i2 . d1
            ok = abs(denominator) > limit
            depth1 = -q[2, c] / denominator
            y2 = q[5, c] + depth1 * (q[3, c] + sr * q[4, c])  # Eq. 15
            depth2 = q[8, c] + depth1 * (q[6, c] + sr * q[7, c])  # Eq. 16
            v2 = f2 * y2 / depth2 + p_v2  # Eq. 14
            v2_out[r, c] = v2 if ok and depth2 != 0 else np.nan
            depth1_out[r, c] = depth1 if ok else np.nan
            depth2_out[r, c] = depth2 if ok else np.nan
            candidate_out[r, c] = (
                column_ok[c] & ok & (depth1 > 0) & (depth2 > 0) & (v2 >= -0.5) & (v2 <= height2 - 0.5)
                & (depth1 >= z_min) & (depth1 <= z_max)
            )  # fmt: skip


#: Columns per block of :func:`_sweep_points` (16 float32 = one cache line of a label's map).
SWEEP_BLOCK = 16


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sweep_points(
    frames, g_min, spacing, columns, t1, j1, k1, s, centre, step, first, delta_lo, delta_hi, f2, p_v2, height2, width2,
    z_min, z_max, parallel_tol, v2_out, candidate_out,
):  # fmt: skip  # pragma: no cover - compiled
    """:meth:`CurveTable.sweep`: per column, the coefficients at every table entry its labels reach, then each pixel.

    The coefficients at the table's grid entries ``g`` (a frame with fraction 0) are computed
    once per column; a curve point at ``u2`` interpolates the two entries around it (the lerp
    of the dot products is the dot product of the lerp). Where the labels are a whole number
    ``ratio`` of table entries apart (1 px labels on the 0.25 px table: 4) a pixel's labels
    all have label 0's fraction and entries ``lower + ratio l``: the coefficients are stored
    by phase (``phase[p, k, m]`` = entry ``p + ratio m``), so the loop over the labels reads
    them contiguously and vectorises (:func:`_sweep_pixel`); its positions differ from the
    per-label ones by rounding only. Otherwise, and at the table's ends, each label has its
    own position, entry and fraction, as :func:`_table_point`. Columns go in blocks of
    :data:`SWEEP_BLOCK`, rows inside a block, so that the ``(count, R, C)`` outputs are
    written a cache line at a time.
    """
    count, rows, width = v2_out.shape
    last = frames.shape[0] - 2
    norms = np.sqrt(1.0 + s * s)
    ratio = int(round(step / spacing))  # labels a whole number of table entries apart: the fast path
    if abs(ratio * spacing - step) > 1e-12 * step or ratio < 1:
        ratio = 0
    phases = max(ratio, 1)
    block = SWEEP_BLOCK
    g_lo = np.empty(block, np.int64)
    for c0 in range(0, width, block):
        c1 = min(c0 + block, width)
        size = 1
        for c in range(c0, c1):
            low, high = np.inf, -np.inf
            for r in range(rows):
                low, high = min(low, centre[r, c]), max(high, centre[r, c])
            low, high = low + first * step, high + (first + count - 1) * step
            g_lo[c - c0] = min(max(int(np.floor((columns[c] + low) / spacing - g_min)), 0), last)
            g_hi = min(max(int(np.floor((columns[c] + high) / spacing - g_min)), 0), last) + 1
            size = max(size, g_hi - g_lo[c - c0] + 1)
        q = np.zeros((c1 - c0, size, 9))
        phase = np.zeros((c1 - c0, phases, 9, size // phases + 2))
        for c in range(c0, c1):
            for g in range(g_lo[c - c0], min(g_lo[c - c0] + size, last + 2)):
                if g <= last:
                    _grid_coefficients(frames, g, 0.0, t1, j1, k1, c, q[c - c0, g - g_lo[c - c0]])
                else:  # the table's last entry: fraction 1 of the one before
                    _grid_coefficients(frames, g - 1, 1.0, t1, j1, k1, c, q[c - c0, g - g_lo[c - c0]])
            if ratio > 0:
                for g in range(size):
                    for k in range(9):
                        phase[c - c0, g % ratio, k, g // ratio] = q[c - c0, g, k]
        for r in range(rows):
            sr, norm = s[r], norms[r]
            for c in range(c0, c1):
                base = g_lo[c - c0]
                if ratio > 0:
                    position = (columns[c] + (centre[r, c] + first * step)) / spacing - g_min
                    lower = int(np.floor(position))
                    if 0 <= position and lower + ratio * (count - 1) <= last:
                        local = lower - base
                        _sweep_pixel(
                            phase, c - c0, local % ratio, (local + 1) % ratio, local // ratio,
                            (local + 1) // ratio, position - lower, centre[r, c], columns[c], step, first, sr,
                            norm, delta_lo, delta_hi, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
                            v2_out, candidate_out, r, c,
                        )  # fmt: skip
                        continue
                table = q[c - c0]
                for label in range(count):
                    d = centre[r, c] + (first + label) * step
                    u2 = columns[c] + d
                    position = u2 / spacing - g_min
                    lower = min(max(int(np.floor(position)), 0), last)
                    fraction = min(max(position - lower, 0.0), 1.0)
                    a, b = fraction, 1.0 - fraction
                    m, n = lower - base, lower + 1 - base
                    depth1, depth2, v2, ok = _curve_point(
                        b * table[m, 0] + a * table[n, 0], b * table[m, 1] + a * table[n, 1],
                        b * table[m, 2] + a * table[n, 2], b * table[m, 3] + a * table[n, 3],
                        b * table[m, 4] + a * table[n, 4], b * table[m, 5] + a * table[n, 5],
                        b * table[m, 6] + a * table[n, 6], b * table[m, 7] + a * table[n, 7],
                        b * table[m, 8] + a * table[n, 8], sr, norm, f2, p_v2, parallel_tol,
                    )  # fmt: skip
                    v2_out[label, r, c] = v2
                    candidate_out[label, r, c] = (
                        delta_lo <= d <= delta_hi
                        and -0.5 <= u2 <= width2 - 0.5
                        and _candidate(depth1, depth2, v2, ok, height2, z_min, z_max)
                    )


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _sweep_pixel(
    phase, block_column, lower, upper, m, n, fraction, centre, column, step, first, s, norm, delta_lo, delta_hi, f2,
    p_v2, height2, width2, z_min, z_max, parallel_tol, v2_out, candidate_out, r, c,
):  # fmt: skip  # pragma: no cover - compiled
    """Pixel ``(r, c)``'s labels in :func:`_sweep_points`: label ``l`` lerps the phases' entries ``m + l``, ``n + l``.

    ``phase[block_column, lower]`` and ``phase[block_column, upper]`` are the two phases;
    :func:`_curve_point` and :func:`_candidate` written without branches (selects), so that the
    loop over the labels vectorises, straight into ``v2_out[:, r, c]``, ``candidate_out[:, r,
    c]``. Every element indexed as a scalar, the label's entries as unsigned integers: numba
    then neither builds an array view per pixel nor tests each index for a negative value
    (which made every load a gather): twice as fast, the same operations.
    """
    a, b = fraction, 1.0 - fraction
    k0, k1 = block_column, lower
    for label in range(v2_out.shape[0]):
        i, j = np.uint64(m + label), np.uint64(n + label)
        q0 = b * phase[k0, k1, 0, i] + a * phase[k0, upper, 0, j]
        q1 = b * phase[k0, k1, 1, i] + a * phase[k0, upper, 1, j]
        q2 = b * phase[k0, k1, 2, i] + a * phase[k0, upper, 2, j]
        q3 = b * phase[k0, k1, 3, i] + a * phase[k0, upper, 3, j]
        q4 = b * phase[k0, k1, 4, i] + a * phase[k0, upper, 4, j]
        q5 = b * phase[k0, k1, 5, i] + a * phase[k0, upper, 5, j]
        q6 = b * phase[k0, k1, 6, i] + a * phase[k0, upper, 6, j]
        q7 = b * phase[k0, k1, 7, i] + a * phase[k0, upper, 7, j]
        q8 = b * phase[k0, k1, 8, i] + a * phase[k0, upper, 8, j]
        denominator = q0 + s * q1
        ok = abs(denominator) > parallel_tol * norm
        depth1 = -q2 / denominator
        y2 = q5 + depth1 * (q3 + s * q4)
        depth2 = q8 + depth1 * (q6 + s * q7)
        v2 = f2 * y2 / depth2 + p_v2
        v2 = v2 if ok and depth2 != 0 else np.nan
        d = centre + (first + label) * step
        u2 = column + d
        v2_out[label, r, c] = v2
        candidate_out[label, r, c] = (
            ok & (depth1 > 0) & (depth2 > 0) & (v2 >= -0.5) & (v2 <= height2 - 0.5) & (depth1 >= z_min)
            & (depth1 <= z_max) & (d >= delta_lo) & (d <= delta_hi) & (u2 >= -0.5) & (u2 <= width2 - 0.5)
        )  # fmt: skip


#: Samples of :func:`_table_range`'s look between two offsets where the curve may pass a
#: candidate stretch: ``step / 8`` (1/4 px at the default ``range_step``).
SUBSAMPLES = 8
#: Bisections for the ends of the inverse depth's passage through the range, and for ``i2 . o = 0``.
BISECTIONS = 20


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _look(frames, g_min, spacing, t1, j1, k1, c, s, norm, x, f2, p_v2, height2, z_min, z_max, tol, q):  # noqa: E501  # pragma: no cover
    """``(1 / depth1, i2 . o, candidate)`` of row ``s`` of column ``c``'s curve at camera 2's column ``x``.

    The inverse depth ``-(i2 . d1) / (i2 . o)`` is smooth where ``depth1`` has its pole (NaN
    where ``i2 . o = 0``); the candidate test is :func:`_candidate`'s.
    """
    _coefficients(frames, g_min, spacing, x, t1, j1, k1, c, q)
    depth1, depth2, v2, ok = _curve_point(q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], s, norm, f2, p_v2, tol)
    inverse = -(q[0] + s * q[1]) / q[2] if q[2] != 0 else np.nan
    return inverse, q[2], _candidate(depth1, depth2, v2, ok, height2, z_min, z_max)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _crossing(frames, g_min, spacing, t1, j1, k1, c, s, a, wa, b, wb, target, q):  # pragma: no cover - compiled
    """The column in ``[a, b]`` where the inverse depth (``wa`` at ``a``, ``wb`` at ``b``) is ``target``, bisected."""
    rising = wb > wa
    for _ in range(BISECTIONS):
        middle = 0.5 * (a + b)
        _coefficients(frames, g_min, spacing, middle, t1, j1, k1, c, q)
        value = -(q[0] + s * q[1]) / q[2] if q[2] != 0 else np.nan
        if not value == value:
            break
        if (value < target) == rising:
            a = middle
        else:
            b = middle
    return 0.5 * (a + b)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _zero_of_offset(frames, g_min, spacing, t1, j1, k1, c, a, qa, b, q):  # pragma: no cover - compiled
    """The column in ``[a, b]`` where ``i2 . o`` (``qa`` at ``a``, the other sign at ``b``) is 0, bisected."""
    for _ in range(BISECTIONS):
        middle = 0.5 * (a + b)
        _coefficients(frames, g_min, spacing, middle, t1, j1, k1, c, q)
        if (q[2] > 0) == (qa > 0):
            a = middle
        else:
            b = middle
    return a, b


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _passage(
    frames, g_min, spacing, t1, j1, k1, c, s, norm, a, wa, b, wb, f2, p_v2, height2, z_min, z_max, parallel_tol, q,
):  # fmt: skip  # pragma: no cover - compiled
    """A candidate in the passage of the inverse depth, monotonic from ``wa`` (at ``a``) to ``wb`` (at ``b``).

    The passage through ``[1 / z_max, 1 / z_min]`` has its ends bisected (:data:`BISECTIONS`)
    and 2 :data:`SUBSAMPLES` + 1 points across it are tested (the row may leave the detector
    inside it).
    """
    inverse_lo, inverse_hi = 1.0 / z_max, 1.0 / z_min
    low, high = min(wa, wb), max(wa, wb)
    if not (low <= inverse_hi and high >= inverse_lo and high > low):
        return False
    ends = (
        (a if wa == low else b) if low >= inverse_lo
        else _crossing(frames, g_min, spacing, t1, j1, k1, c, s, a, wa, b, wb, inverse_lo, q),
        (a if wa == high else b) if high <= inverse_hi
        else _crossing(frames, g_min, spacing, t1, j1, k1, c, s, a, wa, b, wb, inverse_hi, q),
    )  # fmt: skip
    first, last = min(ends[0], ends[1]), max(ends[0], ends[1])
    for m in range(2 * SUBSAMPLES + 1):
        x = first + (last - first) * m / (2 * SUBSAMPLES)
        _, _, found = _look(frames, g_min, spacing, t1, j1, k1, c, s, norm, x, f2, p_v2, height2, z_min, z_max,
                            parallel_tol, q)  # fmt: skip
        if found:
            return True
    return False


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _stretch_between(
    frames, g_min, spacing, t1, j1, k1, c, s, norm, x0, x1, f2, p_v2, height2, z_min, z_max, parallel_tol, q,
):  # fmt: skip  # pragma: no cover - compiled
    """A candidate lies strictly between camera 2's columns ``x0 < x1``.

    :data:`SUBSAMPLES` steps; in each, the inverse depth's passage through the range
    (:func:`_passage`), and where ``i2 . o`` changes sign in the step (the inverse depth through
    infinity, ``depth1`` through 0) the two sides of its zero apart: every stretch over which
    the inverse depth is monotonic on each side within a step, and the row is on the detector
    over a sixteenth of the passage, is found.
    """
    args = (frames, g_min, spacing, t1, j1, k1, c, s, norm)
    a = x0
    wa, qa, found = _look(*args, a, f2, p_v2, height2, z_min, z_max, parallel_tol, q)
    for n in range(1, SUBSAMPLES + 1):
        b = x0 + (x1 - x0) * n / SUBSAMPLES
        wb, qb, found = _look(*args, b, f2, p_v2, height2, z_min, z_max, parallel_tol, q)
        if found and n < SUBSAMPLES:
            return True
        if (qa > 0) != (qb > 0):  # the inverse depth passes infinity between: each side apart
            left, right = _zero_of_offset(frames, g_min, spacing, t1, j1, k1, c, a, qa, b, q)
            w_left, _, _ = _look(*args, left, f2, p_v2, height2, z_min, z_max, parallel_tol, q)
            w_right, _, _ = _look(*args, right, f2, p_v2, height2, z_min, z_max, parallel_tol, q)
            if _passage(*args, a, wa, left, w_left, f2, p_v2, height2, z_min, z_max, parallel_tol, q):
                return True
            if _passage(*args, right, w_right, b, wb, f2, p_v2, height2, z_min, z_max, parallel_tol, q):
                return True
        elif _passage(*args, a, wa, b, wb, f2, p_v2, height2, z_min, z_max, parallel_tol, q):
            return True
        a, wa, qa = b, wb, qb
    return False


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _table_range(
    frames, g_min, spacing, columns, t1, j1, k1, s, offsets, f2, p_v2, height2, width2, z_min, z_max,
    parallel_tol, lo_out, hi_out,
):  # fmt: skip  # pragma: no cover - compiled
    """Per pixel, the lowest and highest candidate ``u2 = u1 + d`` over the ``offsets`` (inf / -inf: none).

    Column by column: the curve's coefficients once per column and offset (:func:`_coefficients`),
    then every row.
    """
    rows, width = lo_out.shape
    norms = np.sqrt(1.0 + s * s)
    q = np.empty(9)
    for c in range(width):
        for r in range(rows):
            lo_out[r, c], hi_out[r, c] = np.inf, -np.inf
        for d in offsets:
            u2 = columns[c] + d
            if not -0.5 <= u2 <= width2 - 0.5:
                continue
            _coefficients(frames, g_min, spacing, u2, t1, j1, k1, c, q)
            for r in range(rows):
                depth1, depth2, v2, ok = _curve_point(
                    q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], s[r], norms[r], f2, p_v2, parallel_tol
                )
                if _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):
                    lo_out[r, c], hi_out[r, c] = min(lo_out[r, c], u2), max(hi_out[r, c], u2)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _narrow_range(
    frames, g_min, spacing, columns, t1, j1, k1, s, offsets, f2, p_v2, height2, width2, z_min, z_max,
    parallel_tol, pixel_rows, pixel_columns, lo_out, hi_out,
):  # fmt: skip  # pragma: no cover - compiled
    """:func:`_table_range` for the pixels ``(pixel_rows, pixel_columns)`` in which no offset was a candidate.

    A candidate stretch may lie wholly between two offsets: where a pixel's ray runs nearly
    parallel to camera 2's view planes, the whole depth range spans less than a column, and
    ``depth1`` passes from below ``z_min`` through its pole to negative values between two
    samples. So between two samples, where the inverse depth ``1 / depth1 = -(i2 . d1) /
    (i2 . o)`` (smooth through that pole) passes through ``[1 / z_max, 1 / z_min]`` (unless,
    with no pole between, both lie behind camera 2 or off its detector on the same side), or
    ``i2 . o`` changes sign (the inverse depth through infinity: it can pass the range and come
    back with its sign), the curve is looked at more finely (:func:`_stretch_between`), and a
    candidate there counts both samples' columns.
    """
    q = np.empty(9)
    between = np.empty(9)
    inverse_lo, inverse_hi = 1.0 / z_max, 1.0 / z_min
    for n in range(pixel_rows.shape[0]):
        r, c = pixel_rows[n], pixel_columns[n]
        sr = s[r]
        norm = np.sqrt(1.0 + sr * sr)
        previous_u2 = previous_inverse = previous_depth2 = previous_offset = previous_denominator = np.nan
        previous_v2 = np.nan
        for d in offsets:
            u2 = columns[c] + d
            if not -0.5 <= u2 <= width2 - 0.5:
                previous_u2 = np.nan  # no stretch across the columns camera 2 does not have
                continue
            _coefficients(frames, g_min, spacing, u2, t1, j1, k1, c, q)
            depth1, depth2, v2, ok = _curve_point(q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], sr, norm, f2,
                                                  p_v2, parallel_tol)  # fmt: skip
            denominator = q[0] + sr * q[1]
            inverse = -denominator / q[2] if q[2] != 0 else np.nan
            depth2_here = q[8] + (q[6] + sr * q[7]) / inverse if inverse != 0 else np.nan
            if _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):  # a stretch wider than the look
                lo_out[r, c], hi_out[r, c] = min(lo_out[r, c], u2), max(hi_out[r, c], u2)
            elif not (np.isnan(previous_u2) or np.isnan(inverse) or np.isnan(previous_inverse)):
                low, high = min(previous_inverse, inverse), max(previous_inverse, inverse)
                pole = (previous_denominator > 0) != (denominator > 0)
                row_pole = pole or (previous_depth2 > 0) != (depth2_here > 0)
                off_side = (previous_v2 < -0.5 and v2 < -0.5) or (previous_v2 > height2 - 0.5 and v2 > height2 - 0.5)
                behind = not (previous_depth2 > 0 or depth2_here > 0)
                away = (behind and not pole) or (off_side and not row_pole)
                passes = low <= inverse_hi and high >= inverse_lo and not away
                passes |= (previous_offset > 0) != (q[2] > 0)
                if passes and _stretch_between(
                    frames, g_min, spacing, t1, j1, k1, c, sr, norm, previous_u2, u2, f2, p_v2, height2, z_min, z_max,
                    parallel_tol, between,
                ):  # fmt: skip
                    lo_out[r, c] = min(lo_out[r, c], previous_u2)
                    hi_out[r, c] = max(hi_out[r, c], u2)
            previous_u2, previous_inverse, previous_depth2 = u2, inverse, depth2_here
            previous_offset, previous_denominator, previous_v2 = q[2], denominator, v2


def warp(image2: np.ndarray, u2: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Image 2 sampled at ``(u2, v2)``, bilinear: ``(H1, W)`` float32 (``cv2.remap``).

    ``image2`` is ``(H2, W2)`` float32; ``u2`` ``(W,)`` or ``(H1, W)``, ``v2`` ``(H1, W)``, pixels
    (centres at integers). Outside image 2 the border is replicated (those labels are not
    candidates anyway).
    """
    unknown = ~(np.isfinite(u2) & np.isfinite(v2))
    map_v = np.where(unknown, -1.0, v2).astype(np.float32)
    map_u = np.broadcast_to(np.where(unknown, -1.0, u2).astype(np.float32), map_v.shape)
    return cv2.remap(image2, np.ascontiguousarray(map_u), map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
