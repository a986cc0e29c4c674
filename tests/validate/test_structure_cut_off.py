"""The structure check does not judge a point made from a detection cut by the image edge (#22, woodbox).

Woodbox at 256 x 192 without antialiasing: feature 2's marker in camera 2 touches the image's
right edge, its centroid 0.70 px off in u (the detection check lists it as cut off and does not
judge it), and the point from it was 30.5 mm off against a first-order bound of 25.6 mm
(docs/scenes.md). The same on the synthetic pair: a cut-off detection moved past what the bound
allows (1.5 px) is reported (``cut_off``), not judged; moved so without the cut, it fails.
"""

import dataclasses

import pytest

from validate.checks import check_pair
from validate.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair()[0]


def _moved(pair, fid, touches_border):
    moved = [
        dataclasses.replace(d, u=d.u - 1.5, touches_border=touches_border) if d.feature_id == fid else d
        for d in pair.detections[1]
    ]
    return check_pair(dataclasses.replace(pair, detections=(pair.detections[0], moved)))


def _structure(result, fid):
    return next(f for f in result["features"] if f["id"] == fid)["structure"]["detected"]


def test_a_point_from_a_cut_off_detection_is_reported_not_judged(pair):
    fid = sorted(set(pair.truth[0]) & set(pair.truth[1]))[0]
    right = check_pair(pair)
    assert "cut_off" not in _structure(right, fid)
    uncut = _moved(pair, fid, False)  # 1.5 px in u: past the bound (0.3 px in each coordinate), judged
    detected = _structure(uncut, fid)
    assert detected["error_m"] > detected["bound_m"] and not uncut["checks"]["structure_detected"]["passed"]
    cut = _moved(pair, fid, True)  # the same blob cut by the edge: listed, not judged
    detected = _structure(cut, fid)
    assert detected["cut_off"] is True and detected["error_m"] > detected["bound_m"]  # still reported
    structure = cut["checks"]["structure_detected"]
    assert structure["passed"] and structure["count"] == right["checks"]["structure_detected"]["count"] - 1
    record = next(f for f in cut["features"] if f["id"] == fid)
    assert "structure_detected" not in record["failures"]
    assert record["cam2"]["observations"][0]["cut_off"]  # the detection check's own verdict


def test_points_from_cut_off_detections_do_not_make_up_the_minimum_of_features(pair):
    """``features`` counts the judged structure points: with all but 2 cut off, 2 < ``min_features``."""
    both = sorted(set(pair.truth[0]) & set(pair.truth[1]))
    right = check_pair(pair)
    assert right["checks"]["features"]["passed"] and right["checks"]["features"]["worst"] == len(both) >= 3
    cut = set(both[2:])  # still detected, still reported, but their structure points are not judged
    marked = [dataclasses.replace(d, touches_border=d.feature_id in cut) for d in pair.detections[1]]
    result = check_pair(dataclasses.replace(pair, detections=(pair.detections[0], marked)))
    features = result["checks"]["features"]
    assert features["worst"] == 2 and features["count"] == len(both) and not features["passed"]
    assert result["checks"]["structure_detected"]["count"] == 2
