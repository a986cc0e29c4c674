"""Table 1 (Section 3) on exact correspondences of real trajectories, and against Eqs. 22-35.

Each row is checked where the paper says it holds: the matching :mod:`pushbroom.trajectory`
class moves two cameras, true 3-D points are projected into both (``camera.project``: the
instants k1, k2 and the rows v1, v2), and the row's ``z_w`` and ``v'_k2`` must reproduce the
point's depth and the observed v2 to 1e-9 relative (ERRATA's measure).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pushbroom import (
    ConcentricMosaic,
    ParallelPerspective,
    Polycentric,
    PushbroomCamera,
    VerticalViewPlane,
    VerticalViewPlane4DOF,
)
from pushbroom.closed_form import epipolar_closed_form, structure_closed_form
from pushbroom.special_cases import (
    concentric_curve,
    concentric_depth,
    parallel_perspective_curve,
    parallel_perspective_depth,
    polycentric_curve,
    polycentric_depth,
    vertical_4dof_curve,
    vertical_4dof_depth,
)
from tests.pushbroom.test_closed_form import reference

RTOL = 1e-9
FLOOR = 1e-6
MIN_POINTS = 50  # each row must be checked on at least this many exact correspondences
F1, F2, HEIGHT = 300.0, 340.0, 600
P_V1, P_V2 = 299.5, 280.0


def rel_err(value, truth, scale):
    """ERRATA's measure: |value - truth| / max(|truth|, FLOOR * scale)."""
    value, truth = np.asarray(value, float), np.asarray(truth, float)
    return np.abs(value - truth) / np.maximum(np.abs(truth), FLOOR * scale)


def polish(camera, u, points, steps=4, h=1e-4):
    """Newton steps on ``i(u) . (p - t(u)) = 0`` from ``project``'s roots (1e-9 column) to
    rounding level, so that the correspondences are exact to working precision."""
    for _ in range(steps):
        g = camera.view_plane_distance(u, points)
        slope = (camera.view_plane_distance(u + h, points) - camera.view_plane_distance(u - h, points)) / (2 * h)
        u = u - g / slope
    return u


def matches(traj1, traj2, points):
    """Project ``points`` into both cameras; keep those seen exactly once (visible) by each.

    Returns the points and their ``u1, v1, u2, v2`` and the poses at ``u1`` and ``u2``; the
    instants are polished by :func:`polish` and ``v`` recomputed there (Eq. 2).
    """
    cam1 = PushbroomCamera(F1, HEIGHT, traj1, p_v=P_V1)
    cam2 = PushbroomCamera(F2, HEIGHT, traj2, p_v=P_V2)

    def once(obs):
        visible = np.nonzero(obs.visible)[0]
        count = np.bincount(obs.point[visible], minlength=len(points))
        index = np.zeros(len(points), dtype=int)
        index[obs.point[visible]] = visible
        return count == 1, index

    obs1, obs2 = cam1.project(points), cam2.project(points)
    (ok1, n1), (ok2, n2) = once(obs1), once(obs2)
    keep = ok1 & ok2
    n1, n2 = n1[keep], n2[keep]
    points = points[keep]
    u1, u2 = polish(cam1, obs1.u[n1], points), polish(cam2, obs2.u[n2], points)
    assert np.max(np.abs(u1 - obs1.u[n1])) < 1e-8 and np.max(np.abs(u2 - obs2.u[n2])) < 1e-8  # same roots
    v1 = cam1.v_from_camera(cam1.cam_from_world_points(u1, points))
    v2 = cam2.v_from_camera(cam2.cam_from_world_points(u2, points))
    return points, u1, v1, u2, v2, traj1.poses(u1), traj2.poses(u2)


def scene(rng, n, lo, hi):
    return rng.uniform(lo, hi, (n, 3))


def ring(rng, n, r_lo, r_hi, y):
    angle = rng.uniform(-np.pi, np.pi, n)
    radius = rng.uniform(r_lo, r_hi, n)
    return np.stack([radius * np.sin(angle), rng.uniform(-y, y, n), radius * np.cos(angle)], axis=1)


def check(depth, curve, points, v2, size):
    assert len(points) >= MIN_POINTS
    assert np.max(rel_err(depth, points[:, 2], size)) <= RTOL
    assert np.max(rel_err(curve, v2, F2 + P_V2)) <= RTOL


# --- row 1: vertical view plane class, 4 DOF -----------------------------------------------


def four_dof_pair(width=400):
    traj1 = VerticalViewPlane4DOF(
        width,
        offset=[0, 0.35, 0, -4.0, 0.0, 0.0],
        rate=[0, 0, 0, 0.02, 0.0, 0.001],
        amplitude=[0, 0.05, 0, 0.0, 0.1, 0.3],
        period=[1, 170, 1, 1, 90, 210],
        phase=[0, 0.3, 0, 0, 1.0, 0.2],
    )
    traj2 = VerticalViewPlane4DOF(
        width,
        offset=[0, -0.3, 0, -3.5, 0.2, 0.4],
        rate=[0, 0.0002, 0, 0.021, 0.0, 0.0],
        amplitude=[0, 0.08, 0, 0.2, 0.05, 0.1],
        period=[1, 130, 1, 300, 70, 150],
        phase=[0, 1.1, 0, 0.5, 0.0, 2.0],
    )
    return traj1, traj2


def test_row1_vertical_view_plane_4dof_on_exact_correspondences():
    traj1, traj2 = four_dof_pair()
    points, u1, v1, u2, v2, pose1, pose2 = matches(
        traj1, traj2, scene(np.random.default_rng(1), 600, [-3, -3, 6], [5, 3, 30])
    )
    depth = vertical_4dof_depth(pose1, pose2)
    curve = vertical_4dof_curve(pose1, pose2, v1, F1, P_V1, F2, P_V2)
    check(depth, curve, points, v2, size=30.0)


def test_row1_depth_holds_for_the_5dof_class_but_the_curve_needs_theta_0():
    """ERRATA: the row-1 depth holds for theta != 0 (psi = 0); the row-1 curve does not."""
    traj1, traj2 = four_dof_pair()
    tilt1 = VerticalViewPlane(
        traj1.width,
        offset=traj1.offset + [0.15, 0, 0, 0, 0, 0],
        rate=traj1.rate,
        amplitude=traj1.amplitude + [0.05, 0, 0, 0, 0, 0],
        period=traj1.period + [60, 0, 0, 0, 0, 0],
        phase=traj1.phase,
    )
    tilt2 = VerticalViewPlane(
        traj2.width,
        offset=traj2.offset + [-0.1, 0, 0, 0, 0, 0],
        rate=traj2.rate,
        amplitude=traj2.amplitude,
        period=traj2.period,
        phase=traj2.phase,
    )
    points, u1, v1, u2, v2, pose1, pose2 = matches(
        tilt1, tilt2, scene(np.random.default_rng(2), 600, [-3, -3, 6], [5, 3, 30])
    )
    assert len(points) >= MIN_POINTS
    assert np.max(rel_err(vertical_4dof_depth(pose1, pose2), points[:, 2], 30.0)) <= RTOL
    with pytest.raises(ValueError, match=r"pose1: theta: this row of Table 1 holds theta = 0"):
        vertical_4dof_curve(pose1, pose2, v1, F1, P_V1, F2, P_V2)
    # Ignoring theta is wrong, while the general closed form (Eq. 35) stays right.
    flat1, flat2 = pose1.copy(), pose2.copy()
    flat1[:, 0] = flat2[:, 0] = 0.0
    wrong = vertical_4dof_curve(flat1, flat2, v1, F1, P_V1, F2, P_V2)
    assert np.max(rel_err(wrong, v2, F2 + P_V2)) > 1e-3
    assert np.max(rel_err(epipolar_closed_form(pose1, pose2, v1, F1, P_V1, F2, P_V2), v2, F2 + P_V2)) <= RTOL


# --- row 2: polycentric panoramas ----------------------------------------------------------


def test_row2_polycentric_on_exact_correspondences():
    width = 720
    centre = np.array([0.4, -0.15, -0.3])
    traj1 = Polycentric(width, radius=1.0, tau=0.25, xi_rate=2 * np.pi / width)
    traj2 = Polycentric(width, radius=0.7, tau=-0.2, xi_rate=2 * np.pi / width * 0.97, xi0=0.3, centre=centre)
    points, u1, v1, u2, v2, pose1, pose2 = matches(traj1, traj2, ring(np.random.default_rng(3), 600, 4.0, 15.0, 2.0))
    phi1, phi2 = pose1[:, 1], pose2[:, 1]  # phi = xi + tau
    depth = polycentric_depth(1.0, 0.7, centre, 0.25, -0.2, phi1, phi2)
    curve = polycentric_curve(1.0, 0.7, centre, 0.25, -0.2, phi1, phi2, v1, F1, P_V1, F2, P_V2)
    check(depth, curve, points, v2, size=15.0)


# --- row 3: concentric mosaics --------------------------------------------------------------


def test_row3_concentric_mosaic_on_exact_correspondences():
    width, radius, tau = 720, 1.2, 0.3
    traj1 = ConcentricMosaic(width, radius=radius, tau=tau, xi_rate=2 * np.pi / width)
    traj2 = ConcentricMosaic(width, radius=radius, tau=-tau, xi_rate=2 * np.pi / width)
    points, u1, v1, u2, v2, pose1, pose2 = matches(traj1, traj2, ring(np.random.default_rng(4), 600, 4.0, 15.0, 2.0))
    depth = concentric_depth(radius, tau, pose1[:, 1], pose2[:, 1])
    curve = concentric_curve(v1, F1, P_V1, F2, P_V2)
    check(depth, curve, points, v2, size=15.0)


# --- row 4: parallel perspective -----------------------------------------------------------


@pytest.mark.parametrize("origin2", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.5)])
def test_row4_parallel_perspective_on_exact_correspondences(origin2):
    width, phi = 500, 0.3
    velocity = [0.03, 0.002, 0.004]  # 3-D linear translation
    traj1 = ParallelPerspective(width, velocity=velocity, origin=[-5.0, 0.0, 0.0], phi=phi)
    traj2 = ParallelPerspective(width, velocity=velocity, origin=np.add([-5.0, 0.0, 0.0], origin2), phi=-phi)
    points, u1, v1, u2, v2, pose1, pose2 = matches(
        traj1, traj2, scene(np.random.default_rng(5), 600, [-4, -3, 6], [8, 3, 30])
    )
    t1, t2 = pose1[:, 3:], pose2[:, 3:]
    depth = parallel_perspective_depth(phi, t1, t2)
    curve = parallel_perspective_curve(phi, t1, t2, v1, F1, P_V1, F2, P_V2)
    check(depth, curve, points, v2, size=30.0)


# --- each row is Eqs. 22-25 and 35 with the row's motion substituted -------------------------


UNIT = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


def v2_scale(pose1, pose2, v1):
    """The rounding scale of the general closed form's v2 (``scale_v2`` of
    tests/pushbroom/test_closed_form.py): the point's rounding carried through
    ``f2 y_k2 / z_k2``, plus ``p_v2``.

    Not ``F2 + P_V2``: where ``f2 y_k2 / z_k2`` cancels ``p_v2`` (v2 near 0) that floor asked the
    general form for ~11 ulps of its 280-px terms, while the point it goes through carries its
    own rounding (``eps scale_p``) into ``y_k2`` and ``z_k2``. With every v1 at the concentric
    row's v2 = 0 (:func:`at_zero_v2`), 45 of 50 seeded batches failed (up to 26 x RTOL); with
    this scale none (0.26 x RTOL at most). The CI flake of test_closed_form's curve test was the
    same floor.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # z_k2 = 0 where the row is not kept
        return reference(pose1, pose2, v1, F1, P_V1, F2, P_V2)["scale_v2"]


def _agree(row, general, scale, keep):
    scale = np.broadcast_to(scale, np.shape(row))[keep]
    assert np.max(rel_err(row[keep], general[keep], scale), initial=0.0) <= RTOL


@settings(max_examples=100, deadline=None)
@given(arrays(np.float64, (64, 10), elements=UNIT))
def test_rows_equal_the_general_closed_forms(unit):
    unit = np.round(unit, 9)
    phi1, phi2 = 1.5 * unit[:, 0], 1.5 * unit[:, 1]
    t1, t2 = 5.0 * unit[:, 2:5], 5.0 * unit[:, 5:8]
    v1 = P_V1 + 300.0 * unit[:, 8]
    zero = np.zeros_like(phi1)
    pose1 = np.stack([zero, phi1, zero, *t1.T], axis=1)
    pose2 = np.stack([zero, phi2, zero, *t2.T], axis=1)
    general_z = structure_closed_form(pose1, pose2, v1, F1, P_V1)[:, 2]
    general_v2 = epipolar_closed_form(pose1, pose2, v1, F1, P_V1, F2, P_V2)
    size = np.maximum(np.abs(t1).max(axis=1), np.abs(t2).max(axis=1)) + 1.0
    apart = np.abs(np.sin(phi2 - phi1)) > 1e-3
    # T_v1 = -z_k2 sin(Delta phi) (ERRATA): away from 0, the curve is away from its pole.
    off_pole = np.abs((t2[:, 0] - t1[:, 0]) * np.cos(phi1) - (t2[:, 2] - t1[:, 2]) * np.sin(phi1)) > 1e-3 * size
    # The depth is a quotient by sin(Delta phi): its scale is the scene's size over that.
    _agree(vertical_4dof_depth(pose1, pose2), general_z, size / np.maximum(np.abs(np.sin(phi2 - phi1)), 1e-300), apart)
    _agree(
        vertical_4dof_curve(pose1, pose2, v1, F1, P_V1, F2, P_V2),
        general_v2,
        v2_scale(pose1, pose2, v1),
        apart & off_pole,
    )

    # Row 4: phi_k2 = -phi_k1.
    sym2 = pose2.copy()
    sym2[:, 1] = -phi1
    apart = np.abs(np.sin(2 * phi1)) > 1e-3
    general_z = structure_closed_form(pose1, sym2, v1, F1, P_V1)[:, 2]
    general_v2 = epipolar_closed_form(pose1, sym2, v1, F1, P_V1, F2, P_V2)
    _agree(
        parallel_perspective_depth(phi1, t1, t2), general_z, size / np.maximum(np.abs(np.sin(2 * phi1)), 1e-300), apart
    )
    _agree(
        parallel_perspective_curve(phi1, t1, t2, v1, F1, P_V1, F2, P_V2),
        general_v2,
        v2_scale(pose1, sym2, v1),
        apart & off_pole,
    )


def at_zero_v2(seed: int) -> np.ndarray:
    """A seeded batch of the polycentric test whose every ``v1`` puts the concentric row's curve
    ``(F2 / F1)(v1 - P_V1) + P_V2`` at 0 (hypothesis reaches there only by chance): the floor case."""
    unit = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, 10))
    unit[:, 9] = -F1 * P_V2 / F2 / 300.0  # v1 = P_V1 + 300 unit[:, 9]
    return unit


@settings(max_examples=100, deadline=None)
@given(arrays(np.float64, (64, 10), elements=UNIT))
@example(at_zero_v2(0))  # 1.28 x RTOL with the floor F2 + P_V2; 0.17 x with v2_scale
def test_polycentric_rows_equal_the_general_closed_forms(unit):
    unit = np.round(unit, 9)
    R1, R2 = 1.05 + unit[:, 0], 1.05 + 0.9 * unit[:, 1]  # radii in [0.05, 2.05] m
    tau1, tau2 = 0.8 * unit[:, 2], 0.8 * unit[:, 3]
    xi1, xi2 = np.pi * unit[:, 4], np.pi * unit[:, 5]
    t_c = 2.0 * np.stack([unit[:, 6], unit[:, 7], unit[:, 8]], axis=1)
    v1 = P_V1 + 300.0 * unit[:, 9]
    phi1, phi2 = xi1 + tau1, xi2 + tau2
    zero = np.zeros_like(xi1)
    pose1 = np.stack([zero, phi1, zero, R1 * np.sin(xi1), zero, R1 * np.cos(xi1)], axis=1)  # Section 3
    pose2 = np.stack([zero, phi2, zero, t_c[:, 0] + R2 * np.sin(xi2), t_c[:, 1], t_c[:, 2] + R2 * np.cos(xi2)], axis=1)
    apart = np.abs(np.sin(phi2 - phi1)) > 1e-3
    size = 5.0
    general_z = structure_closed_form(pose1, pose2, v1, F1, P_V1)[:, 2]
    general_v2 = epipolar_closed_form(pose1, pose2, v1, F1, P_V1, F2, P_V2)
    t_r1 = R1 * np.sin(tau1) + R2 * np.sin(phi2 - phi1 - tau2) + t_c[:, 0] * np.cos(phi1) - t_c[:, 2] * np.sin(phi1)
    off_pole = apart & (np.abs(t_r1) > 1e-3)
    _agree(
        polycentric_depth(R1, R2, t_c, tau1, tau2, phi1, phi2),
        general_z,
        size / np.maximum(np.abs(np.sin(phi2 - phi1)), 1e-300),
        apart,
    )
    _agree(
        polycentric_curve(R1, R2, t_c, tau1, tau2, phi1, phi2, v1, F1, P_V1, F2, P_V2),
        general_v2,
        v2_scale(pose1, pose2, v1),
        off_pole,
    )

    # Row 3: t_c = 0, R1 = R2 = R, tau_k2 = -tau_k1.
    phi2 = xi2 - tau1
    pose1 = np.stack([zero, phi1, zero, R1 * np.sin(xi1), zero, R1 * np.cos(xi1)], axis=1)
    pose2 = np.stack([zero, phi2, zero, R1 * np.sin(xi2), zero, R1 * np.cos(xi2)], axis=1)
    apart = np.abs(np.sin(phi2 - phi1)) > 1e-3
    t_r = R1 * (np.sin(tau1) + np.sin(phi2 - phi1 + tau1))
    _agree(
        concentric_depth(R1, tau1, phi1, phi2),
        structure_closed_form(pose1, pose2, v1, F1, P_V1)[:, 2],
        size / np.maximum(np.abs(np.sin(phi2 - phi1)), 1e-300),
        apart,
    )
    _agree(
        concentric_curve(v1, F1, P_V1, F2, P_V2),
        epipolar_closed_form(pose1, pose2, v1, F1, P_V1, F2, P_V2),
        v2_scale(pose1, pose2, v1),
        apart & (np.abs(t_r) > 1e-3),
    )


# --- the tests can fail -------------------------------------------------------------------


def test_a_flipped_sign_in_a_row_is_detected():
    """Perturbed variants of rows 1 and 4 (one sign flipped) miss the exact correspondences."""
    traj1, traj2 = four_dof_pair()
    points, u1, v1, u2, v2, pose1, pose2 = matches(
        traj1, traj2, scene(np.random.default_rng(1), 300, [-3, -3, 6], [5, 3, 30])
    )
    c1, s1, c2, s2 = np.cos(pose1[:, 1]), np.sin(pose1[:, 1]), np.cos(pose2[:, 1]), np.sin(pose2[:, 1])
    dtx = pose2[:, 3] - pose1[:, 3]
    flipped = (-dtx * c1 * c2 + pose1[:, 5] * s1 * c2 + pose2[:, 5] * c1 * s2) / np.sin(pose2[:, 1] - pose1[:, 1])
    assert np.max(rel_err(vertical_4dof_depth(pose1, pose2), points[:, 2], 30.0)) <= RTOL
    assert np.max(rel_err(flipped, points[:, 2], 30.0)) > 1e-3
    # Row 4 with T_t2 = Dt_x cos - Dt_z sin (the sign of row 1's T_v1) is wrong for phi_k2 = -phi_k1.
    velocity = [0.03, 0.002, 0.004]
    p1 = ParallelPerspective(500, velocity=velocity, origin=[-5.0, 0.0, 0.0], phi=0.3)
    p2 = ParallelPerspective(500, velocity=velocity, origin=[-4.7, 0.2, 0.5], phi=-0.3)
    points, u1, v1, u2, v2, pose1, pose2 = matches(
        p1, p2, scene(np.random.default_rng(5), 300, [-4, -3, 6], [8, 3, 30])
    )
    t1, t2 = pose1[:, 3:], pose2[:, 3:]
    dt = t2 - t1
    wrong = (
        F2
        / F1
        * ((v1 - P_V1) * (dt[:, 0] * np.cos(0.3) - dt[:, 2] * np.sin(0.3)) - F1 * dt[:, 1] * np.sin(0.6))
        / (dt[:, 0] * np.cos(0.3) - dt[:, 2] * np.sin(0.3))
        + P_V2
    )
    assert np.max(rel_err(parallel_perspective_curve(0.3, t1, t2, v1, F1, P_V1, F2, P_V2), v2, F2 + P_V2)) <= RTOL
    assert np.max(rel_err(wrong, v2, F2 + P_V2)) > 1e-3


# --- parameters are validated ---------------------------------------------------------------


def test_bad_parameters_name_the_parameter():
    pose = np.zeros(6)
    tilted = np.array([0.0, 0.1, 0.2, 0, 0, 0])
    with pytest.raises(ValueError, match=r"pose2: psi: this row of Table 1 holds psi = 0, got \|psi\| up to 0.2"):
        vertical_4dof_depth(pose, tilted)
    with pytest.raises(ValueError, match=r"pose1: expected shape \(\.\.\., 6\), got \(4,\)"):
        vertical_4dof_curve(np.zeros(4), pose, 1.0, F1, P_V1, F2, P_V2)
    with pytest.raises(ValueError, match="R1: expected values > 0, got min -1.0"):
        polycentric_depth(-1.0, 1.0, np.zeros(3), 0.1, 0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match="R2: expected values > 0"):
        polycentric_curve(1.0, 0.0, np.zeros(3), 0.1, 0.1, 0.2, 0.3, 1.0, F1, P_V1, F2, P_V2)
    with pytest.raises(ValueError, match=r"t_c: expected shape \(\.\.\., 3\), got \(2,\)"):
        polycentric_depth(1.0, 1.0, np.zeros(2), 0.1, 0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match="tau2: expected finite values"):
        polycentric_depth(1.0, 1.0, np.zeros(3), 0.1, np.nan, 0.2, 0.3)
    with pytest.raises(ValueError, match="R: expected values > 0"):
        concentric_depth(0.0, 0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match="f1: expected values > 0"):
        concentric_curve(1.0, -3.0, 0.0, F2, P_V2)
    with pytest.raises(ValueError, match=r"t2: expected shape \(\.\.\., 3\), got \(3, 2\)"):
        parallel_perspective_depth(0.3, np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="phi: expected finite values"):
        parallel_perspective_curve(np.inf, np.zeros(3), np.ones(3), 1.0, F1, P_V1, F2, P_V2)
