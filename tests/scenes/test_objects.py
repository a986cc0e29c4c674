"""The scene text declares its objects for ``trace()``, and rendering is unchanged by it."""

from __future__ import annotations

import re

import numpy as np
import pytest

import scenes
from render import pipeline
from render.adapters import Quality
from scenes import SCENARIOS_DIR, load_scenario

TINY = load_scenario(SCENARIOS_DIR / "tiny.toml")
FIG4A_PATH, MULTISCALE_PATH = SCENARIOS_DIR / "fig4a.toml", SCENARIOS_DIR / "stereo" / "fig4a-multiscale.toml"
FIG4A = load_scenario(SCENARIOS_DIR / "fig4a.toml", width=96, height=40)
MULTISCALE = load_scenario(SCENARIOS_DIR / "stereo" / "fig4a-multiscale.toml", width=96, height=40)

_DECLARED = re.compile(r"#declare (\w+) = (.*?)\nobject \{ \1 \}", re.DOTALL)


def inline_text(text: str) -> str:
    """The scene text as it was before named objects: each object written in place, no table."""
    head, marker, _ = text.partition("// named objects for trace()")
    assert marker, "the scene text ends with the object table"
    return _DECLARED.sub(lambda m: m.group(2), head)


@pytest.mark.parametrize("scenario", [TINY, FIG4A, MULTISCALE], ids=lambda s: s.name)
def test_lights_and_glossy_objects_of_the_model_are_those_of_the_text(scenario):
    """The scene model's lights and highlights (what the dense photometric check uses) are what POV-Ray reads."""
    text = scenes.scene_text(scenario.scene)
    lights = [[float(c) for c in m.split(",")] for m in re.findall(r"light_source\s*\{\s*<([^>]*)>", text)]
    assert len(lights) >= 1
    np.testing.assert_array_equal(scenes.scene_lights(scenario.scene), np.array(lights))
    highlight = re.compile(r"\b(specular|phong)\s+([0-9.eE+-]+)")
    glossy = {name for name, body in _DECLARED.findall(text) if any(float(v) > 0 for _, v in highlight.findall(body))}
    assert glossy and {o.identifier for o in scenes.scene_objects(scenario.scene) if o.glossy} == glossy
    assert scenes.has_object_table(scenario.scene)


@pytest.mark.parametrize("scenario", [TINY, FIG4A, MULTISCALE], ids=lambda s: s.name)
def test_every_object_is_named_and_in_the_table(scenario):
    text = scenes.scene_text(scenario.scene)
    table = scenes.scene_objects(scenario.scene)
    declared = _DECLARED.findall(text)
    assert [name for name, _ in declared] == [o.identifier for o in table]
    # every object of the scene is declared: no box / sphere / cylinder outside a declaration
    rest = _DECLARED.sub("", text.partition("// named objects for trace()")[0])
    assert not re.search(r"^(box|sphere|cylinder|object) \{", rest, re.M), rest
    ids = [o.id for o in table]
    assert ids == [-(n + 1) for n in range(len(ids) - len(scenario.scene.features))] + [
        f.id for f in scenario.scene.features
    ]
    assert f"#declare Pushbroom_object_ids = array[{len(ids)}] {{ {', '.join(map(str, ids))} }}" in text
    assert text.count("object { ") == 2 * len(table)  # one instance, one member of the union


@pytest.mark.povray
@pytest.mark.parametrize("scenario", [TINY, FIG4A], ids=lambda s: s.name)
def test_named_objects_render_byte_identical(tmp_path, povray_executable, scenario):
    """The same camera rendered from the scene text and from its inline form: identical pixels."""
    text = scenes.scene_text(scenario.scene)
    camera = scenario.cameras[0]
    images = []
    for name, version in (("named", text), ("inline", inline_text(text))):
        image = pipeline.render_camera(
            version,
            camera,
            tmp_path / name,
            mode="single-pass",
            quality=Quality(True, 2),
            executable=povray_executable,
        ).image
        images.append(image)
    assert images[0].std() > 0
    np.testing.assert_array_equal(images[0], images[1])


def test_multiscale_surfaces_change_only_the_rooms_own_textures():
    """``surfaces = "multiscale"``: the same objects, lights and props; floor, ceiling and walls matte noise."""
    patterns, multiscale = scenes.scene_text(FIG4A.scene), scenes.scene_text(MULTISCALE.scene)
    bodies = [dict(_DECLARED.findall(text)) for text in (patterns, multiscale)]
    assert list(bodies[0]) == list(bodies[1])
    for name in bodies[0]:
        changed = bodies[0][name] != bodies[1][name]
        assert changed == (name in {identifier for identifier, _ in scenes.room.ROOM_OBJECTS}), name
        if changed:
            assert "granite" in bodies[1][name] and "checker" not in bodies[1][name]
            assert "specular" not in bodies[1][name]
    assert scenes.scene_lights(FIG4A.scene).tolist() == scenes.scene_lights(MULTISCALE.scene).tolist()


@pytest.mark.povray
def test_multiscale_surfaces_have_texture_where_the_checker_is_flat(tmp_path, povray_executable):
    """Rendered: the multiscale room leaves far fewer textureless matching windows than Fig. 4's checker."""
    from core.colour import linear_from_srgb
    from stereo.cost import window_std
    from stereo.tolerances import MATCHER

    flat = {}
    for scenario in (load_scenario(path, width=200, height=75) for path in (FIG4A_PATH, MULTISCALE_PATH)):
        image = pipeline.render_camera(
            scenes.scene_text(scenario.scene),
            scenario.cameras[0],
            tmp_path / scenario.name,
            mode="single-pass",
            quality=Quality(True, 2),
            executable=povray_executable,
        ).image
        linear = linear_from_srgb(image[..., :3] / float(np.iinfo(image.dtype).max))
        gray = (linear @ np.array([0.2126, 0.7152, 0.0722])).astype(np.float32)
        flat[scenario.name] = float((window_std(gray, 5) < MATCHER.flat_std).mean())
    assert flat["fig4a"] > 0.01 and flat["fig4a-multiscale"] <= 0.2 * flat["fig4a"], flat
