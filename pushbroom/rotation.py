r"""The paper's rotation ``R^t = Rx^t(theta) Ry^t(phi) Rz^t(psi)`` (Appendix A, Eq. 17).

``R^t`` maps world directions into camera coordinates (``cam_from_world``): its rows are the
camera axes ``i`` (X, view-plane normal), ``j`` (Y, along the detector) and ``k`` (Z, optical
axis) in world coordinates (Eqs. 4, 18-20). Angles are in radians.

>>> import numpy as np
>>> cam_from_world = rotation(0.1, -0.2, 0.3)
>>> np.allclose(cam_from_world @ cam_from_world.T, np.eye(3))
True
>>> np.allclose(angles_from_rotation(cam_from_world), (0.1, -0.2, 0.3))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .checks import as_array, check_shape

#: |cos(phi)| below which ``angles_from_rotation`` treats the rotation as gimbal-locked.
GIMBAL_COS = 1e-9


def rotation(theta: ArrayLike, phi: ArrayLike, psi: ArrayLike) -> np.ndarray:
    """``R^t`` of Eq. 17, whose rows are ``i, j, k`` of Eqs. 18-20 (``cam_from_world``).

    Parameters
    ----------
    theta, phi, psi : (...) float, radians
        Rotations about the camera X, Y and Z axes; broadcast against each other.

    Returns
    -------
    cam_from_world : (..., 3, 3) float64
        ``cam_from_world[..., 0, :]`` is ``i`` (Eq. 18), ``[..., 1, :]`` is ``j`` (Eq. 19),
        ``[..., 2, :]`` is ``k`` (Eq. 20); ``p_k = cam_from_world @ (p_w - t)`` (Eq. 3).
    """
    angles = as_array(theta, "theta"), as_array(phi, "phi"), as_array(psi, "psi")
    try:
        theta, phi, psi = np.broadcast_arrays(*angles)
    except ValueError:
        shapes = ", ".join(str(tuple(a.shape)) for a in angles)
        raise ValueError(f"theta, phi, psi: expected shapes that broadcast together, got {shapes}") from None
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(phi), np.cos(phi)
    ss, cs = np.sin(psi), np.cos(psi)
    # The nine entries written in place (one array, no stacking: the same numbers, ~2x faster).
    m = np.empty((*st.shape, 3, 3), dtype=np.result_type(st, 1.0))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = cp * cs, cp * ss, -sp  # Eq. 18: i
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = -ct * ss + st * sp * cs, ct * cs + st * sp * ss, st * cp  # Eq. 19: j
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = st * ss + ct * sp * cs, -st * cs + ct * sp * ss, ct * cp  # Eq. 20: k
    return m


def angles_from_rotation(cam_from_world: ArrayLike) -> np.ndarray:
    """Inverse of :func:`rotation` (Eq. 17): the angles ``(theta, phi, psi)`` of ``R^t``.

    Reads Eq. 17's entries: row ``i`` (Eq. 18) ``= (cos phi cos psi, cos phi sin psi,
    -sin phi)`` gives ``phi`` and ``psi``; ``j_z = sin theta cos phi`` (Eq. 19) and
    ``k_z = cos theta cos phi`` (Eq. 20) give ``theta``.

    Parameters
    ----------
    cam_from_world : (..., 3, 3) float
        ``R^t``, world to camera: rows ``i, j, k`` are the camera axes in world coordinates
        (a proper rotation; not checked for orthonormality).

    Returns
    -------
    angles : (..., 3) float64, radians
        ``theta, psi`` in ``(-pi, pi]`` and ``phi`` in ``[-pi/2, pi/2]``, so that
        ``rotation(*angles.T)`` reproduces the input. In gimbal lock (``cos phi = 0``,
        ``i = (0, 0, -+1)``) only ``theta -+ psi`` is defined: ``psi = 0`` is returned and
        ``theta`` carries the whole angle.
    """
    m = as_array(cam_from_world, "cam_from_world")
    check_shape(m, "cam_from_world", "...,3,3")
    i, j, k = m[..., 0, :], m[..., 1, :], m[..., 2, :]
    cos_phi = np.hypot(i[..., 0], i[..., 1])
    phi = np.arctan2(-i[..., 2], cos_phi)
    locked = cos_phi < GIMBAL_COS
    psi = np.where(locked, 0.0, np.arctan2(i[..., 1], i[..., 0]))
    # Regular: j_z = sin(theta) cos(phi), k_z = cos(theta) cos(phi).
    # Locked with psi = 0: j_y = cos(theta), k_y = -sin(theta).
    theta = np.where(locked, np.arctan2(-k[..., 1], j[..., 1]), np.arctan2(j[..., 2], k[..., 2]))
    return np.stack([theta, phi, psi], axis=-1)
