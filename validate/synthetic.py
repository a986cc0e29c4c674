"""Synthetic panoramas for testing the validator without POV-Ray.

``draw_panorama`` paints antialiased marker discs at known sub-pixel positions on a
low-saturation textured background, the way a renderer does it: coverage is computed at
``supersample`` times the resolution and averaged in *linear* RGB, then encoded as sRGB. A
disc's coverage centroid is then its centre, so a detector can be held to a few
hundredths of a pixel.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from core.colour import linear_from_srgb, srgb8_from_linear, srgb_from_linear
from core.features import Feature, Marker
from core.observations import per_point
from pushbroom import General6DOF, PushbroomCamera

from .checks import Pair
from .detect import detect_markers

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from pushbroom import PushbroomCamera
    from validate.checks import Pair


#: Bits of sub-pixel precision passed to OpenCV's ``shift`` argument.
SHIFT = 8


def textured_background(height: int, width: int, seed: int = 0) -> np.ndarray:
    """``(H, W, 3)`` linear RGB: grey-brown noise and stripes, saturation below ~0.2."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float64)
    noise = cv2.GaussianBlur(rng.random((height, width)), (0, 0), 2.0)
    grey = 0.25 + 0.25 * np.sin(cols / 7.0) * np.cos(rows / 11.0) + 0.3 * (noise - 0.5)
    grey = np.clip(grey, 0.02, 0.9)
    tint = np.array([1.0, 0.92, 0.8])  # warm, low saturation
    return grey[..., None] * tint


def draw_panorama(
    height: int,
    width: int,
    discs: Sequence[tuple[float, float, float, ArrayLike]],
    *,
    background: np.ndarray | None = None,
    supersample: int = 8,
    seed: int = 0,
) -> np.ndarray:
    """Paint discs; returns the image as 8-bit-like sRGB values ``(H, W, 3)`` in ``[0, 1]``.

    Parameters
    ----------
    discs : sequence of (u, v, radius_px, rgb_linear)
        Centre in pixel coordinates (column, row; centres at integers), radius in pixels.
    background : (H, W, 3) linear RGB, optional
        Default :func:`textured_background`.
    """
    if background is None:
        background = textured_background(height, width, seed)
    s = int(supersample)
    big = cv2.resize(background, (width * s, height * s), interpolation=cv2.INTER_NEAREST)
    scale = s * (1 << SHIFT)
    for u, v, radius, rgb in discs:
        mask = np.zeros(big.shape[:2], np.uint8)
        # Pixel (c, r) covers [c - 0.5, c + 0.5]: in the big image its centre is at s*c + (s-1)/2.
        centre = (int(round((u + 0.5) * scale - (1 << SHIFT) / 2)), int(round((v + 0.5) * scale - (1 << SHIFT) / 2)))
        cv2.circle(mask, centre, int(round(radius * scale)), 255, -1, cv2.LINE_8, SHIFT)
        inside = mask > 0
        big[inside] = np.asarray(rgb, dtype=np.float64)
    linear = cv2.resize(big, (width, height), interpolation=cv2.INTER_AREA)
    return np.round(srgb_from_linear(linear) * 255) / 255


#: Fully saturated marker colours (linear RGB) of the synthetic pair, one hue each.
COLOURS = (
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (1.0, 1.0, 0.0),
    (0.0, 1.0, 1.0),
    (1.0, 0.0, 1.0),
    (1.0, 0.216, 0.0),
    (0.216, 0.0, 1.0),
)


def _marker(rgb) -> Marker:
    """A synthetic marker of linear colour ``rgb`` (its size is drawn in pixels, so radius 0 m)."""
    return Marker(radius=0.0, rgb=tuple(float(c) for c in rgb), srgb8=srgb8_from_linear(rgb))


def synthetic_cameras(width: int = 300, height: int = 120, f: float = 150.0) -> tuple[PushbroomCamera, PushbroomCamera]:
    """Two 6 DOF cameras sliding along +X while turning: their curves have poles and fake parts."""

    def camera(offset, phase):
        return PushbroomCamera(
            f=f,
            height=height,
            trajectory=General6DOF(
                width=width,
                offset=offset,
                rate=[0, 0, 0, 0.02, 0, 0],
                amplitude=[0.02, 0.03, 0.01, 0, 0.1, 0.1],
                period=[400] * 6,
                phase=phase,
            ),
        )

    return (
        camera([0.02, -0.1, 0.01, -3, 0, 0], [0, 1, 2, 0, 1, 2]),
        camera([-0.01, 0.15, -0.01, -3, 0.05, 0.3], [1, 2, 0, 2, 0, 1]),
    )


def synthetic_pair(
    cameras: Sequence[PushbroomCamera] | None = None,
    *,
    count: int = 8,
    seed: int = 0,
    radius_px: float = 2.5,
    name: str = "synthetic",
) -> tuple[Pair, tuple[np.ndarray, ...]]:
    """A :class:`validate.checks.Pair` with its two images, drawn at the cameras' projections.

    Features are random points 6-10 m ahead; ground truth is ``pushbroom`` projection,
    detections come from :func:`validate.detect.detect_markers` on the drawn images.

    Returns
    -------
    (Pair, (encoded1, encoded2))
    """

    cameras = cameras or synthetic_cameras()
    rng = np.random.default_rng(seed)
    points = np.column_stack([rng.uniform(-1, 4, count), rng.uniform(-1, 1, count), rng.uniform(6, 10, count)])
    features = tuple(Feature(n, f"f{n}", points[n], _marker(COLOURS[n % len(COLOURS)])) for n in range(count))
    truth, detections, images = [], [], []
    for camera in cameras:
        found = per_point(camera.project(points), count)
        seen = {k: tuple(o for o in obs if o.visible) for k, obs in enumerate(found) if any(o.visible for o in obs)}
        discs = [(o.u, o.v, radius_px, features[k].rgb) for k, list_ in seen.items() for o in list_]
        encoded = draw_panorama(camera.height, camera.width, discs, seed=seed)
        truth.append(seen)
        images.append(encoded)
        detections.append(detect_markers(linear_from_srgb(encoded), [(f.id, f.rgb) for f in features]))
    pair = Pair(name, tuple(cameras), features, tuple(truth), tuple(detections))
    return pair, tuple(images)
