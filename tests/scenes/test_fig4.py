"""The Figure 4 scenarios: motion classes, features seen by both cameras, the singular curve."""

from __future__ import annotations

import numpy as np
import pytest

import pushbroom
import scenes
from pushbroom import POSE_FIELDS
from pushbroom.epipolar import epipolar_curve
from scenes import SCENARIOS_DIR, load_scenario, sighting

FIG4A = load_scenario(SCENARIOS_DIR / "fig4a.toml")
FIG4B = load_scenario(SCENARIOS_DIR / "fig4b.toml")


def _occluders(scenario):
    return scenes.GENERATORS[scenario.scene.generator].occluders(scenario.scene.seed, dict(scenario.scene.params))


def test_fig4a_varies_all_six_pose_parameters_smoothly():
    for camera in FIG4A.cameras:
        assert type(camera.trajectory) is pushbroom.General6DOF
        poses = camera.trajectory.column_poses()
        assert np.all(np.ptp(poses, axis=0) > 0.05), dict(zip(POSE_FIELDS, np.ptp(poses, axis=0), strict=True))
        # smooth: second differences tiny against the range of each parameter
        assert np.all(np.abs(np.diff(poses, 2, axis=0)).max(axis=0) < 1e-3 * np.ptp(poses, axis=0))


def test_fig4b_is_5dof_with_zero_psi():
    for camera in FIG4B.cameras:
        assert type(camera.trajectory) is pushbroom.VerticalViewPlane
        poses = camera.trajectory.column_poses()
        assert np.all(poses[:, 2] == 0.0)
        assert np.all(np.ptp(poses[:, [0, 1, 3, 4, 5]], axis=0) > 0.05)


@pytest.mark.parametrize("scenario", [FIG4A, FIG4B], ids=lambda s: s.name)
def test_every_feature_seen_once_by_both_cameras_away_from_the_border(scenario):
    assert 6 <= len(scenario.scene.features) <= 10
    assert scenario.not_seen == {"cam1": (), "cam2": ()}
    points = np.array([f.position for f in scenario.scene.features])
    for camera in scenario.cameras:
        obs = camera.project(points, samples_per_column=8)
        visible = obs.visible
        assert np.array_equal(np.sort(obs.point[visible]), np.arange(len(points)))  # once each
        u, v = obs.u[visible], obs.v[visible]
        assert np.all((u > 0.02 * camera.width) & (u < 0.98 * camera.width))
        assert np.all((v > 0.02 * camera.height) & (v < 0.98 * camera.height))
        for feature in scenario.scene.features:
            look = sighting(camera, feature, scenario.scene.features, _occluders(scenario))
            assert look.seen and look.problem is None
            du, dv = look.footprint
            assert 2.5 <= min(du, dv) and max(du, dv) <= 12.0  # findable, compact


def test_fig4_features_keep_apart_in_both_images():
    for scenario in (FIG4A, FIG4B):
        points = np.array([f.position for f in scenario.scene.features])
        for camera in scenario.cameras:
            obs = camera.project(points, samples_per_column=4)
            uv = np.stack([obs.u[obs.visible], obs.v[obs.visible]], axis=1)
            gaps = np.linalg.norm(uv[:, None] - uv[None], axis=-1) + np.eye(len(uv)) * 1e9
            assert gaps.min() > 15.0


def _curve_of(scenario, feature_id):
    cam1, cam2 = scenario.cameras
    feature = next(f for f in scenario.scene.features if f.id == feature_id)
    o1 = cam1.project(feature.position[None], samples_per_column=4)
    o2 = cam2.project(feature.position[None], samples_per_column=4)
    u1, v1 = o1.u[o1.visible], o1.v[o1.visible]
    u2_true, v2_true = o2.u[o2.visible][0], o2.v[o2.visible][0]
    u2 = np.arange(cam2.width, dtype=np.float64)
    return epipolar_curve(cam1, cam2, u1, v1, u2), u2_true, v2_true


def test_fig4b_feature_3_curve_has_a_pole_inside_image_2_and_a_real_match():
    """Footnote 3: the curve is singular (z_k2 changes sign with z_k1 > 0) within the image."""
    curve, u2_true, v2_true = _curve_of(FIG4B, 3)
    depth1, depth2 = curve.depth1[0], curve.depth2[0]
    flips = np.flatnonzero((np.sign(depth2[1:]) != np.sign(depth2[:-1])) & (depth1[1:] > 0) & (depth1[:-1] > 0))
    assert len(flips) >= 1
    pole = flips[0]
    assert 0 < pole < curve.u2.size - 2
    # v2 runs off the detector on both sides of the pole (a singularity, not a tangency)
    assert not curve.on_detector[0, pole] or not curve.on_detector[0, pole + 1]
    # the true match is on the real part, and the curve passes through it
    k = int(round(u2_true))
    assert not curve.fake[0, k] and curve.drawable[0, k]
    residual = np.interp(u2_true, curve.u2, curve.v2[0]) - v2_true
    assert abs(residual) < 0.05
    # on the far side of the pole the curve is fake, behind camera 2
    side = slice(0, pole + 1) if pole < u2_true else slice(pole + 1, None)
    assert np.all(curve.behind2[0, side][np.abs(np.arange(curve.u2.size)[side] - pole) < 20])


def test_fig4b_has_a_curve_without_a_pole_in_the_image():
    """Not every curve is singular in the image (as in the paper, feature 3 is the example)."""
    poles = []
    for feature in FIG4B.scene.features:
        curve, _, _ = _curve_of(FIG4B, feature.id)
        d2 = curve.depth2[0]
        poles.append(bool(np.any(np.sign(d2[1:]) != np.sign(d2[:-1]))))
    assert not all(poles) and any(poles)
