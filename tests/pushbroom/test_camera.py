import tracemalloc

import numpy as np
import pytest

import pushbroom as pb
from tests.pushbroom.cases import matches, random_6dof_pair


def brute_force_roots(camera, point, per_column=50):
    """Roots of i(u).(p - t(u)) by dense sampling and linear interpolation (independent)."""
    u = np.linspace(-1, camera.width, (camera.width + 1) * per_column + 1)
    g = camera.view_plane_distance(u, np.broadcast_to(point, (len(u), 3)))
    lo = np.flatnonzero((g[:-1] <= 0) != (g[1:] <= 0))
    return u[lo] - g[lo] * (u[lo + 1] - u[lo]) / (g[lo + 1] - g[lo])


@pytest.mark.parametrize("seed", range(4))
def test_project_finds_every_root_to_1e9_column(seed):
    cam1, _, points = random_6dof_pair(seed)
    obs = cam1.project(points[:40])
    for index in range(40):
        mine = obs.u[obs.point == index]
        truth = brute_force_roots(cam1, points[index])
        assert len(mine) == len(truth)
        np.testing.assert_allclose(mine, truth, atol=1e-3)
    # Each root is bracketed to 1e-9 column: the sign changes across [u - 1e-9, u + 1e-9].
    p = points[obs.point]
    g_lo = cam1.view_plane_distance(obs.u - pb.TOL.root_u, p)
    g_hi = cam1.view_plane_distance(obs.u + pb.TOL.root_u, p)
    assert np.all((np.sign(g_lo) != np.sign(g_hi)) | (np.abs(g_lo * g_hi) < 1e-30))


def test_linear_pushbroom_matches_closed_projection():
    """Gupta & Hartley: a pure translation along X with fixed phi has u, v in closed form."""
    phi, speed, f = 0.3, 0.02, 200.0
    cam = pb.PushbroomCamera(
        f=f, height=201, trajectory=pb.ParallelPerspective(width=500, velocity=[speed, 0, 0], phi=phi)
    )
    points = np.array([[2.0, -0.4, 6.0], [5.0, 0.3, 3.0], [3.0, 0.0, 8.0]])
    obs = cam.project(points)
    # i = (cos phi, 0, -sin phi): view plane through t = (s u, 0, 0) contains p when
    # cos(phi) (x - s u) = sin(phi) z.
    u = (points[:, 0] - np.tan(phi) * points[:, 2]) / speed
    depth = np.hypot(points[:, 0] - speed * u, points[:, 2])
    np.testing.assert_allclose(obs.u, u, atol=1e-8)
    np.testing.assert_allclose(obs.depth, depth, rtol=1e-12)
    np.testing.assert_allclose(obs.v, f * points[:, 1] / depth + 100.0, rtol=1e-12)


def test_rotating_camera_sees_a_point_in_front_and_behind():
    """A concentric mosaic sweeps every point twice per turn: once in front, once behind."""
    cam = pb.PushbroomCamera(
        f=100, height=101, trajectory=pb.ConcentricMosaic(width=720, radius=0.5, tau=0.2, xi_rate=np.radians(0.5))
    )
    obs = cam.project([[2.0, 0.1, 1.0], [-1.5, -0.2, -2.0]])
    for point in (0, 1):
        mine = obs.point == point
        assert mine.sum() == 2
        assert sorted(obs.in_front[mine].tolist()) == [False, True]
        assert obs.visible[mine].tolist() == obs.in_front[mine].tolist()
        assert np.all(obs.depth[mine][obs.in_front[mine]] > 0)


def test_visibility_flags():
    cam = pb.PushbroomCamera(f=100, height=51, trajectory=pb.LinearPushbroom(width=100, velocity=[0.01, 0, 0]))
    points = np.array(
        [
            [0.5, 0.0, 5.0],  # visible
            [0.5, 10.0, 5.0],  # below the detector
            [-0.008, 0.0, 5.0],  # u = -0.8: outside the time range, found all the same
            [0.5, 0.0, -5.0],  # behind
        ]
    )
    obs = cam.project(points)
    assert obs.point.tolist() == [0, 1, 2, 3]
    assert obs.visible.tolist() == [True, False, False, False]
    assert obs.on_detector.tolist() == [True, False, True, False]
    assert obs.in_time.tolist() == [True, True, False, True]
    assert obs.in_front.tolist() == [True, True, True, False]
    assert obs.u[2] == pytest.approx(-0.8)


def test_backproject_inverts_projection():
    cam1, _, points = random_6dof_pair(7)
    obs = cam1.project(points)
    seen = obs.visible
    origin, direction = cam1.backproject(obs.u[seen], obs.v[seen])
    np.testing.assert_allclose(np.linalg.norm(direction, axis=1), 1.0, rtol=1e-14)
    to_point = points[obs.point[seen]] - origin
    along = np.sum(to_point * direction, axis=1)
    np.testing.assert_allclose(to_point, along[:, None] * direction, atol=1e-8)
    assert np.all(along > 0)


def test_hundred_thousand_points_on_2000_columns_in_bounded_memory():
    cam = pb.PushbroomCamera(
        f=500, height=480, trajectory=pb.ConcentricMosaic(width=2000, radius=1, tau=0.3, xi_rate=2 * np.pi / 1800)
    )
    points = np.random.default_rng(0).uniform(-10, 10, (100_000, 3))
    tracemalloc.start()
    obs = cam.project(points)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    full = 2000 * 100_000 * 3 * 8
    assert peak < full / 8, f"peak {peak / 2**20:.0f} MiB"
    # The view plane stays tangent to a circle of radius R |sin tau| about the axis: in one
    # turn (1800 of the 2000 columns) it sweeps every point outside that circle twice and
    # never one inside.
    count = np.bincount(obs.point, minlength=len(points))
    off_axis = np.hypot(points[:, 0], points[:, 2])
    inner = 1.0 * np.sin(0.3)
    assert np.all(count[off_axis > inner + 1e-3] >= 2)
    assert np.all(count[off_axis < inner - 1e-3] == 0)
    assert np.abs(cam.view_plane_distance(obs.u, points[obs.point])).max() < 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_round_trip_project_triangulate_epipolar(seed):
    """project -> triangulate recovers the points; each curve passes through its match."""
    cam1, cam2, points = random_6dof_pair(seed)
    both, uv1, uv2 = matches(cam1, cam2, points)
    assert len(both) > 20
    structure = pb.structure_from_correspondence(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1])
    assert not structure.degenerate.any()
    scale = np.linalg.norm(points[both], axis=1, keepdims=True)
    assert np.max(np.abs(structure.points - points[both]) / scale) < 1e-8
    assert np.max(np.abs(structure.points_lsq - points[both]) / scale) < 1e-8
    np.testing.assert_allclose(structure.residuals, 0, atol=1e-8)
    distance = pb.distance_to_curve(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1])
    assert np.max(np.abs(distance.v_residual)) < 1e-6
    assert np.max(distance.perpendicular) < 1e-6
    assert not distance.fake.any()
    back = pb.distance_to_curve(cam2, cam1, uv2[:, 0], uv2[:, 1], uv1[:, 0], uv1[:, 1])
    assert np.max(np.abs(back.v_residual)) < 1e-6
