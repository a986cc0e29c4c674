"""The slanted-window search (stereo.patchmatch) on the analytic textured plane (exact truth, no renderer)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from pushbroom import curve_at
from stereo.patchmatch import NO_COST, SLOPE_U, SLOPE_V, _bilinear, _in_table, patchmatch
from stereo.resample import _candidate, _ray_direction, _table_point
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


# -- the search's shortcuts (docs/stereo-matcher.md, "Speed") change no answer: the plain search, as it
# was before them (stereo/patchmatch.py at f49d4db~1), compiled here as the reference


@numba.njit(nogil=True, error_model="numpy")
def _plain_cost(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, r, c, u0, slope_u, slope_v, d1,
):  # fmt: skip
    """The window cost as first written (every sample through ``_table_point``)."""
    height, width = gray_a.shape
    # the centre must be a candidate
    if not (-0.5 <= u0 <= width2 - 0.5 and _in_table(frames, g_min, spacing, u0)):
        return 2.0
    _ray_direction(k1, j1, c, s[r], d1)
    norm = np.sqrt(1.0 + s[r] * s[r])
    depth1, depth2, v2, ok = _table_point(frames, g_min, spacing, u0, t1[c], d1, norm, f2, p_v2, parallel_tol)
    if not _candidate(depth1, depth2, v2, ok, height2, z_min, z_max):
        return 2.0
    n = 0
    sa = sb = saa = sbb = sab = 0.0
    total = 0
    for j in range(-radius, radius + 1, step):
        rr = r + j
        if rr < 0 or rr >= height:
            continue
        norm = np.sqrt(1.0 + s[rr] * s[rr])
        for i in range(-radius, radius + 1, step):
            cc = c + i
            if cc < 0 or cc >= width:
                continue
            total += 1
            x = u0 + slope_u * i + slope_v * j
            if not (-0.5 <= x <= width2 - 0.5 and _in_table(frames, g_min, spacing, x)):
                continue
            _ray_direction(k1, j1, cc, s[rr], d1)
            depth1, depth2, y, ok = _table_point(frames, g_min, spacing, x, t1[cc], d1, norm, f2, p_v2, parallel_tol)
            if not (ok and depth1 > 0 and depth2 > 0):
                continue
            value_b = _bilinear(gray_b, x, y)
            if value_b != value_b:  # NaN: off image b
                continue
            value_a = gray_a[rr, cc]
            n += 1
            sa += value_a
            sb += value_b
            saa += value_a * value_a
            sbb += value_b * value_b
            sab += value_a * value_b
    if 2 * n < total or n < 3:
        return 2.0
    var_a = saa / n - (sa / n) ** 2
    var_b = sbb / n - (sb / n) ** 2
    if var_a < flat_std * flat_std or var_b <= 1e-12:
        return 2.0
    return 1.0 - (sab / n - sa * sb / (n * n)) / np.sqrt(var_a * var_b)


@numba.njit(nogil=True, error_model="numpy")
def _plain_search(
    gray_a, gray_b, frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, height2, width2, z_min, z_max, parallel_tol,
    radius, step, flat_std, iterations, search_px, search_slope, seed, settled, u, a, b, cost,
):  # fmt: skip
    """The search as first written: every trial scored, no shortcut."""
    np.random.seed(seed)
    height, width = u.shape
    d1 = np.empty(3)
    args = (
        frames,
        g_min,
        spacing,
        t1,
        j1,
        k1,
        s,
        f2,
        p_v2,
        height2,
        width2,
        z_min,
        z_max,
        parallel_tol,
        radius,
        step,
        flat_std,
    )
    for r in range(height):
        for c in range(width):
            cost[r, c] = _plain_cost(gray_a, gray_b, *args, r, c, u[r, c], a[r, c], b[r, c], d1)
    for iteration in range(iterations):
        forward = iteration % 2 == 0
        direction = 1 if forward else -1
        for rr in range(height):
            r = rr if forward else height - 1 - rr
            for cc in range(width):
                c = cc if forward else width - 1 - cc
                # the scanned neighbours' planes, carried to this pixel
                for dr, dc in ((0, -direction), (-direction, 0)):
                    nr, nc = r + dr, c + dc
                    if nr < 0 or nr >= height or nc < 0 or nc >= width:
                        continue
                    u0 = u[nr, nc] - a[nr, nc] * dc - b[nr, nc] * dr
                    trial = _plain_cost(gray_a, gray_b, *args, r, c, u0, a[nr, nc], b[nr, nc], d1)
                    if trial < cost[r, c]:
                        u[r, c], a[r, c], b[r, c], cost[r, c] = u0, a[nr, nc], b[nr, nc], trial
                # random perturbations of its own, halving (none for a settled pixel)
                size_u, size_slope = (0.0, 0.0) if settled[r, c] else (search_px, search_slope)
                while size_u >= 0.05:
                    u0 = u[r, c] + size_u * (2.0 * np.random.random() - 1.0)
                    a0 = a[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    b0 = b[r, c] + size_slope * (2.0 * np.random.random() - 1.0)
                    a0 = min(max(a0, SLOPE_U[0]), SLOPE_U[1])
                    b0 = min(max(b0, -SLOPE_V), SLOPE_V)
                    trial = _plain_cost(gray_a, gray_b, *args, r, c, u0, a0, b0, d1)
                    if trial < cost[r, c]:
                        u[r, c], a[r, c], b[r, c], cost[r, c] = u0, a0, b0, trial
                    size_u *= 0.5
                    size_slope *= 0.5
    # polish U: a parabola through the costs a half and an eighth of a pixel either side
    for r in range(height if iterations > 0 else 0):
        for c in range(width):
            if settled[r, c] or not cost[r, c] < 2.0:
                continue
            for h in (0.5, 0.125):
                u0, a0, b0 = u[r, c], a[r, c], b[r, c]
                below = _plain_cost(gray_a, gray_b, *args, r, c, u0 - h, a0, b0, d1)
                above = _plain_cost(gray_a, gray_b, *args, r, c, u0 + h, a0, b0, d1)
                best, best_u = cost[r, c], u0
                if below < best:
                    best, best_u = below, u0 - h
                if above < best:
                    best, best_u = above, u0 + h
                curvature = below - 2.0 * cost[r, c] + above
                if below < 2.0 and above < 2.0 and curvature > 0:
                    shift = min(max(0.5 * h * (below - above) / curvature, -h), h)
                    trial = _plain_cost(gray_a, gray_b, *args, r, c, u0 + shift, a0, b0, d1)
                    if trial < best:
                        best, best_u = trial, u0 + shift
                u[r, c], cost[r, c] = best_u, best


def _kernel_inputs(stereo_pair, gray_a, start, slope_u, slope_v, settled, options):
    from pushbroom.tolerances import TOL
    from stereo.resample import Curves, CurveTable

    cam1, cam2 = stereo_pair.cameras
    curves = Curves(cam1, cam2, synthetic_plane.DEPTH_RANGE)
    low, high = -0.5 - curves.columns.max(), cam2.width - 0.5 - curves.columns.min()
    table = CurveTable(curves, low - 1.0, high + 1.0, options.table_spacing)
    z_min, z_max = synthetic_plane.DEPTH_RANGE
    fixed = (
        np.ascontiguousarray(gray_a, dtype=np.float32), stereo_pair.gray(1).astype(np.float32), table.frames,
        float(table.g_min), table.spacing, curves.t1, curves.j1, curves.k1, curves.s[:, 0], float(cam2.f),
        float(cam2.p_v), float(cam2.height), float(cam2.width), z_min, z_max, TOL.parallel,
        options.window // 2, options.pm_sample_step, options.flat_std, options.pm_iterations, options.pm_search_px,
        options.pm_search_slope, options.pm_seed, settled,
    )  # fmt: skip
    state = (start.copy(), np.clip(slope_u, *SLOPE_U), np.clip(slope_v, -SLOPE_V, SLOPE_V), np.empty(start.shape))
    return fixed, state


@pytest.mark.parametrize("sample_step", [1, 2])
def test_the_search_is_bit_for_bit_the_plain_search(plane_truth, sample_step):
    from stereo.patchmatch import _flat_everywhere, _search

    stereo_pair, u2, _, slope_u, slope_v, inside = plane_truth
    height, width = u2.shape
    rng = np.random.default_rng(7)
    # a flat patch (every trial skipped), one faintly textured (a window's variance ~6 flat_std^2:
    # scored), a start off by up to 3 px with wrong slants, a third of the pixels settled
    gray_a = stereo_pair.gray(0).astype(np.float32).copy()
    gray_a[10:30, 20:60] = 0.3
    gray_a[50:70, 120:170] = 0.3 + np.float32(2.5 * MATCHER.flat_std) * rng.standard_normal((20, 50)).astype(np.float32)
    start = np.where(inside, u2, 100.0) + rng.uniform(-3.0, 3.0, u2.shape)
    slopes = np.nan_to_num(slope_u, nan=1.0) + rng.uniform(-0.3, 0.3, u2.shape), np.nan_to_num(slope_v)
    settled = rng.random(u2.shape) < 0.3
    options = MATCHER.with_(pm_sample_step=sample_step)
    flat = _flat_everywhere(gray_a, options.window // 2, sample_step, options.flat_std)
    assert flat[13:27, 23:57].all() and not flat[53:67, 123:167].any() and flat.mean() < 0.1
    fixed, plain = _kernel_inputs(stereo_pair, gray_a, start, *slopes, settled, options)
    _, fast = _kernel_inputs(stereo_pair, gray_a, start, *slopes, settled, options)
    _plain_search(*fixed, *plain)
    _search(*fixed, *fast)
    for name, x, y in zip(("u", "a", "b", "cost"), fast, plain, strict=True):
        assert np.array_equal(x, y, equal_nan=True), name
    # the search did something: hypotheses moved, flat pixels have no cost, the rest mostly do
    assert not np.array_equal(fast[0], start) and np.all(fast[3][flat] == NO_COST)
    assert np.mean(fast[3][inside & ~flat] < NO_COST) > 0.9


def test_a_window_flat_everywhere_has_no_cost_under_any_hypothesis(plane_truth):
    from stereo.patchmatch import _cost, _flat_everywhere

    stereo_pair, u2, _, slope_u, slope_v, inside = plane_truth
    rng = np.random.default_rng(11)
    gray_a = stereo_pair.gray(0).astype(np.float32).copy()
    # near the bound: a window variance ~0.45 flat_std^2 (flat everywhere) and ~0.6 (not: a half
    # of its samples could reach flat_std^2)
    for rows, scale in ((slice(10, 30), 0.68), (slice(40, 60), 0.8)):
        noise = rng.choice([-1.0, 1.0], (20, 60)).astype(np.float32) * np.float32(scale * MATCHER.flat_std)
        gray_a[rows, 100:160] = 0.4 + noise
    flat = _flat_everywhere(gray_a, MATCHER.window // 2, 1, MATCHER.flat_std)
    assert flat[13:27, 103:157].all() and not flat[43:57, 103:157].any()
    fixed, _ = _kernel_inputs(stereo_pair, gray_a, u2, slope_u, slope_v, np.zeros(u2.shape, bool), MATCHER)
    args = fixed[2:19]
    scored = 0
    for _ in range(3000):
        r, c = int(rng.integers(13, 27)), int(rng.integers(103, 157))
        if not inside[r, c]:
            continue
        # any plane whose centre is a candidate, up to the slopes' bounds
        u0, a0, b0 = u2[r, c] + rng.uniform(-2, 2), rng.uniform(*SLOPE_U), rng.uniform(-SLOPE_V, SLOPE_V)
        assert _cost(fixed[0], fixed[1], *args, r, c, u0, a0, b0, np.empty(3)) == NO_COST
        if inside[r + 50, c]:  # the plane's own texture: the same slopes score there
            scored += _plain_cost(fixed[0], fixed[1], *args, r + 50, c, u2[r + 50, c], a0, b0, np.empty(3)) < NO_COST
    assert scored > 100


def test_the_knot_rows_are_the_curve_rows_within_pm_row_error(plane_truth):
    """A window sample's row between two trusted knots (``pm_row_error`` > 0) is the exact row within the bound."""
    from stereo.patchmatch import KNOT_HALF, _knot_row, _reciprocal, _sample_row

    stereo_pair, u2, _, _, _, inside = plane_truth
    fixed, _ = _kernel_inputs(stereo_pair, stereo_pair.gray(0), u2, u2, u2, np.zeros(u2.shape, bool), MATCHER)
    frames, g_min, spacing, t1, j1, k1, s, f2, p_v2, _, width2 = fixed[2:13]
    parallel_tol, row_error = fixed[15], MATCHER.pm_row_error
    inverse = _reciprocal(spacing)
    knots = np.empty((*u2.shape, 2 * KNOT_HALF + 1), dtype=np.float32)
    base = np.empty(u2.shape)
    rng = np.random.default_rng(5)
    rows, columns = np.nonzero(inside)
    checked = exact_knots = 0
    for index in rng.choice(rows.size, 300, replace=False):
        r, c = int(rows[index]), int(columns[index])
        centre = u2[r, c] + rng.uniform(-20.0, 20.0)
        _knot_row(frames, g_min, spacing, inverse, t1, j1, k1, s, f2, p_v2, width2, parallel_tol, row_error, r, c,
                  centre, knots, base)  # fmt: skip
        assert base[r, c] == np.floor(centre) - KNOT_HALF
        d1 = k1[c] + s[r] * j1[c]
        norm = np.sqrt(1.0 + s[r] * s[r])

        def exact(x, r=r, c=c, d1=d1, norm=norm):
            return _sample_row(frames, x * inverse - g_min, *t1[c], *d1, norm, f2, p_v2, parallel_tol)

        for k in range(knots.shape[2] - 1):
            x = base[r, c] + k
            lo, hi = float(knots[r, c, k]), float(knots[r, c, k + 1])
            if not (np.isfinite(lo) and np.isfinite(hi) and -0.5 <= x and x + 1 <= width2 - 0.5):
                continue
            assert lo == np.float32(exact(x)[0])  # a knot is the exact row, in float32
            exact_knots += 1
            for fraction in rng.uniform(0.0, 1.0, 3):
                row, real = exact(x + fraction)
                assert real and abs(lo + fraction * (hi - lo) - row) <= row_error, (r, c, x + fraction)
                checked += 1
    assert checked > 5000 and exact_knots > 2000
