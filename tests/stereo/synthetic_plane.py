"""A textured plane seen by two 6 DOF pushbroom cameras, imaged analytically (no renderer).

Every pixel's ray (``PushbroomCamera.ray``) meets the plane ``n . p = c``; the image is a
band-limited texture of the hit point (40 plane waves, wavelengths 0.25-2 m: 4-30 px at 5 m),
so point sampling at the pixel centre is exact. The true depth of each camera-1 pixel is the
ray parameter of that hit, and the true correspondence its projection into camera 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pushbroom import PushbroomCamera
from pushbroom.trajectory import General6DOF
from stereo import StereoPair

WIDTH, HEIGHT, F = 200, 80, 80.0
#: The plane: slanted 0.1 in x, through z = 5 m on the axis.
NORMAL = np.array([0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0.0, 1.0])
OFFSET = 5.0 * NORMAL[2]
DEPTH_RANGE = (3.0, 9.0)


def _six(**values) -> list[float]:
    return [values.get(name, 0.0) for name in ("theta", "phi", "psi", "tx", "ty", "tz")]


def cameras(theta_error: float = 0.0) -> tuple[PushbroomCamera, PushbroomCamera]:
    """Camera 1 looks right of its path, camera 2 left, both sliding 3 m along +X and wobbling."""
    path1 = General6DOF(
        WIDTH,
        offset=_six(phi=0.2, tx=-1.5),
        rate=_six(tx=3.0 / WIDTH),
        amplitude=_six(theta=0.02, ty=0.05),
        period=[WIDTH * 1.3] * 6,
    )
    path2 = General6DOF(
        WIDTH,
        offset=_six(theta=theta_error, phi=-0.2, tx=0.6, tz=-0.3),
        rate=_six(tx=3.0 / WIDTH, phi=0.05 / WIDTH),
        amplitude=_six(psi=0.02, tz=0.05),
        period=[WIDTH * 0.9] * 6,
    )
    return PushbroomCamera(F, HEIGHT, path1), PushbroomCamera(F, HEIGHT, path2)


def texture(points: np.ndarray, seed: int = 7) -> np.ndarray:
    """Grey value in about [0.1, 0.9] of world points ``(..., 3)`` on the plane."""
    rng = np.random.default_rng(seed)
    count = 40
    wavelength = np.exp(rng.uniform(np.log(0.25), np.log(2.0), count))
    angle = rng.uniform(0, np.pi, count)
    phase = rng.uniform(0, 2 * np.pi, count)
    x, y = points[..., 0], points[..., 1]
    value = np.zeros(x.shape)
    for w, a, p in zip(wavelength, angle, phase, strict=True):
        value += np.cos(2 * np.pi * (x * np.cos(a) + y * np.sin(a)) / w + p)
    return 0.5 + 0.6 * value / np.sqrt(2 * count)


def image(camera: PushbroomCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(H, W, 3)`` float32 linear image, ``(H, W)`` depth ``z_k`` (m), ``(H, W, 3)`` world points."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    origin, direction = camera.ray(u, v)
    depth = (OFFSET - origin @ NORMAL) / (direction @ NORMAL)
    points = origin + depth[..., None] * direction
    gray = np.clip(texture(points), 0.0, 1.0).astype(np.float32)
    return np.repeat(gray[..., None], 3, axis=-1), depth, points


def pair(theta_error: float = 0.0):
    """``(StereoPair, true depth (H, W), true u2, true v2)``; ``theta_error`` rad added to camera 2's theta.

    The images are always made with the true cameras; the pair carries the (possibly wrong) ones.
    """
    cam1, cam2 = cameras()
    (image1, depth, points), (image2, _, _) = image(cam1), image(cam2)
    observed = cam2.project(points.reshape(-1, 3))
    u2 = np.full(depth.size, np.nan)
    v2 = np.full(depth.size, np.nan)
    u2[observed.point[observed.visible]] = observed.u[observed.visible]
    v2[observed.point[observed.visible]] = observed.v[observed.visible]
    used = cameras(theta_error)
    stereo_pair = StereoPair("plane", Path("."), (image1, image2), used, (None, None))
    return stereo_pair, depth, u2.reshape(depth.shape), v2.reshape(depth.shape)
