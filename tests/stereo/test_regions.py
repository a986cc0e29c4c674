"""The regions of the visible pixels (stereo.truth.region_map) and their scores (stereo.metrics)."""

from __future__ import annotations

import numpy as np
import pytest

from stereo import metrics
from stereo.evaluate import _pooled
from stereo.truth import OCCLUDED, REGIONS, VISIBLE, PairTruth, as_matcher, region_map

from .test_evaluate import synthetic_truth


def _names(region: np.ndarray) -> np.ndarray:
    return np.array(["-"] + list(REGIONS))[region + 1]


def test_a_plane_seen_at_the_same_scale_is_interior_and_a_stretched_one_is_binned_by_its_slope():
    v, u = np.mgrid[0:20, 0:60].astype(np.float64)
    visible = np.ones(u.shape, bool)
    for slope, name in ((1.0, "interior"), (0.8, "interior"), (1.4, "interior"), (2.0, "scale_1.5_2.5"),
                        (0.45, "scale_1.5_2.5"), (3.0, "scale_over_2.5"), (0.3, "scale_over_2.5")):  # fmt: skip
        u2, v2 = 5.0 + slope * u + 0.3 * v, 0.9 * v + 0.01 * u  # a plane: no second difference anywhere
        assert (_names(region_map(u2, v2, visible)) == name).all(), slope


def test_pixels_within_the_window_of_a_jump_or_a_hidden_pixel_are_edges():
    v, u = np.mgrid[0:30, 0:80].astype(np.float64)
    u2, v2 = u + 10.0, v.copy()
    u2[:, 40:] += 12.0  # a depth step between columns 39 and 40
    visible = np.ones(u.shape, bool)
    visible[10:14, 10:14] = False  # a small hidden block
    names = _names(region_map(u2, v2, visible, radius=3))
    # the second difference breaks at columns 39 and 40; grown by 3: columns 36 .. 43
    edge_columns = np.flatnonzero((names[20:] == "edges").all(axis=0))
    assert edge_columns.tolist() == list(range(36, 44))
    assert (names[20:, :36][:, 4:] == "interior").all() and (names[20:, 44:] == "interior").all()
    assert (names[10:14, 10:14] == "-").all()  # not visible: no region
    ring = np.zeros(u.shape, bool)
    ring[7:17, 7:17] = True  # within 3 px of the block (Chebyshev)
    ring[10:14, 10:14] = False
    assert (names[ring] == "edges").all()
    assert names[5, 20] == "interior" and names[20, 5] == "interior"


def test_a_vertical_jump_is_an_edge_too():
    v, u = np.mgrid[0:40, 0:30].astype(np.float64)
    u2, v2 = u + 4.0, v.copy()
    v2[20:] += 6.0  # rows jump in camera 2 (a step seen across the rows)
    names = _names(region_map(u2, v2, np.ones(u.shape, bool), radius=2))
    assert (names[17:23] == "edges").all()
    assert (names[5:15, 5:25] == "interior").all() and (names[26:38, 5:25] == "interior").all()


def test_regions_partition_the_visible_pixels_and_refuse_a_wrong_shape():
    truth = synthetic_truth()
    region = region_map(truth.u2, truth.v2, truth.visible)
    assert ((region >= 0) == truth.visible).all()
    with pytest.raises(ValueError, match=r"v2: expected the shape of u2"):
        region_map(truth.u2, truth.v2[:, :-1], truth.visible)


def _with_regions(truth: PairTruth) -> PairTruth:
    return PairTruth(
        truth.u2, truth.v2, truth.status, truth.z_k, truth.textureless, truth.all_u, truth.all_v,
        region=region_map(truth.u2, truth.v2, truth.visible),
    )  # fmt: skip


def test_each_region_is_scored_on_its_own_pixels():
    v, u = np.mgrid[0:60, 0:120].astype(np.float64)
    u2 = np.where(u < 60, u + 10.0, 70.0 + 3.0 * (u - 60))  # the right half seen 3x stretched
    v2 = v.copy()
    status = np.full(u.shape, VISIBLE, np.uint8)
    status[:, 100:] = OCCLUDED
    visible = status == VISIBLE
    truth = _with_regions(
        PairTruth(
            u2,
            v2,
            status,
            np.full(u.shape, 4.0),
            np.zeros(u.shape, bool),
            np.where(visible, u2, np.nan)[..., None],
            np.where(visible, v2, np.nan)[..., None],
        )  # fmt: skip
    )
    est_u, est_v, valid = as_matcher(truth)
    compressed = truth.region == REGIONS.index("scale_over_2.5")
    assert compressed.sum() > 500
    valid = valid & ~(compressed & (np.arange(u.shape[0])[:, None] % 2 == 0))  # half the compressed rows missing
    est_u = np.where(truth.region == REGIONS.index("interior"), est_u + 1.5, est_u)  # the interior all wrong
    s = metrics.score(truth, est_u, est_v, valid, truth.z_k)
    regions = s["regions"]
    assert sum(g["n_visible"] for g in regions.values()) == s["visible"]["n_visible"]
    assert regions["interior"]["bad_1_pct"] == 100 and regions["interior"]["completeness_pct"] == 100
    assert regions["scale_over_2.5"]["bad_1_pct"] == 0
    assert regions["scale_over_2.5"]["completeness_pct"] == pytest.approx(50.0, abs=0.01)
    assert regions["edges"]["completeness_pct"] == 100
    assert "scale_1.5_2.5" not in regions  # no such pixels: left out
    # pooled over two "pairs", per region, by counts
    entry = {"matchers": {"m": {"scores": s}}}
    pooled = _pooled([entry, entry], ["m"])["m"]["regions"]
    assert pooled["interior"]["n_visible"] == 2 * regions["interior"]["n_visible"]
    assert pooled["scale_over_2.5"]["completeness_pct"] == regions["scale_over_2.5"]["completeness_pct"]


def test_the_figure_colours_each_region_and_leaves_the_rest_black():
    from stereo.report import REGION_BGR, region_colours

    truth = _with_regions(synthetic_truth())
    image = region_colours(truth)
    for index, name in enumerate(REGIONS):
        assert (image[truth.region == index] == REGION_BGR[name]).all()
    assert (image[~truth.visible] == 0).all()
    assert len(set(REGION_BGR.values())) == len(REGIONS)
