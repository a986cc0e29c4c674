"""Random pushbroom stereo pairs for the geometry tests (synthetic, no rendering)."""

from __future__ import annotations

import numpy as np

import pushbroom as pb


def random_6dof_pair(seed: int, width: int = 300, height: int = 240):
    """Two cameras moving with smooth, random 6 DOF motion, and points both see.

    Both translate along +X by about 6 m while all six pose parameters wobble; camera 1's
    slit looks ahead-right (phi ~ +0.35), camera 2's ahead-left (phi ~ -0.35) from 0.4-0.8 m
    further along, so their view planes cross the scene (z = 4..9 m) at different times.
    Returns ``cam1, cam2, points (N, 3)``.
    """
    rng = np.random.default_rng(seed)

    def trajectory(phi0, x0):
        return pb.General6DOF(
            width=width,
            offset=[rng.uniform(-0.1, 0.1), phi0, rng.uniform(-0.1, 0.1), x0, rng.uniform(-0.1, 0.1), 0],
            rate=[
                0,
                rng.uniform(-4e-4, 4e-4),
                0,
                rng.uniform(0.018, 0.022),
                rng.uniform(-5e-4, 5e-4),
                rng.uniform(-1e-3, 1e-3),
            ],
            amplitude=rng.uniform(0, 1, 6) * [0.08, 0.08, 0.08, 0.1, 0.05, 0.1],
            period=rng.uniform(150, 600, 6),
            phase=rng.uniform(-np.pi, np.pi, 6),
        )

    cam1 = pb.PushbroomCamera(
        f=rng.uniform(250, 350), height=height, trajectory=trajectory(rng.uniform(0.25, 0.45), 0.0)
    )
    cam2 = pb.PushbroomCamera(
        f=rng.uniform(250, 350),
        height=height,
        trajectory=trajectory(rng.uniform(-0.45, -0.25), rng.uniform(0.4, 0.8)),
        p_v=rng.uniform(100, 140),
    )
    points = rng.uniform([-2, -1, 4], [6, 1, 9], (400, 3))
    return cam1, cam2, points


def first_visible(observations: pb.Observations, n_points: int):
    """``(u, v)`` of each point's first visible observation, NaN where it has none: ``(N, 2)``."""
    uv = np.full((n_points, 2), np.nan)
    for point, u, v in zip(
        *(a[observations.visible][::-1] for a in (observations.point, observations.u, observations.v)),
        strict=True,
    ):
        uv[point] = (u, v)
    return uv


def matches(cam1, cam2, points):
    """Indices of points seen once each by both cameras, and their ``(u, v)`` in each image."""
    o1, o2 = cam1.project(points), cam2.project(points)
    uv1, uv2 = first_visible(o1, len(points)), first_visible(o2, len(points))
    both = np.flatnonzero(np.isfinite(uv1[:, 0]) & np.isfinite(uv2[:, 0]))
    return both, uv1[both], uv2[both]
