"""The curve matcher on the CI-size rendered fig4a pair (real POV-Ray, dense ground truth)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pushbroom import PushbroomCamera
from stereo import save_estimate
from stereo.matcher import match

pytestmark = [pytest.mark.povray, pytest.mark.slow]


@pytest.fixture(scope="module")
def truth(ci_pair):
    from render.dense import OCCLUDED, VISIBLE, load_correspondence

    corr = load_correspondence(ci_pair.folder / "cam1_to_cam2.npz")
    return corr, corr.status == VISIBLE, corr.status == OCCLUDED


@pytest.fixture(scope="module")
def estimate(ci_pair):
    return match(ci_pair)  # default depth range: sparse matches of the pair


def _scores(estimate, truth):
    corr, visible, _ = truth
    matched = estimate.valid & visible
    end_point = np.hypot(estimate.u2 - corr.u, estimate.v2 - corr.v)[matched]
    return matched.sum() / visible.sum(), np.mean(end_point > 1), np.median(end_point)


def test_curve_matcher_on_the_ci_pair(ci_pair, estimate, truth, tmp_path):
    corr, visible, occluded = truth
    completeness, bad1, median = _scores(estimate, truth)
    # measured 54 % complete, 16 % bad-1, 0.24 px median at 320 x 120 (docs/stereo-matcher.md)
    assert completeness > 0.4 and bad1 < 0.25 and median < 0.4
    # the left-right check removes most occluded pixels
    assert np.mean(estimate.valid[occluded]) < 0.6 * np.mean(estimate.valid[visible])
    npz, exr = save_estimate(ci_pair, estimate, "curve", tmp_path)
    assert npz.is_file() and exr.is_file()


def test_a_camera_2_wrong_by_1e_3_rad_in_theta_makes_it_worse(ci_pair, estimate, truth):
    corr, visible, _ = truth
    cam1, cam2 = ci_pair.cameras
    poses = cam2.trajectory.poses(np.arange(cam2.width, dtype=np.float64)) + np.array([1e-3, 0, 0, 0, 0, 0])
    wrong_cam2 = PushbroomCamera.from_poses(poses, cam2.f, cam2.p_v, cam2.height)
    wrong = match(dataclasses.replace(ci_pair, cameras=(cam1, wrong_cam2)))
    # f * 1e-3 = 0.09 px off every curve in v: the matches follow it, and the end-point error grows
    both = estimate.valid & wrong.valid & visible
    right_bias = np.median((estimate.v2 - corr.v)[both])
    wrong_bias = np.median((wrong.v2 - corr.v)[both])
    assert abs(wrong_bias - right_bias) > 0.5 * cam2.f * 1e-3
    assert _scores(wrong, truth)[2] > _scores(estimate, truth)[2]
