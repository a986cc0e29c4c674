"""The baselines, and the point of the curves: on a CI-size pair the curve matcher beats every baseline.

Unit checks on synthetic data: StereoSGBM's disparities of either sign through
``minDisparity``, DIS flow of a shift, the S2P-style affine rectification (rows agree where
the affine epipolar geometry holds; the fit worsens with the depth range). The comparison runs
on fig4a rendered at 320 x 120 with the real POV-Ray (the session's ``ci_evaluation``).
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import pushbroom
from stereo import baselines


def _texture(shape, seed=0):
    rng = np.random.default_rng(seed)
    import cv2

    noise = rng.uniform(0, 255, (shape[0] // 2, shape[1] // 2)).astype(np.float32)
    return cv2.resize(noise, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC).clip(0, 255).astype(np.uint8)


@pytest.mark.parametrize("shift", [-7, 12])
def test_sgbm_finds_disparities_of_either_sign(shift):
    wide = _texture((80, 200))
    left = np.ascontiguousarray(wide[:, 40:160])
    right = np.ascontiguousarray(wide[:, 40 + shift : 160 + shift])  # x_right = x_left - shift: d = shift
    low, count = baselines.disparity_settings(-abs(shift) - 3, abs(shift) + 3)
    assert low < -abs(shift) and count % 16 == 0 and low + count > abs(shift)
    disparity = baselines.run_sgbm(left, right, low, count)
    inner = disparity[10:-10, 40:-40]
    assert np.nanmedian(inner) == pytest.approx(shift, abs=0.25)
    assert np.isfinite(inner).mean() > 0.8


def test_dis_flow_of_a_shift():
    import cv2

    wide = _texture((96, 160), seed=1)
    first, second = np.ascontiguousarray(wide[:, 20:140]), np.ascontiguousarray(wide[:, 24:144])
    flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(first, second, None)
    assert np.median(flow[20:-20, 20:-20, 0]) == pytest.approx(-4, abs=0.2)


def _linear_pair(phi=0.15):
    def camera(angle):
        trajectory = pushbroom.LinearPushbroom(
            width=160, velocity=np.array([0.05, 0.0, 0.0]), origin=np.array([-4.0, 0.0, 0.0]), phi=angle
        )
        return pushbroom.PushbroomCamera(f=200.0, height=64, trajectory=trajectory)

    return types.SimpleNamespace(cameras=(camera(phi), camera(-phi)), shape=(64, 160), name="linear")


def test_affine_rectification_puts_each_point_on_one_row():
    pair = _linear_pair()
    rng = np.random.default_rng(3)
    narrow = baselines.fit_tile(pair, range(64, 128), range(0, 64), (10.0, 11.0))
    wide = baselines.fit_tile(pair, range(64, 128), range(0, 64), (6.0, 20.0))
    assert narrow is not None and wide is not None
    assert narrow.residual_px < wide.residual_px  # an affine camera fits a short depth range better
    assert narrow.disparity[1] - narrow.disparity[0] < wide.disparity[1] - wide.disparity[0]
    u, v, z = rng.uniform(64, 127, 300), rng.uniform(0, 63, 300), rng.uniform(10.0, 11.0, 300)
    origin, direction = pair.cameras[0].ray(u, v)
    seen = baselines._observe(pair.cameras[1], origin + z[:, None] * direction)
    ok = np.isfinite(seen).all(axis=1)
    assert ok.sum() > 100
    _, y1 = baselines._apply(narrow.rect1, u[ok], v[ok])
    x2, y2 = baselines._apply(narrow.rect2, seen[ok, 0], seen[ok, 1])
    assert np.max(np.abs(y1 - y2)) < 0.05  # the linear pushbroom pair's epipolar lines are parallel rows here
    x1, _ = baselines._apply(narrow.rect1, u[ok], v[ok])
    d = x1 - x2
    assert narrow.disparity[0] - 0.5 <= d.min() and d.max() <= narrow.disparity[1] + 0.5


def test_a_tile_camera_2_does_not_see_is_skipped():
    pair = _linear_pair()
    assert baselines.fit_tile(pair, range(0, 32), range(0, 64), (40.0, 44.0)) is None


@pytest.mark.povray
def test_on_a_ci_size_pair_the_curve_matcher_beats_every_baseline(ci_evaluation):
    status, _, result = ci_evaluation
    assert status == 0
    scores = {name: m["scores"]["visible"] for name, m in result["pairs"][0]["matchers"].items()}
    curve = scores.pop("curve")
    assert set(scores) == {"sgbm", "dis", "affine"}
    for name, baseline in scores.items():
        # fewer wrong matches among its matches, and fewer wrong-or-missing pixels overall
        assert curve["bad_1_pct"] < baseline["bad_1_pct"], name
        assert curve["bad_1_or_missing_pct"] < baseline["bad_1_or_missing_pct"], name
        assert curve["epe_median_px"] < baseline["epe_median_px"], name
