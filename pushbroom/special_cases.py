r"""Table 1: depth and epipolar curve of the vertical view plane class (Section 3).

Each row of Table 1 is a pair of functions, ``<row>_depth`` (the world depth ``z_w``, metres)
and ``<row>_curve`` (the image-2 row ``v_k2 = v'_k2 + p_v2``, pixels), written as printed, with
``Delta phi_k = phi_k2 - phi_k1``, ``Delta t = t_k2 - t_k1``, ``v'_k1 = v_k1 - p_v1``:

=========================  ==========================================  ======================================
row                        motion of the two cameras at ``k1``, ``k2``  where the row holds
=========================  ==========================================  ======================================
1 vertical view plane 4DOF ``(0, phi_k, 0, t_xk, t_yk, t_zk)``         depth: any ``theta`` (all of the 5 DOF
                                                                       class, ``psi = 0``; ERRATA); curve:
                                                                       only ``theta_k1 = theta_k2 = 0``
2 polycentric panoramas    camera 1 ``(0, phi_k1, 0, R1 sin xi_k1, 0,   Fig. 3: circles of radii ``R1``, ``R2``,
                           R1 cos xi_k1)``, camera 2 ``(0, phi_k2, 0,   camera 1's about the origin, camera 2's
                           t_c + R2 (sin xi_k2, 0, cos xi_k2))``,       about ``t_c``
                           ``phi = xi + tau``
3 concentric mosaics       row 2 with ``t_c = 0``, ``R1 = R2 = R``,     symmetric slits
                           ``tau_k2 = -tau_k1``
4 parallel perspective     row 1 with ``phi_k2 = -phi_k1``              symmetric slits, any translations
=========================  ==========================================  ======================================

Every row is row 1 (Table 1, Section 3: Eqs. 22-25 and 35 with ``theta = psi = 0``) with the
row's motion substituted; ``tests/pushbroom/test_special_cases.py`` checks each on exact correspondences
of the matching :mod:`pushbroom.trajectory` classes. All inputs broadcast against each other
(leading dimensions ``(...)``); results are ``inf``/``NaN`` where ``sin Delta phi_k = 0``
(parallel view planes, ERRATA E2) or at the pole of the curve. Like the printed curve, the
``_curve`` functions cannot tell real from fake structure: see
:func:`pushbroom.closed_form.depths_closed_form`.

>>> import numpy as np
>>> pose1 = np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
>>> pose2 = np.array([0.0, -0.3, 0.0, 1.0, 0.0, 0.0])
>>> bool(np.isclose(vertical_4dof_depth(pose1, pose2), parallel_perspective_depth(0.3, pose1[3:], pose2[3:])))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .checks import as_array

#: Radians: how far from 0 an angle that a row holds at 0 (``theta``, ``psi``) may be.
ANGLE_ATOL = 1e-12


def _positive(value, name: str) -> np.ndarray:
    array = as_array(value, name)
    if np.any(array <= 0):
        raise ValueError(f"{name}: expected values > 0, got min {float(np.min(array))!r}")
    return array


def _intrinsics(v1, f1, p_v1, f2, p_v2) -> tuple[np.ndarray, ...]:
    v1, p_v1, p_v2 = as_array(v1, "v1"), as_array(p_v1, "p_v1"), as_array(p_v2, "p_v2")
    return v1 - p_v1, _positive(f1, "f1"), _positive(f2, "f2"), p_v2


def _vertical_pose(pose, name: str, zero: tuple[int, ...]) -> np.ndarray:
    pose = as_array(pose, name, "...,6")
    for index in zero:
        label = ("theta", "phi", "psi")[index]
        worst = float(np.max(np.abs(pose[..., index]), initial=0.0))
        if worst > ANGLE_ATOL:
            raise ValueError(f"{name}: {label}: this row of Table 1 holds {label} = 0, got |{label}| up to {worst!r}")
    return pose


# --- row 1: vertical view plane class, 4 DOF -------------------------------------------------


def vertical_4dof_depth(pose1: ArrayLike, pose2: ArrayLike) -> np.ndarray:
    r"""Table 1 row 1 depth: ``z_w = (-Dt_x c1 c2 - t_zk1 s1 c2 + t_zk2 c1 s2) / sin Delta phi_k``.

    ``c1 = cos phi_k1``, ``s2 = sin phi_k2`` etc.

    Parameters
    ----------
    pose1, pose2 : (..., 6) float
        ``(theta, phi, psi, tx, ty, tz)`` at ``k1`` and ``k2`` (radians, metres, world frame);
        ``psi`` must be 0 (``ValueError`` otherwise). ``theta`` may be anything: two vertical
        view planes meet in a vertical line, so the depth holds for the whole 5 DOF class.

    Returns
    -------
    z_w : (...) float64, metres, world frame
    """
    pose1 = _vertical_pose(pose1, "pose1", (2,))
    pose2 = _vertical_pose(pose2, "pose2", (2,))
    c1, s1 = np.cos(pose1[..., 1]), np.sin(pose1[..., 1])
    c2, s2 = np.cos(pose2[..., 1]), np.sin(pose2[..., 1])
    dtx = pose2[..., 3] - pose1[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return (-dtx * c1 * c2 - pose1[..., 5] * s1 * c2 + pose2[..., 5] * c1 * s2) / np.sin(
            pose2[..., 1] - pose1[..., 1]
        )


def vertical_4dof_curve(
    pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike, f2: ArrayLike, p_v2: ArrayLike
) -> np.ndarray:
    r"""Table 1 row 1 curve: ``v'_k2 = (f2 / f1) (v'_k1 T_v2 + f1 Dt_y sin Delta phi_k) / T_v1``.

    ``T_v1 = Dt_x cos phi_k1 - Dt_z sin phi_k1``, ``T_v2 = Dt_x cos phi_k2 - Dt_z sin phi_k2``.

    Parameters
    ----------
    pose1, pose2 : (..., 6) float
        Poses at ``k1`` and ``k2``; ``theta`` and ``psi`` must both be 0 (``ValueError``
        otherwise): with ``theta != 0`` this row's curve is wrong (ERRATA, "Tab. 1 r1").
    v1, f1, p_v1, f2, p_v2 : (...) float, pixels
        Image-1 row, focal lengths (``> 0``) and image centres.

    Returns
    -------
    v2 : (...) float64, pixels (``v'_k2 + p_v2``)
    """
    pose1 = _vertical_pose(pose1, "pose1", (0, 2))
    pose2 = _vertical_pose(pose2, "pose2", (0, 2))
    v1p, f1, f2, p_v2 = _intrinsics(v1, f1, p_v1, f2, p_v2)
    phi1, phi2 = pose1[..., 1], pose2[..., 1]
    dtx, dty, dtz = (pose2[..., 3 + a] - pose1[..., 3 + a] for a in range(3))
    t_v1 = dtx * np.cos(phi1) - dtz * np.sin(phi1)
    t_v2 = dtx * np.cos(phi2) - dtz * np.sin(phi2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return f2 / f1 * (v1p * t_v2 + f1 * dty * np.sin(phi2 - phi1)) / t_v1 + p_v2


# --- row 2: polycentric panoramas --------------------------------------------------------------


def _polycentric(R1, R2, t_c, tau1, tau2, phi1, phi2):
    R1, R2 = _positive(R1, "R1"), _positive(R2, "R2")
    t_c = as_array(t_c, "t_c", "...,3")
    tau1, tau2 = as_array(tau1, "tau1"), as_array(tau2, "tau2")
    phi1, phi2 = as_array(phi1, "phi1"), as_array(phi2, "phi2")
    return R1, R2, t_c, tau1, tau2, phi1, phi2


def polycentric_depth(
    R1: ArrayLike, R2: ArrayLike, t_c: ArrayLike, tau1: ArrayLike, tau2: ArrayLike, phi1: ArrayLike, phi2: ArrayLike
) -> np.ndarray:
    r"""Table 1 row 2 depth (polycentric panoramas, Fig. 3).

    ``z_w = (-R1 cos phi_k2 sin tau_k1 + R2 cos phi_k1 sin tau_k2 - t_cx cos phi_k1 cos phi_k2
    + t_cz cos phi_k1 sin phi_k2) / sin Delta phi_k``.

    Parameters
    ----------
    R1, R2 : (...) float, metres, > 0
        Radii of camera 1's circle (about the world origin) and camera 2's (about ``t_c``).
    t_c : (..., 3) float, metres, world frame
        Centre of camera 2's circle.
    tau1, tau2 : (...) float, radians
        Slit angles ``tau_k1``, ``tau_k2`` from the circles' normals.
    phi1, phi2 : (...) float, radians
        ``phi_k = xi_k + tau_k`` (Section 3), ``xi_k`` the camera's angle on its circle.

    Returns
    -------
    z_w : (...) float64, metres, world frame
    """
    R1, R2, t_c, tau1, tau2, phi1, phi2 = _polycentric(R1, R2, t_c, tau1, tau2, phi1, phi2)
    c1, c2, s2 = np.cos(phi1), np.cos(phi2), np.sin(phi2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (
            -R1 * c2 * np.sin(tau1) + R2 * c1 * np.sin(tau2) - t_c[..., 0] * c1 * c2 + t_c[..., 2] * c1 * s2
        ) / np.sin(phi2 - phi1)


def polycentric_curve(
    R1: ArrayLike,
    R2: ArrayLike,
    t_c: ArrayLike,
    tau1: ArrayLike,
    tau2: ArrayLike,
    phi1: ArrayLike,
    phi2: ArrayLike,
    v1: ArrayLike,
    f1: ArrayLike,
    p_v1: ArrayLike,
    f2: ArrayLike,
    p_v2: ArrayLike,
) -> np.ndarray:
    r"""Table 1 row 2 curve: ``v'_k2 = (f2 / f1) (v'_k1 T_r2 + f1 t_cy sin Delta phi_k) / T_r1``.

    ``T_r1 = R1 sin tau_k1 + R2 sin delta_1 + t_cx cos phi_k1 - t_cz sin phi_k1``,
    ``T_r2 = R1 sin delta_2 - R2 sin tau_k2 + t_cx cos phi_k2 - t_cz sin phi_k2``,
    ``delta_1 = Delta phi_k - tau_k2``, ``delta_2 = Delta phi_k + tau_k1``.

    Parameters
    ----------
    R1, R2, t_c, tau1, tau2, phi1, phi2
        As in :func:`polycentric_depth`.
    v1, f1, p_v1, f2, p_v2 : (...) float, pixels
        Image-1 row, focal lengths (``> 0``) and image centres.

    Returns
    -------
    v2 : (...) float64, pixels (``v'_k2 + p_v2``)
    """
    R1, R2, t_c, tau1, tau2, phi1, phi2 = _polycentric(R1, R2, t_c, tau1, tau2, phi1, phi2)
    v1p, f1, f2, p_v2 = _intrinsics(v1, f1, p_v1, f2, p_v2)
    dphi = phi2 - phi1
    delta1, delta2 = dphi - tau2, dphi + tau1
    t_r1 = R1 * np.sin(tau1) + R2 * np.sin(delta1) + t_c[..., 0] * np.cos(phi1) - t_c[..., 2] * np.sin(phi1)
    t_r2 = R1 * np.sin(delta2) - R2 * np.sin(tau2) + t_c[..., 0] * np.cos(phi2) - t_c[..., 2] * np.sin(phi2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return f2 / f1 * (v1p * t_r2 + f1 * t_c[..., 1] * np.sin(dphi)) / t_r1 + p_v2


# --- row 3: concentric mosaics ----------------------------------------------------------------


def concentric_depth(R: ArrayLike, tau: ArrayLike, phi1: ArrayLike, phi2: ArrayLike) -> np.ndarray:
    r"""Table 1 row 3 depth: ``z_w = -R sin tau_k1 / (sin Delta phi_k / (cos phi_k1 + cos phi_k2))``.

    Parameters
    ----------
    R : (...) float, metres, > 0
        Radius of the common circle, centred on the world origin.
    tau : (...) float, radians
        Camera 1's slit angle ``tau_k1``; camera 2's is ``tau_k2 = -tau`` (symmetric slits).
    phi1, phi2 : (...) float, radians
        ``phi_k = xi_k + tau_k`` at ``k1`` and ``k2``.

    Returns
    -------
    z_w : (...) float64, metres, world frame
    """
    R = _positive(R, "R")
    tau, phi1, phi2 = as_array(tau, "tau"), as_array(phi1, "phi1"), as_array(phi2, "phi2")
    with np.errstate(divide="ignore", invalid="ignore"):
        return -R * np.sin(tau) / (np.sin(phi2 - phi1) / (np.cos(phi1) + np.cos(phi2)))


def concentric_curve(v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike, f2: ArrayLike, p_v2: ArrayLike) -> np.ndarray:
    r"""Table 1 row 3 curve: ``v'_k2 = (f2 / f1) v'_k1``, a horizontal line in image 2.

    Holds for every ``u2`` of a concentric pair (common circle, ``tau_k2 = -tau_k1``): the
    geometry cancels (``T_r1 = T_r2``, ``t_cy = 0`` in row 2).

    Parameters
    ----------
    v1, f1, p_v1, f2, p_v2 : (...) float, pixels
        Image-1 row, focal lengths (``> 0``) and image centres.

    Returns
    -------
    v2 : (...) float64, pixels (``v'_k2 + p_v2``)
    """
    v1p, f1, f2, p_v2 = _intrinsics(v1, f1, p_v1, f2, p_v2)
    return f2 / f1 * v1p + p_v2


# --- row 4: parallel perspective --------------------------------------------------------------


def _parallel(phi, t1, t2):
    return as_array(phi, "phi"), as_array(t1, "t1", "...,3"), as_array(t2, "t2", "...,3")


def parallel_perspective_depth(phi: ArrayLike, t1: ArrayLike, t2: ArrayLike) -> np.ndarray:
    r"""Table 1 row 4 depth: ``z_w = Dt_x / (2 tan phi_k1) + (t_zk1 + t_zk2) / 2``.

    Parameters
    ----------
    phi : (...) float, radians
        Camera 1's ``phi_k1``; camera 2's is ``phi_k2 = -phi`` (symmetric slits), ``theta =
        psi = 0`` for both.
    t1, t2 : (..., 3) float, metres, world frame
        Camera centres at ``k1`` and ``k2`` (any translations, e.g. a linear pushbroom).

    Returns
    -------
    z_w : (...) float64, metres, world frame
    """
    phi, t1, t2 = _parallel(phi, t1, t2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (t2[..., 0] - t1[..., 0]) / (2 * np.tan(phi)) + (t1[..., 2] + t2[..., 2]) / 2


def parallel_perspective_curve(
    phi: ArrayLike,
    t1: ArrayLike,
    t2: ArrayLike,
    v1: ArrayLike,
    f1: ArrayLike,
    p_v1: ArrayLike,
    f2: ArrayLike,
    p_v2: ArrayLike,
) -> np.ndarray:
    r"""Table 1 row 4 curve: ``v'_k2 = (f2 / f1) (v'_k1 T_t2 - f1 Dt_y sin 2 phi_k1) / T_t1``.

    ``T_t1 = Dt_x cos phi_k1 - Dt_z sin phi_k1``, ``T_t2 = Dt_x cos phi_k1 + Dt_z sin phi_k1``.

    Parameters
    ----------
    phi, t1, t2
        As in :func:`parallel_perspective_depth`.
    v1, f1, p_v1, f2, p_v2 : (...) float, pixels
        Image-1 row, focal lengths (``> 0``) and image centres.

    Returns
    -------
    v2 : (...) float64, pixels (``v'_k2 + p_v2``)
    """
    phi, t1, t2 = _parallel(phi, t1, t2)
    v1p, f1, f2, p_v2 = _intrinsics(v1, f1, p_v1, f2, p_v2)
    dt = t2 - t1
    t_t1 = dt[..., 0] * np.cos(phi) - dt[..., 2] * np.sin(phi)
    t_t2 = dt[..., 0] * np.cos(phi) + dt[..., 2] * np.sin(phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        return f2 / f1 * (v1p * t_t2 - f1 * dt[..., 1] * np.sin(2 * phi)) / t_t1 + p_v2


__all__ = [
    "ANGLE_ATOL",
    "concentric_curve",
    "concentric_depth",
    "parallel_perspective_curve",
    "parallel_perspective_depth",
    "polycentric_curve",
    "polycentric_depth",
    "vertical_4dof_curve",
    "vertical_4dof_depth",
]
