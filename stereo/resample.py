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
    candidate : (H1, W) bool   real, on the detector, in time, in the depth range
    """

    u2: np.ndarray
    v2: np.ndarray
    depth1: np.ndarray
    depth2: np.ndarray
    candidate: np.ndarray


class Curves:
    """The epipolar curves of all pixels of camera 1 in camera 2, evaluated one label at a time.

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera    (camera 1: the pixels; camera 2: where they are searched)
    depth_range : (z_min, z_max) metres or None   candidates outside it are not candidates
    rows : (R,) or None   the camera-1 rows evaluated (default all ``H1``; a subset for a quick scan)
    """

    def __init__(self, cam1: PushbroomCamera, cam2: PushbroomCamera, depth_range=None, rows=None):
        self.cam1, self.cam2 = cam1, cam2
        self.depth_range = None if depth_range is None else (float(depth_range[0]), float(depth_range[1]))
        width = cam1.width
        self.rows = np.arange(cam1.height, dtype=np.float64) if rows is None else np.asarray(rows, dtype=np.float64)
        self.columns = np.arange(width, dtype=np.float64)
        self.s = ((self.rows - cam1.p_v) / cam1.f)[:, None]  # (R, 1)
        rotation1, self.t1 = cam1.frames(self.columns)  # (W, 3, 3), (W, 3)
        self.j1, self.k1 = rotation1[:, 1, :], rotation1[:, 2, :]
        self.ray_norm = np.sqrt(1.0 + self.s**2)  # |d1| (j, k orthonormal)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), self.cam1.width

    def at(self, d: float, base: np.ndarray | None = None) -> CurvePoints:
        """The curve point of every camera-1 pixel at column ``u2 = base + d`` of camera 2.

        ``base`` pixels: ``(W,)`` one column per camera-1 column (default ``u1``,
        :func:`stereo.labels.base_columns`), or ``(H1, W)`` one per pixel (a refinement around
        an earlier estimate); ``CurvePoints.u2`` has the shape of ``base``.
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
    """The curves of camera 1's pixels at columns ``u2 = u1 + delta`` for any offsets ``delta``, tabulated.

    Every dot product of the equations above is ``a + s b`` with ``a, b`` depending only on the
    pair of columns ``(u1, u2)``. They are tabulated once for ``delta`` on a grid of
    ``spacing`` pixels (``(K, W)`` each: camera 2's frames evaluated ``K`` times on ``W``
    columns) and interpolated linearly in ``delta``; any map of per-pixel offsets is then two
    gathers and a few ``(H1, W)`` operations (:meth:`at`). This is how a refinement searches
    around a per-pixel estimate at the cost of a per-column one. The frames are smooth in
    time, so the interpolation error is ``spacing^2 / 8`` times their second derivative: at
    a quarter pixel, well under 1e-4 px in ``v2`` on the shipped pairs (a test bounds it).

    Parameters
    ----------
    curves : Curves
    delta_min, delta_max : float, px   the offsets covered
    spacing : float, px                the grid of the table
    """

    def __init__(self, curves: Curves, delta_min: float, delta_max: float, spacing: float = 0.25):
        self.curves, self.spacing = curves, float(spacing)
        self.k_min = int(np.floor(delta_min / self.spacing))
        self.k_max = int(np.ceil(delta_max / self.spacing)) + 1
        width = curves.shape[1]
        count = self.k_max - self.k_min + 1
        self.table = np.empty((9, count, width))
        for row, k in enumerate(range(self.k_min, self.k_max + 1)):
            rotation2, t2 = curves.cam2.frames(curves.columns + k * self.spacing)
            offset = curves.t1 - t2
            for n, axis in enumerate(rotation2.transpose(1, 0, 2)):  # i2, j2, k2: (W, 3) each
                self.table[3 * n, row] = np.einsum("wc,wc->w", axis, curves.k1)
                self.table[3 * n + 1, row] = np.einsum("wc,wc->w", axis, curves.j1)
                self.table[3 * n + 2, row] = np.einsum("wc,wc->w", axis, offset)
        self.flat = self.table.reshape(9, -1)

    def at(self, delta: np.ndarray) -> CurvePoints:
        """The curve points at ``u2 = u1 + delta`` for a ``(H1, W)`` map of offsets ``delta`` (pixels).

        Offsets outside the table are not candidates.
        """
        curves = self.curves
        delta = np.asarray(delta, dtype=np.float64)
        height, width = delta.shape
        position = delta / self.spacing - self.k_min
        inside = (position >= 0) & (position <= self.k_max - self.k_min - 1)
        lower = np.clip(np.floor(position), 0, self.k_max - self.k_min - 1).astype(np.int64)
        fraction = np.clip(position - lower, 0.0, 1.0)
        flat = (lower * width + np.arange(width)[None, :]).ravel()
        below = np.take(self.flat, flat, axis=1).reshape(9, height, width)
        above = np.take(self.flat, flat + width, axis=1).reshape(9, height, width)
        ik, ij, io, jk, jj, jo, kk, kj, ko = below + fraction * (above - below)
        s = curves.s
        u2 = curves.columns[None, :] + delta
        denominator = ik + s * ij
        parallel = np.abs(denominator) <= TOL.parallel * curves.ray_norm
        cam2 = curves.cam2
        with np.errstate(divide="ignore", invalid="ignore"):
            depth1 = np.where(parallel, np.nan, -io / denominator)
            y2 = jo + depth1 * (jk + s * jj)  # Eq. 15
            depth2 = ko + depth1 * (kk + s * kj)  # Eq. 16
            v2 = cam2.f * y2 / depth2 + cam2.p_v  # Eq. 14
            candidate = inside & ~parallel & (depth1 > 0) & (depth2 > 0) & cam2.on_detector(v2) & cam2.in_time(u2)
            if curves.depth_range is not None:
                candidate &= (depth1 >= curves.depth_range[0]) & (depth1 <= curves.depth_range[1])
        return CurvePoints(u2, v2, depth1, depth2, candidate)


def warp(image2: np.ndarray, u2: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Image 2 sampled at ``(u2, v2)``, bilinear: ``(H1, W)`` float32 (``cv2.remap``).

    ``image2`` is ``(H2, W2)`` float32; ``u2`` ``(W,)`` or ``(H1, W)``, ``v2`` ``(H1, W)``, pixels
    (centres at integers). Outside image 2 the border is replicated (those labels are not
    candidates anyway).
    """
    map_v = np.nan_to_num(v2, nan=-1.0).astype(np.float32)
    map_u = np.broadcast_to(np.asarray(u2, dtype=np.float32), map_v.shape)
    return cv2.remap(image2, np.ascontiguousarray(map_u), map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
