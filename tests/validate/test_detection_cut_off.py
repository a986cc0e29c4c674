"""A detection cut by the image edge is judged against the marker's footprint (#22's leftover).

A cut blob's centroid lies inside the whole blob, so the cut can move it at most as far as the
marker's image reaches from its centre (``validate.checks.marker_footprint_px``); beyond that
the detection check judges it as any other, so a cut marker far out of place fails.
"""

import numpy as np
import pytest

from tests.validate.cut_off import check_moved, feature_record, footprint_in_camera_2, with_sphere_markers
from validate.checks import check_pair, marker_footprint_px
from validate.report import build_report, markdown
from validate.synthetic import synthetic_pair
from validate.thresholds import THRESHOLDS


@pytest.fixture(scope="module")
def pair():
    """The synthetic pair, its markers given spheres of 4 cm (it draws its discs in pixels: radius 0 m)."""
    return with_sphere_markers(synthetic_pair()[0])


def test_a_point_marker_has_no_footprint():
    pair = synthetic_pair()[0]
    feature = next(f for f in pair.features if f.id in pair.truth[0])
    assert marker_footprint_px(pair.cameras[0], feature, pair.truth[0][feature.id][0]) == 0.0


def _sphere_reach(camera, feature, truth, n=4000):
    """Independent: the farthest image of 4000 points on the sphere, each the observation nearest ``truth``."""
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = feature.position + feature.marker.radius * directions
    obs = camera.project(points)
    reach = np.zeros(n)
    nearest = np.full(n, np.inf)
    for k, u, v in zip(obs.point, obs.u, obs.v, strict=True):
        d = np.hypot(u - truth.u, v - truth.v)
        if d < nearest[k]:
            nearest[k], reach[k] = d, d
    assert np.all(np.isfinite(nearest))
    return reach.max()


def test_footprint_is_how_far_the_sphere_images(pair):
    for index, camera in enumerate(pair.cameras):
        for feature in pair.features:
            for truth in pair.truth[index].get(feature.id, ())[:1]:
                footprint = marker_footprint_px(camera, feature, truth)
                assert footprint > 0.5  # a marker of several pixels, so the comparison can fail
                assert footprint == pytest.approx(_sphere_reach(camera, feature, truth), rel=0.03)


def _observation(result, fid):
    return feature_record(result, fid)["cam2"]["observations"][0]


def test_a_cut_off_detection_is_judged_beyond_its_footprint(pair):
    fid = sorted(pair.truth[1])[0]
    right = check_pair(pair)
    assert right["checks"]["detection"]["passed"]
    assert "cut_allowance_px" not in _observation(right, fid)
    truth = pair.truth[1][fid][0]
    allowance = footprint_in_camera_2(pair, fid)
    blob = next(d for d in pair.detections[1] if d.feature_id == fid)
    offset = blob.u - truth.u  # the detection's own error in u (sub-pixel)
    limit = THRESHOLDS.detection_px
    # Moved within what the cut explains: judged, and passes.
    within = check_moved(pair, fid, allowance + 0.5 * limit - offset)
    obs = _observation(within, fid)
    assert obs["cut_off"] and obs["cut_allowance_px"] == pytest.approx(allowance)
    assert within["checks"]["detection"]["passed"]
    assert within["checks"]["detection"]["count"] == right["checks"]["detection"]["count"]
    within["name"] = "synthetic"
    assert f"(cut off: {allowance:.2f} allowed)" in markdown(build_report([within]))  # report.md says so
    # Moved farther than the cut can: fails, as an uncut detection 1.5 limits off does.
    beyond = check_moved(pair, fid, allowance + 2.0 * limit - offset)
    detection = beyond["checks"]["detection"]
    assert not detection["passed"] and detection["worst"] == pytest.approx(2.0 * limit, abs=0.05 * limit)
    assert "cam2.detection" in next(f for f in beyond["features"] if f["id"] == fid)["failures"]
    # Far out of place (20 px): before, a cut detection was not judged at all.
    assert not check_moved(pair, fid, 20.0)["checks"]["detection"]["passed"]
