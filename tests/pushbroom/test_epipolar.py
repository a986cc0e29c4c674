import numpy as np
import pytest

import pushbroom as pb
from tests.pushbroom.cases import matches, random_6dof_pair


def test_curve_against_independent_intersection():
    """Each curve sample equals an independent ray / view-plane intersection (numpy solve)."""
    cam1, cam2, points = random_6dof_pair(2)
    _, uv1, _ = matches(cam1, cam2, points)
    u2 = np.linspace(-20, 320, 41)
    curve = pb.epipolar_curve(cam1, cam2, uv1[:6, 0], uv1[:6, 1], u2)
    assert curve.v2.shape == (6, 41)
    for n in range(6):
        origin, direction = cam1.backproject(uv1[n, 0], uv1[n, 1])
        rows1, _ = cam1.frames(uv1[n, 0])
        for m in range(0, 41, 4):
            rows2, centre2 = cam2.frames(u2[m])
            # Solve origin + s direction on plane i2.(p - t2) = 0 for s (unit direction).
            s = rows2[0] @ (centre2 - origin) / (rows2[0] @ direction)
            p = origin + s * direction
            p_k2 = rows2 @ (p - centre2)
            assert curve.v2[n, m] == pytest.approx(cam2.f * p_k2[1] / p_k2[2] + cam2.p_v, rel=1e-9, abs=1e-9)
            assert curve.depth1[n, m] == pytest.approx(rows1[2] @ (p - origin), rel=1e-9, abs=1e-12)
            assert curve.depth2[n, m] == pytest.approx(p_k2[2], rel=1e-9, abs=1e-12)
            assert curve.behind1[n, m] == (s <= 0)
            assert curve.behind2[n, m] == (p_k2[2] <= 0)
    assert np.array_equal(curve.fake, curve.behind1 | curve.behind2)
    assert np.array_equal(curve.drawable, ~curve.fake & ~curve.parallel & curve.on_detector)


def test_concentric_mosaic_curves_are_horizontal_lines():
    """Table 1 row 3: symmetric slits on one circle give v'_k2 = (f2 / f1) v'_k1."""

    def cam(tau, f):
        return pb.PushbroomCamera(
            f=f, height=201, trajectory=pb.ConcentricMosaic(width=720, radius=0.6, tau=tau, xi_rate=np.radians(0.5))
        )

    cam1, cam2 = cam(0.25, 150.0), cam(-0.25, 180.0)
    curve = pb.epipolar_curve(cam1, cam2, [100.0, 300.0], [60.0, 150.0], np.arange(720.0))
    real = ~curve.fake & ~curve.parallel
    assert real.any(axis=1).all()
    expected = (180.0 / 150.0) * (np.array([60.0, 150.0]) - 100.0) + 100.0
    np.testing.assert_allclose(curve.v2[real], np.broadcast_to(expected[:, None], real.shape)[real], atol=1e-9)


def test_perpendicular_distance_on_a_sloped_curve():
    """For a small offset, perpendicular ~ |v residual| cos(atan(slope)) (local linearity)."""
    cam1, cam2, points = random_6dof_pair(4)
    _, uv1, uv2 = matches(cam1, cam2, points)
    offset = 0.5
    d = pb.distance_to_curve(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0], uv2[:, 1] + offset)
    np.testing.assert_allclose(d.v_residual, offset, atol=1e-6)
    h = 1e-3
    c_lo = pb.distance_to_curve(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0] - h, uv2[:, 1])
    c_hi = pb.distance_to_curve(cam1, cam2, uv1[:, 0], uv1[:, 1], uv2[:, 0] + h, uv2[:, 1])
    slope = (c_lo.v_residual - c_hi.v_residual) / (2 * h)  # dv/du of the curve at u2
    np.testing.assert_allclose(d.perpendicular, offset / np.sqrt(1 + slope**2), rtol=2e-3)
    assert np.all(d.perpendicular <= offset + 1e-9)
