"""The dense checks (``validate.dense``) on the shipped pairs at the CI size, real POV-Ray renders.

Uses the session's CI run (``ci_run``: ``validate.golden.validate_at_ci_size``, six scenarios at 480 x 180):
checks 1-4 pass with the renderer's cameras, checks 1-3 fail with a wrong camera, check 3
fails on a panorama shifted by one pixel; the dense files fail loudly when missing.
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

import scenes
from core.colour import linear_from_srgb
from core.sidecar import Sidecar
from render import dense as render_dense
from validate import dense, dense_checks, pose_fit
from validate.checks import perturbed_camera
from validate.pipeline import load_pair

pytestmark = pytest.mark.povray


def _scenario(report, name):
    (scenario,) = [s for s in report["scenarios"] if s["name"] == name]
    return scenario


def _scene(report, name):
    record = _scenario(report, name)
    size = record["size"]
    return scenes.load_scenario(record["scenario_file"], width=size["width"], height=size["heights"][0]).scene


def _pair_and_data(ci_run, name):
    out, report = ci_run
    sidecars = [out / path for path in _scenario(report, name)["sidecars"]]
    pair, images = load_pair(sidecars, name=name)
    return pair, dense.load_dense(pair.sidecars, [linear_from_srgb(e) for e in images], _scene(report, name)), sidecars


def test_dense_checks_pass_on_the_shipped_scenarios(ci_run):
    out, report = ci_run
    for scenario in report["scenarios"]:
        checks = scenario["checks"]
        for name in dense.CHECK_NAMES:
            assert checks[name]["passed"], (scenario["name"], name, checks[name])
        assert checks["dense_reprojection"]["worst"] < 1e-6
        assert checks["dense_reprojection"]["count"] == 2 * 480 * 180  # every pixel hits the room
        assert checks["dense_epipolar"]["worst"] < 1e-6 and checks["dense_epipolar"]["count"] > 50_000
        assert checks["dense_photometric"]["count"] > 30_000
        assert checks["dense_markers"]["count"] >= 6
        assert (out / scenario["dense_figure"]).is_file()
        assert scenario["passed"]


@pytest.mark.parametrize("parameter, delta", [("phi", 1e-2), ("theta", 1e-2), ("ty", 0.05)])
def test_checks_1_to_3_fail_on_a_wrong_camera(ci_run, parameter, delta):
    """Camera 2 off in one pose parameter (the right cameras pass: the test above)."""
    pair, data, _ = _pair_and_data(ci_run, "fig4a")
    cam1, cam2 = pair.cameras
    wrong = (cam1, perturbed_camera(cam2, parameter, delta))
    reprojection = dense.check_reprojection(wrong, data)
    assert not reprojection.passed
    assert [c["over_threshold"] == 0 for c in reprojection.extra["cameras"]] == [True, False]  # camera 2 only
    assert not dense.check_epipolar(wrong, data).passed
    photometric = dense.check_photometric(wrong, data).check
    assert not photometric.passed
    # direction 1 -> 2 tests camera 2: its image is sampled where the wrong camera says
    direction = photometric.extra["directions"][0]
    assert direction["misalignment_px"] > direction["threshold_px"] >= dense.DENSE.misalignment_px


def test_check_3_fails_a_wrong_image_by_its_agreement_above_chance(ci_run):
    """Image 2 turned by 180 degrees (a wrong image of the same room): agreement at chance or below."""
    pair, data, _ = _pair_and_data(ci_run, "fig4a")
    linear = list(data.linear)
    linear[1] = np.ascontiguousarray(linear[1][::-1, ::-1])
    result = dense.check_photometric(pair.cameras, dataclasses.replace(data, linear=tuple(linear))).check
    assert not result.passed
    direction = result.extra["directions"][0]
    assert direction["above_chance"] < dense.DENSE.photometric_min_above_chance
    assert not direction["passed"]
    right = dense.check_photometric(pair.cameras, data).check.extra["directions"][0]
    assert right["above_chance"] > 2 * dense.DENSE.photometric_min_above_chance
    assert 0 < right["chance_fraction"] < right["fraction_within"]


@pytest.mark.parametrize("parameter, delta", [("phi", 1e-3), ("tz", 5e-3)])
def test_the_pose_correction_finds_the_motion_a_wrong_camera_causes(ci_run, parameter, delta):
    """Camera 2 off by ``delta``: the fitted correction of camera 2 changes by what undoes it (validate.pose_fit).

    Pose parameters are correlated over a pair (a yaw and a sideways shift move the samples
    alike), so the test is on the samples' motion: the change of the fitted correction moves
    them by ``-J delta`` within 30 % RMS of that motion.
    """
    pair, data, _ = _pair_and_data(ci_run, "fig4a")
    cam1, cam2 = pair.cameras
    wrong_cam = perturbed_camera(cam2, parameter, delta)
    (right,) = pose_fit.estimate_pose(pair.cameras, data, directions=(0,))
    (wrong,) = pose_fit.estimate_pose((cam1, wrong_cam), data, directions=(0,))
    assert wrong["camera"] == "cam2"
    change = np.array([wrong["delta"][k] - right["delta"][k] for k in pose_fit.POSE_FIELDS])
    _, _, u_b, v_b, points = dense_checks.matched_pixels((cam1, wrong_cam), data, 0)
    jacobian, ok = pose_fit.pose_jacobian(wrong_cam, points[::50], u_b[::50], v_b[::50])
    injected = np.zeros(6)
    injected[pose_fit.POSE_FIELDS.index(parameter)] = delta
    undo = -np.einsum("nij,j->ni", jacobian[ok], injected)
    found = np.einsum("nij,j->ni", jacobian[ok], change)
    assert np.sqrt(np.mean(np.sum((found - undo) ** 2, axis=1))) < 0.3 * np.sqrt(np.mean(np.sum(undo**2, axis=1)))
    assert wrong["rms_px"] > right["rms_px"]
    if parameter == "tz":  # tz is the parameter least correlated with the others here
        assert change[5] == pytest.approx(-delta, rel=0.3)


@pytest.mark.parametrize("size", [(160, 96), (128, 64)], ids=["own-size", "128x64"])
def test_check_3_passes_the_right_tiny_render_at_small_sizes(request, tmp_path, size):
    """tiny.toml (no antialiasing) failed check 3 at its own size with nothing wrong (issue #21):
    the threshold now follows the image's own precision (``misalignment_threshold``).

    At its own size the pair is the session's ``rendered_tiny`` (the same render, dense ground
    truth included, which ``main`` finds up to date), copied: validate runs on it, nothing is
    rendered again.
    """
    from pathlib import Path

    from validate.pipeline import main

    width, height = size
    tiny = Path(scenes.__file__).parent / "scenarios" / "tiny.toml"
    reused = size == (160, 96)  # tiny's own size
    if reused:
        shutil.copytree(request.getfixturevalue("rendered_tiny").out, tmp_path, dirs_exist_ok=True)
        rendered = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "tiny").iterdir() if p.name[0] != "."}
    (record,) = main([tiny], tmp_path, width=width, height=height, min_width=width)["scenarios"]
    if reused:  # main rendered nothing again
        assert {name: (tmp_path / "tiny" / name).stat().st_mtime_ns for name in rendered} == rendered
    check = record["checks"]["dense_photometric"]
    assert check["passed"], check
    for direction in check["directions"]:
        assert direction["misalignment_px"] <= direction["threshold_px"]
        assert direction["threshold_px"] > dense.DENSE.misalignment_px  # this image cannot measure 0.06 px
        assert "below what it can resolve" in direction["threshold_reason"]
    assert [p["camera"] for p in check["pose_correction"]] == ["cam2", "cam1"]


@pytest.mark.parametrize("name", ["fig4b", "concentric"])
@pytest.mark.parametrize("axis", [0, 1], ids=["rows", "columns"])
def test_check_3_fails_on_a_render_shifted_by_one_pixel(ci_run, name, axis):
    pair, data, _ = _pair_and_data(ci_run, name)
    assert dense.check_photometric(pair.cameras, data).check.passed
    linear = list(data.linear)
    linear[1] = np.roll(linear[1], 1, axis=axis)
    shifted = dataclasses.replace(data, linear=tuple(linear))
    result = dense.check_photometric(pair.cameras, shifted).check
    assert not result.passed
    direction = result.extra["directions"][0]  # cam1 -> cam2: image 2 sampled where the truth says
    assert 0.8 < direction["misalignment_px"] < 1.5


def test_missing_or_foreign_dense_files_are_named(ci_run, tmp_path):
    pair, data, sidecars = _pair_and_data(ci_run, "fig4a")
    scene = _scene(ci_run[1], "fig4a")
    copy = tmp_path / "fig4a"
    shutil.copytree(sidecars[0].parent, copy)
    images = [np.zeros(t.hit.shape + (3,)) for t in data.truths]
    paths = [copy / p.name for p in sidecars]
    sidecar = json.loads(paths[0].read_text())
    del sidecar["dense"]
    paths[0].write_text(json.dumps(sidecar))
    with pytest.raises(dense.DenseInputError, match=r"cam1\.json: dense: missing"):
        dense.load_dense([Sidecar.load(p) for p in paths], images, scene)
    (copy / "cam2.dense.npz").write_bytes(b"not a zip")
    with pytest.raises(render_dense.DenseError, match=r"cam2\.dense\.npz: <npz>: cannot be read"):
        render_dense.load(copy / "cam2.dense.npz")
    with pytest.raises(render_dense.DenseError, match=r"cam1\.dense\.npz: format: expected 'pushbroom-correspondence'"):
        render_dense.load_correspondence(copy / "cam1.dense.npz")  # a dense file is not a correspondence
