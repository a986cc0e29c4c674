import numpy as np
import pytest

import pushbroom as pb
from tests.pushbroom.cases import matches, random_6dof_pair


def independent_eq11(cam1, cam2, u1, v1, u2):
    """Eq. 11 built from the printed Eqs. 8, 12, 13 with the rotation of Eq. 17 (one point)."""
    p1, p2 = cam1.trajectory.poses(u1), cam2.trajectory.poses(u2)
    rows1, rows2 = pb.rotation(*p1[:3]), pb.rotation(*p2[:3])
    r1 = (v1 - cam1.p_v) * rows1[2] - cam1.f * rows1[1]
    a = np.array([rows1[0], rows2[0], r1])
    b = np.array([rows1[0] @ p1[3:], rows2[0] @ p2[3:], r1 @ p1[3:]])
    return np.linalg.det(a), np.linalg.solve(a, b)


def test_eq11_against_independent_solve_and_errata_determinant():
    cam1, cam2, points = random_6dof_pair(11)
    both, uv1, uv2 = matches(cam1, cam2, points)
    structure = pb.triangulate(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1])
    for n in range(0, len(both), 7):
        det, point = independent_eq11(cam1, cam2, uv1[n, 0], uv1[n, 1], uv2[n, 0])
        assert structure.det_A[n] == pytest.approx(det, rel=1e-10)
        np.testing.assert_allclose(structure.points[n], point, rtol=1e-10)
    # ERRATA E2: |A| = f1 (i_k2 . d1), d1 = k_k1 + v'_k1 / f1 j_k1.
    rows1, _ = cam1.frames(uv1[:, 0])
    rows2, _ = cam2.frames(uv2[:, 0])
    d1 = rows1[:, 2] + ((uv1[:, 1] - cam1.p_v) / cam1.f)[:, None] * rows1[:, 1]
    np.testing.assert_allclose(structure.det_A, cam1.f * np.sum(rows2[:, 0] * d1, axis=1), rtol=1e-10)


def test_inconsistent_correspondence_shows_in_the_fourth_residual():
    cam1, cam2, points = random_6dof_pair(3)
    _, uv1, uv2 = matches(cam1, cam2, points)
    good = pb.triangulate(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1])
    bad = pb.triangulate(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1] + 2.0)
    np.testing.assert_allclose(bad.residuals[:, :3], 0, atol=1e-9)
    assert np.all(np.abs(bad.residuals[:, 3]) > 100 * np.abs(good.residuals[:, 3]).max())
    # Least squares spreads the inconsistency over all four constraints.
    assert np.all(np.abs(bad.residuals_lsq[:, 3]) < np.abs(bad.residuals[:, 3]))


def test_degenerate_motion_is_flagged():
    """Both cameras on one line with parallel view planes: rank A < 3 (ERRATA E2)."""
    velocity = [0.01, 0, 0]
    cam1 = pb.PushbroomCamera(
        f=200, height=101, trajectory=pb.ParallelPerspective(width=400, velocity=velocity, phi=0.2)
    )
    cam2 = pb.PushbroomCamera(
        f=200, height=101, trajectory=pb.ParallelPerspective(width=400, velocity=velocity, origin=[0.5, 0, 0], phi=0.2)
    )
    u = np.array([100.0, 200.0, 300.0])
    structure = pb.triangulate(cam1, cam2, u, [40.0, 50.0, 60.0], u - 30, [40.0, 50.0, 60.0])
    assert structure.degenerate.all()
    assert np.isnan(structure.points).all() and np.isnan(structure.points_lsq).all()
    np.testing.assert_allclose(structure.det_A, 0, atol=1e-9)
    # The same cameras with symmetric slits are fine.
    cam3 = pb.PushbroomCamera(
        f=200, height=101, trajectory=pb.ParallelPerspective(width=400, velocity=velocity, phi=-0.2)
    )
    ok = pb.triangulate(cam1, cam3, u, [40.0, 50.0, 60.0], u - 30, [40.0, 50.0, 60.0])
    assert not ok.degenerate.any()


def test_fake_structure_depths_are_negative():
    """A correspondence whose Eq. 11 point lies behind camera 2 reports depth2 < 0."""
    cam1, cam2, points = random_6dof_pair(5)
    _, uv1, _ = matches(cam1, cam2, points)
    curve = pb.epipolar_curve(cam1, cam2, uv1[:5, 0], uv1[:5, 1], np.arange(-300.0, 600.0, 0.5))
    n, m = np.argwhere(curve.behind2 & ~curve.behind1 & np.isfinite(curve.v2))[0]
    s = pb.triangulate(cam1, cam2, uv1[n : n + 1, 0], uv1[n : n + 1, 1], curve.u2[m : m + 1], curve.v2[n : n + 1, m])
    assert s.depth2[0] < 0 < s.depth1[0]
    assert s.depth1[0] == pytest.approx(curve.depth1[n, m], rel=1e-9)
    assert s.depth2[0] == pytest.approx(curve.depth2[n, m], rel=1e-9)


def test_far_from_the_world_origin_keeps_precision():
    """A pair 1e6 m from the origin (e.g. map coordinates): the points come back to a few ulp.

    Eq. 11 is solved for ``p_w - t_k1``; solving ``A p_w = b`` directly lost ~20 ulp in the
    least-squares point to the cancellation of the large ``n . t`` terms.
    """
    import dataclasses

    cam1, cam2, points = random_6dof_pair(0)
    shift = np.array([1e6, 3e5, 5e5])

    def far(cam):
        offset = cam.trajectory.offset.copy()
        offset[3:] += shift
        return pb.PushbroomCamera(
            f=cam.f, height=cam.height, p_v=cam.p_v, trajectory=dataclasses.replace(cam.trajectory, offset=offset)
        )

    both, uv1, uv2 = matches(cam1, cam2, points)
    structure = pb.triangulate(far(cam1), far(cam2), uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1])
    truth = points[both] + shift
    ulp = np.spacing(np.abs(truth).max())
    assert np.abs(structure.points - truth).max() <= 8 * ulp
    assert np.abs(structure.points_lsq - truth).max() <= 8 * ulp
    np.testing.assert_allclose(structure.residuals, 0, atol=1e-8)
