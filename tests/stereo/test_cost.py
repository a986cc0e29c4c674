"""stereo.cost: the fused ZNCC pass against cv2.multiply, cv2.boxFilter and the per-label ZNCC it replaced."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stereo import cost as C


def reference_cost(gray1, warped, candidate, window, scale=256, invalid=512):
    """The cost as the OpenCV calls form it (stereo.cost before #19's speed-up)."""
    mean1 = C._box(gray1, window)
    std1 = np.sqrt(np.maximum(C._box(gray1 * gray1, window) - mean1 * mean1, 0.0))
    flat = std1 < 2e-3
    mean2 = C._box(warped, window)
    square2 = C._box(cv2.multiply(warped, warped), window)
    cross = C._box(cv2.multiply(gray1, warped), window)
    out = np.empty(gray1.shape, np.uint16)
    C._zncc_cost(mean1, std1, mean2, square2, cross, flat, candidate, np.float32(scale), np.uint16(invalid), out)
    return out, mean1, std1, flat


@pytest.mark.parametrize("shape", [(40, 57), (5, 9), (3, 2), (1, 12)])
@pytest.mark.parametrize("window", [7, 9, 11])
def test_the_fused_zncc_is_bitwise_the_opencv_one(shape, window):
    rng = np.random.default_rng(window + shape[0])
    gray1 = (rng.random(shape, dtype=np.float32) ** 4).astype(np.float32)  # dark: a wide range of magnitudes
    warped = np.float32(10) ** rng.uniform(-6, 0, shape).astype(np.float32)
    gray1[:, : shape[1] // 3] = 0.25  # a flat part
    candidate = rng.random(shape) > 0.2
    expected, mean1, std1, flat = reference_cost(gray1, warped, candidate, window)
    out = np.empty(shape, np.uint16)
    ring, sums = np.empty((3, window, shape[1])), np.empty((3, shape[1]))
    C._zncc_fused(gray1, warped, mean1, std1, flat, candidate, window, np.float32(256), np.uint16(512), out, ring, sums)
    assert np.array_equal(out, expected)


def test_the_volume_is_stored_label_major():
    rng = np.random.default_rng(3)
    gray1, gray2 = rng.random((12, 20), dtype=np.float32), rng.random((12, 20), dtype=np.float32)
    columns, rows = np.arange(20.0)[None, :], np.arange(12.0)[:, None] * np.ones((1, 20))

    def points_at(index):
        return C.CurvePoints(columns + index - 2.0, rows + 0.3, None, None, np.ones((12, 20), bool))

    cost, _ = C.cost_volume(gray1, gray2, points_at, 5)
    assert cost.shape == (12, 20, 5) and cost.dtype == np.uint16 and cost.transpose(2, 0, 1).flags.c_contiguous
