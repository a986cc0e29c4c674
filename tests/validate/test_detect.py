"""Marker detection (validate.detect) on synthetic panoramas with known sub-pixel centres."""

import numpy as np
import pytest

from core.colour import linear_from_srgb
from validate.detect import detect_markers, hue_degrees
from validate.synthetic import COLOURS, draw_panorama


def _random_discs(seed, count=8, height=100, width=300):
    rng = np.random.default_rng(seed)
    return [
        (rng.uniform(8, width - 9), rng.uniform(8, height - 9), rng.uniform(1.5, 4.0), COLOURS[n]) for n in range(count)
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_centroids_are_sub_pixel_accurate_and_ids_follow_colours(seed):
    discs = _random_discs(seed)
    encoded = draw_panorama(100, 300, discs, seed=seed)
    found = detect_markers(linear_from_srgb(encoded), [(10 + n, c) for n, c in enumerate(COLOURS)])
    assert [d.feature_id for d in found] == [10 + n for n in range(len(discs))]
    for d in found:
        u, v, radius, _ = discs[d.feature_id - 10]
        assert np.hypot(d.u - u, d.v - v) < 0.05
        assert d.area == pytest.approx(np.pi * radius**2, rel=0.15)
        assert not d.touches_border


def test_a_marker_seen_twice_gives_two_blobs_and_a_missing_one_none():
    discs = [(40.3, 50.2, 3.0, COLOURS[0]), (200.7, 30.9, 3.0, COLOURS[0])]
    encoded = draw_panorama(100, 300, discs)
    found = detect_markers(linear_from_srgb(encoded), [(1, COLOURS[0]), (2, COLOURS[1])])
    assert [d.feature_id for d in found] == [1, 1]
    assert found[0].u == pytest.approx(40.3, abs=0.05) and found[1].u == pytest.approx(200.7, abs=0.05)


def test_a_marker_cut_by_the_image_edge_is_flagged():
    encoded = draw_panorama(100, 300, [(0.5, 50.0, 3.0, COLOURS[2])])
    (found,) = detect_markers(linear_from_srgb(encoded), [(1, COLOURS[2])])
    assert found.touches_border


def test_adjacent_palette_hues_are_told_apart():
    # 30 degrees apart in sRGB hue, like scenes.markers.PALETTE's neighbours.
    orange = linear_from_srgb(np.array([1.0, 128 / 255, 0.0]))
    red = np.array([1.0, 0.0, 0.0])
    encoded = draw_panorama(60, 120, [(30.2, 30.0, 3.0, red), (80.6, 25.4, 3.0, orange)])
    found = detect_markers(linear_from_srgb(encoded), [(1, red), (2, orange)])
    assert [(d.feature_id, round(d.u)) for d in found] == [(1, 30), (2, 81)]
    assert hue_degrees(np.array([1.0, 128 / 255, 0.0])) == pytest.approx(30.1, abs=0.2)


def test_bad_markers_raise_naming_the_argument():
    image = np.zeros((10, 10, 3))
    with pytest.raises(ValueError, match="share a hue"):
        detect_markers(image, [(1, COLOURS[0]), (2, COLOURS[0])])
    with pytest.raises(ValueError, match="markers: feature 3: expected a saturated"):
        detect_markers(image, [(3, (0.5, 0.5, 0.5))])
    with pytest.raises(ValueError, match=r"hue_tolerance: expected degrees > 0, got 0"):
        detect_markers(image, [(1, COLOURS[0])], hue_tolerance=0)
    with pytest.raises(ValueError, match=r"linear: expected an \(H, W, 3\)"):
        detect_markers(np.zeros((10, 10)), [(1, COLOURS[0])])
