"""The depth-guided repair beside edges (stereo.repair) on the analytic textured plane (exact truth, no renderer)."""

from __future__ import annotations

import numpy as np
import pytest

from pushbroom import curve_at
from stereo import structure
from stereo.matcher import match
from stereo.patchmatch import NO_COST
from stereo.repair import edge_pixels, window_cost
from stereo.tolerances import MATCHER

from . import synthetic_plane

RADIUS = MATCHER.window // 2


@pytest.fixture(scope="module")
def plane_truth():
    stereo_pair, depth, u2, v2 = synthetic_plane.pair()
    slope_v, slope_u = np.gradient(u2)  # the true plane of each pixel: du2/dv1, du2/du1
    return stereo_pair, depth, u2, slope_u, slope_v


def _zncc_by_hand(gray1, gray2, cam1, cam2, r, c, u0, a, b, keep):
    """1 - ZNCC over the window samples ``keep`` ((7, 7) bool), from pushbroom.curve_at and a bilinear sample."""
    j, i = np.mgrid[-RADIUS : RADIUS + 1, -RADIUS : RADIUS + 1].astype(np.float64)
    j, i = j[keep], i[keep]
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


def test_the_guided_cost_is_zncc_over_the_samples_whose_current_answer_agrees(plane_truth):
    stereo_pair, _, u2, slope_u, slope_v = plane_truth
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    r, c = 40, 100
    u0, a, b = u2[r, c] + 0.3, slope_u[r, c], slope_v[r, c]
    everything = np.ones((7, 7), dtype=bool)
    guide = np.full(u2.shape, np.nan)  # no answers: every sample counts
    cost = window_cost(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, guide, r, c, u0, a, b)
    assert cost == pytest.approx(_zncc_by_hand(gray1, gray2, cam1, cam2, r, c, u0, a, b, everything), abs=2e-4)
    # the left three columns' answers lie on another surface (20 px off the plane): left out
    guide = u2.copy()
    guide[r - RADIUS : r + RADIUS + 1, c - RADIUS : c - RADIUS + 3] += 20.0
    keep = everything.copy()
    keep[:, :3] = False
    cost = window_cost(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, guide, r, c, u0, a, b)
    assert cost == pytest.approx(_zncc_by_hand(gray1, gray2, cam1, cam2, r, c, u0, a, b, keep), abs=2e-4)
    # under half the window left: no cost at the default fraction, a cost at a lower one
    guide[r - RADIUS : r + RADIUS + 1, c - RADIUS : c + 1] += 20.0
    assert window_cost(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, guide, r, c, u0, a, b) == NO_COST
    lower = MATCHER.with_(pm_repair_min_fraction=0.4)
    assert window_cost(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, guide, r, c, u0, a, b, lower) < NO_COST


def test_a_window_half_on_a_nearer_surface_matches_when_the_current_answers_mask_it(plane_truth):
    """Foreground fattening: the nearer surface's texture in half the window spoils the far surface's true plane."""
    stereo_pair, _, u2, slope_u, slope_v = plane_truth
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0).copy(), stereo_pair.gray(1)
    r, c = 40, 100
    rng = np.random.default_rng(5)
    near = (slice(r - RADIUS, r + RADIUS + 1), slice(c - RADIUS, c))  # three columns of another texture
    gray1[near] = rng.uniform(gray1.min(), gray1.max(), gray1[near].shape).astype(gray1.dtype)
    args = (gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE)
    truth = (r, c, u2[r, c], slope_u[r, c], slope_v[r, c])
    plain = window_cost(*args, np.full(u2.shape, np.nan), *truth)
    guide = u2.copy()
    guide[near] -= 15.0  # the current answers there: the nearer surface's
    guided = window_cost(*args, guide, *truth)
    assert plain > 0.1 and guided < 0.01


def test_edge_pixels_are_those_near_a_step_of_the_answers():
    rows, columns = np.mgrid[0:30, 0:40].astype(np.float64)
    u = 0.8 * columns + 0.3 * rows  # a plane: no edge
    assert not edge_pixels(u, 1.0, 3).any()
    u[:, 20:] += 6.0  # a step between columns 19 and 20
    near = edge_pixels(u, 1.0, 3)
    assert near[:, 16:24].all() and not near[:, :15].any() and not near[:, 25:].any()
    u[5, 5] = np.nan  # a pixel without an answer is no edge
    assert not edge_pixels(u, 1.0, 0)[:, :15].any()


def test_the_repair_keeps_the_planes_accuracy_and_the_depth_range(plane_truth):
    """On (``pm_repair``), the plane is matched as well as without it, and no answer leaves the depth range.

    The matcher's promise of guessing nothing (test_matcher.py: at most 5 % of the pixels beyond
    a depth range cut below the truth called valid) is *not* kept with the repair on: 5.49 %
    against 4.83 % without (2026-12-21, eleventh session), as it grows the clusters of
    accidental fits as it grows the surfaces; one reason the repair is off by default.
    """
    stereo_pair, depth, u2, _, _ = plane_truth
    options = MATCHER.with_(pm_repair=True)
    estimate = match(stereo_pair, depth_range=synthetic_plane.DEPTH_RANGE, options=options)
    error = np.abs(estimate.u2 - u2)[estimate.valid]
    assert estimate.valid.mean() > 0.9 and np.median(error) < 0.1 and np.mean(error > 1.0) < 0.01
    near = match(stereo_pair, depth_range=(3.0, 4.9), options=options)
    z_k, _ = structure(stereo_pair, near)
    assert np.all(z_k[near.valid] <= 4.9 * 1.001)


def test_the_repair_options_are_checked():
    assert not MATCHER.pm_repair  # off by default (docs/stereo-matcher.md, eleventh session)
    for field, value in (
        ("pm_repair_radius", -1),
        ("pm_repair_jump_px", 0.0),
        ("pm_repair_agree_px", -1.0),
        ("pm_repair_min_fraction", 0.0),
        ("pm_repair_min_fraction", 1.5),
        ("pm_repair_reach", 0),
        ("pm_repair_scans", 0),
        ("pm_repair_rounds", 0),
        ("pm_repair_cost_ratio", 0.5),
    ):
        with pytest.raises(ValueError, match=field):
            MATCHER.with_(**{field: value})
