r"""The epipolar curve between two pushbroom images (Section 2.4, Eqs. 14-16).

The curve of an image-1 point ``(u1, v1)`` is ``v2 = f(u2)``: camera 1's view ray at ``u1``,

.. math::  p(\lambda) = t_{k1} + \lambda d_1, \qquad d_1 = k_{k1} + \frac{v_1 - p_{v1}}{f_1} j_{k1},

meets camera 2's view plane at ``u2`` where ``i_{k2} . (p - t_{k2}) = 0``,

.. math::  \lambda = \frac{i_{k2} \cdot (t_{k2} - t_{k1})}{i_{k2} \cdot d_1},

and that point projects (Eq. 14) to ``v2 = f2 y_{k2} / z_{k2} + p_{v2}``. Because ``d1`` has a
unit ``k`` component, ``lambda`` is the depth ``z_k1``. Where ``lambda <= 0`` the point is
behind camera 1, where ``z_k2 <= 0`` behind camera 2: fake structure (footnote 3, ERRATA
"Fake structures"). Where ``i_k2 . d1 = 0`` the ray is parallel to the view plane (``|A| = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .camera import PushbroomCamera
from .checks import as_array
from .tolerances import TOL


@dataclass(frozen=True)
class EpipolarCurve:
    """The curves of ``N`` image-1 points sampled at ``M`` columns of image 2: ``(N, M)`` arrays.

    Attributes
    ----------
    u2 : (M,)            the columns of image 2 (pixels)
    v2 : (N, M)          Eq. 14; NaN where the ray is parallel to the view plane
    depth1 : (N, M)      ``z_k1`` (ray parameter) of the intersection, metres
    depth2 : (N, M)      ``z_k2`` of the intersection in camera 2 at ``u2``, metres
    behind1, behind2 : (N, M) bool   fake structure behind camera 1 / camera 2
    fake : (N, M) bool   ``behind1 | behind2``
    parallel : (N, M) bool  ray parallel to view plane 2 (``|A| = 0``, ERRATA E2)
    on_detector : (N, M) bool  ``-0.5 <= v2 <= height2 - 0.5``
    drawable : (N, M) bool  real, not parallel, on the detector: the part drawn as the curve
    """

    u2: np.ndarray
    v2: np.ndarray
    depth1: np.ndarray
    depth2: np.ndarray
    behind1: np.ndarray
    behind2: np.ndarray
    fake: np.ndarray
    parallel: np.ndarray
    on_detector: np.ndarray
    drawable: np.ndarray


def _intersect(origin, d1, cam2: PushbroomCamera, u2):
    """v2, depth1, depth2, parallel of the ray ``origin + lambda d1`` with view plane 2 at ``u2``.

    ``origin, d1`` are ``(..., 3)`` and ``u2`` ``(...)``, broadcast against each other.
    """
    cam_from_world, centre = cam2.frames(u2)
    i2, j2, k2 = cam_from_world[..., 0, :], cam_from_world[..., 1, :], cam_from_world[..., 2, :]
    offset = origin - centre  # t_k1 - t_k2
    denominator = np.sum(i2 * d1, axis=-1)
    parallel = np.abs(denominator) <= TOL.parallel * np.linalg.norm(d1, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth1 = np.where(parallel, np.nan, -np.sum(i2 * offset, axis=-1) / denominator)
        y2 = np.sum(j2 * offset, axis=-1) + depth1 * np.sum(j2 * d1, axis=-1)  # Eq. 15
        depth2 = np.sum(k2 * offset, axis=-1) + depth1 * np.sum(k2 * d1, axis=-1)  # Eq. 16
        v2 = cam2.f * y2 / depth2 + cam2.p_v  # Eq. 14
    return v2, depth1, depth2, parallel


def _check_points(u1, v1):
    u1, v1 = as_array(u1, "u1", "N"), as_array(v1, "v1", "N")
    if len(u1) != len(v1):
        raise ValueError(f"u1, v1: expected equal lengths, got {len(u1)} and {len(v1)}")
    return u1, v1


def epipolar_curve(
    cam1: PushbroomCamera, cam2: PushbroomCamera, u1: ArrayLike, v1: ArrayLike, u2: ArrayLike
) -> EpipolarCurve:
    """``v2`` of the epipolar curves of ``N`` image-1 points at ``M`` image-2 columns (Eq. 14).

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera
    u1, v1 : (N,) float, pixels   points in image 1
    u2 : (M,) float, pixels       columns (times) of image 2, fractional allowed

    Returns
    -------
    EpipolarCurve
        ``(N, M)`` arrays, with fake structure and off-detector parts flagged, not removed.
    """
    u1, v1 = _check_points(u1, v1)
    u2 = as_array(u2, "u2", "M")
    origin, d1 = cam1.ray(u1, v1)  # d1 with unit k component
    v2, depth1, depth2, parallel = _intersect(origin[:, None, :], d1[:, None, :], cam2, u2[None, :])
    behind1 = ~parallel & (depth1 <= 0)
    behind2 = ~parallel & (depth2 <= 0)
    fake = behind1 | behind2
    on_detector = cam2.on_detector(v2)
    return EpipolarCurve(
        u2, v2, depth1, depth2, behind1, behind2, fake, parallel, on_detector, ~fake & ~parallel & on_detector
    )


@dataclass(frozen=True)
class CurveDistance:
    """How far ``N`` image-2 points lie from the epipolar curves of their image-1 matches.

    Attributes
    ----------
    v_residual : (N,)     px, observed ``v2`` minus the curve's ``v2`` at the observed ``u2``
    perpendicular : (N,)  px, Euclidean distance in the image to the nearest point of the
                          curve's real part (NaN if no real part lies within the search window)
    fake : (N,) bool      the curve at the observed ``u2`` is fake structure
    """

    v_residual: np.ndarray
    perpendicular: np.ndarray
    fake: np.ndarray


def curve_at(
    cam1: PushbroomCamera, cam2: PushbroomCamera, u1: ArrayLike, v1: ArrayLike, u2: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """The epipolar curve of each image-1 point ``(u1, v1)`` at its own column ``u2`` of image 2.

    ``u1, v1, u2`` are ``(N,)`` (pixels); returns ``v2`` ``(N,)`` (Eq. 14, NaN where the ray is
    parallel to the view plane) and ``fake`` ``(N,)`` bool (behind camera 1 or 2, footnote 3).
    One point per image-1 point, where :func:`epipolar_curve` samples ``(N, M)``.
    """
    u1, v1 = _check_points(u1, v1)
    u2 = as_array(u2, "u2", "N")
    if len(u2) != len(u1):
        raise ValueError(f"u2: expected {len(u1)} columns (one per image-1 point), got {len(u2)}")
    origin, d1 = cam1.ray(u1, v1)  # d1 with unit k component
    v2, depth1, depth2, parallel = _intersect(origin, d1, cam2, u2)
    return v2, ~parallel & ((depth1 <= 0) | (depth2 <= 0))


def distance_to_curve(
    cam1: PushbroomCamera, cam2: PushbroomCamera, u1: ArrayLike, v1: ArrayLike, u2: ArrayLike, v2: ArrayLike
) -> CurveDistance:
    """Distance of each image-2 point ``(u2, v2)`` from the epipolar curve of its match ``(u1, v1)``.

    The curve is Eq. 14, ``v2(u) = f2 y_k2 / z_k2 + p_v2``, with ``y_k2``, ``z_k2`` from Eqs.
    15-16 at the point where camera 1's ray through ``(u1, v1)`` meets camera 2's view plane
    at time ``u`` (module docstring). ``v_residual`` is ``v2 - v2(u2)``; the perpendicular
    distance is measured in the image plane ``(u, v)``, in pixels, to the curve's real part
    (both depths ``z_k1``, ``z_k2`` > 0; fake structure, footnote 3, is excluded).

    The perpendicular distance is minimised over the curve's real part within
    ``|u - u2| <= |v_residual| + TOL.curve_search_px`` (at most 64 px), first on a grid of 257
    samples, then by golden-section search between the neighbours of the best sample.

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera
        The two cameras (world frame, metres; ``u`` in columns, ``v`` in pixels).
    u1, v1 : (N,) float, pixels
        Points in image 1.
    u2, v2 : (N,) float, pixels
        Their matches in image 2, one per image-1 point.

    Returns
    -------
    CurveDistance
        ``(N,)`` arrays ``v_residual`` (px), ``perpendicular`` (px, NaN when no real part of
        the curve lies in the search window) and ``fake`` (bool).
    """
    u1, v1 = _check_points(u1, v1)
    u2, v2 = _check_points(u2, v2)
    if len(u1) != len(u2):
        raise ValueError(f"u2, v2: expected {len(u1)} points (one per image-1 point), got {len(u2)}")
    origin, d1 = cam1.ray(u1, v1)  # d1 with unit k component
    v_at, fake = curve_at(cam1, cam2, u1, v1, u2)
    v_residual = v2 - v_at

    def distance(u):  # (N, S) -> (N, S), inf off the real part
        v, z1, z2, par = _intersect(origin[:, None], d1[:, None], cam2, u)
        real = ~par & (z1 > 0) & (z2 > 0) & np.isfinite(v)
        return np.where(real, np.hypot(u - u2[:, None], v - v2[:, None]), np.inf)

    half = np.minimum(np.nan_to_num(np.abs(v_residual), nan=64.0) + TOL.curve_search_px, 64.0)
    steps = np.linspace(-1.0, 1.0, 257)
    grid = u2[:, None] + half[:, None] * steps[None, :]
    on_grid = distance(grid)  # (N, 257), evaluated once: the search's start and its fallback
    best = np.argmin(on_grid, axis=1)
    spacing = half * (steps[1] - steps[0])
    lo = grid[np.arange(len(u2)), best] - spacing
    hi = lo + 2 * spacing
    ratio = (np.sqrt(5.0) - 1) / 2
    for _ in range(60):
        a = hi - ratio * (hi - lo)
        b = lo + ratio * (hi - lo)
        da, db = distance(a[:, None])[:, 0], distance(b[:, None])[:, 0]
        left = da <= db
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
    mid = 0.5 * (lo + hi)
    perpendicular = np.minimum(distance(mid[:, None])[:, 0], on_grid.min(axis=1))
    perpendicular = np.where(np.isfinite(perpendicular), perpendicular, np.nan)
    return CurveDistance(v_residual, perpendicular, fake)
