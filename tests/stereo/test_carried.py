"""The carried-back check (stereo.carried) on the analytic textured plane (exact truth, no renderer)."""

from __future__ import annotations

import numpy as np
import pytest

from stereo.carried import Planes, confirmed, hidden, inverse_planes, plane_rows, reference_cost
from stereo.matcher import _nothing, _with_slanted
from stereo.patchmatch import NO_COST, patchmatch, search_table, window_costs
from stereo.tolerances import MATCHER, PM_COST_FLOOR

from . import synthetic_plane
from .test_patchmatch import _zncc_by_hand


@pytest.fixture(scope="module")
def plane_truth():
    """The plane's truth both ways: camera 1 -> 2 (u2, v2 and its slopes) and camera 2 -> 1 (u1, v1)."""
    stereo_pair, depth, u2, v2 = synthetic_plane.pair()
    cam1, cam2 = stereo_pair.cameras
    _, _, points2 = synthetic_plane.image(cam2)
    seen = cam1.project(points2.reshape(-1, 3))
    u1 = np.full(points2.shape[0] * points2.shape[1], np.nan)
    v1 = np.full(u1.shape, np.nan)
    u1[seen.point[seen.visible]] = seen.u[seen.visible]
    v1[seen.point[seen.visible]] = seen.v[seen.visible]
    slope_v, slope_u = np.gradient(u2)
    inside = np.isfinite(u2) & np.isfinite(slope_u) & np.isfinite(slope_v)
    return stereo_pair, u2, v2, slope_u, slope_v, inside, u1.reshape(points2.shape[:2]), v1.reshape(points2.shape[:2])


def test_window_costs_are_the_searchs_cost_and_zncc_along_the_curves(plane_truth):
    stereo_pair, u2, _, slope_u, slope_v, inside, _, _ = plane_truth
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    rows, cols = np.array([20, 40, 60, 35, 50]), np.array([50, 100, 150, 77, 120])
    assert inside[rows, cols].all()
    shift = np.array([0.0, 0.7, -1.3, 0.2, 3.0])
    u, a, b = u2[rows, cols] + shift, slope_u[rows, cols], slope_v[rows, cols]
    costs = window_costs(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, rows, cols, u, a, b)
    for n in range(len(rows)):
        expected = _zncc_by_hand(stereo_pair, rows[n], cols[n], u[n], a[n], b[n], MATCHER.window // 2)
        assert costs[n] == pytest.approx(expected, abs=2e-4)
    assert costs[0] < 0.01 and costs[4] > 10 * costs[0]
    # the search's own cost of the same plane with exact rows and no scan: the same number
    start = np.full(u2.shape, 100.0)
    start[rows, cols] = u
    start_a, start_b = np.ones(u2.shape), np.zeros(u2.shape)
    start_a[rows, cols], start_b[rows, cols] = a, b
    options = MATCHER.with_(pm_iterations=0, pm_row_error=0.0)
    _, _, cost, _, _ = patchmatch(
        gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, start, (start_a, start_b), options
    )  # fmt: skip
    assert np.array_equal(cost[rows, cols], costs.astype(np.float32))
    # a centre outside the depth range is no candidate
    far = window_costs(gray1, gray2, cam1, cam2, (20.0, 40.0), rows[:1], cols[:1], u[:1], a[:1], b[:1])
    assert far[0] == NO_COST


def test_window_costs_check_their_input(plane_truth):
    stereo_pair = plane_truth[0]
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    one = np.array([1.0])
    with pytest.raises(ValueError, match="slope_v: expected shape"):
        window_costs(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, [5], [5], one, one, [0.0, 0.0])
    with pytest.raises(ValueError, match="rows, cols: expected pixels"):
        window_costs(gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE, [500], [5], one, one, one)


def test_the_carried_plane_is_the_inverse_map(plane_truth):
    """Camera 1's true plane, carried to camera 2's pixel at the landing, predicts camera 2's own truth."""
    stereo_pair, u2, v2, slope_u, slope_v, inside, u1, v1 = plane_truth
    cam1, cam2 = stereo_pair.cameras
    _, table = search_table(cam1, cam2, synthetic_plane.DEPTH_RANGE)
    dv_du, dv_dv = plane_rows(table, np.where(inside, u2, np.nan), np.nan_to_num(slope_u), np.nan_to_num(slope_v))
    # the plane's rows at the neighbours are the true map's rows there (a plane is locally linear)
    grad_v_rows, grad_v_cols = np.gradient(v2)
    both = inside & np.isfinite(dv_du) & np.isfinite(grad_v_cols)
    assert both.mean() > 0.8
    assert np.median(np.abs(dv_du - grad_v_cols)[both]) < 1e-3 and np.median(np.abs(dv_dv - grad_v_rows)[both]) < 1e-3
    rows, cols = np.nonzero(both)
    q_r, q_c, back_u, back_a, back_b, ok = inverse_planes(
        rows, cols, u2[both], v2[both], slope_u[both], slope_v[both], dv_du[both], dv_dv[both],
        (cam2.height, cam2.width),
    )  # fmt: skip
    assert ok.mean() > 0.99
    truth = u1[q_r, q_c]
    known = ok & np.isfinite(truth)
    assert known.mean() > 0.9
    # where camera 2's pixel q maps back to in camera 1: the truth of camera 2 -> 1, to thousandths
    assert np.percentile(np.abs(back_u - truth)[known], 99) < 0.005
    # and the slopes of that map around q
    slope_v1, slope_u1 = np.gradient(u1)
    known &= np.isfinite(slope_u1[q_r, q_c]) & np.isfinite(slope_v1[q_r, q_c])
    assert known.mean() > 0.9
    assert np.median(np.abs(back_a - slope_u1[q_r, q_c])[known]) < 0.002
    assert np.median(np.abs(back_b - slope_v1[q_r, q_c])[known]) < 0.002


def test_inverse_planes_invert_the_local_map():
    # J = [[A, B], [dv/du, dv/dv]] = [[2, 0.5], [0.1, 1]]: det 1.95, inverse slopes 1/1.95 and -0.5/1.95
    one = np.ones(6)
    rows, cols = np.arange(6), 10 * np.arange(6)
    u = np.array([3.4, 7.6, -0.7, 3.0, 3.0, 3.0])  # the third lands left of camera b
    v = np.array([2.2, 1.8, 2.0, 2.0, 2.0, 2.0])
    slope_u = np.array([2.0, 2.0, 2.0, 2.0, -2.0, 2.0])  # the fifth folds the map (det < 0)
    slope_v, dv_du, dv_dv = 0.5 * one, 0.1 * one, one.copy()
    dv_dv[3] = -1.0  # det = -2.05: not ok either
    dv_du[5], dv_dv[5] = -1.0, -0.1  # det = 0.3 > 0, but the inverse's du1/du2 = -1/3: folded
    q_r, q_c, back_u, back_a, back_b, ok = inverse_planes(rows, cols, u, v, slope_u, slope_v, dv_du, dv_dv, (20, 30))
    assert ok.tolist() == [True, True, False, False, False, False]
    assert q_c[:2].tolist() == [3, 8] and q_r[:2].tolist() == [2, 2]
    assert np.allclose(back_a[:2], 1 / 1.95) and np.allclose(back_b[:2], -0.5 / 1.95)
    # back_u: camera a's column whose plane lands on q, by J's inverse: du1 = (dv_dv du2 - B dv2) / det
    expected = cols[:2] + (1.0 * (q_c[:2] - u[:2]) - 0.5 * (q_r[:2] - v[:2])) / 1.95
    assert np.allclose(back_u[:2], expected)
    assert q_r[2:].tolist() == [0, 0, 0, 0] and np.all(back_u[2:] == 0.0)
    # a compression beyond the search's slopes is clipped to them, as every hypothesis is
    first = slice(0, 1)
    steep = inverse_planes(rows[first], cols[first], u[first], v[first], 0.05, 0.0, 0.0, 1.0, (20, 30))
    steep_a, steep_ok = steep[3], steep[5]
    assert steep_ok[0] and steep_a[0] == 10.0


def _planes(stereo_pair, u, slope_u, slope_v, searched, forward=True):
    cam1, cam2 = stereo_pair.cameras
    gray_a, gray_b = (
        (stereo_pair.gray(0), stereo_pair.gray(1)) if forward else (stereo_pair.gray(1), stereo_pair.gray(0))
    )
    cams = (cam1, cam2) if forward else (cam2, cam1)
    rows, cols = np.nonzero(searched)
    cost = np.full(u.shape, NO_COST, dtype=np.float32)
    cost[searched] = window_costs(
        gray_a, gray_b, *cams, synthetic_plane.DEPTH_RANGE, rows, cols, u[searched], slope_u[searched],
        slope_v[searched],
    )  # fmt: skip
    return Planes(searched, np.where(searched, slope_u, np.nan), np.where(searched, slope_v, np.nan), cost)


def test_a_right_answer_camera_2_got_wrong_is_confirmed_and_a_wrong_one_is_not(plane_truth):
    stereo_pair, u2, v2, slope_u, slope_v, inside, u1, _ = plane_truth
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    # camera 2's own answers are wrong everywhere (4 px off): the left-right check would fail every pixel
    inside2 = np.isfinite(u1)
    slope_v1, slope_u1 = np.gradient(u1)
    inside2 &= np.isfinite(slope_u1) & np.isfinite(slope_v1)
    wrong_back = _planes(stereo_pair, np.where(inside2, u1 + 4.0, 0.0), slope_u1, slope_v1, inside2, forward=False)
    right = _planes(stereo_pair, u2, slope_u, slope_v, inside)
    candidates = inside.copy()

    def check(u, planes, back, **options):
        return confirmed(
            u, v2, planes, back, candidates, gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE,
            MATCHER.with_(**options),
        )  # fmt: skip

    kept = check(u2, right, wrong_back)
    assert kept[inside].mean() > 0.9
    # the same answers 3 px off, each on its own curve (camera 2's own answers still wrong):
    # camera 2's window under them does not match
    _, table = search_table(cam1, cam2, synthetic_plane.DEPTH_RANGE)
    columns = np.arange(u2.shape[1])[None, :]
    points = table.at(np.where(inside, u2 + 3.0 - columns, 0.0))
    v_off = np.where(inside & points.candidate, points.v2, np.nan)
    off = _planes(stereo_pair, np.where(inside, u2 + 3.0, 0.0), slope_u, slope_v, inside)
    off_kept = confirmed(
        np.where(inside, u2 + 3.0, np.nan), v_off, off, wrong_back, candidates, gray1, gray2, cam1, cam2,
        synthetic_plane.DEPTH_RANGE,
    )  # fmt: skip
    assert np.isfinite(v_off[inside]).mean() > 0.9 and off_kept[inside].mean() < 0.02
    # no check: nothing confirmed; pixels whose answer is not the search's: not considered
    assert not check(u2, right, wrong_back, carry_margin=0.0).any()
    not_searched = Planes(np.zeros(inside.shape, bool), right.slope_u, right.slope_v, right.cost)
    assert not check(u2, not_searched, wrong_back).any()
    # a direction that had nothing to search has no planes: nothing confirmed
    assert not confirmed(u2, v2, right, None, candidates, gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE).any()
    # camera 2's own answers costing nothing: only carried planes within one reference cost of
    # that (the noiseless plane's best tenth) are confirmed, a subset of the above
    better = Planes(wrong_back.searched, wrong_back.slope_u, wrong_back.slope_v, np.zeros_like(wrong_back.cost))
    strict = check(u2, right, better)
    assert not (strict & ~kept).any() and strict.sum() < 0.75 * kept.sum()


def test_an_answer_that_fits_anywhere_along_its_curve_is_never_confirmed(plane_truth):
    """Texture that does not change along u (stripes along the rows): every answer is as good as its neighbours."""
    stereo_pair, u2, v2, slope_u, slope_v, inside, _, _ = plane_truth
    cam1, cam2 = stereo_pair.cameras
    gray1, gray2 = stereo_pair.gray(0), stereo_pair.gray(1)
    stripes1 = np.repeat(gray1[:, :1], gray1.shape[1], axis=1) + 0.2 * np.sin(np.arange(gray1.shape[0]))[:, None]
    stripes2 = np.repeat(gray2[:, :1], gray2.shape[1], axis=1) + 0.2 * np.sin(np.arange(gray2.shape[0]))[:, None]
    stripes1, stripes2 = stripes1.astype(np.float32), stripes2.astype(np.float32)
    rows, cols = np.nonzero(inside)
    cost = np.full(u2.shape, NO_COST, dtype=np.float32)
    cost[inside] = window_costs(
        stripes1, stripes2, cam1, cam2, synthetic_plane.DEPTH_RANGE, rows, cols, u2[inside], slope_u[inside],
        slope_v[inside],
    )  # fmt: skip
    assert np.median(cost[inside]) < 0.2  # the stripes match: the windows have a cost
    planes = Planes(inside, np.where(inside, slope_u, np.nan), np.where(inside, slope_v, np.nan), cost)
    back = Planes(
        np.zeros(u2.shape, bool), np.full(u2.shape, np.nan), np.full(u2.shape, np.nan), np.full(u2.shape, 1.0)
    )
    kept = confirmed(u2, v2, planes, back, inside, stripes1, stripes2, cam1, cam2, synthetic_plane.DEPTH_RANGE)
    assert kept.mean() < 0.01
    # the plane's own texture, with the same camera-2 answers: confirmed
    right = _planes(stereo_pair, u2, slope_u, slope_v, inside)
    assert (
        confirmed(u2, v2, right, back, inside, gray1, gray2, cam1, cam2, synthetic_plane.DEPTH_RANGE)[inside].mean()
        > 0.9
    )


def test_the_reference_cost_is_the_pairs_best_tenth():
    cost = np.full((10, 10), NO_COST, dtype=np.float32)
    cost[:5] = np.linspace(0.01, 0.5, 50).reshape(5, 10)
    assert reference_cost(cost) == pytest.approx(np.percentile(cost[:5], 10))
    assert reference_cost(np.zeros((3, 3))) == PM_COST_FLOOR
    assert reference_cost(np.full((3, 3), NO_COST)) == PM_COST_FLOOR


def test_the_slanted_step_with_nothing_checked_confirms_nothing(plane_truth):
    """Passes without one left-right-checked pixel: the slanted step has nothing to start from, and no planes."""
    stereo_pair = plane_truth[0]
    cam1, cam2 = stereo_pair.cameras
    shape = stereo_pair.gray(0).shape
    nothing = _nothing(shape, {}, 1)
    chosen, valid = _with_slanted(
        nothing, nothing, np.zeros(shape, bool), stereo_pair.gray(0), stereo_pair.gray(1), cam1, cam2,
        synthetic_plane.DEPTH_RANGE, MATCHER,
    )  # fmt: skip
    assert chosen.planes is None and not valid.any()


def test_an_answer_behind_the_surface_camera_2_sees_is_hidden_and_one_in_front_is_not(plane_truth):
    """stereo.carried.hidden on the plane's exact answers: a point moved along its curve behind the plane is hidden."""
    stereo_pair, u2, v2, _, _, inside, _, _ = plane_truth
    cam1, cam2 = stereo_pair.cameras
    table = search_table(cam1, cam2, synthetic_plane.DEPTH_RANGE)[1]
    columns = np.arange(u2.shape[1], dtype=np.float64)[None, :]
    truth = table.at(np.where(inside, u2 - columns, 0.0))
    valid = inside & truth.candidate
    rows, cols = np.array([30, 40, 50, 45]), np.array([60, 100, 140, 90])
    assert valid[rows, cols].all()
    added = np.zeros(u2.shape, dtype=bool)
    added[rows, cols] = True
    shape_b = stereo_pair.gray(1).shape
    # the true answers: one surface, compressed or not, hides none of itself
    assert not hidden(table, u2, v2, valid & ~added, added, shape_b, MATCHER.carry_hidden).any()
    # each added pixel moved along its own curve to a point 25 % farther from camera 2, then 25 % nearer
    for factor, expected in ((1.25, True), (0.75, False)):
        u, v = u2.copy(), v2.copy()
        for r, c in zip(rows, cols, strict=True):
            shifts = np.arange(-60.0, 60.25, 0.25)
            delta = u2 - columns
            depth = []
            for shift in shifts:
                delta[r, c] = u2[r, c] - c + shift
                point = table.at(np.where(np.isfinite(delta), delta, 0.0))
                depth.append(point.depth2[r, c] if point.candidate[r, c] else np.nan)
            ratio = np.array(depth) / truth.depth2[r, c]
            best = int(np.nanargmin(np.abs(ratio - factor)))
            assert abs(ratio[best] - factor) < 0.02, (r, c, ratio[best])
            delta[r, c] = u2[r, c] - c + shifts[best]
            u[r, c], v[r, c] = c + delta[r, c], table.at(np.where(np.isfinite(delta), delta, 0.0)).v2[r, c]
            assert 0 <= u[r, c] <= cam2.width - 1 and 0 <= v[r, c] <= cam2.height - 1
        found = hidden(table, u, v, valid & ~added, added, shape_b, MATCHER.carry_hidden)
        assert found[rows, cols].tolist() == [expected] * len(rows) and not found[~added].any(), factor
        # off (fraction 1), nothing is hidden; with no valid answer, nothing either
        assert not hidden(table, u, v, valid & ~added, added, shape_b, 1.0).any()
        assert not hidden(table, u, v, np.zeros_like(added), added, shape_b, MATCHER.carry_hidden).any()


class _Depths:
    """A stand-in for a curve table (``CurveTable.at``): every answer a candidate at the given depth in camera 2."""

    delta_range = (-10.0, 10.0)

    def __init__(self, depth2):
        self.depth2 = np.asarray(depth2, dtype=np.float64)

    def at(self, delta):
        from stereo.resample import CurvePoints

        shape = np.shape(delta)
        nan = np.full(shape, np.nan)
        return CurvePoints(nan, nan, nan, self.depth2, np.ones(shape, dtype=bool))


def test_hidden_reaches_the_3_x_3_pixels_around_a_landing_and_no_farther():
    """A valid answer one pixel away diagonally hides an added one behind it; two pixels away it does not."""
    # camera a's pixels (0, 0) valid and (0, 1), (0, 2), (0, 3) added; their landings in a 7 x 7 camera b
    u = np.array([[3.0, 4.0, 5.0, 3.4]])
    v = np.array([[3.0, 4.0, 3.0, 2.6]])
    valid = np.array([[True, False, False, False]])
    added = ~valid
    depths = _Depths([[5.0, 6.0, 6.0, 6.0]])  # the valid point 5 m from camera b, the added ones 6 m
    found = hidden(depths, u, v, valid, added, (7, 7), 0.1)
    # (4, 4): diagonal neighbour of (3, 3), hidden; (5, 3): two columns away, not; (3.4, 2.6) rounds to (3, 3): hidden
    assert found.tolist() == [[False, True, False, True]]
    # not nearer by more than the fraction: nothing hidden (6 m against 5.5 m is 8 % nearer, under 10 %)
    assert not hidden(_Depths([[5.5, 6.0, 6.0, 6.0]]), u, v, valid, added, (7, 7), 0.1).any()
    # landings on the edges of camera b (-0.5 and W - 0.5 round into its first and last pixels) are tested
    edge_u, edge_v = np.array([[6.0, 6.5, -0.5]]), np.array([[0.0, -0.5, 0.0]])
    edge = hidden(_Depths([[5.0, 6.0, 6.0]]), edge_u, edge_v, np.array([[True, False, False]]),
                  np.array([[False, True, True]]), (7, 7), 0.1)  # fmt: skip
    assert edge.tolist() == [[False, True, False]]
