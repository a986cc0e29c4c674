"""The pair checks (validate.checks) on synthetic pairs: they pass when right, fail when wrong."""

import dataclasses

import numpy as np
import pytest

from validate.checks import check_pair, perturbed_camera
from validate.detect import Detection
from validate.synthetic import synthetic_pair
from validate.thresholds import THRESHOLDS


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair()[0]


def test_a_right_pair_passes_every_check(pair):
    result = check_pair(pair)
    assert result["passed"], {k: v for k, v in result["checks"].items() if not v["passed"]}
    checks = result["checks"]
    assert checks["features"]["count"] >= THRESHOLDS.min_features
    assert checks["epipolar_truth"]["worst"] < 1e-6  # the geometry alone
    assert checks["detection"]["worst"] < 0.1
    assert checks["epipolar_detected"]["worst"] < 0.1
    stereo = [f for f in result["features"] if "epipolar" in f]
    assert {f["id"] for f in stereo} == set(pair.truth[0]) & set(pair.truth[1])
    for record in stereo:
        assert record["structure"]["truth"]["relative"] < 1e-9
        detected = record["structure"]["detected"]
        assert 0 < detected["error_m"] <= detected["bound_m"]


@pytest.mark.parametrize("parameter, delta", [("theta", 1e-3), ("phi", 1e-3), ("tz", 1e-3)])
def test_a_wrong_camera_fails(pair, parameter, delta):
    wrong = dataclasses.replace(pair, cameras=(pair.cameras[0], perturbed_camera(pair.cameras[1], parameter, delta)))
    result = check_pair(wrong)
    assert not result["passed"]
    assert not result["checks"]["epipolar_truth"]["passed"]
    assert not result["checks"]["reprojection"]["passed"]
    assert result["checks"]["epipolar_truth"]["worst"] > 10 * THRESHOLDS.epipolar_truth_px
    assert any("epipolar_truth" in name for f in result["features"] for name in f["failures"])


def test_the_aggregate_epipolar_check_catches_an_error_every_single_point_tolerates(pair):
    right = check_pair(pair)["checks"]["epipolar_detected_rms"]
    assert right["passed"] and right["detection_sigma_px"] >= THRESHOLDS.detection_noise_floor_px
    assert right["threshold"] == pytest.approx(THRESHOLDS.epipolar_rms_factor * right["expected_px"])
    # The smallest phi error (of a geometric sequence) that fails the RMS check; the Table 1 check
    # (~20 % of a check_pair here, 21 of them) is not what the loop reads, so it is not run.
    for delta in 1e-4 * 1.25 ** np.arange(40):
        wrong = dataclasses.replace(pair, cameras=(pair.cameras[0], perturbed_camera(pair.cameras[1], "phi", delta)))
        checks = check_pair(wrong, table1=None)["checks"]
        if not checks["epipolar_detected_rms"]["passed"]:
            break
    # The limit comes from the images' detection noise: the wrong camera barely changes it.
    assert checks["epipolar_detected_rms"]["threshold"] == pytest.approx(right["threshold"], rel=1e-2)
    assert checks["epipolar_detected"]["worst"] < THRESHOLDS.epipolar_detected_px  # every point passes
    assert checks["detection"]["passed"]


def test_noise_gain_is_at_least_one(pair):
    from validate.checks import epipolar_noise_gain

    ids = sorted(set(pair.truth[0]) & set(pair.truth[1]))
    o1 = np.array([[pair.truth[0][i][0].u, pair.truth[0][i][0].v] for i in ids])
    o2 = np.array([[pair.truth[1][i][0].u, pair.truth[1][i][0].v] for i in ids])
    gain = epipolar_noise_gain(*pair.cameras, o1[:, 0], o1[:, 1], o2[:, 0], o2[:, 1])
    assert gain.shape == (len(ids),) and np.all(gain >= 1 - 1e-9) and np.all(gain < 10)


def test_a_displaced_detection_fails_that_feature_only(pair):
    fid = sorted(set(pair.truth[0]) & set(pair.truth[1]))[0]
    moved = [dataclasses.replace(d, u=d.u + 0.6) if d.feature_id == fid else d for d in pair.detections[1]]
    result = check_pair(dataclasses.replace(pair, detections=(pair.detections[0], moved)))
    assert not result["checks"]["detection"]["passed"]
    failing = {f["id"]: f["failures"] for f in result["features"] if not f["passed"]}
    assert list(failing) == [fid] and "cam2.detection" in failing[fid]


def test_a_missing_marker_and_a_stray_blob_fail(pair):
    fid = sorted(pair.truth[1])[0]
    kept = [d for d in pair.detections[1] if d.feature_id != fid]
    result = check_pair(dataclasses.replace(pair, detections=(pair.detections[0], kept)))
    assert not result["checks"]["missing_detections"]["passed"]
    stray = list(pair.detections[1]) + [Detection(fid, 5.0, 5.0, 20.0, 15, False)]
    result = check_pair(dataclasses.replace(pair, detections=(pair.detections[0], stray)))
    assert not result["checks"]["unexpected_detections"]["passed"]
    assert result["unexpected_detections"][0]["id"] == fid
    # A stray blob cut by the image edge is listed but not judged.
    edge = list(pair.detections[1]) + [Detection(fid, 0.2, 5.0, 3.0, 2, True)]
    result = check_pair(dataclasses.replace(pair, detections=(pair.detections[0], edge)))
    unexpected = result["checks"]["unexpected_detections"]
    assert unexpected["passed"] and unexpected["worst"] == 0 and unexpected["count"] == 1


def test_perturbed_camera_changes_only_the_named_parameter(pair):
    camera = pair.cameras[0]
    wrong = perturbed_camera(camera, "psi", 2e-3)
    u = np.linspace(0, camera.width - 1, 7)
    np.testing.assert_allclose(
        wrong.trajectory.poses(u) - camera.trajectory.poses(u), np.tile([0, 0, 2e-3, 0, 0, 0], (7, 1)), atol=1e-15
    )
    with pytest.raises(ValueError, match="parameter: expected one of"):
        perturbed_camera(camera, "yaw", 1e-3)


@pytest.mark.parametrize("parameter, delta", [("theta", 1e-3), ("tx", 0.05), ("psi", 3e-4)])
def test_the_feature_verdicts_and_the_summary_read_one_rule_table(pair, parameter, delta):
    """A per-feature check fails in the summary exactly when some feature lists it in its failures."""
    from validate.rules import MARKER_RULES

    for index in (0, 1):
        cameras = list(pair.cameras)
        cameras[index] = perturbed_camera(cameras[index], parameter, delta)
        moved = [dataclasses.replace(d, u=d.u + 0.4) for d in pair.detections[1][:2]] + list(pair.detections[1][3:])
        result = check_pair(dataclasses.replace(pair, cameras=tuple(cameras), detections=(pair.detections[0], moved)))
        listed = {
            name.split(".")[-1] if name.startswith("cam") else name.split(".")[0]
            for f in result["features"]
            for name in f["failures"]
        }
        for rule in MARKER_RULES:
            if rule.scope == "pair":
                continue
            stem = rule.label.split(".")[-1] if rule.label.startswith("{camera}") else rule.label.split(".")[0]
            assert (stem in listed) == (not result["checks"][rule.name]["passed"]), (rule.name, listed)
        assert not result["passed"]
