"""A point or an epipolar distance made from a detection cut by the image edge is judged within what the cut explains.

Woodbox at 256 x 192 without antialiasing: feature 2's marker in camera 2 touches the image's
right edge, its centroid 0.70 px off in u, and the point from it was 30.5 mm off against a
first-order bound of 25.6 mm (docs/scenes.md). A cut blob's centroid lies inside the whole blob,
so the cut moves it at most the marker's footprint (``validate.checks.marker_footprint_px``):
the structure check widens the bound by the footprint in both of that camera's coordinates
(``cut_bound_m``), the epipolar check judges the distance beyond the footprints carried to it
(``validate.checks.epipolar_cut_allowance``). By woodbox's recorded numbers its point passes
(30.5 mm against 25.6 mm plus |dp/du2| = 38.7 mm/px times a footprint of about 7 px: a blob of
164 px), and a cut marker far out of place fails both, as an uncut one does. Before, the structure check did not judge
such a point at all (20 px off passed it) and the epipolar check judged it as if uncut.
"""

import dataclasses

import numpy as np
import pytest

from core.observations import Observation
from pushbroom.epipolar import distance_to_curve
from pushbroom.structure import structure_from_correspondence
from tests.validate.cut_off import check_moved, feature_record, footprint_in_camera_2, with_sphere_markers
from validate.checks import check_pair, epipolar_cut_allowance, epipolar_noise_gain
from validate.detect import Detection
from validate.report import build_report, markdown
from validate.results import Distance, EpipolarResult, ObservationResult, StructurePoint, StructureResult
from validate.rules import RULES
from validate.synthetic import synthetic_pair
from validate.thresholds import THRESHOLDS


@pytest.fixture(scope="module")
def points():
    """The synthetic pair as it is: its markers are discs drawn in pixels (radius 0 m), no footprint."""
    return synthetic_pair()[0]


@pytest.fixture(scope="module")
def spheres(points):
    """The same pair, its markers given spheres of 4 cm (a footprint of several pixels)."""
    return with_sphere_markers(points)


def _both(pair):
    return sorted(set(pair.truth[0]) & set(pair.truth[1]))


def test_a_point_from_a_cut_detection_is_judged_within_its_widened_bound(spheres):
    fid = _both(spheres)[0]
    right = check_pair(spheres)
    assert "cut_off" not in feature_record(right, fid)["structure"]["detected"]
    footprint = footprint_in_camera_2(spheres, fid)
    assert footprint > 1.5 + THRESHOLDS.detection_px  # the marker reaches past the 1.5 px moved below
    # 1.5 px in u: past the uncut bound (judged as uncut, it fails) ...
    uncut = check_moved(spheres, fid, -1.5, touches_border=False)
    detected = feature_record(uncut, fid)["structure"]["detected"]
    assert detected["error_m"] > detected["bound_m"] and not uncut["checks"]["structure_detected"]["passed"]
    # ... but within what a cut explains: the bound widened by the footprint, judged, passes
    cut = check_moved(spheres, fid, -1.5)
    detected = feature_record(cut, fid)["structure"]["detected"]
    assert detected["cut_off"] is True and 0.0 < detected["cut_bound_m"] < detected["bound_m"]
    assert detected["bound_m"] - detected["cut_bound_m"] < detected["error_m"] < detected["bound_m"]
    structure = cut["checks"]["structure_detected"]
    assert structure["passed"] and structure["count"] == right["checks"]["structure_detected"]["count"]
    assert "structure_detected" not in feature_record(cut, fid)["failures"]
    cut["name"] = "synthetic"
    assert f"(cut off: {detected['cut_bound_m']:.4f} m of it from the footprint)" in markdown(build_report([cut]))
    # far out of place (20 px): the point fails, where before it was reported and not judged
    far = check_moved(spheres, fid, 20.0)
    assert not far["checks"]["structure_detected"]["passed"]
    assert "structure_detected" in feature_record(far, fid)["failures"]


def test_a_point_marker_cut_off_is_judged_as_an_uncut_one(points):
    """A marker without footprint (radius 0): nothing explains the offset, the widened bound is the bound."""
    fid = _both(points)[0]
    cut = check_moved(points, fid, -1.5)
    detected = feature_record(cut, fid)["structure"]["detected"]
    assert detected["cut_off"] is True and detected["cut_bound_m"] == 0.0
    assert detected["error_m"] > detected["bound_m"] and not cut["checks"]["structure_detected"]["passed"]


def test_points_from_cut_detections_make_up_the_minimum_of_features(spheres):
    """``features`` counts the judged structure points: a cut one is judged, so it counts."""
    both = _both(spheres)
    marked = [dataclasses.replace(d, touches_border=d.feature_id in set(both[2:])) for d in spheres.detections[1]]
    result = check_pair(dataclasses.replace(spheres, detections=(spheres.detections[0], marked)))
    features = result["checks"]["features"]
    assert features["worst"] == len(both) == features["count"] and features["passed"]
    assert result["checks"]["structure_detected"]["count"] == len(both)


def _curve_normal(pair, fid):
    """A unit vector in image 2 across camera 1's epipolar curve at the truth (the curve's local slope)."""
    cam1, cam2 = pair.cameras
    t1, t2 = pair.truth[0][fid][0], pair.truth[1][fid][0]
    h = 1e-3
    res = [distance_to_curve(cam1, cam2, [t1.u], [t1.v], [t2.u + s], [t2.v]).v_residual[0] for s in (-h, h)]
    slope = -(res[1] - res[0]) / (2 * h)  # dv_curve / du: v_residual = v - v_curve(u)
    normal = np.array([-slope, 1.0])
    return normal / np.linalg.norm(normal)


def test_an_epipolar_distance_from_a_cut_detection_is_judged_beyond_the_cut(spheres):
    fid = _both(spheres)[0]
    limit = THRESHOLDS.epipolar_detected_px
    footprint = footprint_in_camera_2(spheres, fid)
    du, dv = _curve_normal(spheres, fid) * (footprint + 0.5 * limit)  # across the curve, within what the cut explains
    uncut = check_moved(spheres, fid, du, dv, touches_border=False)
    assert "epipolar_detected.1to2" in feature_record(uncut, fid)["failures"]  # judged as uncut: off the curve
    cut = check_moved(spheres, fid, du, dv)
    record = feature_record(cut, fid)
    allowance = record["epipolar"]["1to2"]["detected"]["cut_allowance_px"]
    assert allowance == pytest.approx(footprint)  # the cut is in image 2 of 1to2: the distance moves 1:1
    assert not any(f.startswith("epipolar_detected") for f in record["failures"]), record["failures"]
    du, dv = _curve_normal(spheres, fid) * (footprint + 2.0 * limit)  # beyond: fails as an uncut point would
    beyond = feature_record(check_moved(spheres, fid, du, dv), fid)
    assert "epipolar_detected.1to2" in beyond["failures"]


def test_the_cut_allowance_bounds_how_far_a_cut_moves_the_distance(spheres):
    """Independent: the distance recomputed with image a's point moved by the footprint in 360 directions."""
    cam1, cam2 = spheres.cameras
    rng = np.random.default_rng(3)
    for fid in _both(spheres):
        t1, t2 = spheres.truth[0][fid][0], spheres.truth[1][fid][0]
        gain = epipolar_noise_gain(cam1, cam2, [t1.u], [t1.v], [t2.u], [t2.v])
        cut = 2.0
        allowance = epipolar_cut_allowance(gain, [cut], [0.0])[0]
        angles = np.linspace(0.0, 2 * np.pi, 360, endpoint=False) + rng.uniform(0, 0.01)
        ua, va = t1.u + cut * np.cos(angles), t1.v + cut * np.sin(angles)
        base = distance_to_curve(cam1, cam2, [t1.u], [t1.v], [t2.u], [t2.v]).perpendicular[0]
        moved = distance_to_curve(cam1, cam2, ua, va, np.full(360, t2.u), np.full(360, t2.v)).perpendicular
        change = np.abs(np.asarray(moved) - base)
        assert change.max() <= allowance * 1.05 + 1e-9
        assert change.max() >= allowance * 0.9  # the bound is reached: it is not merely loose


def test_the_widened_bound_bounds_how_far_a_cut_moves_the_point(spheres):
    """Independent: Eq. 11 again with camera 2's detection moved by the footprint in 360 directions."""
    cam1, cam2 = spheres.cameras
    for fid in _both(spheres):
        result = check_moved(spheres, fid, 0.0)  # flagged cut, not moved
        detected = feature_record(result, fid)["structure"]["detected"]
        d1 = next(d for d in spheres.detections[0] if d.feature_id == fid)
        d2 = next(d for d in spheres.detections[1] if d.feature_id == fid)
        footprint = footprint_in_camera_2(spheres, fid)
        angles = np.linspace(0.0, 2 * np.pi, 360, endpoint=False)
        n = len(angles)
        moved = structure_from_correspondence(
            cam1,
            cam2,
            np.full(n, d1.u),
            np.full(n, d1.v),
            d2.u + footprint * np.cos(angles),
            d2.v + footprint * np.sin(angles),
        ).points
        base = structure_from_correspondence(cam1, cam2, [d1.u], [d1.v], [d2.u], [d2.v]).points[0]
        move = np.linalg.norm(moved - base, axis=1).max()
        # the widening sums |dp/du2| and |dp/dv2| times the footprint: at least the largest move
        # over the circle (to first order; 3 % for the curvature), at most sqrt(2) times it
        assert move <= 1.03 * detected["cut_bound_m"]
        assert move >= detected["cut_bound_m"] / np.sqrt(2) * 0.97


def test_a_cut_in_image_a_is_carried_to_the_distance_by_the_curves_motion(spheres):
    """2to1: camera 2 is image a; its cut moves camera 1's point's distance by sqrt(gain^2 - 1) per px."""
    fid = _both(spheres)[0]
    record = feature_record(check_moved(spheres, fid, 0.0), fid)
    footprint = footprint_in_camera_2(spheres, fid)
    two_to_one = record["epipolar"]["2to1"]["detected"]
    gain = two_to_one["noise_gain"]
    assert two_to_one["cut_allowance_px"] == pytest.approx(footprint * np.sqrt(gain**2 - 1.0))
    assert record["epipolar"]["1to2"]["detected"]["cut_allowance_px"] == pytest.approx(footprint)


def test_a_cut_that_nothing_bounds_is_not_judged():
    """An infinite allowance (no observation of the shifted marker, an undefined gain): not judged, not passed at 0."""
    rule = RULES["epipolar_detected"]
    far = EpipolarResult(Distance(0.0, 0.0), Distance(3.0, 3.0, 1.5, float("inf")))
    assert rule.measure(far) is None
    assert rule.measure(EpipolarResult(Distance(0.0, 0.0), Distance(3.0, 3.0, 1.5, 1.0))) == pytest.approx(2.0)
    assert rule.measure(EpipolarResult(Distance(0.0, 0.0), Distance(3.0, 3.0, 1.5))) == pytest.approx(3.0)
    ratio = RULES["structure_detected"].measure
    point = StructurePoint((0.0, 0.0, 1.0), 0.5, 0.5, float("inf"), 0.5, True, float("inf"))
    assert ratio(StructureResult(1.0, point, point)) is None
    bounded = dataclasses.replace(point, bound_m=0.25, cut_bound_m=0.2)
    assert ratio(StructureResult(1.0, point, bounded)) == pytest.approx(2.0)
    error = RULES["detection"].measure  # the detection itself: 3 px from its truth, cut by the edge
    truth = Observation(10.0, 0.0, 2.0, True, True, True, True)
    blob = Detection(feature_id=1, u=13.0, v=0.0, area=5.0, seeds=1, touches_border=True)
    assert error(ObservationResult(truth, 0.0, blob, float("inf"))) is None
    assert error(ObservationResult(truth, 0.0, blob, 1.0)) == pytest.approx(2.0)
    assert error(ObservationResult(truth, 0.0, dataclasses.replace(blob, touches_border=False))) == pytest.approx(3.0)


def test_a_cut_detection_does_not_dilute_the_aggregate_epipolar_check(spheres):
    """A camera 2 whose p_v is 0.1 px off fails the RMS check; flagging one detection as cut must not make it pass
    (the review's case: the cut direction's judged distance, 0, had diluted the uncut ones' systematic error)."""
    cam2 = spheres.cameras[1]
    wrong = dataclasses.replace(spheres, cameras=(spheres.cameras[0], dataclasses.replace(cam2, p_v=cam2.p_v + 0.1)))
    assert not check_pair(wrong)["checks"]["epipolar_detected_rms"]["passed"]
    fid = _both(spheres)[0]
    marked = [dataclasses.replace(d, touches_border=d.feature_id == fid) for d in wrong.detections[1]]
    cut = check_pair(dataclasses.replace(wrong, detections=(wrong.detections[0], marked)))
    rms = cut["checks"]["epipolar_detected_rms"]
    assert not rms["passed"] and rms["count"] == check_pair(wrong)["checks"]["epipolar_detected_rms"]["count"] - 2


def test_an_unbounded_cut_gives_an_infinite_bound_not_nan(spheres):
    """An infinite footprint: the bound's noise part stays finite, the widening and the bound are infinite
    (the bound was once formed as ``(noise + widening) - widening``, NaN there)."""
    from validate.checks import _structure_bound

    cam1, cam2 = spheres.cameras
    fid = _both(spheres)[0]
    d1 = next(d for d in spheres.detections[0] if d.feature_id == fid)
    d2 = next(d for d in spheres.detections[1] if d.feature_id == fid)
    noise, widening = _structure_bound(cam1, cam2, d1.u, d1.v, d2.u, d2.v, THRESHOLDS, (0.0, float("inf")))
    assert np.isfinite(noise) and noise > 0.0 and widening == float("inf")
    assert THRESHOLDS.structure_detected_bound_factor * noise + widening == float("inf")
    assert _structure_bound(cam1, cam2, d1.u, d1.v, d2.u, d2.v, THRESHOLDS) == (noise, 0.0)
