"""The slanted-window search (stereo.patchmatch) on the analytic textured plane (exact truth, no renderer)."""

from __future__ import annotations

import numpy as np
import pytest

from pushbroom import curve_at
from stereo.patchmatch import NO_COST, patchmatch
from stereo.tolerances import MATCHER

from . import synthetic_plane


@pytest.fixture(scope="module")
def plane_truth():
    stereo_pair, depth, u2, v2 = synthetic_plane.pair()
    slope_v, slope_u = np.gradient(u2)  # the true plane of each pixel: du2/dv1, du2/du1
    inside = np.isfinite(u2) & np.isfinite(slope_u) & np.isfinite(slope_v)
    return stereo_pair, u2, v2, slope_u, slope_v, inside


def _search(stereo_pair, start_u, slope_u, slope_v, **options):
    cam1, cam2 = stereo_pair.cameras
    return patchmatch(
        stereo_pair.gray(0), stereo_pair.gray(1), cam1, cam2, synthetic_plane.DEPTH_RANGE,
        start_u, (slope_u, slope_v), MATCHER.with_(**options),
    )  # fmt: skip


def _zncc_by_hand(stereo_pair, r, c, u0, a, b, radius):
    """1 - ZNCC of pixel (r, c)'s window under the plane, from pushbroom.curve_at and a bilinear sample."""
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    j, i = np.mgrid[-radius : radius + 1, -radius : radius + 1].reshape(2, -1).astype(np.float64)
    x = u0 + a * i + b * j
    y, fake = curve_at(cam1, cam2, c + i, r + j, x)
    assert not fake.any()
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    sample = (1 - fy) * ((1 - fx) * gray2[y0, x0] + fx * gray2[y0, x0 + 1]) + fy * (
        (1 - fx) * gray2[y0 + 1, x0] + fx * gray2[y0 + 1, x0 + 1]
    )
    window = gray1[(r + j).astype(int), (c + i).astype(int)].astype(np.float64)
    return 1.0 - np.corrcoef(window, sample)[0, 1]


def test_the_window_cost_is_zncc_along_the_curves(plane_truth):
    stereo_pair, u2, _, slope_u, slope_v, inside = plane_truth
    radius = MATCHER.window // 2
    pixels = ((20, 50), (40, 100), (60, 150), (35, 77))
    costs = {}
    for name, (shift, tilt) in {"true": (0.0, 0.0), "off": (0.7, 0.1)}.items():
        start = np.where(inside, u2 + shift, 100.0)
        slopes = np.nan_to_num(slope_u, nan=1.0) + tilt, np.nan_to_num(slope_v)
        u, v, cost, a, b = _search(stereo_pair, start, *slopes, pm_iterations=0)
        for r, c in pixels:
            assert inside[r, c]
            expected = _zncc_by_hand(stereo_pair, r, c, u2[r, c] + shift, slope_u[r, c] + tilt, slope_v[r, c], radius)
            # the kernel interpolates camera 2's frames (CurveTable, ~1e-4 px) and sums float32 pixels
            assert cost[r, c] == pytest.approx(expected, abs=2e-4)
        costs[name] = np.array([cost[p] for p in pixels])
        # no scan: the start is the answer
        scored = np.isfinite(u)
        assert scored[tuple(np.array(pixels).T)].all()
        assert np.array_equal(u[scored], start[scored]) and np.array_equal(a[scored], slopes[0][scored])
    assert np.all(costs["true"] < 0.01) and np.all(costs["off"] > 2 * costs["true"])


def test_a_wrong_start_is_repaired_to_the_truth(plane_truth):
    stereo_pair, u2, v2, slope_u, slope_v, inside = plane_truth
    height, width = u2.shape
    # the start 6 px off (beyond the first random step) everywhere, with no slant; the truth
    # only where the propagation can carry it in from: one band of columns
    start = np.where(inside, u2 + 6.0, 100.0)
    band = inside.copy()
    band[:, : width // 2 - 5] = False
    band[:, width // 2 + 5 :] = False
    start[band] = u2[band]
    ones, zeros = np.ones((height, width)), np.zeros((height, width))
    u, v, cost, _, _ = _search(stereo_pair, start, np.where(band, slope_u, ones), np.where(band, slope_v, zeros))
    border = MATCHER.window
    judged = inside.copy()
    judged[:border], judged[-border:], judged[:, :border], judged[:, -border:] = False, False, False, False
    error = np.hypot(u - u2, v - v2)[judged]
    # every pixel repaired from 6 px; the precision is the cost's own (ZNCC of a bilinear image 2:
    # its minimum lies ~0.08 px from the truth, at a lower cost than the truth's)
    assert np.mean(error <= 1.0) > 0.99, np.percentile(error, [50, 90, 99])
    assert np.median(error) < 0.1 and np.percentile(error, 90) < 0.4
    assert np.all(cost[judged] < NO_COST)


def test_the_search_is_deterministic_and_checks_its_input(plane_truth):
    stereo_pair, u2, _, slope_u, slope_v, inside = plane_truth
    start = np.where(inside, u2 + 2.0, 100.0)
    ones, zeros = np.ones(u2.shape), np.zeros(u2.shape)
    first = _search(stereo_pair, start, ones, zeros, pm_iterations=1)
    second = _search(stereo_pair, start, ones, zeros, pm_iterations=1)
    for x, y in zip(first, second, strict=True):
        assert np.array_equal(x, y, equal_nan=True)
    other_seed = _search(stereo_pair, start, ones, zeros, pm_iterations=1, pm_seed=1)
    assert not np.array_equal(first[0], other_seed[0], equal_nan=True)
    with pytest.raises(ValueError, match=r"start_u: expected shape \(80, 200\)"):
        _search(stereo_pair, start[:, :-1], ones, zeros)
    with pytest.raises(ValueError, match="start_slope\\[1\\]: expected finite"):
        _search(stereo_pair, start, ones, np.full(u2.shape, np.nan))


def test_no_match_outside_the_depth_range_or_against_its_edge(plane_truth):
    from pushbroom import structure_from_correspondence

    stereo_pair, u2, _, slope_u, slope_v, inside = plane_truth
    cam1, cam2 = stereo_pair.cameras
    start = np.where(inside, u2, 100.0)  # the truth: beyond 4.9 m for the plane's far part
    z_max = 4.9
    u, v, cost, _, _ = patchmatch(
        stereo_pair.gray(0), stereo_pair.gray(1), cam1, cam2, (3.0, z_max), start,
        (np.nan_to_num(slope_u, nan=1.0), np.nan_to_num(slope_v)), MATCHER,
    )  # fmt: skip
    rows, columns = np.nonzero(np.isfinite(u))
    result = structure_from_correspondence(
        cam1, cam2, columns.astype(float), rows.astype(float), u[rows, columns], v[rows, columns]
    )
    assert len(rows) > 1000 and np.all(result.depth1 <= z_max * (1 + 1e-9)) and np.all(result.depth1 >= 3.0)
    # one label step further is still inside the range (no match pressed against z_max)
    further = structure_from_correspondence(
        cam1, cam2, columns.astype(float), rows.astype(float), u[rows, columns] + MATCHER.label_step, v[rows, columns]
    )
    nearer = structure_from_correspondence(
        cam1, cam2, columns.astype(float), rows.astype(float), u[rows, columns] - MATCHER.label_step, v[rows, columns]
    )
    assert np.all(np.maximum(further.depth1, nearer.depth1) <= z_max * 1.02)
