r"""The two geometric constraints one pushbroom observation puts on a world point (Section 2.2).

- View plane (Eq. 6): ``i_k . p_w = i_k . t_k`` -- the point lies in the plane ``x_k = 0``.
- Detector (Eqs. 7-8): ``r_k . p_w = r_k . t_k`` with ``r_k = (v_k - p_v) k_k - f j_k`` -- the
  point lies in the plane through the camera centre that contains the pixel's ray.

Each ``*_residual`` returns ``n . (p_w - t)`` for the plane's normal ``n``: zero when the
constraint holds. ``view_plane_residual`` is in metres (``|i| = 1``); ``detector_residual``
is in pixel-metres (``|r| ~ f``), as Eq. 7 is written.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .camera import PushbroomCamera


def view_plane_normal(camera: PushbroomCamera, u: ArrayLike) -> np.ndarray:
    """``i_k`` at times ``u`` (Eq. 18): ``(...)`` in, ``(..., 3)`` unit vectors (world) out."""
    cam_from_world, _ = camera.frames(u)
    return cam_from_world[..., 0, :]


def view_plane_residual(camera: PushbroomCamera, u: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Eq. 6 as ``i_k . (p_w - t_k)``, metres; ``u (...)``, ``points (..., 3)`` world."""
    return camera.view_plane_distance(u, points)


def detector_normal(camera: PushbroomCamera, u: ArrayLike, v: ArrayLike) -> np.ndarray:
    """``r_k = (v - p_v) k_k - f j_k`` of Eq. 8 at ``(u, v)``: ``(...)`` in, ``(..., 3)`` out."""
    cam_from_world, _ = camera.frames(u)
    v_prime = np.asarray(v, dtype=np.float64) - camera.p_v
    return v_prime[..., None] * cam_from_world[..., 2, :] - camera.f * cam_from_world[..., 1, :]


def detector_residual(camera: PushbroomCamera, u: ArrayLike, v: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Eq. 7 as ``r_k . (p_w - t_k)``; ``u, v (...)``, ``points (..., 3)`` world."""
    _, centre = camera.frames(u)
    return np.sum(detector_normal(camera, u, v) * (np.asarray(points) - centre), axis=-1)
