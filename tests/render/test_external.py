"""Scene files of the user's rendered as pushbroom pairs, in the sandbox, with the real POV-Ray.

- the shipped examples (POV-Ray's own desk, landscape and isocacti scenes) render and pass
  validation; the desk declares its objects and gets dense ground truth, traced in the
  sandbox, in the world frame, passing the dense checks; desk_auto's features are placed on
  traced surfaces (seeded), seen by both cameras and detected where projected; the others
  declare none and the report says the dense checks did not run;
- round trip of the scene frame: a marker placed at a scene coordinate (+Y up centimetres,
  or +Z up metres) is detected where the projection of ``metres_per_unit * U s`` says, with
  the scene's own camera looking elsewhere (POV-Ray uses the last camera: the project's);
- the frame does not mirror the scene: what is left in the author's own render is left in
  the pushbroom panorama;
- a hostile scene file fails cleanly through the whole pipeline, in the render and in the
  dense trace and the feature placement (the trace runs are sandboxed too); a machine without
  the sandbox refuses foreign scenes unless ``--unsafe-no-sandbox``, the dense trace too.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

import render
import render.__main__
import scenes
import validate
from core.sidecar import Sidecar
from render import dense, povray, sandbox
from render.dense import DenseError
from scenes import SCENARIOS_DIR
from validate.dense_checks import CHECK_NAMES
from validate.detect import detect_markers
from validate.images import read_panorama

pytestmark = pytest.mark.povray

EXAMPLES = sorted((SCENARIOS_DIR / "external").glob("*.toml"))
HAVE_EXAMPLES = Path("/usr/share/doc/povray/examples/advanced/desk/desk.pov").is_file()


def _need_examples():
    if not HAVE_EXAMPLES:
        if os.environ.get("CI") == "true":
            pytest.fail("povray-examples is not installed, but CI must render them: run `make setup` first")
        pytest.skip("povray-examples is not installed (apt-get install -y povray-examples, or make setup)")


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_povray_example_scene_renders_and_passes_validation(path, tmp_path):
    _need_examples()
    report = validate.main([path], tmp_path, min_width=160)
    record = report["scenarios"][0]
    assert record["passed"], {name: check for name, check in record["checks"].items() if not check["passed"]}
    assert len(record["features"]) >= 3
    sidecar = Sidecar.load(tmp_path / path.stem / "cam1.json")
    assert sidecar.render.details["sandbox"]["confined"] is True
    assert not list((tmp_path / path.stem).rglob(".sandbox-*")) and not list((tmp_path / path.stem).glob(".dense-*"))
    params = scenes.load_scenario(path).scene.params
    declared = params["objects"]
    dense_checks = {name for name in record["checks"] if name.startswith("dense_")}
    if not params["dense"]:  # markers only ([scene] dense = false), and the report says so
        assert dense_checks == set() and "dense = false" in record["dense_skipped"]
        assert "Dense checks: not run" in (tmp_path / "report.md").read_text()
        return
    assert dense_checks == set(CHECK_NAMES) and "dense_skipped" not in record
    # check 5 needs the project's scene text (each object instance id-coded): it says why not
    assert record["checks"]["dense_absolute"]["worst"] is None
    assert "not applicable" in record["checks"]["dense_absolute"]["skipped"]
    from render import dense

    truth = dense.load(tmp_path / path.stem / "cam1.dense.npz")
    assert truth.object_names.tolist()[: len(declared)] == declared  # the table names the declared objects
    assert truth.hit.mean() > 0.9
    # the world frame (+Y down, metres): the desk top's upper face, y = -18 cm up in the scene,
    # is y = +0.18 m with its normal pointing up, -Y
    top = truth.object_id == -(declared.index("Desk_Top") + 1)
    normal_up = truth.normal[top][:, 1] < -0.999
    assert top.sum() > 500 and normal_up.mean() > 0.9
    np.testing.assert_allclose(truth.point[top][normal_up][:, 1], 0.18, atol=1e-9)
    for feature in sidecar.features:  # every marker is on its own object id in both cameras
        for camera in ("cam1", "cam2"):
            ids = dense.load(tmp_path / path.stem / f"{camera}.dense.npz").object_id
            assert (ids == feature.id).sum() >= 4, (camera, feature.id)


#: desk.toml with 8 features placed automatically instead of its own 4 (docs/scenes.md, "Automatic features").
AUTO_FEATURES = """
# Features on the declared objects' visible surfaces, found by trace() in the sandbox when the
# scenario is loaded; hues that the scene's saturated colours (red, green, blue pencils) lack.
feature_count = 8
seed = SEED
hues = [180, 300, 270, 150, 60, 210, 330, 90]

"""


def _desk_auto(folder: Path, seed: int = 0) -> Path:
    text = (SCENARIOS_DIR / "external" / "desk.toml").read_text()
    path = folder / f"desk_auto{seed}.toml"
    path.write_text(
        text.split("# The desk top is")[0]
        + AUTO_FEATURES.replace("SEED", str(seed))
        + "[cameras.cam1]"
        + text.split("[cameras.cam1]")[1]
    )
    return path


def test_automatic_features_are_seeded_on_visible_surfaces_and_detected_where_projected(tmp_path):
    """desk.toml with feature_count = 8: features from trace() in the sandbox, the same each load, others for
    another seed, each 1.5 marker radii off a declared object's surface, spread over both images, and
    every one detected in both renders where its projection says (validate's detection checks)."""
    _need_examples()
    from render import placement

    path = _desk_auto(tmp_path)
    loaded = scenes.load_scenario(path)
    assert loaded.scene.features == () and placement.pending(loaded)  # loading traces nothing
    placement._PLACED.clear()  # trace again, not the placement cached in this process
    first = placement.place(loaded)
    placement._PLACED.clear()
    again = placement.place(scenes.load_scenario(path))
    positions = np.array([f.position for f in first.scene.features])
    assert len(positions) == 8
    np.testing.assert_array_equal(positions, [f.position for f in again.scene.features])
    assert [f.marker.hue for f in first.scene.features] == [180, 300, 270, 150, 60, 210, 330, 90]
    others = placement.place(scenes.load_scenario(_desk_auto(tmp_path, 1))).scene.features
    assert not np.allclose(positions, [f.position for f in others])
    # on a surface: the nearest surface point is 1.5 radii from the marker centre (traced again,
    # here, from each centre in 400 directions spread over the sphere)
    from render import dense_trace
    from scenes.visibility import sphere_directions

    executable = povray.find_povray()
    radius = first.scene.features[0].marker.radius
    bare = scenes.scene_text(dataclasses.replace(first.scene, features=()))
    around = sphere_directions(400)
    hits = dense_trace.trace_rays(
        bare,
        np.repeat(positions, len(around), axis=0),
        np.tile(around, (len(positions), 1)),
        executable=executable,
        box=sandbox.for_scene(first.scene, str(path), executable),
    )
    gap = (
        np.where(
            hits[:, 0] == 1, np.linalg.norm(hits[:, 1:4] - np.repeat(positions, len(around), axis=0), axis=1), np.inf
        )
        .reshape(len(positions), -1)
        .min(axis=1)
    )
    assert np.all(gap > 1.0 * radius) and np.all(gap < 1.55 * radius), gap / radius
    for cam in first.cameras:  # spread over most of each image
        obs = [cam.project(p[None]) for p in positions]
        u = np.array([o.u[o.visible][0] for o in obs])
        v = np.array([o.v[o.visible][0] for o in obs])
        assert np.ptp(u) > 0.5 * cam.width and np.ptp(v) > 0.3 * cam.height
    # rendered: every feature detected in both images within the detection threshold of its projection
    report = validate.main([path], tmp_path / "out", min_width=160, dense=False)
    record = report["scenarios"][0]
    assert record["passed"], {name: check for name, check in record["checks"].items() if not check["passed"]}
    assert record["checks"]["missing_detections"]["worst"] == 0 and record["checks"]["features"]["count"] == 8
    # a structure point from a detection cut by the image edge is judged too, within its bound widened
    # by the marker's footprint (validate.checks), so it counts toward the features
    cut = [((f.get("structure") or {}).get("detected") or {}) for f in record["features"]]
    cut = [d for d in cut if d.get("cut_off")]
    assert record["checks"]["features"]["worst"] == 8
    assert all(0.0 < d["cut_bound_m"] < d["bound_m"] and d["error_m"] <= d["bound_m"] for d in cut), cut
    sidecar = Sidecar.load(tmp_path / "out" / path.stem / "cam1.json")
    np.testing.assert_array_equal([f.position for f in sidecar.features], positions)  # recorded in the sidecar


# --- a small scene of the test's own, in two frames

#: Objects in "author" coordinates (right, up, forward), centimetres: the scene's own emissive
#: red ball on the left and blue ball on the right of its camera's view.
BALLS = {"red": ((-60.0, 0.0, 100.0), (1, 0, 0)), "blue": ((60.0, 0.0, 100.0), (0, 0, 1))}
#: The features, same coordinates (the project's markers: cyan, magenta, yellow).
FEATURES = [(180, (-30.0, 20.0, 0.0)), (300, (10.0, -25.0, 20.0)), (60, (35.0, 10.0, -40.0))]
#: frame -> (``up``, scene units per centimetre, scene coordinates of (right, up, forward), the camera's
#: axes). "+z-left" is POV-Ray's benchmark.pov camera: +Z up, ``right -x``, left-handed.
FRAMES = {
    "+y": ("+y", 1.0, lambda r, u, f: (r, u, f), ""),
    "+z": ("+z", 0.01, lambda r, u, f: (r, f, u), "direction y sky z up z right x"),
    "+z-left": ("+z", 0.01, lambda r, u, f: (-r, f, u), "direction y sky z up z right -x*image_width/image_height"),
}
#: U of scenes/external.py, written out again here: world from scene (before the unit scale).
U = {
    "+y": np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1]]),
    "+z": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "+z-left": np.array([[-1, 0, 0], [0, 0, -1], [0, 1, 0]]),
}


def _scene_files(folder: Path, frame: str, own_camera_away: bool) -> Path:
    up, scale, axes, camera_axes = FRAMES[frame]

    def vec(point):
        return "<" + ", ".join(repr(scale * c) for c in axes(*point)) + ">"

    location, look_at = (0.0, 0.0, -300.0), (0.0, 0.0, 0.0)
    if own_camera_away:
        look_at = (0.0, 0.0, -600.0)  # looks backwards, at nothing but the background
    lines = [
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 }",
        "background { rgb 0.3 }",
        f"camera {{ {camera_axes} location {vec(location)} look_at {vec(look_at)} angle 50 }}",
    ]
    for centre, rgb in BALLS.values():
        lines.append(
            f"sphere {{ {vec(centre)}, {15 * scale!r} pigment {{ rgb <{rgb[0]}, {rgb[1]}, {rgb[2]}> }} "
            "finish { emission 1 diffuse 0 ambient 0 } }"
        )
    (folder / "scene").mkdir(exist_ok=True)
    (folder / "scene" / "balls.pov").write_text("\n".join(lines) + "\n")
    features = "".join(
        f"[[scene.features]]\nid = {n + 1}\nhue = {hue}\n"
        f"position = [{', '.join(map(repr, [scale * c for c in axes(*p)]))}]\n"
        for n, (hue, p) in enumerate(FEATURES)
    )
    cameras = "".join(
        f"""[cameras.{name}]
f = 80.0
height = 64
[cameras.{name}.trajectory]
class = "around_scene_camera"
location = {list(map(float, [scale * c for c in axes(*location)]))}
look_at = {list(map(float, [scale * c for c in axes(0.0, 0.0, 0.0)]))}
travel = 1.6
look = {look}
"""
        for name, look in (("cam1", 0.08), ("cam2", -0.08))
    )
    path = folder / f"balls{frame.strip('+').replace('-', '')}.toml"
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
    _, scale, axes, _ = FRAMES[up]
    metres_per_unit = 0.01 / scale
    rendered = render.render_scenario(path, tmp_path / "out")
    for camera, sidecar in zip(scenario.cameras, rendered.sidecars, strict=True):
        _, linear = read_panorama(sidecar.with_suffix(".png"))
        blobs = detect_markers(linear, [(f.id, f.marker.rgb) for f in scenario.scene.features])
        for (_hue, point), feature in zip(FEATURES, scenario.scene.features, strict=True):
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
    rendered = render.render_scenario(path, tmp_path / "out")
    ours = _ball_columns(read_panorama(rendered.camera("cam1").image)[1])
    assert ours["red"] < ours["blue"]


#: POV-Ray's sample scenes (the shipped examples' and those issue #22 tried): file, ``up``, and the
#: scene camera's (location, look_at) where the file's own are not literal (CamLoc, two cameras).
SAMPLE_CAMERAS = {
    "benchmark/benchmark.pov": ("+z", None),
    "balcony/balcony.pov": ("+z", None),
    "landscape.pov": ("+z", ((3.0, 2.3, 0.3), (0.0, 0.0, 0.1))),
    "woodbox.pov": ("+y", None),
    "chess2.pov": ("+y", None),  # its camera's focal blur reads these
    "glasschess/glasschess.pov": ("+y", None),
    "wineglass.pov": ("+y", None),
    "isocacti.pov": ("+y", ((5.0, 10.0, -10.0), (0.0, 0.0, 0.0))),
    "desk/desk.pov": ("+y", None),
}


@pytest.mark.parametrize("name", sorted(SAMPLE_CAMERAS))
def test_sample_scene_cameras_see_right_where_the_project_camera_does(name, tmp_path):
    """Never mirrored: two emissive balls, one to the project camera's right (+i) of the scene
    camera's line of sight, one to its left, placed in the scene through the scenario's frame,
    rendered by POV-Ray with the scene file's own (first) camera statement: the +i ball is on the
    right of POV-Ray's image. The pushbroom panorama's columns run along +i
    (test_the_frame_does_not_mirror_the_scene renders that side)."""
    from scenes import external_sdl
    from scenes.external import SceneFrame

    _need_examples()
    text = (Path("/usr/share/doc/povray/examples/advanced") / name).read_text(errors="replace")
    up, given = SAMPLE_CAMERAS[name]
    preamble = "".join(f"#declare FB_Quality{q} = {n};\n" for n, q in enumerate(["_Off", "_Fast", "_Default", "_High"]))
    handedness, where = external_sdl.scene_handedness(text)
    assert handedness is not None, where
    frame = SceneFrame(1.0, up, handedness)
    camera = external_sdl.scene_camera(text)
    location, look_at = given or (camera["location"], camera["look_at"])
    centre, target = frame.to_world(location), frame.to_world(look_at)
    k = (target - centre) / np.linalg.norm(target - centre)
    phi = np.arctan2(k[0], k[2])
    i = np.array([np.cos(phi), 0.0, -np.sin(phi)])  # scenes/external_trajectory.py: the travel axis
    reach = np.linalg.norm(target - centre)
    right, left = (frame.to_scene(centre + 0.5 * reach * k + s * 0.12 * reach * i) for s in (1.0, -1.0))
    block = next(external_sdl._camera_blocks(external_sdl._strip_comments(text)))[1]
    declares = f"#declare CamLoc = <{', '.join(repr(float(c)) for c in location)}>;\n" if given else ""

    def ball(centre, rgb):
        c = ", ".join(repr(float(x)) for x in centre)
        finish = "finish { emission 1 diffuse 0 ambient 0 }"
        return f"sphere {{ <{c}>, {float(0.04 * reach)!r} pigment {{ rgb <{rgb}> }} {finish} }}\n"

    work = tmp_path / "own"
    work.mkdir()
    (work / "own.pov").write_text(
        "#version 3.7;\nglobal_settings { assumed_gamma 1.0 }\nbackground { rgb 0 }\n"
        + declares
        + preamble
        + "#declare FB_Quality = 0;\n"
        + "camera {"
        + block
        + "}\n"
        + ball(right, "1, 0, 0")
        + ball(left, "0, 0, 1")
    )
    povray.run(povray.find_povray(), work, "own.pov", "own.png", 96, 72, ())
    _, linear = read_panorama(work / "own.png")
    columns = {}
    for channel, label in ((0, "+i"), (2, "-i")):
        rows, cols = np.nonzero(linear[..., channel] > 0.5)
        assert cols.size > 4, (label, cols.size)
        columns[label] = cols.mean()
    assert columns["+i"] > columns["-i"] + 10, (name, handedness, columns)


# --- dense truth is the scene as rendered (woodbox.pov's case)

#: A box and a ball declared, then placed turned inside a union (woodbox.pov's ``rotate -y*35``),
#: on a floor placed as declared; centimetres, +Y up. Line 9 is the rotate.
TURNED = """#version 3.7;
global_settings { assumed_gamma 1.0 }
camera { location <0, 60, -160> look_at <0, 20, 0> angle 50 }
light_source { <100, 300, -200> rgb 1 }
#declare Box = box { <-20, 0, -20>, <20, 40, 20> pigment { rgb <0.8, 0.5, 0.2> } }
#declare Ball = sphere { <0, 55, 0>, 15 pigment { rgb <0.3, 0.6, 0.3> } finish { phong 0.8 } }
#declare Floor = plane { y, 0 pigment { checker rgb 0.2 rgb 0.7 scale 10 } }
union { object { Box } object { Ball }
  rotate -y*35 }
object { Floor }
"""


def _turned(folder: Path, objects: list[str], extra: str = "", text: str = TURNED) -> Path:
    (folder / "scene").mkdir(exist_ok=True)
    (folder / "scene" / "turned.pov").write_text(text)
    cameras = "".join(
        f"""[cameras.{name}]
f = 60.0
height = 48
[cameras.{name}.trajectory]
class = "around_scene_camera"
travel = 0.6
look = {look}
"""
        for name, look in (("cam1", 0.05), ("cam2", -0.05))
    )
    path = folder / "turned.toml"
    path.write_text(
        f"""width = 64
[render]
antialias = false
mode = "single-pass"
[scene]
file = "scene/turned.pov"
metres_per_unit = 0.01
up = "+y"
marker_radius = 3.0
objects = {objects!r}
{extra}feature_count = 3
hues = [180, 300, 60]
{cameras}""".replace("'", '"')
    )
    return path


def test_dense_truth_is_what_the_scene_renders_without_declared_objects(tmp_path):
    """No objects list: every traced hit lies on the turned box, the turned ball or the floor,
    where the scene places them; the floor, declared and placed as declared, gets its own id, and
    the box and the ball, children of one union, each their own (#22: ids below one statement)."""
    from render import dense
    from scenes.external import SceneFrame

    path = _turned(tmp_path, ["Floor"])
    scenario = scenes.load_scenario(path)
    render.render_scenario(path, tmp_path / "out")
    truth = dense.load(tmp_path / "out" / "turned" / "cam1.dense.npz")
    assert truth.hit.mean() > 0.7  # the sky above the floor is a miss
    assert truth.object_names.tolist()[:3] == ["Floor", "Pushbroom_part_1", "Pushbroom_part_2"]  # declared, parts
    s = SceneFrame.of(scenario.scene.params).to_scene(truth.point[truth.hit])  # centimetres, +Y up
    turn = np.radians(35.0)  # undo rotate -y*35: POV-Ray's rotate about y by a, x' = x cos a + z sin a
    c, n = np.cos(turn), np.sin(turn)
    local = np.column_stack([c * s[:, 0] + n * s[:, 2], s[:, 1], -n * s[:, 0] + c * s[:, 2]])
    on_floor = np.abs(s[:, 1]) < 1e-9
    inside = np.all(np.abs(local - [0, 20, 0]) <= [20 + 1e-9, 20 + 1e-9, 20 + 1e-9], axis=1)
    on_box = inside & np.any(np.isclose(np.abs(local - [0, 20, 0]), 20, atol=1e-9), axis=1)
    on_ball = np.isclose(np.linalg.norm(local - [0, 55, 0], axis=1), 15, atol=1e-9)
    markers = truth.object_id[truth.hit] > 0
    assert np.all(on_floor | on_box | on_ball | markers)
    assert on_box.sum() > 100 and on_ball.sum() > 50  # the turned box and ball are traced, not unturned
    ids = truth.object_id[truth.hit]
    assert np.all(ids[on_floor & ~markers] == -1)
    assert np.all(ids[on_box & ~markers] == -2) and np.all(ids[on_ball & ~markers] == -3)


def test_view_dependent_surfaces_are_left_out_of_check_3_and_the_report_says_why(tmp_path):
    """The floor, stated view_dependent, is not judged by check 3 (its pixels counted); the ball's
    phong, read from the SDL, is judged near no highlight (the light is literal) and reported;
    check 4 says where its worst cell is."""
    path = _turned(tmp_path, ["Floor"], 'view_dependent = ["Floor"]\n')
    scene = scenes.load_scenario(path).scene
    table = {o.identifier: o for o in scenes.scene_objects(scene)}
    assert table["Floor"].view_dependent == "stated in [scene] view_dependent"
    assert table["Pushbroom_part_2"].glossy and "phong (Ball)" in table["Pushbroom_part_2"].materials
    assert not table["Pushbroom_part_1"].glossy  # the box, its own part (the union's first child)
    np.testing.assert_allclose(scenes.scene_lights(scene), [[1.0, -3.0, -2.0]])  # <100, 300, -200> cm, +Y down
    record = validate.main([path], tmp_path / "out", min_width=64)["scenarios"][0]
    photometric = record["checks"]["dense_photometric"]
    floor = int((dense.load(tmp_path / "out" / "turned" / "cam1.dense.npz").object_id == -1).sum())
    assert floor > 500 and 0 < photometric["excluded_view_dependent"] <= 2 * floor
    assert [d["excluded_view_dependent"] > 0 for d in photometric["directions"]] == [True, True]
    assert photometric["view_dependent"] == [
        {
            "object": "Floor",
            "id": -1,
            "description": "Floor of turned.pov",
            "reason": "stated in [scene] view_dependent",
        }
    ]
    assert [e["object"] for e in photometric["view_dependent_found"]] == ["Pushbroom_part_2"]
    worst = record["checks"]["dense_consistency"]["directions"][0]["worst_at"]
    assert 0 <= worst["column"] < 64 and 0 <= worst["row"] < 48 and len(worst["point"]) == 3
    text = (tmp_path / "out" / "report.md").read_text()
    assert "Check 3 leaves out Floor of turned.pov (id -1): stated in [scene] view_dependent." in text
    assert "pixels of view-dependent surfaces left out" in text and "Check 4 cam1->cam2: worst" in text


#: TURNED with a mirror floor: it shows the box and the ball (the sky is black, which it mirrors as black).
MIRROR = TURNED.replace("scale 10 } }", "scale 10 } finish { reflection 0.6 } }")


def test_check_3_compares_the_renders_without_mirrors(tmp_path):
    """A scene file's cameras are rendered again at +Q5 (render/view_mask.py): the pixels that
    change are the floor's where it mirrors the box and the ball, nothing else; the render is kept
    and read again; check 3 compares those renders, says so, and passes, judging more pixels
    right than on the panoramas (the mirror's), and a camera 2 turned by 2e-2 rad still fails it.
    128 x 96: at 64 x 48 check 3 has too few pixels for its tiles. This matte, unantialiased scene
    measures its tiles' shift to ~0.35 px, so check 3's threshold follows that (a turn of 1e-2 rad
    passes here, with or without mirrors); chess2.pov is where 2e-3 rad is measured (docs/scenes.md)."""
    from render import view_mask
    from validate.checks import perturbed_camera
    from validate.dense import load_dense, photometric_direction, with_mirror_free_images
    from validate.pipeline import load_pair

    path = _turned(tmp_path, [], text=MIRROR)
    scenario = scenes.load_scenario(path, width=128, height=96)
    record = validate.main([path], tmp_path / "out", width=128, height=96, min_width=128)["scenarios"][0]
    folder = tmp_path / "out" / "turned@128x96"
    truth = dense.load(folder / "cam1.dense.npz")
    assert truth.object_names.tolist()[2] == "Pushbroom_part_3"  # the floor: box, ball, floor
    with np.load(folder / "cam1.view_mask.npz") as kept:
        mask = kept["mask"]
    floor = truth.object_id == -3
    assert mask.sum() > 30 and np.all(floor[mask])  # only the mirror changes, only where it shows something
    photometric = record["checks"]["dense_photometric"]
    assert [m["pixels"] for m in photometric["view_mask"]][0] == int(mask.sum())
    assert "+Q5" in photometric["view_mask_reason"] and photometric["passed"]
    assert "Check 3: check 3 compares each camera's render at +Q5" in (tmp_path / "out" / "report.md").read_text()
    pair, _ = load_pair([folder / f"{c}.json" for c in ("cam1", "cam2")], name="turned")
    again = view_mask.view_mask(pair.sidecars[0], scenario.scene)
    assert again.seconds is None and np.array_equal(again.mask, mask)  # read, not rendered again
    data = load_dense(pair.sidecars, [read_panorama(s.image)[1] for s in pair.sidecars], scenario.scene)
    raw = photometric_direction(pair.cameras, data, 0)
    data, _ = with_mirror_free_images(data, pair, scenario.scene)
    cam1, cam2 = pair.cameras
    mirror_free = photometric_direction((cam1, cam2), data, 0)
    assert mirror_free["passed"] and mirror_free["fraction_within"] > raw["fraction_within"] + 0.03  # 0.97, 0.92
    for sign in (1, -1):
        assert not photometric_direction((cam1, perturbed_camera(cam2, "theta", sign * 2e-2)), data, 0)["passed"]


def test_dense_sensitivity_of_a_scene_file_measures_what_check_3_compares(tmp_path):
    """``validate.dense_sensitivity`` on a scene file judges camera 2 on the +Q5 renders, as check 3
    does (#22): its baseline is validate's check 3 (direction 1 -> 2) number for number, not the
    panoramas' (the mirror floor changes them); its output says so; a 2e-2 rad turn is caught."""
    from validate import dense_sensitivity
    from validate.dense import load_dense, photometric_direction
    from validate.pipeline import load_pair

    path = _turned(tmp_path, [], text=MIRROR)
    out = tmp_path / "out"
    report = dense_sensitivity.measure(
        [path], out, width=128, height=96, parameters=["theta"], angle_range=(2e-2, 2e-2), pose_checks=False
    )
    (record,) = report["scenarios"]
    assert record["compared"] == "mirror_free" and record["view_mask"][0]["pixels"] > 30
    assert record["parameters"]["theta"]["caught_at"] == 2e-2
    checked = validate.main([path], out, width=128, height=96, min_width=128)["scenarios"][0]
    direction = checked["checks"]["dense_photometric"]["directions"][0]
    for key in ("count", "fraction_within", "misalignment_px"):
        assert record["baseline"][key] == direction[key], key
    folder = out / "turned@128x96"
    pair, _ = load_pair([folder / f"{c}.json" for c in ("cam1", "cam2")], name="turned")
    scene = scenes.load_scenario(path, width=128, height=96).scene
    panoramas = photometric_direction(
        pair.cameras, load_dense(pair.sidecars, [read_panorama(s.image)[1] for s in pair.sidecars], scene), 0
    )
    assert panoramas["fraction_within"] < record["baseline"]["fraction_within"] - 0.02  # what it measured before
    assert "Check 3 of turned compares each camera's +Q5 render" in (out / "dense-sensitivity.md").read_text()
    # the render-bug table: its right render's check 3 is validate's too (+Q5 renders, stored as the panoramas)
    bugs = dense_sensitivity.render_bug_sensitivity(
        scenes.load_scenario(path, width=128, height=96), out, kinds=["column"], steps=(0.2,)
    )
    assert bugs["compared"] == "mirror_free"
    right = bugs["baseline"]["dense_photometric"]
    assert (right["passed"], right["worst"]) == (True, checked["checks"]["dense_photometric"]["worst"])


def _moved(path: Path, travel: float, location, look_at) -> scenes.Scenario:
    """``_turned``'s scenario at ``path`` with both cameras' path moved (``around_scene_camera``): ``travel``
    metres centred on ``location``, looking at ``look_at`` (scene units), the file rewritten and loaded again."""
    moved = f"travel = {travel}\nlocation = {list(map(float, location))}\nlook_at = {list(map(float, look_at))}\n"
    path.write_text(path.read_text().replace("travel = 0.6\n", moved))
    return scenes.load_scenario(path)


def test_a_path_through_the_scene_is_found_and_warned(tmp_path, caplog):
    """A camera path through the ball (centre <0, 55, 0> cm, radius 15) crosses its surface twice,
    at x = -15 and +15 cm; the scene camera's path crosses nothing; render warns (#22)."""
    from render.pipeline import path_crossings, warn_if_paths_cross_the_scene

    path = _turned(tmp_path, [])
    scenario = scenes.load_scenario(path)
    executable = povray.find_povray()
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    assert path_crossings(scenario, scenes.scene_text(scenario.scene), executable, box) == []
    through = _moved(path, 0.6, (0, 55, 0), (0, 55, 100))
    lines = path_crossings(through, scenes.scene_text(through.scene), executable, box)
    assert [line.split(":")[0] for line in lines] == ["cam1", "cam1", "cam2", "cam2"], lines
    xs = sorted(float(line.split("(")[1].split(",")[0]) for line in lines[:2])
    np.testing.assert_allclose(xs, [-0.15, 0.15], atol=1e-9)  # metres, the ball's surface on the path
    warn_if_paths_cross_the_scene(through, scenes.scene_text(through.scene), executable, box)  # render's call
    assert "turned: the trajectory passes through the scene's geometry" in caplog.text


def test_a_path_wholly_inside_an_object_is_found_and_warned(tmp_path, caplog):
    """A 10 cm path at the ball's centre (radius 15 cm) crosses no surface, but every centre is
    inside the ball (its surface counted along six rays); the scene camera's path is inside nothing
    (the floor plane is an open surface to it); a sky sphere the scene's own camera is in too is not
    warned about, and a triangle (which POV-Ray's inside() would refuse) spoils nothing (#22)."""
    from render.pipeline import path_crossings, path_insides, warn_if_paths_cross_the_scene

    path = _turned(tmp_path, [])
    executable = povray.find_povray()
    scenario = scenes.load_scenario(path)
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    assert path_insides(scenario, scenes.scene_text(scenario.scene), executable, box) == []
    inside = _moved(path, 0.1, (0, 55, 0), (0, 55, 100))
    text = scenes.scene_text(inside.scene)
    assert path_crossings(inside, text, executable, box) == []  # no surface on the way: the old warning is silent
    lines = path_insides(inside, text, executable, box)
    ball = next(o for o in scenes.scene_objects(inside.scene) if o.identifier == "Pushbroom_part_2").description
    ball = f"Pushbroom_part_2 ({ball})"  # the ball: the union's second child
    assert lines == [
        f"{name}: its centre is inside {ball} at columns -0.5 to 63.5 (the whole path)" for name in ("cam1", "cam2")
    ], lines
    warn_if_paths_cross_the_scene(inside, text, executable, box)
    assert "turned: the trajectory runs inside the scene's geometry" in caplog.text and ball in caplog.text
    # a sky sphere holding the scene's camera and the whole path: meant to be seen from inside, not warned
    dome = "sphere { 0, 5000 hollow pigment { rgb 0.2 } }\ntriangle { <0, 40, 0>, <5, 60, 0>, <0, 60, 5> }\n"
    (tmp_path / "scene" / "turned.pov").write_text(TURNED + dome)
    domed = scenes.load_scenario(path)
    lines = path_insides(domed, scenes.scene_text(domed.scene), executable, box)
    assert len(lines) == 2 and all(ball in line for line in lines), lines  # the ball, not the dome


def test_a_path_below_an_open_floor_plane_is_found_and_warned(tmp_path, caplog):
    """A path 20 cm below TURNED's floor plane crosses nothing and is inside nothing (a plane encloses
    nothing), but every upward ray meets the floor's underside: warned, naming the scenario file, the
    camera's field and the floor; a back wall plane whose inside holds both the path and the scene's own
    camera (so the scene's side) is not warned about, nor is the path above the floor (#22)."""
    from render.external_paths import paths_behind
    from render.pipeline import path_crossings, path_insides, warn_if_paths_cross_the_scene

    wall = TURNED + "plane { z, 500 pigment { rgb 0.5 } }\n"  # its inside, z < 500, holds every camera
    path = _turned(tmp_path, [], text=wall)
    executable = povray.find_povray()
    scenario = scenes.load_scenario(path)
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    assert paths_behind(scenario, scenes.scene_text(scenario.scene), executable, box) == []
    below = _moved(path, 0.6, (0, -20, -160), (0, -20, 0))
    text = scenes.scene_text(below.scene)
    assert path_crossings(below, text, executable, box) == [] and path_insides(below, text, executable, box) == []
    lines = paths_behind(below, text, executable, box)
    floor = next(o for o in scenes.scene_objects(below.scene) if o.identifier == "Pushbroom_part_3").description
    assert floor == "object (line 10) of turned.pov"  # object { Floor }, the declared plane
    assert lines == [
        f"{path}: cameras.{name}.trajectory: its centre is on the far side of the unbounded surface "
        f"Pushbroom_part_3 ({floor}) from the scene's own camera, at columns -0.5 to 63.5 (the whole path): a path "
        "below a floor plane or behind a wall plane sees that surface's back, not the scene beyond it"
        for name in ("cam1", "cam2")
    ], lines
    warn_if_paths_cross_the_scene(below, text, executable, box)  # render's call
    assert f"{path}: cameras.cam1.trajectory: its centre is on the far side" in caplog.text


def test_a_path_behind_a_plane_of_a_scene_whose_camera_is_not_literal_is_judged_by_its_objects(tmp_path):
    """Without a literal scene camera, the scene's side of an unbounded surface is the side of its bounded
    objects' centres: a back wall plane whose inside (z < 500) holds the path and the objects is not warned
    about (before, every path on a plane's inside was: a wall or sky plane whose normal points away), a path
    below the floor is, the floor named once per camera (#22)."""
    from render.external_paths import paths_behind

    text = TURNED.replace("camera { location <0, 60, -160>", "#declare Eye = <0, 60, -160>;\ncamera { location Eye")
    path = _turned(tmp_path, [], text=text + "plane { z, 500 pigment { rgb 0.5 } }\n")
    path.write_text(
        path.read_text().replace(
            'class = "around_scene_camera"\n',
            'class = "around_scene_camera"\nlocation = [0.0, 60.0, -160.0]\nlook_at = [0.0, 20.0, 0.0]\n',
        )
    )
    executable = povray.find_povray()
    scenario = scenes.load_scenario(path)
    assert scenario.scene.params["camera"]["location"] is None  # not literal: no reference camera
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    assert paths_behind(scenario, scenes.scene_text(scenario.scene), executable, box) == []
    path.write_text(path.read_text().replace("location = [0.0, 60.0", "location = [0.0, -20.0"))
    below = scenes.load_scenario(path)
    lines = paths_behind(below, scenes.scene_text(below.scene), executable, box)
    assert [line.split(": ", 2)[1] for line in lines] == ["cameras.cam1.trajectory", "cameras.cam2.trajectory"]
    assert all(
        "the unbounded surface Pushbroom_part_3 (object (line 11) of turned.pov) from the scene's objects" in line
        for line in lines
    ), lines


def test_a_declared_object_the_scene_places_turned_is_refused_by_name(tmp_path):
    path = _turned(tmp_path, ["Floor", "Box"])
    with pytest.raises(
        DenseError,
        match=r"turned\.toml: scene\.objects: Box: its own trace is nearer than the rendered surface on \d+ of 3072 "
        r"pixels of cam1: the scene places it transformed \(rotate, line 9\) inside union \(line 8\) - declare the "
        r"placed object",
    ) as caught:
        render.render_scenario(path, tmp_path / "out")
    assert "Floor:" not in str(caught.value)  # placed as declared


# --- the sandbox in the pipeline


def test_hostile_scene_file_fails_cleanly_through_render(tmp_path):
    path = _scene_files(tmp_path, "+y", own_camera_away=True)
    scene = tmp_path / "scene" / "balls.pov"
    scene.write_text(scene.read_text() + '#fopen W "../escaped.txt" write #write (W, "x") #fclose W\n')
    with pytest.raises(povray.PovrayError, match="Cannot open"):
        render.render_scenario(path, tmp_path / "out")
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
        assert render.__main__.main([str(path), "--out", str(tmp_path / "out")]) == 2
        message = capsys.readouterr().err
        assert "refusing to render a POV-Ray scene the project did not write without the sandbox" in message
        assert "bubblewrap (bwrap) is not installed" in message and "--unsafe-no-sandbox" in message
        assert not (tmp_path / "out" / "ballsy" / "cam1.png").exists()
        assert render.__main__.main([str(path), "--out", str(tmp_path / "out"), "--unsafe-no-sandbox"]) == 0
        sidecar = Sidecar.load(tmp_path / "out" / "ballsy" / "cam1.json")
        assert sidecar.render.details["sandbox"]["confined"] is False
    finally:
        sandbox.check_available.cache_clear()


def _declaring(path: Path, attack: str = "") -> Path:
    """The balls scenario with a declared wall behind the balls (``objects = ["Wall"]``), and ``attack``
    in the scene file only where the trace parses run (their image is 1 x 1; the renders' are not)."""
    scene = path.parent / "scene" / "balls.pov"
    scene.write_text(
        scene.read_text()
        + "#declare Wall = plane { z, 250 pigment { rgb 0.4 } }\nobject { Wall }\n"
        + (f"#if (image_width = 1)\n{attack}\n#end\n" if attack else "")
    )
    path.write_text(path.read_text().replace('up = "+y"\n', 'up = "+y"\nobjects = ["Wall"]\n'))
    return path


#: Scene text that the trace parses of a hostile scene run: (what it does, the file it would touch).
ESCAPE = f"/tmp/pushbroom-escape-{os.getpid()}.txt"
ATTACKS = {
    "write /tmp": (f'#fopen W "{ESCAPE}" write #write (W, "x") #fclose W', Path(ESCAPE)),
    "write ../": ('#fopen W "../escaped.txt" write #write (W, "x") #fclose W', None),
    "read /etc/passwd": ('#fopen R "/etc/passwd" read #read (R, Secret) #fclose R', None),
}


@pytest.mark.parametrize("attack", sorted(ATTACKS))
def test_a_hostile_scene_with_declared_objects_cannot_escape_through_the_trace(tmp_path, attack):
    """The render of the scene passes (the attack runs only in 1 x 1 parses); the dense trace then
    fails cleanly in the sandbox: nothing written outside, no dense file, no scratch folder left."""
    text, target = ATTACKS[attack]
    path = _declaring(_scene_files(tmp_path, "+y", own_camera_away=False), text)
    with pytest.raises(povray.PovrayError, match="Cannot open"):
        render.render_scenario(path, tmp_path / "out")
    folder = tmp_path / "out" / "ballsy"
    assert (folder / "cam1.png").is_file() and (folder / "cam2.json").is_file()  # the render is kept
    assert Sidecar.load(folder / "cam1.json").dense is None
    assert not list(folder.glob("*.dense.*")) and not list(folder.glob("*_to_*.npz"))
    assert not list(folder.rglob(".dense-*")) and not list(folder.rglob(".sandbox-*"))
    assert not list(tmp_path.rglob("escaped.txt")) and (target is None or not target.exists())
    # the automatic placement traces the same way, when the scenario is rendered (loading traces nothing)
    path.write_text(
        path.read_text().split("[[scene.features]]")[0]
        + "feature_count = 2\n[cameras.cam1]"
        + path.read_text().split("[cameras.cam1]")[1]
    )
    loaded = scenes.load_scenario(path)
    with pytest.raises(
        scenes.ScenarioError, match=r"scene\.objects: tracing the declared objects failed: .*Cannot open"
    ):
        render.render_scenario(loaded, tmp_path / "out2")
    assert target is None or not target.exists()


def test_the_dense_trace_of_a_scene_file_needs_the_sandbox(tmp_path, monkeypatch):
    """Declared objects are traced in the sandbox; without one, refused unless --unsafe-no-sandbox."""
    from render import dense, dense_stage

    path = _declaring(_scene_files(tmp_path, "+y", own_camera_away=False))
    scenario = scenes.load_scenario(path)
    render.render_scenario(path, tmp_path / "out", dense=False)
    folder = tmp_path / "out" / scenario.name
    text = scenes.scene_text(scenario.scene)
    real_which = sandbox.shutil.which
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None if name == "bwrap" else real_which(name))
    sandbox.check_available.cache_clear()
    try:
        with pytest.raises(sandbox.SandboxUnavailable, match="refusing to render .* --unsafe-no-sandbox"):
            dense_stage.update(folder, scenario, text)
        assert not list(folder.glob("*.dense.*"))
        info = dense_stage.update(folder, scenario, text, render.RenderOptions(unsafe_no_sandbox=True))
    finally:
        sandbox.check_available.cache_clear()
    assert set(info) == {"cam1", "cam2"}
    truth = dense.load(folder / "cam1.dense.npz")
    wall = truth.object_id == -1
    assert wall.sum() > 0.5 * truth.hit.size  # the wall at z = 250 cm: +Z forward in both frames
    np.testing.assert_allclose(truth.point[wall][:, 2], 2.5, atol=1e-9)
