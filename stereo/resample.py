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
        width = curves.shape[1]
        self.g_min = int(np.floor(float(delta_min) / self.spacing))
        self.g_max = int(np.ceil((width - 1 + float(delta_max)) / self.spacing)) + 1
        self.delta_range = (float(delta_min), float(delta_max))
        rotation2, t2 = curves.cam2.frames(np.arange(self.g_min, self.g_max + 1) * self.spacing)
        # (12, G), planes i2 (3), j2 (3), k2 (3), t2 (3): gathers and arithmetic stay contiguous
        self.frames = np.ascontiguousarray(np.concatenate([rotation2.reshape(-1, 9), t2], axis=1).T)

    def at(self, delta: np.ndarray) -> CurvePoints:
        """The curve points at ``u2 = u1 + delta`` for a ``(H1, W)`` map of offsets ``delta`` (pixels).

        Offsets outside ``[delta_min, delta_max]`` are not candidates.
        """
        curves = self.curves
        delta = np.asarray(delta, dtype=np.float64)
        u2 = curves.columns[None, :] + delta
        position = u2 / self.spacing - self.g_min
        last = self.g_max - self.g_min - 1
        inside = (delta >= self.delta_range[0]) & (delta <= self.delta_range[1])
        lower = np.clip(np.floor(position), 0, last).astype(np.int64)
        fraction = np.clip(position - lower, 0.0, 1.0)
        below = np.take(self.frames, lower, axis=1)
        frame = below + fraction * (np.take(self.frames, lower + 1, axis=1) - below)  # (12, H, W)
        i2, j2, k2, t2 = frame[0:3], frame[3:6], frame[6:9], frame[9:12]
        offset = curves.t1.T[:, None, :] - t2  # (3, H, W)

        def dot(a, b):  # a (3, H, W), b (W, 3) or (3, H, W)
            b = b.T[:, None, :] if b.ndim == 2 else b
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

        s = curves.s
        denominator = dot(i2, curves.k1) + s * dot(i2, curves.j1)
        parallel = np.abs(denominator) <= TOL.parallel * curves.ray_norm
        cam2 = curves.cam2
        with np.errstate(divide="ignore", invalid="ignore"):
            depth1 = np.where(parallel, np.nan, -dot(i2, offset) / denominator)
            y2 = dot(j2, offset) + depth1 * (dot(j2, curves.k1) + s * dot(j2, curves.j1))  # Eq. 15
            depth2 = dot(k2, offset) + depth1 * (dot(k2, curves.k1) + s * dot(k2, curves.j1))  # Eq. 16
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
