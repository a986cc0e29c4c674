"""The evaluation itself: the truth scores perfectly, the truth plus known noise scores what the noise predicts.

Synthetic truths check the metrics' definitions exactly (stereo/metrics.py); the rendered CI
pair (real POV-Ray, dense ground truth) checks the whole path through ``evaluate_pair``: the
ground truth given as a matcher, and the ground truth plus isotropic 2D Gaussian noise of
``sigma`` px, whose end-point error is Rayleigh: ``P(EPE > t) = exp(-t^2 / (2 sigma^2))``,
median ``sigma sqrt(2 ln 2)``, mean ``sigma sqrt(pi / 2)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo import StereoError, metrics, registry
from stereo.evaluate import _pooled, evaluate_pair
from stereo.report import markdown
from stereo.truth import OCCLUDED, OUTSIDE, REGIONS, VISIBLE, PairTruth, as_matcher, load_truth, textureless_mask

SIGMA = 0.8
SEED = 19


def synthetic_truth(shape=(60, 90), seed=0) -> PairTruth:
    """Visible everywhere but an occluded block and an outside strip; one observation per point."""
    rng = np.random.default_rng(seed)
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    u2 = u + 20 + rng.uniform(-3, 3, shape)
    v2 = v + rng.uniform(-2, 2, shape)
    status = np.full(shape, VISIBLE, np.uint8)
    status[10:20, 10:30] = OCCLUDED
    status[:, -5:] = OUTSIDE
    visible = status == VISIBLE
    z = rng.uniform(2, 8, shape)
    texture = np.zeros(shape, bool)
    texture[40:, :] = True
    return PairTruth(
        u2=u2,
        v2=v2,
        status=status,
        z_k=z,
        textureless=texture,
        all_u=np.where(visible, u2, np.nan)[..., None],
        all_v=np.where(visible, v2, np.nan)[..., None],
    )


def test_truth_as_matcher_scores_zero_error():
    truth = synthetic_truth()
    u2, v2, valid = as_matcher(truth)
    s = metrics.score(truth, u2, v2, valid, truth.z_k)
    v = s["visible"]
    assert v["n_visible"] == int(truth.visible.sum()) > 0
    assert v["epe_mean_px"] == 0 and v["epe_median_px"] == 0
    assert v["bad_1_pct"] == 0 and v["bad_0.5_pct"] == 0 and v["bad_1_or_missing_pct"] == 0
    assert v["completeness_pct"] == 100 and v["depth_median_rel_pct"] == 0 and v["depth_within_1pct"] == 100
    assert s["occluded"] == {"n": 200, "called_valid": 0, "called_valid_pct": 0.0}
    assert s["textureless"]["n_visible"] + s["textured"]["n_visible"] == v["n_visible"]


def test_noise_scores_what_it_predicts_and_counts_every_group():
    truth = synthetic_truth((200, 300))
    rng = np.random.default_rng(SEED)
    u2 = truth.u2 + rng.normal(0, SIGMA, truth.shape)
    v2 = truth.v2 + rng.normal(0, SIGMA, truth.shape)
    valid = truth.status != 0  # valid on occluded and outside pixels too: counted
    z = truth.z_k * (1 + 0.02)  # 2 % too far everywhere
    s = metrics.score(truth, u2, v2, valid, z)
    v = s["visible"]
    n = v["n_visible"]
    for t in metrics.BAD_THRESHOLDS_PX:
        expected = math.exp(-(t**2) / (2 * SIGMA**2))
        spread = 4 * math.sqrt(expected * (1 - expected) / n)  # four binomial standard deviations
        assert abs(v[f"{metrics.bad_key(t)}_pct"] / 100 - expected) < spread
    assert v["epe_median_px"] == pytest.approx(SIGMA * math.sqrt(2 * math.log(2)), rel=0.02)
    assert v["epe_mean_px"] == pytest.approx(SIGMA * math.sqrt(math.pi / 2), rel=0.02)
    assert v["depth_median_rel_pct"] == pytest.approx(2.0, rel=1e-9)
    assert v["depth_within_1pct"] == 0
    assert s["occluded"]["called_valid"] == s["occluded"]["n"] == 200
    assert s["outside"]["called_valid_pct"] == 100


def test_unmatched_pixels_lower_completeness_not_bad():
    truth = synthetic_truth()
    u2, v2, valid = as_matcher(truth)
    valid = valid.copy()
    valid[:30] = False  # half the rows missing
    u2 = np.where(valid, u2 + 5, np.nan)  # and every match 5 px off
    s = metrics.score(truth, u2, v2, valid, truth.z_k)["visible"]
    matched = int((valid & truth.visible).sum())
    assert s["n_matched"] == matched
    assert s["completeness_pct"] == pytest.approx(100 * matched / s["n_visible"], abs=1e-3)
    assert s["bad_1_pct"] == 100  # of the matched pixels
    assert s["bad_1_of_visible_pct"] == pytest.approx(s["completeness_pct"], abs=1e-3)
    assert s["bad_1_or_missing_pct"] == 100


def test_end_point_error_takes_the_nearest_visible_observation():
    truth = synthetic_truth((4, 4))
    second = truth.all_u + 50.0  # the point seen a second time 50 columns later
    truth = PairTruth(
        truth.u2,
        truth.v2,
        truth.status,
        truth.z_k,
        truth.textureless,
        np.concatenate([truth.all_u, second], axis=-1),
        np.concatenate([truth.all_v, truth.all_v], axis=-1),
    )
    epe = metrics.end_point_error(truth, truth.u2 + 50.25, truth.v2)
    assert np.allclose(epe[truth.visible], 0.25)


def test_pooling_adds_counts():
    a = metrics.score(synthetic_truth(seed=1), *as_matcher(synthetic_truth(seed=1)), synthetic_truth(seed=1).z_k)
    truth = synthetic_truth(seed=2)
    u2, v2, valid = as_matcher(truth)
    b = metrics.score(truth, u2 + 3.0, v2, valid, truth.z_k)
    pooled = metrics.combine([a["visible"], b["visible"]])
    assert pooled["n_visible"] == a["visible"]["n_visible"] + b["visible"]["n_visible"]
    assert pooled["bad_1_pct"] == pytest.approx(100 * b["visible"]["n_matched"] / pooled["n_matched"], abs=1e-3)
    assert pooled["pairs"] == 2


def test_textureless_is_where_the_rows_do_not_vary():
    image = np.full((40, 60), 0.3)
    image[:, 30:] += 0.2 * np.sin(np.arange(30) * 1.3)[None, :]  # texture along u on the right half only
    image[:20, :30] += np.linspace(0, 0.2, 20)[:, None]  # a vertical ramp: varies down v, not along u
    mask = textureless_mask(image)
    assert mask[:, :25].all()
    assert not mask[:, 34:].any()


def test_a_flat_box_beside_strong_texture_is_textureless():
    """The summed-area table rounds a flat box's mean square below zero (-4e-17 here); it is still flat."""
    image = np.full((60, 200), 0.2)
    image[:, :100] = np.random.default_rng(0).uniform(0, 1, (60, 100))
    with np.errstate(invalid="raise"):
        mask = textureless_mask(image)
    assert mask[:, 110:].all() and not mask[:, :90].any()


def test_scores_refuse_a_wrong_shape():
    truth = synthetic_truth()
    u2, v2, valid = as_matcher(truth)
    with pytest.raises(ValueError, match=r"u2: expected shape \(60, 90\)"):
        metrics.score(truth, u2[:, 1:], v2, valid, truth.z_k)


# --- on the rendered CI pair -----------------------------------------------------------------


def truth_matcher(pair):
    """The dense ground truth of ``pair`` returned as a matcher's answer."""
    return as_matcher(load_truth(pair))


def noisy_truth_matcher(pair):
    """The ground truth plus isotropic Gaussian noise of :data:`SIGMA` px (seeded)."""
    u2, v2, valid = as_matcher(load_truth(pair))
    rng = np.random.default_rng(SEED)
    return u2 + rng.normal(0, SIGMA, u2.shape), v2 + rng.normal(0, SIGMA, v2.shape), valid


@pytest.mark.povray
def test_ground_truth_as_a_matcher_scores_epe_zero_on_the_rendered_pair(ci_pair):
    matchers = [registry.resolve(f"{__name__}:truth_matcher")]
    entry = evaluate_pair(ci_pair, matchers, depth_range=(1.0, 30.0))
    scores = entry["matchers"][f"{__name__}:truth_matcher"]["scores"]
    v = scores["visible"]
    assert v["n_visible"] == entry["visible"] > 0.5 * ci_pair.shape[0] * ci_pair.shape[1]
    assert v["epe_mean_px"] == 0 and v["bad_1_pct"] == 0 and v["bad_0.5_pct"] == 0
    assert v["completeness_pct"] == 100
    # Eq. 11 of the true correspondence gives back the true depth (to rounding of the truth's roots).
    assert v["depth_median_rel_pct"] < 1e-4 and v["depth_within_1pct"] > 99.9
    assert scores["occluded"]["called_valid"] == 0 and scores["occluded"]["n"] > 0


@pytest.mark.povray
def test_ground_truth_plus_noise_scores_what_the_noise_predicts_on_the_rendered_pair(ci_pair):
    name = f"{__name__}:noisy_truth_matcher"
    v = evaluate_pair(ci_pair, [registry.resolve(name)], depth_range=(1.0, 30.0))["matchers"][name]["scores"]["visible"]
    n = v["n_visible"]
    for t in metrics.BAD_THRESHOLDS_PX:
        expected = math.exp(-(t**2) / (2 * SIGMA**2))
        assert abs(v[f"{metrics.bad_key(t)}_pct"] / 100 - expected) < 4 * math.sqrt(expected * (1 - expected) / n)
    assert v["epe_median_px"] == pytest.approx(SIGMA * math.sqrt(2 * math.log(2)), rel=0.03)
    assert v["completeness_pct"] == 100
    assert v["depth_median_rel_pct"] > 0.01  # the noise moves the depth, measurably


@pytest.mark.povray
def test_the_rendered_pair_has_every_kind_of_region_and_the_report_names_them(ci_pair):
    name = f"{__name__}:truth_matcher"
    entry = evaluate_pair(ci_pair, [registry.resolve(name)], depth_range=(1.0, 30.0))
    regions = entry["matchers"][name]["scores"]["regions"]
    assert set(regions) == set(REGIONS)  # the 6 DOF room has edges, same-scale and compressed surfaces
    assert sum(g["n_visible"] for g in regions.values()) == entry["visible"]
    assert all(g["completeness_pct"] == 100 and g["bad_1_pct"] == 0 for g in regions.values())
    result = {
        "machine": {"date_utc": "-", "cores": 2, "cpu_model": None, "load_average": [0, 0, 0]},
        "descriptions": {name: "the truth"}, "overall": _pooled([entry], [name]), "classes": {},
        "grouping": "pair", "pairs": [entry],
    }  # fmt: skip
    text = markdown(result)
    assert text.count("per region") == 2 and "`scale_over_2.5`" in text


# --- the registry ---------------------------------------------------------------------------


def test_registry_resolves_builtins_and_refuses_unknown_names():
    assert set(registry.MATCHERS) == {"curve", "sgbm", "dis", "affine"}
    name, function = registry.resolve("sgbm")
    assert name == "sgbm" and callable(function)
    with pytest.raises(StereoError, match=r"matcher 'nope': <name>: expected one of curve, sgbm, dis, affine"):
        registry.resolve("nope")
    with pytest.raises(StereoError, match=r"matcher 'no_such_module:f': <module>: cannot import"):
        registry.resolve("no_such_module:f")
    with pytest.raises(StereoError, match=r"matcher 'stereo.metrics:nothing': <function>: module 'stereo.metrics'"):
        registry.resolve("stereo.metrics:nothing")
    with pytest.raises(StereoError, match=r"is not callable"):
        registry.resolve("stereo.metrics:DEPTH_WITHIN")


def test_targets_are_checked_against_the_affine_baseline():
    from stereo.report import TARGETS, check_targets

    def entry(bad, complete, depth):
        visible = {"bad_1_pct": bad, "completeness_pct": complete, "depth_median_rel_pct": depth}
        return {"scores": {"visible": visible}}

    good = check_targets({"curve": entry(4.0, 95.0, 0.3), "affine": entry(20.0, 50.0, 5.0)})
    assert good["passed"] and good["checks"]["bad_1_vs_affine"]["value"] == pytest.approx(0.2)
    bad = check_targets({"curve": entry(12.0, 95.0, 0.3), "affine": entry(20.0, 50.0, 5.0)})
    assert not bad["passed"]
    assert not bad["checks"]["bad_1_pct"]["passed"] and not bad["checks"]["bad_1_vs_affine"]["passed"]
    assert bad["checks"]["completeness_pct"]["passed"] and bad["checks"]["depth_median_rel_pct"]["passed"]
    assert check_targets({"affine": entry(20.0, 50.0, 5.0)}) is None
    assert check_targets({"curve": {"error": "no depth range"}}) is None
    assert TARGETS["bad_1_pct"] == 8.0
