"""stereo.sgm against a brute-force evaluation of the SGM recursion on tiny volumes."""

from __future__ import annotations

import numpy as np
import pytest

from stereo import sgm
from stereo.sgm import DIRECTIONS, aggregate, path_cost, winner


def brute_force_path(cost: np.ndarray, direction, p1: int, p2: int) -> np.ndarray:
    """``L_r`` pixel by pixel, in plain Python, straight from the recursion (Hirschmueller 2008, Eq. 13)."""
    dv, du = direction
    height, width, depth = cost.shape
    out = np.zeros(cost.shape, dtype=np.int64)
    rows = range(height) if dv >= 0 else range(height - 1, -1, -1)
    columns = range(width) if du >= 0 else range(width - 1, -1, -1)
    order = [(v, u) for u in columns for v in rows] if du != 0 else [(v, u) for v in rows for u in columns]
    for v, u in order:
        pv, pu = v - dv, u - du
        if not (0 <= pv < height and 0 <= pu < width):
            out[v, u] = cost[v, u]
            continue
        previous = out[pv, pu]
        low = previous.min()
        for d in range(depth):
            options = [previous[d], low + p2]
            if d > 0:
                options.append(previous[d - 1] + p1)
            if d < depth - 1:
                options.append(previous[d + 1] + p1)
            out[v, u, d] = cost[v, u, d] + min(options) - low
    return out


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_each_path_equals_the_brute_force_recursion(direction):
    rng = np.random.default_rng(DIRECTIONS.index(direction))
    cost = rng.integers(0, 300, size=(5, 7, 6)).astype(np.uint16)
    expected = brute_force_path(cost, direction, 7, 40)
    assert np.array_equal(path_cost(cost, direction, 7, 40).astype(np.int64), expected)


def test_aggregate_is_the_sum_of_the_paths():
    rng = np.random.default_rng(1)
    cost = rng.integers(0, 512, size=(4, 6, 9)).astype(np.uint16)
    for paths in (4, 8):
        expected = sum(brute_force_path(cost, r, 10, 100) for r in DIRECTIONS[:paths])
        total = aggregate(cost, 10, 100, paths)
        assert total.dtype == np.uint16 and np.array_equal(total.astype(np.int64), expected)
    with pytest.raises(ValueError, match="uint16"):
        aggregate(cost.astype(np.float32), 10, 100)


def test_smoothing_fills_a_textureless_gap_from_its_neighbours():
    # Every pixel prefers label 3 except a band with no information (flat cost): SGM gives it 3.
    cost = np.full((6, 12, 8), 100, dtype=np.uint16)
    cost[..., 3] = 20
    cost[:, 4:8] = 60
    total = aggregate(cost, 5, 50, 8)
    assert np.all(np.argmin(total, axis=-1) == 3)
    # without aggregation the band is a tie (argmin 0)
    assert np.all(np.argmin(cost[:, 4:8], axis=-1) == 0)


def test_winner_refines_a_parabola_and_skips_invalid_labels():
    depth = 11
    true = np.array([[2.3, 5.5, 7.8]])  # (1, 3) sub-label minima
    labels = np.arange(depth)
    total = (10 * (labels[None, None, :] - true[..., None]) ** 2 + 5).astype(np.float32)
    label, confidence, best, interior = winner(total)
    assert np.allclose(label, true, atol=1e-6) and interior.all()
    assert np.all((confidence > 0) & (confidence <= 1))
    invalid = np.zeros(total.shape, bool)
    invalid[0, 0, 1:4] = True  # the true minimum of the first pixel is not a candidate
    label, _, best, interior = winner(total, invalid)
    assert best[0, 0] == 4 and not interior[0, 0]  # the edge of what is left: not a true minimum
    invalid[0, 1, :] = True  # no candidate at all
    label, confidence, _, interior = winner(total, invalid)
    assert np.isnan(label[0, 1]) and confidence[0, 1] == 0.0 and not interior[0, 1]
    # integer volumes (the aggregate) give the same answer; 65535 in one is not a candidate
    integer = np.rint(total).astype(np.uint16)
    assert np.array_equal(winner(integer, invalid)[2], winner(np.rint(total), invalid)[2])
    integer[0, 2, 8] = np.iinfo(np.uint16).max
    assert winner(integer)[2][0, 2] == 7 and not winner(integer)[3][0, 2]


def test_the_uint16_winner_is_the_general_one():
    """A uint16 aggregate (its own compiled winner) gives what the same values as float64 give, everywhere."""
    rng = np.random.default_rng(5)
    total = rng.integers(0, 400, size=(20, 30, 17)).astype(np.uint16)
    total[rng.random(total.shape) < 0.05] = np.iinfo(np.uint16).max  # not a candidate
    total[3, 4, :5] = 7  # ties: the first smallest
    invalid = rng.random(total.shape) < 0.1
    invalid[2, :, :] = True  # rows without a candidate
    as_float = np.where(total == np.iinfo(np.uint16).max, np.inf, total.astype(np.float64))
    for a, b in zip(winner(total, invalid), winner(as_float, invalid), strict=True):
        assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("shape", [(9, 13, 17), (1, 5, 3), (4, 1, 3), (3, 4, 1), (1, 1, 1)])
@pytest.mark.parametrize("rows", [64, 4])
def test_the_fused_aggregate_is_the_sum_of_path_cost_in_either_layout(shape, rows, monkeypatch):
    """aggregate (all paths in two compiled calls, 16-bit lanes) gives the integers of path_cost summed.

    In the label-major layout (stereo.cost's) and the C-contiguous one; penalties with P1 > P2
    and 0; the horizontal paths in one block of rows and in blocks of 4; a volume whose costs
    could wrap 16 bits in the fused form takes the paths one by one.
    """
    monkeypatch.setattr(sgm, "HORIZONTAL_ROWS", rows)
    rng = np.random.default_rng(sum(shape))
    cost = rng.integers(0, 513, size=shape).astype(np.uint16)
    label_major = np.ascontiguousarray(cost.transpose(2, 0, 1)).transpose(1, 2, 0)
    for p1, p2 in ((12, 160), (30, 20), (0, 0)):
        for paths in (4, 8):
            expected = np.zeros(shape, np.uint16)
            for direction in DIRECTIONS[:paths]:
                path_cost(cost, direction, p1, p2, out=expected)
            assert np.array_equal(aggregate(cost, p1, p2, paths), expected)
            assert np.array_equal(aggregate(label_major, p1, p2, paths), expected)
    large = cost * np.uint16(40)  # up to 20480: the fused form's 16384 bound is passed
    expected = sum(brute_force_path(large, r, 7, 40) for r in DIRECTIONS) % 2**16
    assert np.array_equal(aggregate(large, 7, 40).astype(np.int64), expected)


def test_the_label_major_winner_is_the_pixel_major_one():
    """winner on a label-major uint16 aggregate (its own compiled loops) answers as on the values stored per pixel."""
    rng = np.random.default_rng(6)
    total = rng.integers(0, 400, size=(23, 45, 17)).astype(np.uint16)  # 1035 pixels: more than one block
    total[rng.random(total.shape) < 0.05] = np.iinfo(np.uint16).max
    total[rng.random(total.shape) < 0.2] = 7  # ties
    total[0, 0, :] = 9  # a pixel all at one value
    invalid = rng.random(total.shape) < 0.1
    invalid[2] = True
    major = np.ascontiguousarray(total.transpose(2, 0, 1)).transpose(1, 2, 0)
    assert not major.flags.c_contiguous
    for mask in (invalid, None):
        for a, b in zip(winner(total, mask), winner(major, mask), strict=True):
            assert np.array_equal(a, b, equal_nan=True)
