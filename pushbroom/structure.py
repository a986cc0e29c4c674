r"""Structure recovery from one correspondence between two pushbroom images (Section 2.3).

Camera 1 sees a point at ``(u1, v1)``, camera 2 at ``(u2, v2)``. Each observation gives two
planes through the point: its view plane (Eq. 6, normal ``i``) and its detector plane
(Eq. 7, normal ``r = (v - p_v) k - f j``, Eq. 8). Eq. 11 solves three of the four,

.. math::  A p_w = b, \quad A = (i_{k1}, i_{k2}, r_{k1})^t,
           \quad b = (i_{k1} \cdot t_{k1}, i_{k2} \cdot t_{k2}, r_{k1} \cdot t_{k1})^t,

and :func:`structure_from_correspondence` also returns the least-squares point over all four
(Eqs. 9-10), with every plane normalised so that each residual is a distance in metres.
Both are solved for ``p_w - t_k1`` (the same equations, ``b - A t_k1`` on the right), which
keeps full precision for scenes far from the world origin.

``|A| = f1 (i_k2 . d1)`` with ``d1 = k_k1 + (v'_k1 / f1) j_k1`` (ERRATA E2): A is singular
exactly when camera 1's view ray is parallel to camera 2's view plane. Configurations whose
row-normalised ``A`` has a condition number above ``TOL.max_condition`` are flagged
``degenerate`` and get NaN points instead of garbage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .camera import PushbroomCamera
from .checks import as_array
from .constraints import detector_normal
from .tolerances import TOL


@dataclass(frozen=True)
class Structure:
    """Recovered points and diagnostics, all ``(N, ...)``.

    Attributes
    ----------
    points : (N, 3)      Eq. 11 solution (world, metres); NaN where degenerate
    points_lsq : (N, 3)  least squares over the four constraints of Eqs. 9-10
    residuals : (N, 4)   signed distances (metres) of ``points`` from the planes
                         (view plane 1, view plane 2, detector plane 1, detector plane 2);
                         the first three vanish by construction, the fourth measures how
                         far the correspondence is from consistent (Eq. 10, second half)
    residuals_lsq : (N, 4)  the same for ``points_lsq``
    det_A : (N,)         ``|A|`` of Eq. 11 as the paper writes A (unnormalised rows)
    condition : (N,)     2-norm condition number of the row-normalised ``A``
    degenerate : (N,)    ``rank A < 3`` to working precision (``condition > TOL.max_condition``)
    depth1, depth2 : (N,)  ``z_k`` of ``points`` in camera 1 at ``u1`` and camera 2 at ``u2``;
                         a depth ``<= 0`` is fake structure behind that camera (footnote 3)
    """

    points: np.ndarray
    points_lsq: np.ndarray
    residuals: np.ndarray
    residuals_lsq: np.ndarray
    det_A: np.ndarray
    condition: np.ndarray
    degenerate: np.ndarray
    depth1: np.ndarray
    depth2: np.ndarray


def _planes(camera: PushbroomCamera, u, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normals of view plane (Eq. 6) and detector plane (Eq. 7), and the camera centre."""
    cam_from_world, centre = camera.frames(u)
    r = detector_normal(camera, u, v)
    return cam_from_world[..., 0, :], r / np.linalg.norm(r, axis=-1, keepdims=True), centre


def structure_from_correspondence(
    cam1: PushbroomCamera, cam2: PushbroomCamera, u1: ArrayLike, v1: ArrayLike, u2: ArrayLike, v2: ArrayLike
) -> Structure:
    """Eq. 11 (and least squares over Eqs. 9-10) for ``N`` correspondences.

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera
    u1, v1, u2, v2 : (N,) float, pixels
        The point at column ``u1``, row ``v1`` of image 1 and ``(u2, v2)`` of image 2.

    Returns
    -------
    Structure
    """
    u1, v1, u2, v2 = (as_array(x, name, "N") for x, name in ((u1, "u1"), (v1, "v1"), (u2, "u2"), (v2, "v2")))
    if not len(u1) == len(v1) == len(u2) == len(v2):
        raise ValueError(f"u1, v1, u2, v2: expected equal lengths, got {len(u1)}, {len(v1)}, {len(u2)}, {len(v2)}")
    i1, r1, t1 = _planes(cam1, u1, v1)
    i2, r2, t2 = _planes(cam2, u2, v2)
    normals = np.stack([i1, i2, r1, r2], axis=-2)  # (N, 4, 3), unit rows
    # Solve for p_w - t_k1, not p_w: b - A t_k1 = (0, i_k2 . (t_k2 - t_k1), 0, r_k2 . (t_k2 - t_k1))
    # has no cancellation between the large n . t terms of a scene far from the world origin.
    baseline = t2 - t1  # (N, 3)
    zero = np.zeros(len(u1))
    offsets = np.stack([zero, np.sum(i2 * baseline, axis=-1), zero, np.sum(r2 * baseline, axis=-1)], axis=-1)

    # Eq. 11 as printed: r_k1 unnormalised, for |A| (ERRATA E2: |A| = f1 i_k2 . d1).
    det_A = np.linalg.det(np.stack([i1, i2, detector_normal(cam1, u1, v1)], axis=-2))
    a = normals[:, :3]
    condition = np.linalg.cond(a)
    degenerate = ~np.isfinite(condition) | (condition > TOL.max_condition)
    safe = np.where(degenerate[:, None, None], np.eye(3), a)
    points = t1 + np.linalg.solve(safe, offsets[:, :3, None])[..., 0]
    points[degenerate] = np.nan
    pseudo_inverse = np.linalg.pinv(normals)  # (N, 3, 4)
    points_lsq = t1 + np.einsum("nac,nc->na", pseudo_inverse, offsets)
    points_lsq[degenerate] = np.nan

    def residuals(p):  # n . (p_w - t), each plane through its own camera centre
        return np.einsum("nca,nca->nc", normals, p[:, None, :] - np.stack([t1, t2, t1, t2], axis=-2))

    depth1 = cam1.cam_from_world_points(u1, points)[:, 2]
    depth2 = cam2.cam_from_world_points(u2, points)[:, 2]
    return Structure(
        points, points_lsq, residuals(points), residuals(points_lsq), det_A, condition, degenerate, depth1, depth2
    )


#: Short name for :func:`structure_from_correspondence`.
triangulate = structure_from_correspondence
