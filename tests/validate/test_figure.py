"""Epipolar curve sampling (validate.curves), Figure 4 drawing and the image comparison."""

import dataclasses

import numpy as np
import pytest

from pushbroom.epipolar import epipolar_curve
from validate.checks import perturbed_camera
from validate.compare import compare_images, compare_numbers, write_diff
from validate.curves import poles, sample_curve
from validate.figure import draw_figure4
from validate.images import read_png8
from validate.synthetic import synthetic_pair


@pytest.fixture(scope="module")
def synthetic():
    return synthetic_pair()


def _stereo_ids(pair):
    return sorted(set(pair.truth[0]) & set(pair.truth[1]))


def test_curve_pieces_pass_through_the_match_and_break_at_poles(synthetic):
    pair, _ = synthetic
    cam1, cam2 = pair.cameras
    saw_fake = saw_pole = False
    for fid in _stereo_ids(pair):
        o1, o2 = pair.truth[0][fid][0], pair.truth[1][fid][0]
        pieces = sample_curve(cam1, cam2, o1.u, o1.v)
        real = [p for p in pieces if p.kind == "real" and p.points[0, 0] <= o2.u <= p.points[-1, 0]]
        assert len(real) == 1
        assert np.interp(o2.u, real[0].points[:, 0], real[0].points[:, 1]) == pytest.approx(o2.v, abs=0.02)
        for piece in pieces:
            u, v = piece.points.T
            assert np.all(np.diff(u) > 0)
            assert np.all((v >= -4.5 - 1e-9) & (v <= cam2.height - 0.5 + 4 + 1e-9))
            # Inner steps are short: no polyline jumps across a pole.
            assert np.all(np.abs(np.diff(v)) <= 0.5 + 1e-9)
            # Every piece has one label, the label epipolar_curve gives at its samples.
            curve = epipolar_curve(cam1, cam2, [o1.u], [o1.v], u[1:-1])
            assert np.all(curve.fake[0] == (piece.kind == "fake"))
        saw_fake |= any(p.kind == "fake" for p in pieces)
        for u_pole in poles(cam1, cam2, o1.u, o1.v):
            saw_pole = True
            near = epipolar_curve(cam1, cam2, [o1.u], [o1.v], [u_pole - 1e-6, u_pole + 1e-6])
            assert np.all(np.abs(near.v2) > 1e3) and near.depth2[0, 0] * near.depth2[0, 1] < 0
            assert all(not (p.points[0, 0] < u_pole < p.points[-1, 0]) for p in pieces)
    assert saw_fake and saw_pole  # the synthetic cameras exercise both


def test_figure_is_deterministic_and_a_wrong_camera_moves_its_curves(synthetic, tmp_path):
    pair, images = synthetic
    figure = draw_figure4(pair, images, title="synthetic", min_width=600)
    again = draw_figure4(pair, images, title="synthetic", min_width=600)
    assert np.array_equal(figure, again)
    assert figure.shape[1] >= 600
    moved = draw_figure4(
        dataclasses.replace(pair, cameras=(pair.cameras[0], perturbed_camera(pair.cameras[1], "phi", 5e-3))),
        images,
        title="synthetic",
        min_width=600,
    )
    result = compare_images(moved, figure, name="fig")
    assert not result.passed
    assert result.box is not None
    diff = write_diff(tmp_path / "diff.png", moved, figure, result)
    assert read_png8(diff).shape[1] > 2 * figure.shape[1]


def test_comparison_ignores_noise_and_catches_a_one_pixel_shift(synthetic):
    pair, images = synthetic
    figure = draw_figure4(pair, images, title="synthetic", min_width=600)
    rng = np.random.default_rng(0)
    noisy = np.clip(figure.astype(int) + rng.integers(-3, 4, figure.shape), 0, 255).astype(np.uint8)
    assert compare_images(noisy, figure).passed
    for axis in (0, 1):
        shifted = compare_images(np.roll(figure, 1, axis=axis), figure, name="fig4a")
        assert not shifted.passed
        assert "fig4a:" in shifted.message and "differing pixels within" in shifted.message
    cropped = compare_images(figure[:-1], figure, name="fig4a")
    assert not cropped.passed and "size differs" in cropped.message


def test_number_comparison_names_what_moved():
    def report(u):
        observation = {"truth": {"u": 10.0, "v": 5.0}, "detected": {"u": u, "v": 5.0}}
        feature = {
            "id": 3,
            "passed": True,
            "failures": [],
            "cam1": {"observations": [observation]},
            "cam2": {"observations": []},
        }
        return {"scenarios": [{"name": "fig4a", "checks": {"detection": {"passed": True}}, "features": [feature]}]}

    assert compare_numbers(report(10.01), report(10.0)) == []
    (problem,) = compare_numbers(report(10.1), report(10.0))
    assert problem.startswith("fig4a: feature 3: cam1[0] detected u")


def _without_camera2(pair, fid):
    """The pair as if camera 2 did not see feature ``fid`` (no truth, no blob)."""
    truth2 = {k: v for k, v in pair.truth[1].items() if k != fid}
    blobs2 = [d for d in pair.detections[1] if d.feature_id != fid]
    return dataclasses.replace(pair, truth=(pair.truth[0], truth2), detections=(pair.detections[0], blobs2))


def test_top_image_marks_features_camera_2_does_not_see_without_a_curve(synthetic):
    from validate.figure import _curve_points, _top_marks

    pair, images = synthetic
    fid = max(pair.truth[0])  # the last feature camera 1 sees: the others keep their colours
    only1 = _without_camera2(pair, fid)
    assert fid not in _curve_points(only1) and fid in _top_marks(only1, _curve_points(only1))
    # Reference: the same feature unseen by camera 1 too (and dropped), so it is marked nowhere.
    gone = dataclasses.replace(
        only1,
        features=tuple(f for f in pair.features if f.id != fid),
        truth=({k: v for k, v in pair.truth[0].items() if k != fid}, only1.truth[1]),
        detections=([d for d in pair.detections[0] if d.feature_id != fid], only1.detections[1]),
    )
    figure = draw_figure4(only1, images, title="synthetic", min_width=600)
    reference = draw_figure4(gone, images, title="synthetic", min_width=600)
    rows = min(figure.shape[0], reference.shape[0]) - 200  # above the legends, which differ
    differs = np.argwhere(np.any(figure[:rows] != reference[:rows], axis=2))
    assert len(differs), "the feature camera 2 does not see is not marked in the top image"
    scale = int(np.ceil(600 / pair.cameras[0].width))
    o1 = pair.truth[0][fid][0]
    x = scale * (o1.u + 0.5) - 0.5 + 10
    # Only its rectangle and id differ: a small patch around its image-1 point, no curve, no ring.
    assert differs[:, 1].min() >= x - 30 and differs[:, 1].max() <= x + 40
    assert np.ptp(differs[:, 0]) < 50


def test_figure_marks_the_detection_the_checks_associate(synthetic):
    from validate.checks import check_pair, nearest_detection
    from validate.figure import _marked_point

    pair, _ = synthetic
    record = check_pair(pair)
    for feature in record["features"]:
        for camera in (0, 1):
            observations = feature[f"cam{camera + 1}"]["observations"]
            if not observations or observations[0]["detected"] is None:
                continue
            detected = observations[0]["detected"]
            assert _marked_point(pair, camera, feature["id"]) == (detected["u"], detected["v"])
            blobs = [d for d in pair.detections[camera] if d.feature_id == feature["id"]]
            best = nearest_detection(pair.truth[camera][feature["id"]][0], blobs)
            assert (best.u, best.v) == (detected["u"], detected["v"])


def test_each_feature_is_drawn_in_its_marker_colour(synthetic):
    from core.colour import srgb8_from_linear
    from validate.figure import marker_colour

    pair, images = synthetic
    figure = draw_figure4(pair, images, title="synthetic", min_width=600)
    legend = figure[-200:]  # the legend swatches are filled with the feature's colour
    for feature in pair.features:
        if feature.id not in pair.truth[0]:
            continue
        bgr = marker_colour(feature)
        assert bgr == tuple(reversed(srgb8_from_linear(feature.rgb)))
        assert np.sum(np.all(legend == bgr, axis=2)) >= 50, feature.id


def test_fake_structure_is_drawn_only_where_it_continues_a_real_curve(synthetic):
    from validate.figure import FAKE_LENGTH, _fake_continuations, _truncate

    pair, _ = synthetic
    cam1, cam2 = pair.cameras
    low, high = -4.5, cam2.height - 0.5 + 4
    fake_total = drawn_total = 0
    for fid in _stereo_ids(pair):
        o1 = pair.truth[0][fid][0]
        pieces = sample_curve(cam1, cam2, o1.u, o1.v)
        pole_us = poles(cam1, cam2, o1.u, o1.v)
        runs_into, parts = _fake_continuations(pieces, pole_us, low, high)
        assert set(runs_into) <= set(float(u) for u in pole_us)
        fake = [p for p in pieces if p.kind == "fake"]
        fake_total += len(fake)
        drawn_total += len(parts)
        real_ends = [p.points[k] for p in pieces if p.kind == "real" for k in (0, -1)]
        for points, from_end in parts:
            assert any(points is p.points for p in fake)  # a fake piece, never a real one
            junction = points[-1] if from_end else points[0]
            at_real = any(np.abs(junction - end).max() < 1.0 for end in real_ends)
            through_pole = any(abs(junction[0] - u) < cam2.width / 4 for u in runs_into)
            assert at_real or through_pole
            shown = _truncate(points * 4.0, FAKE_LENGTH, from_end=from_end)
            assert np.linalg.norm(np.diff(shown, axis=0), axis=1).sum() <= FAKE_LENGTH + 1e-9
            assert np.allclose(shown[0], (points[-1] if from_end else points[0]) * 4.0)
    assert 1 <= drawn_total <= fake_total
