"""Both render modes give the same panorama, and markers land on their projections."""

from __future__ import annotations

import numpy as np
import pytest

import render
from core.sidecar import observe
from render import pipeline, povray
from render.adapters import Quality
from render.single_pass import detector_extent
from render.slits import slit_camera_sdl
from tests.fixtures_render import ENCODING_SCENE, marker_centroid

pytestmark = pytest.mark.povray


def _visible(camera, features):
    return [(f.feature, o.as_dict()) for f in observe(camera, features) for o in f.visible]


def _render_both_modes(work, executable, scenario, antialias: bool):
    """cam1 of ``scenario`` in both modes: ``camera, {mode: (H, W, 3) uint16}``."""
    import scenes

    text = scenes.scene_text(scenario.scene)
    camera = scenario.cameras[0]
    images = {}
    for mode in pipeline.MODES:
        result = pipeline.render_camera(
            text, camera, work / mode, mode=mode, quality=Quality(antialias, 3), executable=executable
        )
        assert isinstance(result, render.CameraRender)  # one result type, whatever the mode
        assert result.settings["mode"] == mode and result.settings["samples_per_pixel"] == (9 if antialias else 1)
        assert result.columns_rendered == camera.width and result.runs >= 1
        images[mode] = result.image
    return camera, images


@pytest.fixture(scope="module")
def both_modes(tmp_path_factory, povray_executable, tiny_scenario):
    """cam1 of the tiny scenario (160 x 96), no antialiasing, in both modes."""
    return _render_both_modes(tmp_path_factory.mktemp("modes"), povray_executable, tiny_scenario, False)


def test_modes_agree_pixelwise(both_modes):
    camera, images = both_modes
    slit, single = images["slits"].astype(np.float64), images["single-pass"].astype(np.float64)
    assert slit.shape == single.shape == (camera.height, camera.width, 3)
    difference = np.abs(slit - single).max(axis=-1) / 257.0  # in 8-bit steps
    assert np.mean(difference <= 2.0) >= 0.998
    assert np.std(slit) > 1000  # a real scene, not a blank image


def test_modes_agree_on_marker_centroids(both_modes, tiny_scenario):
    camera, images = both_modes
    seen = _visible(camera, tiny_scenario.scene.features)
    assert len(seen) >= 3
    for feature, obs in seen:
        a = marker_centroid(images["slits"], feature.marker.rgb, obs["u"], obs["v"])
        b = marker_centroid(images["single-pass"], feature.marker.rgb, obs["u"], obs["v"])
        assert a is not None and b is not None, f"feature {feature.id} not found"
        assert np.hypot(a[0] - b[0], a[1] - b[1]) <= 0.05, (feature.id, a, b)


@pytest.fixture(scope="module")
def both_modes_antialiased(tmp_path_factory, povray_executable, tiny_scenario):
    """cam1 of the tiny scenario (160 x 96), antialiased (the fig4a settings), in both modes."""
    return _render_both_modes(tmp_path_factory.mktemp("modes-aa"), povray_executable, tiny_scenario, True)


def test_antialiased_modes_agree_pixelwise(both_modes_antialiased):
    """With antialiasing on, single pass matches the slits as closely as without it.

    (POV-Ray's own +AM2 in mesh_camera type 3 shared the samples on column boundaries
    between two columns' poses: 84% of pixels within 2/255 here.)
    """
    camera, images = both_modes_antialiased
    slit, single = images["slits"].astype(np.float64), images["single-pass"].astype(np.float64)
    assert slit.shape == single.shape == (camera.height, camera.width, 3)
    difference = np.abs(slit - single).max(axis=-1) / 257.0
    assert np.mean(difference <= 2.0) >= 0.998
    assert np.std(slit) > 1000


def test_antialiased_modes_agree_on_marker_centroids(both_modes_antialiased, tiny_scenario):
    camera, images = both_modes_antialiased
    seen = _visible(camera, tiny_scenario.scene.features)
    assert len(seen) >= 3
    for feature, obs in seen:
        found = {mode: marker_centroid(images[mode], feature.marker.rgb, obs["u"], obs["v"]) for mode in images}
        assert None not in found.values(), f"feature {feature.id} not found: {found}"
        a, b = found["slits"], found["single-pass"]
        assert np.hypot(a[0] - b[0], a[1] - b[1]) <= 0.05, (feature.id, a, b)
        for mode, (u, v) in found.items():
            assert np.hypot(u - obs["u"], v - obs["v"]) <= 0.3, (mode, feature.id, (u, v), obs)


def test_box_average_is_linear_light():
    from render.single_pass import box_average

    black, white = 0, 65535
    pixels = np.array([[[black] * 3, [white] * 3], [[black] * 3, [white] * 3]], dtype=np.uint16)
    mean = box_average(pixels, 2)
    assert mean.shape == (1, 1, 3)
    # half the radiance is sRGB 0.7354, not 0.5 (the average of encoded values)
    assert abs(mean[0, 0, 0] / 65535.0 - 0.7354) < 1e-3
    flat = np.full((6, 9, 3), 30000, dtype=np.uint16)
    assert np.all(np.abs(box_average(flat, 3).astype(int) - 30000) <= 1)


def test_marker_centroids_on_ground_truth(tmp_path, povray_executable, tiny_scenario):
    """Antialiased single pass: every visible marker within 0.3 px of its projection."""
    import scenes

    text = scenes.scene_text(tiny_scenario.scene)
    worst = 0.0
    for index, camera in enumerate(tiny_scenario.cameras):
        image = pipeline.render_camera(
            text,
            camera,
            tmp_path / f"cam{index}",
            mode="single-pass",
            quality=Quality(True, 3),
            executable=povray_executable,
        ).image
        seen = _visible(camera, tiny_scenario.scene.features)
        assert len(seen) >= 3
        for feature, obs in seen:
            found = marker_centroid(image, feature.marker.rgb, obs["u"], obs["v"])
            assert found is not None, f"cam{index + 1}: feature {feature.id} not found"
            error = np.hypot(found[0] - obs["u"], found[1] - obs["v"])
            worst = max(worst, error)
            assert error <= 0.3, (index, feature.id, found, obs)
    assert worst > 0.0


def test_probe_measures_and_caches(tmp_path, povray_executable):
    cache = tmp_path / "probe.json"
    first = render.probe(povray_executable, tmp_path / "probe", cache)
    assert cache.is_file()
    assert first.v_sign in (-1, 1) and first.normal_sign == 1
    (tmp_path / "probe" / "probe.png").unlink()
    second = render.probe(povray_executable, tmp_path / "probe", cache)
    assert second == first
    assert not (tmp_path / "probe" / "probe.png").exists()  # the cached result, no new render


def _synthetic_probe(u_offset, v_offset, v_sign, width=12, height=8):
    """The probe image a POV-Ray with this pixel -> UV map would render (position = UV)."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    v_origin = 0.0 if v_sign > 0 else 1.0
    pixels = np.zeros((height, width, 3))
    pixels[..., 0] = (x + u_offset) / width
    pixels[..., 1] = v_origin + v_sign * (y + v_offset) / height
    return pixels


@pytest.mark.parametrize("u_offset, v_offset, v_sign", [(0.0, 0.0, -1), (0.5, 0.5, -1), (0.5, -0.5, 1)])
def test_probe_fit_recovers_the_pixel_to_uv_map(u_offset, v_offset, v_sign):
    from render.single_pass import _behaviour_from_probe

    pixels = np.round(_synthetic_probe(u_offset, v_offset, v_sign) * 65535) / 65535  # 16-bit PNG
    found = _behaviour_from_probe(pixels, "test")
    assert (found.u_offset, found.v_offset, found.v_sign, found.normal_sign) == (u_offset, v_offset, v_sign, 1)
    y, x = np.mgrid[0:8, 0:12]
    u, v = found.uv(x, y, 12, 8)
    np.testing.assert_allclose(np.stack([u, v], -1), pixels[..., :2], atol=1e-4)


def test_probe_fit_refuses_what_single_pass_cannot_handle():
    from render.single_pass import _behaviour_from_probe

    reversed_rays = np.zeros((8, 12, 3))
    reversed_rays[..., 2] = 1.0  # every ray went backwards, to the blue plane
    with pytest.raises(render.ProbeError, match="against the smooth normals.*--mode slits"):
        _behaviour_from_probe(reversed_rays, "test")
    bent = _synthetic_probe(0.0, 0.0, -1)
    bent[..., 0] = bent[..., 0] ** 2
    with pytest.raises(render.ProbeError, match="not affine"):
        _behaviour_from_probe(bent, "test")


@pytest.mark.parametrize("p_v", [20.0, 27.3])
def test_slit_rays_follow_eq2(tmp_path, povray_executable, p_v):
    """A slit's pixel r looks along f k + (r - p_v) j, also off the detector centre."""
    from pushbroom import LinearPushbroom, PushbroomCamera

    height, f = 48, 40.0
    camera = PushbroomCamera(f=f, height=height, p_v=p_v, trajectory=LinearPushbroom(width=2, velocity=[0.1, 0.0, 0.0]))
    (tmp_path / "scene.inc").write_text(ENCODING_SCENE)
    vectors = render.slit_camera_vectors(*camera.frames(0.0), camera.f, camera.p_v, camera.height)
    (tmp_path / "slit.pov").write_text('#include "scene.inc"\n' + slit_camera_sdl(vectors))
    povray.run(povray_executable, tmp_path, "slit.pov", "slit.png", 1, height, ("-A",), file_gamma="1.0")
    pixels = povray.read_png16(tmp_path / "slit.png")[:, 0].astype(np.float64) / 65535.0
    y_on_plane = pixels[:, 1] * 2 - 1  # ray from the origin along k + (r - p_v)/f j meets z = 1
    r = np.arange(height)
    expected = (r - p_v) / f
    inside = np.abs(expected) < 0.99
    assert np.max(np.abs(y_on_plane[inside] - expected[inside]) * f) < 0.01


def test_single_pass_needs_half_integer_p_v():
    assert detector_extent(96, 47.5) == (-0.5, 95.5)
    top, bottom = detector_extent(96, 60.0)
    assert (top + bottom) / 2 == 60.0 and top <= -0.5 and bottom >= 95.5
    with pytest.raises(render.SinglePassUnsupported, match="p_v.*slits"):
        detector_extent(96, 47.3)
    assert issubclass(render.SinglePassUnsupported, ValueError)


def test_modes_agree_off_centre_principal_point(tmp_path, povray_executable, tiny_scenario):
    """Single pass with p_v off the centre (a taller, cropped image) still matches the slits."""
    import scenes
    from pushbroom import PushbroomCamera, SampledTrajectory

    base = tiny_scenario.cameras[0]
    camera = PushbroomCamera(
        f=base.f * 0.5, height=48, p_v=31.0, trajectory=SampledTrajectory(base.trajectory.column_poses()[40:80])
    )
    text = scenes.scene_text(tiny_scenario.scene)
    images = [
        pipeline.render_camera(
            text, camera, tmp_path / mode, mode=mode, quality=Quality(False), executable=povray_executable
        ).image.astype(np.float64)
        for mode in pipeline.MODES
    ]
    difference = np.abs(images[0] - images[1]).max(axis=-1) / 257.0
    assert np.mean(difference <= 2.0) >= 0.998
    assert np.std(images[0]) > 1000
