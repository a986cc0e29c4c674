"""Synthetic panoramas for testing the validator without POV-Ray.

``draw_panorama`` paints antialiased marker discs at known sub-pixel positions on a
low-saturation textured background, the way a renderer does it: coverage is computed at
``supersample`` times the resolution and averaged in *linear* RGB, then encoded as sRGB. A
disc's coverage centroid is then its centre, so a detector can be held to a few
hundredths of a pixel.
"""

from __future__ import annotations

import numpy as np
import cv2

from .images import linear_to_srgb, srgb_to_linear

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


def draw_panorama(height: int, width: int, discs, *, background=None, supersample: int = 8,
                  seed: int = 0) -> np.ndarray:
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
    return np.round(linear_to_srgb(linear) * 255) / 255


def as_linear(encoded: np.ndarray) -> np.ndarray:
    return srgb_to_linear(encoded)
