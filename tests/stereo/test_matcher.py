"""The curve matcher on an analytic pair: a textured plane through two 6 DOF pushbroom cameras."""

from __future__ import annotations

import numpy as np
import pytest

from stereo import Estimate, StereoError, structure
from stereo.matcher import match
from stereo.resample import Curves
from stereo.tolerances import MATCHER, MatcherOptions

from . import synthetic_plane


@pytest.fixture(scope="module")
def plane():
    return synthetic_plane.pair()


@pytest.fixture(scope="module")
def plane_estimate(plane):
    return match(plane[0], depth_range=synthetic_plane.DEPTH_RANGE)


def test_curves_are_pushbroom_epipolar_curves():
    from pushbroom import epipolar_curve

    cam1, cam2 = synthetic_plane.cameras()
    curves = Curves(cam1, cam2)
    rows = np.arange(cam1.height, dtype=np.float64)
    for column, d in ((3, -7.0), (120, 2.5), (199, -30.0)):
        points = curves.at(d)
        exact = epipolar_curve(cam1, cam2, np.full(len(rows), float(column)), rows, [column + d])
        assert np.allclose(points.v2[:, column], exact.v2[:, 0], atol=1e-9, rtol=0)
        assert np.allclose(points.depth1[:, column], exact.depth1[:, 0], atol=1e-12)
        assert np.array_equal(points.candidate[:, column], exact.drawable[:, 0] & cam2.in_time(column + d))


def test_the_curve_table_interpolates_the_exact_curves():
    from pushbroom import curve_at
    from stereo.resample import CurveTable

    cam1, cam2 = synthetic_plane.cameras()
    curves = Curves(cam1, cam2)
    table = CurveTable(curves, -40.0, 40.0, 0.25)
    rows, columns = np.mgrid[0 : cam1.height, 0 : cam1.width].astype(np.float64)
    delta = 10.0 * np.sin(rows / 9.0) + 7.3 * np.cos(columns / 13.0) - 3.1
    points = table.at(delta)
    exact, fake = curve_at(cam1, cam2, columns.ravel(), rows.ravel(), (columns + delta).ravel())
    assert np.nanmax(np.abs(points.v2 - exact.reshape(delta.shape))) < 1e-4
    assert np.array_equal(points.u2, columns + delta)
    assert not table.at(np.full(delta.shape, 60.0)).candidate.any()  # outside the table
    # the compiled candidate test is the exact curves' (away from the edges' rounding)
    ranged = Curves(cam1, cam2, synthetic_plane.DEPTH_RANGE)
    table = CurveTable(ranged, -40.0, 40.0, 0.25)
    for d in (-12.0, 0.0, 9.5):
        tabled, exact = table.at(np.full(delta.shape, d)).candidate, ranged.at(d).candidate
        assert tabled.any() and (tabled != exact).mean() < 1e-3


def test_the_curve_tables_per_column_offsets_and_label_sweep_are_its_per_pixel_points():
    """``CurveTable.at`` with one offset per column, and ``CurveTable.sweep``, equal ``at`` per pixel (to rounding)."""
    from stereo.resample import CurveTable

    cam1, cam2 = synthetic_plane.cameras()
    table = CurveTable(Curves(cam1, cam2, synthetic_plane.DEPTH_RANGE), -50.0, 50.0, 0.25)
    rows, columns = np.mgrid[0 : cam1.height, 0 : cam1.width].astype(np.float64)
    per_column = 20.0 * np.sin(columns[0] / 17.0) - 3.3
    a, b = table.at(np.broadcast_to(per_column, rows.shape)), table.at(per_column)
    assert b.u2.shape == per_column.shape and np.array_equal(np.broadcast_to(b.u2, a.u2.shape), a.u2)
    assert np.nanmax(np.abs(a.v2 - b.v2)) < 1e-9 and np.array_equal(np.isnan(a.v2), np.isnan(b.v2))
    assert a.candidate.any() and np.array_equal(a.candidate, b.candidate)
    centre = 10.0 * np.sin(rows / 9.0) + 7.3 * np.cos(columns / 13.0) - 3.1  # reaches both ends of the table
    # step 1: four table entries apart (the vectorised path); 0.7: each label its own entry
    for step, first, count in ((1.0, -40, 81), (0.7, -50, 101)):
        sweep = table.sweep(centre, step, first, count)
        assert sweep.v2.shape == (count, *rows.shape) and sweep.v2.dtype == np.float32
        for index in range(count):
            exact, swept = table.at(centre + (first + index) * step), sweep(index)
            assert np.array_equal(swept.u2, exact.u2)
            # float32 maps: within one float32 rounding of the per-pixel points
            assert np.nanmax(np.abs(swept.v2 - exact.v2), initial=0.0) <= 1e-4
            assert np.array_equal(np.isnan(swept.v2), np.isnan(exact.v2))
            assert np.array_equal(swept.candidate, exact.candidate), (step, index)
    with pytest.raises(ValueError, match="step > 0"):
        table.sweep(centre, 0.0, 0, 3)


def test_column_range_and_a_coarse_grid_of_curves():
    """``Curves`` on every other row and column is the full grid's curves there; the column range contains them."""
    from stereo.labels import camera_column_range

    cam1, cam2 = synthetic_plane.cameras()
    full = Curves(cam1, cam2, synthetic_plane.DEPTH_RANGE)
    coarse = Curves(
        cam1,
        cam2,
        synthetic_plane.DEPTH_RANGE,
        rows=np.arange(0, cam1.height, 2.0),
        columns=np.arange(0, cam1.width, 2.0),
    )
    a, b = full.at(4.5), coarse.at(4.5)
    assert coarse.shape == (len(range(0, cam1.height, 2)), len(range(0, cam1.width, 2)))
    assert np.allclose(b.v2, a.v2[::2, ::2], equal_nan=True) and np.array_equal(b.candidate, a.candidate[::2, ::2])
    lo, hi = camera_column_range(cam1, cam2, synthetic_plane.DEPTH_RANGE, 2.0)
    for d in np.arange(-60.0, 60.0, 0.5):
        points = full.at(d)
        u2 = np.broadcast_to(points.u2[None, :], points.v2.shape)
        assert np.all((u2 >= lo - 1e-9) & (u2 <= hi + 1e-9) | ~points.candidate), d


def test_left_right_and_smoothing_on_a_coarse_grid():
    """The coarse first pass's grid: the left-right check and the smoothed offsets in full-resolution pixels."""
    from stereo.matcher import OneWay, left_right, smooth_offsets

    height, width, shift = 40, 60, 5.25
    rows, columns = np.mgrid[0:height, 0:width].astype(np.float64)

    def one_way(u, v, stride):
        found = np.isfinite(u)
        return OneWay(u, v, found, found.astype(np.float32), np.zeros(u.shape, bool), 1, {}, stride)

    # camera b = camera a moved by `shift` columns: forward on every other pixel, backward on all
    forward = one_way(columns[::2, ::2] + shift, rows[::2, ::2], 2)
    backward = one_way(np.where(columns >= shift, columns - shift, np.nan), rows, 1)
    target = columns[::2, ::2] + shift  # all four backward neighbours matched: columns >= 6
    inside = (target >= np.ceil(shift)) & (target <= width - 2)
    checked = left_right(forward, backward, 0.01)
    assert checked[inside].all()
    wrong = one_way(forward.u + 1.5, forward.v, 2)
    assert not left_right(wrong, backward, 1.0).any()
    # a constant offset on the coarse grid is that offset at every full-resolution pixel
    valid = np.ones(forward.u.shape, bool)
    valid[5:9, 5:12] = False  # a hole, filled from around it
    smoothed = smooth_offsets(forward, valid, 4.0, (height, width))
    assert smoothed.shape == (height, width) and np.allclose(smoothed, shift)


def test_left_right_measures_the_round_trip_in_the_coarser_images_pixels():
    """A surface 4x compressed in camera b: a match 0.5 px off in b (2 px in a) passes; an occlusion does not."""
    from stereo.matcher import OneWay, left_right

    height, width, squeeze = 30, 200, 4.0
    rows, columns = np.mgrid[0:height, 0:width].astype(np.float64)

    def one_way(u, v):
        found = np.isfinite(u)
        return OneWay(u, v, found, found.astype(np.float32), np.zeros(u.shape, bool), 1, {}, 1)

    # camera a's column x is camera b's x / squeeze: forward 0.5 px of b off, backward exact
    backward = one_way(squeeze * columns[:, : int(width / squeeze)], rows[:, : int(width / squeeze)])
    forward = one_way(columns / squeeze + 0.5, rows)
    inside = (columns >= 8) & (columns <= width - 12) & (rows >= 1) & (rows <= height - 2)
    assert not left_right(forward, backward, 1.0)[inside].any()  # 2 px in a's pixels
    scaled = left_right(forward, backward, 1.0, scale_max=10.0)
    assert scaled[inside].all()
    assert not left_right(forward, backward, 1.0, scale_max=1.5)[inside].any()  # the cap holds
    off = one_way(columns / squeeze + 1.5, rows)  # 1.5 px of b: wrong in either unit
    assert not left_right(off, backward, 1.0, scale_max=10.0)[inside].any()
    # an occlusion: columns 100..139 of a hidden in b all land at b's occluding edge (a flat
    # forward map), where the backward map jumps by 40 columns: it looks compressed to the
    # forward map alone, not to both
    edge = 100.0
    occluding = np.where(columns < edge, columns, np.where(columns < edge + 40, edge, columns - 40))
    backward = one_way(np.where(columns < edge, columns, columns + 40), rows)
    forward = one_way(occluding + 0.3, rows)
    hidden = (columns > edge + 2) & (columns < edge + 38) & (rows >= 1) & (rows <= height - 2)
    assert not left_right(forward, backward, 1.0, scale_max=10.0)[hidden].any()
    assert left_right(forward, backward, 1.0, scale_max=10.0)[(columns < edge - 3) & inside].all()


def test_textured_plane_depth_within_0_2_percent(plane, plane_estimate):
    stereo_pair, depth, u2, v2 = plane
    estimate = plane_estimate
    assert isinstance(estimate, Estimate) and estimate.shape == depth.shape
    valid = estimate.valid
    assert valid.mean() > 0.7  # the rest: image borders (the window) and the left-right check
    z_k, points = structure(stereo_pair, estimate)
    error = np.abs(z_k[valid] / depth[valid] - 1)
    assert np.median(error) < 0.002
    assert np.percentile(error, 90) < 0.005
    end_point = np.hypot(estimate.u2 - u2, estimate.v2 - v2)[valid]
    assert np.median(end_point) < 0.25 and np.mean(end_point > 1) < 0.01
    assert estimate.confidence is not None and np.all(estimate.confidence[~valid] == 0)
    assert np.all(np.isnan(estimate.u2[~valid]))


def test_a_camera_2_wrong_by_1e_3_rad_in_theta_moves_the_matches_off_the_curve(plane, plane_estimate):
    # theta turns camera 2 about its own x axis: its view planes (and so u2 and Eq. 11's depth)
    # stay, but every curve moves by about f * 1e-3 = 0.08 px in v: the matches follow the wrong curve.
    _, _, _, v2 = plane
    wrong = match(synthetic_plane.pair(theta_error=1e-3)[0], depth_range=synthetic_plane.DEPTH_RANGE)
    both = plane_estimate.valid & wrong.valid
    right_bias = np.median((plane_estimate.v2 - v2)[both])
    wrong_bias = np.median((wrong.v2 - v2)[both])
    assert abs(wrong_bias - right_bias) > 0.05


def test_nothing_is_guessed_where_the_depth_range_has_no_candidate(plane):
    stereo_pair, depth, _, _ = plane
    estimate = match(stereo_pair, depth_range=(20.0, 40.0))  # the plane is at ~5 m: no candidate
    assert not estimate.valid.any() and np.isnan(estimate.u2).all()
    near = match(stereo_pair, depth_range=(3.0, 4.9))  # only the plane's far part (> 4.9 m) is out of range
    z_k, _ = structure(stereo_pair, near)
    assert np.all(z_k[near.valid] <= 4.9 * 1.001)
    assert np.mean(near.valid[depth > 4.95]) < 0.05
    with pytest.raises(StereoError, match="depth_range"):
        match(stereo_pair, depth_range=(5.0, 1.0))


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_two_directions_on_two_threads_give_the_same_answer_bit_for_bit(plane, plane_estimate, jobs):
    """``jobs`` only says how the two directions run: one after the other, or at once."""
    estimate = match(plane[0], depth_range=synthetic_plane.DEPTH_RANGE, jobs=jobs)
    assert estimate.valid.mean() > 0.5  # something to compare
    for name in ("u2", "v2", "valid", "confidence"):
        assert np.array_equal(getattr(estimate, name), getattr(plane_estimate, name), equal_nan=name != "valid"), name
    with pytest.raises(ValueError, match="jobs: expected 1 or 2"):
        match(plane[0], depth_range=synthetic_plane.DEPTH_RANGE, jobs=3)


def test_options_are_checked():
    assert MATCHER.window % 2 == 1
    with pytest.raises(ValueError, match="window"):
        MatcherOptions(window=4)
    with pytest.raises(ValueError, match="paths"):
        MATCHER.with_(paths=5)
    with pytest.raises(ValueError, match="uint16"):
        MATCHER.with_(invalid_cost=9000)
    with pytest.raises(ValueError, match="first_stride"):
        MATCHER.with_(first_stride=0)
    with pytest.raises(ValueError, match="refine_passes >= 1"):
        MATCHER.with_(refine_passes=0)
    assert MATCHER.with_(refine_passes=0, first_stride=1).refine_passes == 0
    sigmas = [MATCHER.refine_sigma(k) for k in range(MATCHER.refine_passes)]
    assert sigmas[0] == MATCHER.base_sigma and np.isclose(sigmas[-1], MATCHER.final_sigma)
    assert all(a >= b for a, b in zip(sigmas, sigmas[1:], strict=False))
    with pytest.raises(ValueError, match="fill_order"):
        MATCHER.with_(fill_order=2)
    with pytest.raises(ValueError, match="pm_min_support"):
        MATCHER.with_(pm_min_support=9)
    with pytest.raises(ValueError, match="pm_cost_ratio"):
        MATCHER.with_(pm_cost_ratio=0.5)
    for field, bad in (
        ("carry_margin", -1.0),
        ("carry_bound", 0.5),
        ("carry_distinct", -0.1),
        ("carry_shift", 0.0),
        ("carry_hidden", 0.0),
        ("carry_hidden", 1.5),
        ("carry_hidden", float("nan")),
    ):
        with pytest.raises(ValueError, match=f"{field}: expected"):
            MATCHER.with_(**{field: bad})


def test_a_slanted_answer_counts_where_it_matches_as_well_as_the_pairs_good_matches():
    from stereo.matcher import matches_as_well
    from stereo.tolerances import PM_COST_FLOOR

    rng = np.random.default_rng(3)
    cost = rng.uniform(0.02, 0.06, (40, 50))  # the lower quartile of the found answers: ~0.03
    found = np.ones(cost.shape, dtype=bool)
    found[:5] = False
    cost[:5] = 0.0  # not found: neither counted in the quartile nor made found
    cost[20, 10], cost[21, 11] = 0.17, 0.19  # accidental fits, ~6x the quartile
    typical = np.percentile(cost[found], 25)
    kept = matches_as_well(cost, found, 6.0)
    assert np.array_equal(kept, found & (cost <= 6.0 * typical))
    assert kept[20, 10] and not kept[21, 11] and not kept[:5].any() and kept[found & (cost < 0.1)].all()
    assert np.array_equal(matches_as_well(cost, found, np.inf), found)
    # a noiseless pair: the floor keeps the bound above rounding
    exact = np.where(found, 0.0, 2.0)
    exact[30, 30] = 5.5 * PM_COST_FLOOR
    assert matches_as_well(exact, found, 6.0)[found].all()
    assert not matches_as_well(exact, found, 5.0)[30, 30]


def test_the_cost_bound_keeps_accidental_slanted_fits_out_where_the_depth_range_has_no_candidate(plane):
    # the analytic plane's smooth texture is fitted by accident by planes with three free
    # parameters; with the neighbours' support alone (5 of 8) those fits pass the left-right check
    stereo_pair, depth, _, _ = plane
    outside = depth > 4.95
    guessed = {}
    for ratio in (MATCHER.pm_cost_ratio, np.inf):
        estimate = match(stereo_pair, depth_range=(3.0, 4.9), options=MATCHER.with_(pm_cost_ratio=ratio))
        guessed[ratio] = np.mean(estimate.valid[outside])
    assert guessed[np.inf] > 0.055 and guessed[MATCHER.pm_cost_ratio] < 0.05


@pytest.mark.parametrize("sigma", [2.0, 8.0, 40.0, 300.0])
def test_the_plane_fill_carries_a_slant_into_a_hole(sigma):
    """First-order normalised convolution reproduces a slanted offset field across holes and to the edges."""
    from stereo.matcher import _normalised_convolution

    rng = np.random.default_rng(3)
    height, width = 90, 230
    rows, columns = np.mgrid[0:height, 0:width].astype(np.float64)
    field = 3.0 + 0.5 * columns - 2.0 * rows  # fig4a's floor changes by up to 2 px a row
    weight = (rng.random((height, width)) < 0.4).astype(np.float64)
    weight[30:60, 50:170] = 0.0  # a hole 120 px wide
    plane, total = _normalised_convolution(np.where(weight > 0, field, 0.0), weight, sigma, 1)
    known = np.isfinite(plane)
    assert known.mean() > 0.9 and (known.all() or sigma < 8)  # a narrow Gaussian does not reach the hole's middle
    assert np.allclose(plane[known], field[known], atol=1e-6)
    assert np.all(total[np.isfinite(plane)] > 0)
    mean, _ = _normalised_convolution(np.where(weight > 0, field, 0.0), weight, sigma, 0)
    if sigma >= 8:  # the mean fills the hole with its rim's mean: tens of pixels off
        assert np.nanmax(np.abs(mean - field)) > 10


def test_the_slanted_windows_keep_every_pixel_the_passes_kept_and_match_no_worse(plane, plane_estimate):
    # the matcher with its last step (stereo.patchmatch) against the same passes without it
    stereo_pair, _, u2, v2 = plane
    passes_only = match(stereo_pair, depth_range=synthetic_plane.DEPTH_RANGE, options=MATCHER.with_(pm_iterations=0))
    assert MATCHER.pm_iterations > 0
    assert np.all(plane_estimate.valid[passes_only.valid])  # valid when either answer passes the check
    with_step = np.hypot(plane_estimate.u2 - u2, plane_estimate.v2 - v2)[plane_estimate.valid]
    without = np.hypot(passes_only.u2 - u2, passes_only.v2 - v2)[passes_only.valid]
    assert np.mean(with_step > 1) <= np.mean(without > 1) + 1e-3
    assert np.median(with_step) < 0.1


def test_the_carried_back_check_only_adds_pixels_and_they_are_right(plane, plane_estimate):
    # the matcher without the check (carry_margin 0) against the default: the same answers where
    # both are valid, and the check's pixels (stereo.carried) within 1 px of the truth
    stereo_pair, _, u2, v2 = plane
    before = match(stereo_pair, depth_range=synthetic_plane.DEPTH_RANGE, options=MATCHER.with_(carry_margin=0.0))
    assert MATCHER.carry_margin > 0
    assert not (before.valid & ~plane_estimate.valid).any()
    for name in ("u2", "v2", "confidence"):
        assert np.array_equal(getattr(before, name)[before.valid], getattr(plane_estimate, name)[before.valid]), name
    added = plane_estimate.valid & ~before.valid
    assert added.sum() > 20  # something to check
    assert np.all(np.hypot(plane_estimate.u2 - u2, plane_estimate.v2 - v2)[added] < 1.0)
