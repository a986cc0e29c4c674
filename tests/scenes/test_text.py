"""Scene text: pure and deterministic, markers exact and distinct, environment unsaturated."""

from __future__ import annotations

import colorsys
import itertools
import re
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest

import scenes
from core.colour import linear_from_srgb, srgb8_from_linear, srgb_from_linear
from scenes import PALETTE, SCENARIOS_DIR, load_scenario, scene_text
from scenes.markers import hsv_saturation
from scenes.room import MAX_SATURATION

TINY = load_scenario(SCENARIOS_DIR / "tiny.toml")
FIG4 = [load_scenario(SCENARIOS_DIR / f"{name}.toml") for name in ("fig4a", "fig4b")]
_RGB = re.compile(r"rgb\s*<\s*([-0-9.e]+)\s*,\s*([-0-9.e]+)\s*,\s*([-0-9.e]+)\s*>")


def test_same_seed_same_text_different_seed_different_text():
    assert scene_text(TINY.scene) == scene_text(replace(TINY.scene))
    other = replace(TINY.scene, seed=TINY.scene.seed + 1)
    assert scene_text(other) != scene_text(TINY.scene)
    assert scenes.environment_text(other) != scenes.environment_text(TINY.scene)


def test_text_has_no_camera_and_sets_linear_gamma():
    text = scene_text(TINY.scene)
    assert "camera" not in text
    assert "assumed_gamma 1.0" in text
    assert text.count("light_source") >= 2


def test_markers_are_written_exactly():
    text = scenes.markers_text(FIG4[1].scene)
    spheres = re.findall(r"sphere \{ <([^>]*)>, ([^ ]*)  // feature (\d+)", text)
    assert len(spheres) == len(FIG4[1].scene.features)
    for (centre, radius, fid), feature in zip(spheres, FIG4[1].scene.features, strict=True):
        assert int(fid) == feature.id
        assert [float(c) for c in centre.split(",")] == feature.position.tolist()  # bit-exact repr
        assert float(radius) == feature.marker.radius
    assert text.count("emission 1 ambient 0 diffuse 0 specular 0") == len(spheres)
    assert text.count("no_shadow no_reflection") == len(spheres)


def _hue(srgb8):
    return 360.0 * colorsys.rgb_to_hsv(*(np.array(srgb8) / 255.0))[0]


def test_palette_hues_distinct_and_fully_saturated():
    hues = [_hue(m.srgb8) for m in PALETTE]
    gaps = [min(abs(a - b), 360 - abs(a - b)) for a, b in itertools.combinations(hues, 2)]
    assert min(gaps) >= 360 / len(PALETTE) - 0.5
    assert np.all(hsv_saturation(np.array([m.srgb8 for m in PALETTE], float)) == 1.0)
    assert all(max(m.srgb8) == 255 for m in PALETTE)


def test_neighbouring_palette_entries_have_far_apart_hues():
    # Feature n gets PALETTE[n] and Figure 4 draws it in that colour: neighbouring ids
    # (1, 2, ...) must not get neighbouring hues, and a small scene's features the most
    # distinct ones.
    hues = [_hue(m.srgb8) for m in PALETTE]

    def gap(a, b):
        return min(abs(a - b), 360 - abs(a - b))

    assert sorted(round(h) for h in hues) == list(range(0, 360, 30))
    assert min(gap(a, b) for a, b in itertools.pairwise(hues)) >= 60 - 0.5
    assert min(gap(a, b) for a, b in itertools.pairwise(hues[:10])) >= 90 - 0.5
    assert min(gap(a, b) for a, b in itertools.combinations(hues[:6], 2)) >= 60 - 0.5


@pytest.mark.parametrize("scenario", [TINY] + FIG4, ids=lambda s: s.name)
def test_feature_markers_use_distinct_palette_entries(scenario):
    srgb = [f.marker.srgb8 for f in scenario.scene.features]
    assert len(set(srgb)) == len(srgb)
    for feature in scenario.scene.features:
        m = feature.marker
        assert srgb8_from_linear(m.rgb) == m.srgb8  # what POV-Ray stores for the pigment
        np.testing.assert_allclose(linear_from_srgb(np.array(m.srgb8) / 255.0), m.rgb, atol=1e-12)


def test_srgb_transfer_function_matches_its_definition():
    x = np.array([0.0, 0.002, 0.0031308, 0.18, 0.5, 1.0])
    expected = [
        0.0,
        12.92 * 0.002,
        12.92 * 0.0031308,
        1.055 * 0.18 ** (1 / 2.4) - 0.055,
        1.055 * 0.5 ** (1 / 2.4) - 0.055,
        1.0,
    ]
    np.testing.assert_allclose(srgb_from_linear(x), expected, atol=1e-6)
    np.testing.assert_allclose(linear_from_srgb(srgb_from_linear(x)), x, atol=1e-12)


@pytest.mark.parametrize("scenario", [TINY] + FIG4, ids=lambda s: s.name)
def test_environment_colours_have_low_saturation(scenario):
    colours = np.array([[float(c) for c in m] for m in _RGB.findall(scenes.environment_text(scenario.scene))])
    assert len(colours) >= 15
    bright = colours[colours.max(axis=1) > 0]  # the black background has no hue
    assert np.all(hsv_saturation(bright) < MAX_SATURATION)
    # stored (sRGB) values are even less saturated: the transfer function is concave
    assert np.all(hsv_saturation(srgb_from_linear(bright)) <= hsv_saturation(bright) + 1e-12)


@pytest.mark.povray
def test_rendered_view_shows_exact_marker_colours_on_an_unsaturated_room(tmp_path):
    """A perspective view (CONVENTIONS.md camera vectors) of the tiny scene, rendered for real."""
    width, height, f = 200, 120, 100.0
    camera_text = (
        f"camera {{ perspective location <0, 0, -1> direction <0, 0, 1> "
        f"up <0, {-height / f}, 0> right <{width / f}, 0, 0> }}\n"
    )
    (tmp_path / "view.pov").write_text(scene_text(TINY.scene) + camera_text)
    subprocess.run(
        [shutil.which("povray"), f"+W{width}", f"+H{height}", "-D", "-A", "+FN8", "+Iview.pov", "+Oview.png"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    import cv2

    rgb = cv2.imread(str(tmp_path / "view.png"), cv2.IMREAD_COLOR)[..., ::-1].reshape(-1, 3)
    saturation = hsv_saturation(rgb.astype(float))
    marker_colours = {f.marker.srgb8 for f in TINY.scene.features}
    is_marker = np.array([tuple(c) in marker_colours for c in rgb.tolist()])
    assert is_marker.sum() >= 3 * 2  # several markers in view, each a few pixels
    seen = {tuple(c) for c in rgb[is_marker].tolist()}
    assert len(seen) >= 3
    # without antialiasing every pixel is either a marker's exact colour or unsaturated room
    assert np.all(saturation[~is_marker] < MAX_SATURATION)
