"""Markers that do not collide with the scene (#22 part 4), on a small scene written for it, real POV-Ray.

The scene: a grey floor and wall, a saturated red block (palette hue 0, the first feature's
default colour) and a glass pane in front of feature 2.

- ``hues = "auto"``: the marker-free probe finds the red, the chosen hues keep clear of it, the
  sidecars record them and validation passes; the same scenario with the palette's fixed
  hues fails ``unexpected_detections`` on the red block;
- the report names that stray blob: camera, place (where the block projects), the scene's
  colour and a palette hue that would not collide;
- the probe is kept in ``hues.json``: a new process renders no probe again and gets the same hues,
  a named hue or a feature more is chosen again from it without a probe; a damaged one is not
  used; without the sandbox the probe is refused by name unless asked;
- feature_count with ``hues = "auto"``: placed first, then coloured clear of the red;
- ``render --preview``: feature 2, behind the glass, is occluded (the hit on the pane's face),
  features 1 and 3 are visible, in both cameras; the table is printed and the PNG written.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import render
import render.__main__
import scenes
import validate
from core.sidecar import Sidecar
from render import hue_choice, preview
from scenes.hues import MARGIN_DEG, hue_distance

pytestmark = pytest.mark.povray

#: Centimetres, +Y up. The block's front face is z = 10, its centre (-50, 25); the pane's front face z = -40.
SCENE = """#version 3.7;
global_settings { assumed_gamma 1.0 }
camera { location <0, 60, -160> look_at <0, 20, 0> angle 50 }
light_source { <100, 300, -200> rgb 1 }
plane { y, 0 pigment { checker rgb 0.25 rgb 0.6 scale 20 } }
plane { z, 80 pigment { rgb 0.45 } }
box { <-70, 0, 10>, <-30, 50, 40> pigment { rgb <1, 0, 0> } finish { emission 1 diffuse 0 } }
box { <20, 0, -40>, <70, 60, -38> pigment { rgbf <1, 1, 1, 0.95> } interior { ior 1.5 } }
"""


def _scenario(folder: Path, name: str, hues: str) -> Path:
    (folder / "scene").mkdir(exist_ok=True)
    (folder / "scene" / "red.pov").write_text(SCENE)
    features = "".join(
        f"[[scene.features]]\nid = {n}\nposition = {list(p)}\n"
        for n, p in ((1, (-10.0, 30.0, 0.0)), (2, (45.0, 30.0, 0.0)), (3, (10.0, 10.0, -30.0)))
    )
    cameras = "".join(
        f"""[cameras.{cam}]
f = 80.0
height = 64
[cameras.{cam}.trajectory]
class = "around_scene_camera"
travel = 1.8
look = {look}
"""
        for cam, look in (("cam1", 0.05), ("cam2", -0.05))
    )
    path = folder / f"{name}.toml"
    path.write_text(f"""width = 96
[render]
antialias = false
mode = "single-pass"
[scene]
file = "scene/red.pov"
metres_per_unit = 0.01
up = "+y"
marker_radius = 4.0
dense = false
{hues}
{features}{cameras}""")
    return path


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    """The scenarios validated once: (folder, report, auto path, fixed path); "default" gives no ``hues``."""
    folder = tmp_path_factory.mktemp("hues")
    auto, fixed = _scenario(folder, "auto", 'hues = "auto"'), _scenario(folder, "fixed", 'hues = "palette"')
    report = validate.main([auto, fixed, _scenario(folder, "default", "")], folder / "out", min_width=96)
    return folder, {s["name"]: s for s in report["scenarios"]}, auto, fixed


def test_automatic_hues_avoid_the_red_block_and_validation_passes_where_fixed_hues_fail(validated):
    folder, records, _, _ = validated
    kept = json.loads((folder / "out" / "auto" / "hues.json").read_text())
    histogram = np.array(kept["histogram"])
    assert histogram[0] > 100 and histogram[1:].sum() == 0  # the block, seen by the probe; nothing else saturated
    chosen = kept["choice"]["hues"]
    assert kept["features"] == [1, 2, 3] and kept["choice"]["collisions"] == [0, 0, 0]
    assert all(hue_distance(h, 0.0) > 20 + MARGIN_DEG for h in chosen)
    for cam in ("cam1", "cam2"):  # the sidecars carry the chosen colours, which validate detects
        sidecar = Sidecar.load(folder / "out" / "auto" / f"{cam}.json")
        assert [f.marker.hue for f in sidecar.features] == chosen
    assert records["auto"]["passed"], {n: c for n, c in records["auto"]["checks"].items() if not c["passed"]}
    assert not records["auto"]["unexpected_detections"]
    # the palette's fixed hues: feature 1 is red, and the block is found as a second feature 1
    fixed = Sidecar.load(folder / "out" / "fixed" / "cam1.json")
    assert fixed.features[0].marker.hue == 0.0
    failed = [n for n, c in records["fixed"]["checks"].items() if not c["passed"]]
    assert failed == ["unexpected_detections"]


def test_a_scene_file_whose_features_name_no_hue_gets_hues_chosen_by_default(validated):
    """No ``hues`` in the scenario (#22, "markers that pick themselves"): the features' hues are chosen
    from the marker-free render as with ``hues = "auto"``, clear of the red block, and validation passes;
    ``hues = "palette"`` is the old default, which fails on the block (above)."""
    folder, records, _, _ = validated
    kept = json.loads((folder / "out" / "default" / "hues.json").read_text())
    auto = json.loads((folder / "out" / "auto" / "hues.json").read_text())
    assert kept["choice"] == auto["choice"] and kept["features"] == [1, 2, 3]
    assert all(hue_distance(h, 0.0) > 20 + MARGIN_DEG for h in kept["choice"]["hues"])
    sidecar = Sidecar.load(folder / "out" / "default" / "cam1.json")
    assert [f.marker.hue for f in sidecar.features] == kept["choice"]["hues"]
    assert records["default"]["passed"] and not records["default"]["unexpected_detections"]


def test_the_report_names_the_stray_blob_its_colour_and_a_hue_that_would_not_collide(validated):
    folder, records, _, fixed = validated
    strays = records["fixed"]["unexpected_detections"]
    assert sorted(b["camera"] for b in strays) == ["cam1", "cam2"]
    scenario = scenes.load_scenario(fixed)
    block = np.array([-0.5, -0.25, 0.1])  # the block's front face centre, world metres (+Y down)
    for blob in strays:
        camera = scenario.cameras[scenario.CAMERA_NAMES.index(blob["camera"])]
        obs = camera.project(block[None])
        u, v = obs.u[obs.visible][0], obs.v[obs.visible][0]
        assert blob["id"] == 1 and np.hypot(blob["u"] - u, blob["v"] - v) < 4.0, (blob, u, v)
        assert blob["colour_srgb8"] == [255, 0, 0] and blob["colour_hue_deg"] == 0.0
        assert blob["colour_saturation"] == 1.0
        assert hue_distance(blob["suggested_hue"], 0.0) >= 90 and blob["suggested_hue"] not in (180.0, 60.0)
    text = (folder / "out" / "report.md").read_text()
    assert "- cam1, feature 1's colour at (" in text and "sRGB (255, 0, 0) (hue 0 degrees" in text
    assert f"a hue that would not: {strays[0]['suggested_hue']:g}" in text and 'hues = "auto"' in text


def test_the_choice_is_kept_and_a_new_process_renders_no_probe(validated, monkeypatch):
    folder, _, auto, _ = validated
    monkeypatch.setattr(hue_choice, "_PROBED", {})  # as a new process
    monkeypatch.setattr(hue_choice, "_CHOSEN", {})

    def no_probe(*args, **kwargs):
        raise AssertionError("the hue probe was rendered again")

    monkeypatch.setattr(hue_choice, "probe", no_probe)
    again = render.render_scenario(auto, folder / "out")
    assert not any(c.rendered for c in again.cameras)  # up to date: the same hues, so the same sidecars
    kept = json.loads((folder / "out" / "auto" / "hues.json").read_text())["choice"]["hues"]
    assert [f.marker.hue for f in Sidecar.load(folder / "out" / "auto" / "cam1.json").features] == kept
    # the probe's key is the marker-free scene's: naming a hue, or adding a feature that names
    # none, chooses again from the kept histogram (no probe), and keeps that choice in the file
    copy = folder / "elsewhere"
    copy.mkdir()
    (copy / hue_choice.FILE_NAME).write_bytes((folder / "out" / "auto" / hue_choice.FILE_NAME).read_bytes())
    named = auto.with_name("auto_named.toml")
    named.write_text(auto.read_text().replace("id = 3\n", "id = 3\nhue = 210\n"))
    chosen = hue_choice.apply(scenes.load_scenario(named), copy).scene.features
    assert chosen[2].marker.hue == 210.0 and all(hue_distance(f.marker.hue, 0.0) > 20 for f in chosen)
    assert json.loads((copy / hue_choice.FILE_NAME).read_text())["features"] == [1, 2]
    more = auto.with_name("auto_more.toml")
    fourth = "[[scene.features]]\nid = 4\nposition = [-20.0, 10.0, -30.0]\n"
    more.write_text(auto.read_text().replace("[cameras.cam1]", fourth + "[cameras.cam1]", 1))
    chosen = hue_choice.apply(scenes.load_scenario(more), copy).scene.features
    hues = [f.marker.hue for f in chosen]
    assert len(set(hues)) == 4 and all(hue_distance(h, 0.0) > 20 + MARGIN_DEG for h in hues)
    kept = json.loads((copy / hue_choice.FILE_NAME).read_text())
    assert kept["features"] == [1, 2, 3, 4] and kept["choice"]["hues"] == hues


def test_preview_marks_the_feature_behind_glass_occluded_and_writes_its_picture(validated, capsys):
    folder, _, auto, _ = validated
    out = folder / "preview"
    status = render.__main__.main(["--preview", str(auto), "--out", str(out)])
    assert status == 0
    printed = capsys.readouterr().out
    assert "where each feature lands" in printed and "occluded" in printed
    picture = out / "auto" / preview.FILE_NAME
    image, _ = render.read_image(picture)
    assert image.shape[1] >= 2 * preview.PANEL_WIDTH and image.shape[0] > 64
    spots, _, placed = preview.preview(scenes.load_scenario(auto), out)
    seen = {(s.camera, s.feature_id): s for s in spots}
    assert len(seen) == 6 == len(spots)  # each feature once in each camera
    for cam, camera in zip(placed.CAMERA_NAMES, placed.cameras, strict=True):
        assert seen[(cam, 1)].status == "visible" and seen[(cam, 3)].status == "visible"
        behind = seen[(cam, 2)]
        assert behind.status == "occluded" and "-0.400) m" in behind.why  # the pane's face, z = -40 cm
        feature = placed.scene.features[1]
        obs = camera.project(np.asarray(feature.position)[None])
        assert np.hypot(behind.u - obs.u[obs.visible][0], behind.v - obs.v[obs.visible][0]) < 1e-9
        assert f"{behind.u:.1f}" in printed


def test_a_damaged_or_other_keyed_choice_file_is_not_used(tmp_path, caplog):
    path = tmp_path / hue_choice.FILE_NAME
    path.write_text('{"format": "pushbroom-hue-choice", "version": 1, "key": "abc", "histogram": [1, 2]')
    assert hue_choice._read(path, "abc") is None and "cannot be read" in caplog.text
    good = {"format": "pushbroom-hue-choice", "version": 1, "key": "abc", "histogram": [0] * 360, "choice": {}}
    path.write_text(json.dumps(good))
    assert hue_choice._read(path, "abc") is not None and hue_choice._read(path, "other") is None
    for damaged in ([0] * 10, [-1] + [0] * 359, [0.5] * 360, None):
        path.write_text(json.dumps({**good, "histogram": damaged}))
        assert hue_choice._read(path, "abc") is None
    for damaged in ("[]", "3", '"text"', "null"):  # valid JSON but not the file's object: not used, no crash
        path.write_text(damaged)
        assert hue_choice._read(path, "abc") is None


def test_without_the_sandbox_the_probe_is_refused_by_name_unless_asked(tmp_path, monkeypatch, capsys):
    from render import sandbox

    path = _scenario(tmp_path, "auto", 'hues = "auto"')
    real_which = sandbox.shutil.which
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None if name == "bwrap" else real_which(name))
    monkeypatch.setattr(hue_choice, "_PROBED", {})
    monkeypatch.setattr(hue_choice, "_CHOSEN", {})
    sandbox.check_available.cache_clear()
    try:
        assert render.__main__.main([str(path), "--out", str(tmp_path / "out"), "--no-dense"]) == 2
        message = capsys.readouterr().err
        assert "auto.toml: scene.hues: cannot render the scene to choose" in message
        assert "--unsafe-no-sandbox" in message and not (tmp_path / "out" / "auto" / "hues.json").exists()
        argv = [str(path), "--out", str(tmp_path / "out"), "--no-dense", "--unsafe-no-sandbox"]
        assert render.__main__.main(argv) == 0
        assert (tmp_path / "out" / "auto" / "hues.json").is_file()
    finally:
        sandbox.check_available.cache_clear()


def test_automatic_features_get_automatic_hues_after_they_are_placed(tmp_path):
    """feature_count with hues = "auto": the features are placed on the traced surfaces first (their
    hues the palette's), then all of them get hues clear of the red block."""
    from render import placement

    path = _scenario(tmp_path, "placed", 'hues = "auto"')
    text = path.read_text()
    text = text[: text.index("[[scene.features]]")] + "feature_count = 3\n" + text[text.index("[cameras.cam1]") :]
    path.write_text(text.replace("dense = false\n", ""))
    placed = placement.place(scenes.load_scenario(path), tmp_path / "out")
    assert len(placed.scene.features) == 3 and placed.scene.params["hue_choice"] == "chosen"
    hues = [f.marker.hue for f in placed.scene.features]
    assert all(hue_distance(h, 0.0) > 20 + MARGIN_DEG for h in hues) and len(set(hues)) == 3
    kept = json.loads((tmp_path / "out" / "placed" / "hues.json").read_text())
    assert kept["features"] == [1, 2, 3] and kept["choice"]["hues"] == hues


def test_every_rule_of_the_loader_gives_the_preview_a_status_none_reads_as_visible():
    assert preview.status_of(None) == ("visible", "")
    for problem, status in (
        ("hidden by feature 3 (f3) at (u, v) = (40.2, 12.0)", "hidden by feature 3 (f3)"),
        ("seen more than once (u = 3.0, u = 80.5)", "seen twice"),
        ("too near the border at (u, v) = (1.0, 30.0); margins 3.0, 3.0 px", "near the border"),
        ("smeared along u at (u, v) = (50.0, 30.0): the view plane sweeps it slowly", "smeared"),
        ("something new at (u, v) = (1.0, 2.0)", "something new"),
    ):
        assert preview.status_of(problem) == (status, problem)


def test_a_failed_probe_says_where_and_leaves_no_choice_and_no_scratch(tmp_path, monkeypatch):
    from render.povray import PovrayError

    path = _scenario(tmp_path, "auto", 'hues = "auto"')
    scene = tmp_path / "scene" / "red.pov"
    scene.write_text(SCENE + "box { 0, 1 pigment { rgb <1, 0, 0> } finish { emission bad } }\n")
    monkeypatch.setattr(hue_choice, "_PROBED", {})
    with pytest.raises(PovrayError, match=r"(red\.pov:|line )9: Parse Error") as failed:
        hue_choice.apply(scenes.load_scenario(path), tmp_path / "out" / "auto")
    assert not (tmp_path / "out" / "auto" / hue_choice.FILE_NAME).exists()
    scratch = failed.value.scene.parent.parent  # <scratch>/cam1/band000.pov
    assert scratch.name.startswith("pushbroom-hues-") and not scratch.exists()
    # the message does not send the user to the removed copy: it says so and quotes the line (#22)
    message, line = str(failed.value), failed.value.one_line()
    assert "kept for inspection" not in message and "scene kept" not in line
    assert f"The scene file {failed.value.scene} was a scratch copy and has been removed" in message
    assert re.search(r"red\.pov:9: box \{ 0, 1 pigment \{ rgb <1, 0, 0> \} finish \{ emission bad \} \}", message)
    assert "the scene was a scratch copy, removed; failing line: " in line and "emission bad }" in line


def test_a_failed_main_render_names_the_scene_file_it_keeps(tmp_path, capsys):
    """The main render's run folder stays in the output folder: the message names its file, which is there (#22)."""
    path = _scenario(tmp_path, "fixed", 'hues = "palette"')
    (tmp_path / "scene" / "red.pov").write_text(SCENE + "box { 0, 1 pigment { rgb 1 } finish { emission bad } }\n")
    assert render.__main__.main([str(path), "--out", str(tmp_path / "out")]) == 1
    message = capsys.readouterr().err
    assert re.search(r"red\.pov:9: Parse Error", message), message
    kept = Path(re.search(r"\(scene kept: (\S+);", message).group(1))
    assert kept.is_file() and kept.is_relative_to(tmp_path / "out" / "fixed"), kept
    assert "scratch copy" not in message


def test_a_preview_whose_scene_fails_to_parse_exits_1_naming_the_line(tmp_path, capsys):
    path = _scenario(tmp_path, "fixed", 'hues = "palette"')
    (tmp_path / "scene" / "red.pov").write_text(SCENE + "box { 0, 1 pigment { rgb 1 } finish { emission bad } }\n")
    assert render.__main__.main(["--preview", str(path), "--out", str(tmp_path / "out")]) == 1
    message = capsys.readouterr().err
    assert re.search(r"(red\.pov:|line )9: Parse Error", message), message
    scratch = Path(re.search(r"rendering (\S+)/surface\d+\.pov", message).group(1))
    assert scratch.name.startswith("pushbroom-trace-") and not scratch.exists()
    assert not (tmp_path / "out" / "fixed" / preview.FILE_NAME).exists()
    assert "scene kept" not in message and "the scene was a scratch copy, removed; failing line: " in message
    assert "red.pov:9: box { 0, 1 pigment { rgb 1 } finish { emission bad } }" in message


def test_a_named_hue_the_scene_has_is_warned_naming_the_file_the_field_and_clear_hues(tmp_path, monkeypatch, caplog):
    """Feature 1 names hue 0, the red block's: the choice warns (a forecast from the probe, not refused:
    render/hue_choice.py), naming the scenario file, scene.features[0].hue, the feature and hues clear of
    the scene; the probe is the kept one, so nothing renders."""
    from render import povray

    path = _scenario(tmp_path, "named", 'hues = "auto"')
    path.write_text(path.read_text().replace("id = 1\n", 'id = 1\nname = "door"\nhue = 0\n', 1))
    scenario = scenes.load_scenario(path)
    cameras = hue_choice.probe_cameras(scenario)
    executable = povray.find_povray()
    key = hue_choice.probe_key(
        hue_choice._marker_free_text(scenario.scene),
        cameras,
        scenario.render.mode,
        hue_choice.quality_of(scenario),
        povray.povray_version(executable),
    )
    histogram = [0] * 360
    histogram[0], histogram[359] = 300, 20  # the red block, as the probe counts it
    folder = tmp_path / "out" / "named"
    folder.mkdir(parents=True)
    kept = {"format": hue_choice.FORMAT, "version": hue_choice.VERSION, "key": key, "histogram": histogram}
    (folder / hue_choice.FILE_NAME).write_text(json.dumps(kept))
    monkeypatch.setattr(hue_choice, "_PROBED", {})
    monkeypatch.setattr(hue_choice, "_CHOSEN", {})

    def no_probe(*args, **kwargs):
        raise AssertionError("the kept probe was not used")

    monkeypatch.setattr(hue_choice, "probe", no_probe)
    features = hue_choice.apply(scenario, folder).scene.features
    assert features[0].marker.hue == 0.0  # kept: the user named it
    assert all(hue_distance(f.marker.hue, 0.0) > 20 + MARGIN_DEG for f in features[1:])
    warning = next(r.getMessage() for r in caplog.records if "own hue" in r.getMessage())
    assert warning.startswith(f"{path}: scene.features[0].hue: feature 1 (door)'s own hue 0 has 320 pixels"), warning
    clear = [float(h) for h in warning.split("name one clear of the scene: ")[1].split(", ")]
    assert clear and all(hue_distance(h, 0.0) > 20 + MARGIN_DEG for h in clear)
    assert not {f.marker.hue for f in features} & set(clear)  # the hues the others got are not offered
