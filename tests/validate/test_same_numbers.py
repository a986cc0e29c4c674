"""Speed-ups that must keep every bit: each against the plain formula it replaced (issue 18, part 2).

``General6DOF.poses`` (computed in place) and ``view_plane_distance`` (phi .. tz only) against
the pose formula written out; ``validate.pose_fit.cubic`` (weights once, flat gathers) against
the 4 x 4 loop it replaced. Equality is on the bytes, not a tolerance.
"""

from __future__ import annotations

import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.trajectory import General6DOF, VerticalViewPlane
from validate.pose_fit import _keys, cubic


def _trajectory(cls, rng):
    amplitude = rng.uniform(0.01, 0.3, 6)
    if cls is VerticalViewPlane:
        amplitude[2] = 0.0
    return cls(
        width=400,
        offset=rng.uniform(-1, 1, 6) * [0.1, 0.3, 0.0 if cls is VerticalViewPlane else 0.1, 6, 0.2, 0.5],
        rate=rng.uniform(-0.01, 0.01, 6) * [1, 1, 0.0 if cls is VerticalViewPlane else 1, 1, 1, 1],
        amplitude=amplitude,
        period=rng.uniform(0.4, 1.2, 6),
        phase=rng.uniform(0, 3, 6),
    )


def _plain_poses(t, u):
    u = np.asarray(u, dtype=np.float64)[..., None]
    return t.offset + t.rate * u + t.amplitude * np.sin(2 * np.pi * u / t.period + t.phase)


def test_poses_and_view_plane_distance_are_the_plain_formulas_bit_for_bit():
    rng = np.random.default_rng(18)
    for cls in (General6DOF, VerticalViewPlane):
        t = _trajectory(cls, rng)
        for u in (rng.uniform(-2, 402, 5000), rng.uniform(0, 400, (7, 9)), np.float64(3.25), np.array([-0.0, 0.0])):
            assert t.poses(u).tobytes() == _plain_poses(t, u).tobytes()
        camera = PushbroomCamera(f=200.0, height=120, trajectory=t)
        u = rng.uniform(-1, 401, 3000)
        points = rng.normal(size=(3000, 3)) * 4
        pose = _plain_poses(t, u)
        phi, psi = pose[..., 1], pose[..., 2]
        i = np.stack([np.cos(phi) * np.cos(psi), np.cos(phi) * np.sin(psi), -np.sin(phi)], axis=-1)
        plain = np.einsum("...b,...b->...", i, points - pose[..., 3:])
        assert camera.view_plane_distance(u, points).tobytes() == plain.tobytes()


def _plain_cubic(image, u, v):
    h, w = image.shape
    x0, y0 = np.floor(u), np.floor(v)
    inside = np.isfinite(u) & np.isfinite(v) & (x0 >= 1) & (y0 >= 1) & (x0 <= w - 3) & (y0 <= h - 3)
    xi, yi = np.where(inside, x0, 1).astype(int), np.where(inside, y0, 1).astype(int)
    fx, fy = np.where(inside, u - x0, 0.0), np.where(inside, v - y0, 0.0)
    value, d_u, d_v = (np.zeros(len(xi)) for _ in range(3))
    for j in (-1, 0, 1, 2):
        wy, dwy = _keys(fy - j)
        for i in (-1, 0, 1, 2):
            wx, dwx = _keys(fx - i)
            pixel = image[yi + j, xi + i]
            value += wy * wx * pixel
            d_u += wy * dwx * pixel
            d_v += dwy * wx * pixel
    nan = np.where(inside, 1.0, np.nan)
    return value * nan, d_u * nan, d_v * nan


def test_cubic_is_the_plain_four_by_four_loop_bit_for_bit():
    rng = np.random.default_rng(3)
    image = rng.random((60, 90))
    u, v = rng.uniform(-3, 93, 20000), rng.uniform(-3, 63, 20000)
    u[::97] = np.nan
    u[5], v[6] = 1.0, 57.0  # the support's first and last allowed rows and columns
    for img in (image, np.asfortranarray(image), image[:, ::-1]):
        with np.errstate(invalid="ignore"):
            for ours, plain in zip(cubic(img, u, v), _plain_cubic(img, u, v), strict=True):
                assert ours.tobytes() == plain.tobytes()
