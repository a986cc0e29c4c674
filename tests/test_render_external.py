"""Scene files of the user's rendered as pushbroom pairs, in the sandbox, with the real POV-Ray.

- the shipped examples (POV-Ray's own desk, landscape and isocacti scenes) render and pass
  validation;
- round trip of the scene frame: a marker placed at a scene coordinate (+Y up centimetres,
  or +Z up metres) is detected where the projection of ``metres_per_unit * U s`` says, with
  the scene's own camera looking elsewhere (POV-Ray uses the last camera: the project's);
- the frame does not mirror the scene: what is left in the author's own render is left in
  the pushbroom panorama;
- a hostile scene file fails cleanly through the whole pipeline; a machine without the
  sandbox refuses foreign scenes unless ``--unsafe-no-sandbox``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest

import render
import render.__main__
import scenes
import validate
from render import povray, sandbox
from scenes import SCENARIOS_DIR
from validate.detect import detect_markers
from validate.images import read_panorama

pytestmark = pytest.mark.povray

EXAMPLES = sorted((SCENARIOS_DIR / "external").glob("*.toml"))
HAVE_EXAMPLES = Path("/usr/share/doc/povray/examples/advanced/desk/desk.pov").is_file()


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_povray_example_scene_renders_and_passes_validation(path, tmp_path):
    if not HAVE_EXAMPLES:
        if os.environ.get("CI") == "true":
            pytest.fail("povray-examples is not installed, but CI must render them: run `make setup` first")
        pytest.skip("povray-examples is not installed (apt-get install -y povray-examples, or make setup)")
    report = validate.main([path], tmp_path, min_width=160, stream=open(os.devnull, "w"))
    record = report["scenarios"][0]
    assert record["passed"], {name: check for name, check in record["checks"].items() if not check["passed"]}
    assert len(record["features"]) >= 3
    sidecar = render.load_sidecar(tmp_path / path.stem / "cam1.json")
    assert sidecar.data["render"]["sandbox"]["confined"] is True
    assert not list((tmp_path / path.stem).rglob(".sandbox-*"))


# --- a small scene of the test's own, in two frames

#: Objects in "author" coordinates (right, up, forward), centimetres: the scene's own emissive
#: red ball on the left and blue ball on the right of its camera's view.
BALLS = {"red": ((-60.0, 0.0, 100.0), (1, 0, 0)), "blue": ((60.0, 0.0, 100.0), (0, 0, 1))}
#: The features, same coordinates (the project's markers: cyan, magenta, yellow).
FEATURES = [(180, (-30.0, 20.0, 0.0)), (300, (10.0, -25.0, 20.0)), (60, (35.0, 10.0, -40.0))]
#: ``up`` -> (scene units per centimetre, scene coordinates of (right, up, forward), the camera's axes).
FRAMES = {
    "+y": (1.0, lambda r, u, f: (r, u, f), ""),
    "+z": (0.01, lambda r, u, f: (r, f, u), "direction y sky z up z right x"),
}
#: U of scenes/external.py, written out again here: world from scene (before the unit scale).
U = {"+y": np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "+z": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])}


def _scene_files(folder: Path, up: str, own_camera_away: bool) -> Path:
    scale, axes, camera_axes = FRAMES[up]

    def vec(point):
        return "<" + ", ".join(repr(scale * c) for c in axes(*point)) + ">"

    location, look_at = (0.0, 0.0, -300.0), (0.0, 0.0, 0.0)
    if own_camera_away:
        look_at = (0.0, 0.0, -600.0)  # looks backwards, at nothing but the background
    lines = ["#version 3.7;", "global_settings { assumed_gamma 1.0 }", "background { rgb 0.3 }",
             f"camera {{ {camera_axes} location {vec(location)} look_at {vec(look_at)} angle 50 }}"]
    for centre, rgb in BALLS.values():
        lines.append(f"sphere {{ {vec(centre)}, {15 * scale!r} pigment {{ rgb <{rgb[0]}, {rgb[1]}, {rgb[2]}> }} "
                     "finish { emission 1 diffuse 0 ambient 0 } }")
    (folder / "scene").mkdir(exist_ok=True)
    (folder / "scene" / "balls.pov").write_text("\n".join(lines) + "\n")
    features = "".join(f"[[scene.features]]\nid = {n + 1}\nhue = {hue}\nposition = [{', '.join(map(repr, [scale * c for c in axes(*p)]))}]\n"
                       for n, (hue, p) in enumerate(FEATURES))
    cameras = "".join(f"""[cameras.{name}]
f = 80.0
height = 64
[cameras.{name}.trajectory]
class = "around_scene_camera"
location = {list(map(float, [scale * c for c in axes(*location)]))}
look_at = {list(map(float, [scale * c for c in axes(0.0, 0.0, 0.0)]))}
travel = 1.6
look = {look}
""" for name, look in (("cam1", 0.08), ("cam2", -0.08)))
    path = folder / f"balls{up[1]}.toml"
    path.write_text(f"""width = 120
[render]
antialias = true
supersample = 3
[scene]
file = "scene/balls.pov"
metres_per_unit = {0.01 / scale!r}
up = "{up}"
marker_radius = {4.0 * scale!r}
{features}{cameras}""")
    return path


@pytest.mark.parametrize("up", sorted(FRAMES))
def test_marker_at_a_scene_coordinate_is_detected_at_its_projection(tmp_path, up):
    path = _scene_files(tmp_path, up, own_camera_away=True)
    scenario = scenes.load_scenario(path)
    scale, axes, _ = FRAMES[up]
    metres_per_unit = 0.01 / scale
    sidecars = render.render_scenario(path, tmp_path / "out", stream=open(os.devnull, "w"))
    for camera, sidecar in zip(scenario.cameras, (sidecars["cam1"], sidecars["cam2"])):
        _, linear = read_panorama(sidecar.with_suffix(".png"))
        blobs = detect_markers(linear, [(f.id, f.marker.rgb) for f in scenario.scene.features])
        for (hue, point), feature in zip(FEATURES, scenario.scene.features):
            scene_point = np.array([scale * c for c in axes(*point)])
            world = metres_per_unit * U[up] @ scene_point  # the documented transform, independently
            obs = camera.project(world[None])
            u, v = obs.u[obs.visible][0], obs.v[obs.visible][0]
            found = [b for b in blobs if b.feature_id == feature.id]
            assert len(found) == 1, (feature.id, found)
            assert np.hypot(found[0].u - u, found[0].v - v) < 0.3, (feature.id, found[0], u, v)


def _ball_columns(linear) -> dict:
    blobs = detect_markers(linear, [(n, rgb) for n, (_, rgb) in enumerate(BALLS.values())])
    assert sorted({b.feature_id for b in blobs}) == [0, 1], blobs
    return {name: np.mean([b.u for b in blobs if b.feature_id == n]) for n, name in enumerate(BALLS)}


@pytest.mark.parametrize("up", sorted(FRAMES))
def test_the_frame_does_not_mirror_the_scene(tmp_path, up):
    path = _scene_files(tmp_path, up, own_camera_away=False)
    work = tmp_path / "author"
    work.mkdir()
    (work / "author.pov").write_text(f'#include "{tmp_path / "scene" / "balls.pov"}"\n')
    povray.run(povray.find_povray(), work, "author.pov", "author.png", 96, 72, ("-A",))
    author = _ball_columns(read_panorama(work / "author.png")[1])
    assert author["red"] < author["blue"]  # the author's own view: red left
    sidecars = render.render_scenario(path, tmp_path / "out", stream=open(os.devnull, "w"))
    ours = _ball_columns(read_panorama(sidecars["cam1"].parent / "cam1.png")[1])
    assert ours["red"] < ours["blue"]


# --- the sandbox in the pipeline

def test_hostile_scene_file_fails_cleanly_through_render(tmp_path):
    path = _scene_files(tmp_path, "+y", own_camera_away=True)
    scene = tmp_path / "scene" / "balls.pov"
    scene.write_text(scene.read_text() + '#fopen W "../escaped.txt" write #write (W, "x") #fclose W\n')
    with pytest.raises(povray.PovrayError, match="Cannot open"):
        render.render_scenario(path, tmp_path / "out", stream=open(os.devnull, "w"))
    assert not (tmp_path / "escaped.txt").exists() and not (tmp_path / "out" / "escaped.txt").exists()
    folder = tmp_path / "out" / "ballsy"
    assert not list(folder.glob("cam*")) and not list(folder.rglob("band*.png"))  # no image, no sidecar
    assert not list(folder.rglob(".sandbox-*"))


def test_without_the_sandbox_foreign_scenes_are_refused_unless_asked(tmp_path, monkeypatch, capsys):
    path = _scene_files(tmp_path, "+y", own_camera_away=True)
    real_which = sandbox.shutil.which
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None if name == "bwrap" else real_which(name))
    sandbox.check_available.cache_clear()
    try:
        assert render.__main__.cli([str(path), "--out", str(tmp_path / "out")]) == 2
        message = capsys.readouterr().err
        assert "refusing to render a POV-Ray scene the project did not write without the sandbox" in message
        assert "bubblewrap (bwrap) is not installed" in message and "--unsafe-no-sandbox" in message
        assert not (tmp_path / "out" / "ballsy" / "cam1.png").exists()
        assert render.__main__.cli([str(path), "--out", str(tmp_path / "out"), "--unsafe-no-sandbox"]) == 0
        sidecar = render.load_sidecar(tmp_path / "out" / "ballsy" / "cam1.json")
        assert sidecar.data["render"]["sandbox"]["confined"] is False
    finally:
        sandbox.check_available.cache_clear()


def test_the_dense_trace_never_runs_a_scene_file_outside_the_sandbox(tmp_path):
    """Even a scene file whose text carries the object table gets no dense trace (it would run
    POV-Ray on the user's program unconfined): render/dense.py refuses by generator, not by text."""
    from render import dense

    path = _scene_files(tmp_path, "+y", own_camera_away=False)
    scenario = scenes.load_scenario(path)
    text = scenes.scene_text(scenario.scene) + "#declare Pushbroom_scene = union { sphere { 0, 1 } }\n"
    assert dense.has_object_table(text)
    log = io.StringIO()
    folder = tmp_path / "out" / scenario.name
    folder.mkdir(parents=True)
    assert dense.update(folder, scenario, text, executable="/nonexistent/povray", stream=log) == {}
    assert "outside the sandbox" in log.getvalue()
    assert sorted(p.name for p in folder.iterdir()) == []
