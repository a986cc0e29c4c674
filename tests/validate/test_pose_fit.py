"""The pose correction reported with check 3 (``validate.pose_fit``), check 3's image-derived threshold,
and check 6 (each camera's pose fitted to check 5's boundaries, judged; real POV-Ray).

Against independent computations: the pose Jacobian of a linear pushbroom camera in closed
form; the Gauss-Newton fit on a synthetic pair whose image 2 is image 1 moved by a known pose
offset through that Jacobian; the quadrant noise of a tile against the scatter it is defined by.
"""

from __future__ import annotations

import numpy as np
import pytest

from pushbroom import PushbroomCamera
from pushbroom.trajectory import LinearPushbroom
from validate import dense_checks as dc
from validate.pose_fit import cubic, fit_pose, pose_jacobian
from validate.thresholds import DENSE


def _camera(width=200, f=150.0, height=100):
    return PushbroomCamera(f=f, height=height, trajectory=LinearPushbroom(width=width, velocity=[0.02, 0.0, 0.0]))


def test_pose_jacobian_of_a_linear_pushbroom_matches_its_closed_form():
    # Centre (0.02 u, 0, 0), identity orientation: column u = X / 0.02, row v = f Y / Z + p_v.
    # A constant offset moves them by du/dtx = -1 / 0.02, dv/dty = -f / Z, dv/dtz = f Y / Z^2.
    camera = _camera()
    rng = np.random.default_rng(3)
    points = np.stack([rng.uniform(0.5, 3.5, 50), rng.uniform(-1, 1, 50), rng.uniform(3, 8, 50)], axis=1)
    obs = camera.project(points)
    assert np.all(np.bincount(obs.point, minlength=50) == 1)
    u, v = obs.u[np.argsort(obs.point)], obs.v[np.argsort(obs.point)]
    jacobian, ok = pose_jacobian(camera, points, u, v)
    assert ok.all() and jacobian.shape == (50, 2, 6)
    X, Y, Z = points.T
    np.testing.assert_allclose(jacobian[:, 0, 3], -1 / 0.02, rtol=1e-6)
    np.testing.assert_allclose(jacobian[:, 1, 4], -camera.f / Z, rtol=1e-4)
    np.testing.assert_allclose(jacobian[:, 1, 5], camera.f * Y / Z**2, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(jacobian[:, 0, 4:], 0.0, atol=1e-6)  # ty, tz leave the view plane's column


def test_pose_jacobian_names_a_bad_shape():
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\)"):
        pose_jacobian(_camera(), np.zeros((4, 2)), np.zeros(4), np.zeros(4))


def _texture(h=120, w=200, seed=0):
    """A smooth random texture: a sum of sinusoids with periods of 6-40 px."""
    rng = np.random.default_rng(seed)
    rr, cc = np.mgrid[0:h, 0:w].astype(float)
    y = np.full((h, w), 0.5)
    for _ in range(12):
        period, angle, phase = rng.uniform(6, 40), rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi)
        y += 0.03 * np.sin(2 * np.pi * (cc * np.cos(angle) + rr * np.sin(angle)) / period + phase)
    return y


def _pair(delta_true, seed=0):
    rng = np.random.default_rng(seed)
    y_b = _texture(seed=seed)
    h, w = y_b.shape
    rows, cols = (a.ravel() for a in np.mgrid[10 : h - 10, 10 : w - 10])
    u_b, v_b = cols + rng.uniform(-0.5, 0.5, len(cols)), rows + rng.uniform(-0.5, 0.5, len(rows))
    jacobian = rng.normal(size=(len(rows), 2, 6)) * np.array([300.0, 300.0, 300.0, 20.0, 20.0, 20.0])
    moved = np.einsum("nij,j->ni", jacobian, delta_true)
    y_a = np.zeros_like(y_b)
    y_a[rows, cols] = cubic(y_b, u_b + moved[:, 0], v_b + moved[:, 1])[0]
    groups = (rows * 3 // h) * 6 + cols * 6 // w
    return y_a, y_b, rows, cols, u_b, v_b, jacobian, groups


def test_fit_pose_recovers_a_known_offset_and_its_error_covers_it():
    delta_true = np.array([2e-4, -1e-4, 3e-4, 2e-3, -1e-3, 1.5e-3])
    fit = fit_pose(*_pair(delta_true))
    np.testing.assert_allclose(fit["delta"], delta_true, rtol=2e-2, atol=1e-6)
    assert fit["blocks"] == 18 and np.all(np.isfinite(fit["se"]))
    assert np.all(np.abs(fit["delta"] - delta_true) <= 5 * fit["se"] + 1e-7)
    assert fit["rms_px"] > 0.05  # the offset moves the samples by about 0.1 px


def test_fit_pose_of_aligned_images_is_zero():
    fit = fit_pose(*_pair(np.zeros(6)))
    np.testing.assert_allclose(fit["delta"], 0.0, atol=1e-9)
    assert fit["rms_px"] < 1e-6


def test_tile_noise_is_the_scatter_of_its_quadrants():
    # Image a is image b moved by a different known shift in each quadrant of the tile: the
    # noise is that scatter / 2 per axis, a common shift adds nothing.
    y_b = _texture(seed=1)
    h, w = y_b.shape
    rows, cols = (a.ravel() for a in np.mgrid[20:80, 20:120])
    quadrant_shift = {(0, 0): (0.1, 0.0), (0, 1): (-0.1, 0.0), (1, 0): (0.0, 0.1), (1, 1): (0.0, -0.1)}
    common = np.array([0.3, -0.2])
    y_a = np.zeros_like(y_b)
    row0, col0 = np.median(rows), np.median(cols)
    du, dv = np.zeros(len(rows)), np.zeros(len(rows))
    for (lower, right), (a, b) in quadrant_shift.items():
        q = ((rows >= row0) == bool(lower)) & ((cols >= col0) == bool(right))
        du[q], dv[q] = a + common[0], b + common[1]
    y_a[rows, cols] = dc.bilinear(y_b, cols + du, rows + dv)
    noise = dc.tile_noise(y_a, y_b, rows, cols, cols.astype(float), rows.astype(float), (h, w))
    shifts = np.array(list(quadrant_shift.values()))
    expected = np.sqrt(np.sum((shifts - shifts.mean(0)) ** 2) / (2 * 3 * 4))
    assert noise == pytest.approx(expected, rel=0.05)


def test_misalignment_threshold_follows_the_image_only_where_it_cannot_measure_the_fixed_one():
    assert dc.misalignment_threshold(0.01) == (DENSE.misalignment_px, "fixed")
    assert dc.misalignment_threshold(None) == (DENSE.misalignment_px, "fixed")
    threshold, reason = dc.misalignment_threshold(0.1)
    assert threshold == pytest.approx(DENSE.misalignment_noise_factor * 0.1)
    assert "0.100 px" in reason and "0.06 px" in reason


def test_cubic_reproduces_a_cubic_polynomial_and_its_derivatives():
    # Keys' kernel (a = -0.5) reproduces polynomials up to degree 2 exactly; its derivative is
    # checked against the polynomial's own.
    rr, cc = np.mgrid[0:20, 0:30].astype(float)
    image = 0.3 + 0.02 * cc - 0.01 * rr + 0.001 * cc**2 + 0.002 * cc * rr - 0.0005 * rr**2
    rng = np.random.default_rng(5)
    u, v = rng.uniform(1, 26.99, 200), rng.uniform(1, 16.99, 200)
    value, d_u, d_v = cubic(image, u, v)
    np.testing.assert_allclose(
        value, 0.3 + 0.02 * u - 0.01 * v + 0.001 * u**2 + 0.002 * u * v - 0.0005 * v**2, atol=1e-12
    )
    np.testing.assert_allclose(d_u, 0.02 + 0.002 * u + 0.002 * v, atol=1e-12)
    np.testing.assert_allclose(d_v, -0.01 + 0.002 * u - 0.001 * v, atol=1e-12)
    assert np.isnan(cubic(image, np.array([0.5, 27.5, 28.5]), np.array([5.0, 5.0, 5.0]))[0]).tolist() == [
        True,
        False,
        True,
    ]  # support inside up to column W - 1


def test_chance_fraction_of_a_flat_image_is_one_and_of_texture_is_low():
    y = _texture(seed=2)
    h, w = y.shape
    rows, cols = (a.ravel() for a in np.mgrid[10 : h - 10, 10 : w - 10])
    u, v = cols.astype(float), rows.astype(float)
    flat = np.full_like(y, 0.4)
    assert dc.chance_fraction(flat, flat, rows, cols, u, v) == 1.0
    textured = 3 * (y - 0.5) + 0.5  # +-0.3 of contrast: a sample 4 px away rarely agrees within 0.01
    assert dc.chance_fraction(textured, textured, rows, cols, u, v) < 0.2


# --- check 6: each camera's absolute pose, from check 5's boundaries (real POV-Ray) ----------


def _tiny_pair(rendered_tiny):
    """``(sidecars, dense truths, cameras, scene, probe cache)`` of the session's tiny render."""
    from core.sidecar import Sidecar
    from render import dense as render_dense

    sidecars = [Sidecar.load(rendered_tiny.sidecar(c)) for c in ("cam1", "cam2")]
    truths = [render_dense.load(s.path.parent / s.dense.file) for s in sidecars]
    cameras = [s.camera for s in sidecars]
    return sidecars, truths, cameras, rendered_tiny.scenario.scene, rendered_tiny.out / "povray-probe.json"


def _ids_of(sidecar, camera, scene, scratch, probe, mode=None):
    """Camera ``camera``'s id image rendered by ``sidecar``'s adapter in ``scratch`` (not the shared folder).

    ``mode``: the render mode to use instead of the sidecar's (``"slits"``: the slit adapter).
    """
    import dataclasses
    import shutil

    from render.id_render import render_ids

    cache = scratch / "povray-probe.json"
    if probe.is_file() and not cache.is_file():
        shutil.copyfile(probe, cache)
    (scratch / "pair").mkdir(exist_ok=True)
    sidecar = dataclasses.replace(
        sidecar,
        path=scratch / "pair" / sidecar.path.name,
        camera_record=dataclasses.replace(sidecar.camera_record, camera=camera),
        render=sidecar.render if mode is None else dataclasses.replace(sidecar.render, mode=mode),
    )
    return render_ids(sidecar, scene, probe_cache=cache)


@pytest.mark.povray
def test_check_pose_fails_a_camera_2_rendered_at_a_wrong_pose_and_passes_the_right_one(rendered_tiny, tmp_path):
    from validate.checks import perturbed_camera
    from validate.pose_fit import check_pose

    sidecars, truths, cameras, scene, probe = _tiny_pair(rendered_tiny)
    right = check_pose([_ids_of(s, s.camera, scene, tmp_path, probe) for s in sidecars], truths, cameras)
    assert right.passed and right.threshold == DENSE.absolute_px, right
    assert all(c["flips"] <= DENSE.absolute_min_pixels for c in right.extra["cameras"]), right
    # camera 2 rendered turned by theta: its id image's boundaries move; the fit names theta
    theta = 2e-3
    wrong2 = perturbed_camera(cameras[1], "theta", theta)
    wrong = check_pose([_ids_of(sidecars[1], wrong2, scene, tmp_path, probe)], truths[1:], [wrong2])
    (camera,) = wrong.extra["cameras"]
    assert not wrong.passed and "theta" in camera["reason"], camera
    assert camera["rms_px"] > DENSE.absolute_px and camera["z"] >= DENSE.pose_min_z
    assert 0.5 * theta < camera["delta"]["theta"] < 1.5 * theta, camera["delta"]


@pytest.mark.povray
def test_check_pose_in_slit_mode_passes_the_right_cameras_and_fails_a_turned_one(rendered_tiny, tmp_path):
    # slit mode has its own ray code path (render/slits.py): its id images go through the same check 6
    from validate.checks import perturbed_camera
    from validate.pose_fit import check_pose

    sidecars, truths, cameras, scene, probe = _tiny_pair(rendered_tiny)
    ids = [_ids_of(s, s.camera, scene, tmp_path, probe, "slits") for s in sidecars]
    assert all(i.mode == "slits" for i in ids)
    right = check_pose(ids, truths, cameras)
    assert right.passed, right
    theta = 2e-3
    wrong2 = perturbed_camera(cameras[1], "theta", theta)
    wrong = check_pose([_ids_of(sidecars[1], wrong2, scene, tmp_path, probe, "slits")], truths[1:], [wrong2])
    (camera,) = wrong.extra["cameras"]
    assert not wrong.passed and "theta" in camera["reason"], camera
    assert 0.5 * theta < camera["delta"]["theta"] < 1.5 * theta, camera["delta"]


@pytest.mark.povray
def test_dense_sensitivity_gives_the_first_failing_delta_of_checks_3_5_and_6(rendered_tiny, tmp_path):
    """``validate.dense_sensitivity`` on a copy of the tiny render (on disk: nothing rendered but id images)."""
    import json
    import shutil

    from validate import dense_sensitivity

    shutil.copytree(rendered_tiny.folder, tmp_path / rendered_tiny.folder.name)
    probe = rendered_tiny.out / "povray-probe.json"
    if probe.is_file():
        shutil.copyfile(probe, tmp_path / "povray-probe.json")
    result = dense_sensitivity.measure(
        [rendered_tiny.scenario.path], tmp_path, parameters=("theta",), angle_range=(1e-3, 7e-2)
    )
    (record,) = result["scenarios"]
    assert record["columns"] == ["dense_photometric", "dense_absolute", "dense_pose"]
    assert not record["baseline"]["dense_absolute_fails"] and not record["baseline"]["dense_pose_fails"]
    theta = record["parameters"]["theta"]
    first = theta["first_failing"]
    assert all(first[c] is not None for c in record["columns"]), theta["tried"]
    assert first["dense_absolute"] <= first["dense_pose"]  # check 6 needs a significant fit of check 5's flips
    at = next(t for t in theta["tried"] if t["delta"] == first["dense_pose"])
    assert at["plus"]["dense_pose_delta"]["theta"] > 0 > at["minus"]["dense_pose_delta"]["theta"]
    assert json.loads((tmp_path / "dense-sensitivity.json").read_text()) == json.loads(json.dumps(result))
    table = (tmp_path / "dense-sensitivity.md").read_text()
    (line,) = [row for row in table.splitlines() if row.startswith("| `theta` | ")]
    assert [cell.lstrip("<=") for cell in line[len("| `theta` | ") : -len(" rad |")].split(" / ")] == [
        f"{first[c]:g}" for c in record["columns"]
    ], line


def test_tukey_weights_down_weight_outliers_and_are_zero_with_nothing_good():
    residual = np.array([0.1, -0.2, 0.15, 30.0, np.nan])
    good = np.array([True, True, True, True, False])
    weights = dc.tukey_weights(residual, good)
    assert weights[3] == 0 and weights[4] == 0 and np.all((weights[:3] > 0.9) & (weights[:3] <= 1))
    with np.errstate(all="raise"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no "Mean of empty slice"
            assert np.array_equal(dc.tukey_weights(residual, np.zeros(5, bool)), np.zeros(5))
