"""Scene files of the user's (scenes/external.py): frame, parsing, loading, bad input."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from core.colour import srgb8_from_linear, srgb_from_linear
from pushbroom import rotation
from scenes import ScenarioError, external_sdl, load_scenario, scene_text
from scenes.external import HUES, SceneFrame, marker_pigment, scene_camera, scene_gamma
from scenes.external_sdl import scene_handedness
from scenes.markers import PALETTE

SCENE = """// a small +Y up scene in centimetres
#version 3.7;
global_settings { assumed_gamma 1.0 }
/* camera { location <9, 9, 9> } in a comment does not count */
camera { location <0, 40, -150>  // the author's view
         look_at <0.0, 0, 0> angle 60 }
light_source { <0, 500, -500> rgb 1 }
plane { z, 300 pigment { rgb 0.5 } }
"""

SCENARIO = """width = 160
[render]
antialias = false
[scene]
file = "scene/room.pov"
metres_per_unit = 0.01
up = "+y"
marker_radius = 3.0
[[scene.features]]
id = 1
position = [-20.0, 10.0, 0.0]
[[scene.features]]
id = 2
position = [20.0, -10.0, 50.0]
hue = 240
[[scene.features]]
id = 3
position = [0.0, 30.0, 20.0]
[cameras.cam1]
f = 100.0
height = 96
[cameras.cam1.trajectory]
class = "around_scene_camera"
travel = 1.2
look = 0.12
[cameras.cam2]
f = 100.0
height = 96
[cameras.cam2.trajectory]
class = "around_scene_camera"
travel = 1.2
look = -0.12
"""


@pytest.fixture
def scenario_file(tmp_path):
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "room.pov").write_text(SCENE)
    path = tmp_path / "mine.toml"
    path.write_text(SCENARIO)
    return path


# --- the frame


@pytest.mark.parametrize("up, scene_up", [("+y", (0, 1, 0)), ("+z", (0, 0, 1)), ("-y", (0, -1, 0))])
def test_frame_maps_the_scene_up_axis_to_world_minus_y(up, scene_up):
    frame = SceneFrame(0.25, up)
    np.testing.assert_allclose(frame.to_world(scene_up), [0.0, -0.25, 0.0])
    np.testing.assert_allclose(frame.to_world([1, 0, 0]), [0.25, 0.0, 0.0])  # x stays right
    points = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(frame.to_scene(frame.to_world(points)), points, atol=1e-15)


def test_frame_handedness_keeps_the_authors_camera_unmirrored():
    """det U = -det(right, up, direction) of the camera the frame is written for (scenes/external.py)."""
    pov_default = np.linalg.det(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]]))  # right x, up y, direction z
    landscape = np.linalg.det(np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]]))  # right x, up z, direction y
    assert np.linalg.det(SceneFrame(1.0, "+y").world_from_scene) == pytest.approx(-pov_default)
    assert np.linalg.det(SceneFrame(1.0, "+z").world_from_scene) == pytest.approx(-landscape)


@pytest.mark.parametrize("up", ["+y", "+z", "-y"])
@pytest.mark.parametrize("handedness", ["left", "right"])
def test_frame_determinant_is_minus_the_cameras_handedness_and_up_stays_up(up, handedness):
    """det U = -h (h = +1 left, -1 right); the mirror reverses the scene's x and keeps its up axis."""
    frame = SceneFrame(0.25, up, handedness)
    assert np.linalg.det(frame.axes) == pytest.approx(-1.0 if handedness == "left" else 1.0)
    np.testing.assert_allclose(frame.world_from_scene, 0.25 * frame.axes)
    np.testing.assert_allclose(frame.axes[:, 1:], SceneFrame(0.25, up).axes[:, 1:])  # only x may turn
    points = np.random.default_rng(2).normal(size=(4, 3))
    np.testing.assert_allclose(frame.to_scene(frame.to_world(points)), points, atol=1e-15)


@pytest.mark.parametrize(
    "camera, expected",
    [
        ("camera { location <0, 1, -5> look_at 0 }", "left"),  # POV-Ray's default vectors
        ("camera { right x*image_width/image_height location <0, 1, -5> look_at 0 }", "left"),
        ("camera { right -x*image_width/image_height look_at 0 }", "right"),
        ("camera { right <-1.33, 0, 0> }", "right"),
        ("camera { right -1.33*x up y direction -z }", "left"),
        # benchmark.pov: +Z up, right -x -> left-handed (POV-Ray's default frame, turned)
        ("camera { direction y sky z up z right -x*image_width/image_height look_at <-1, -1, 0.9> }", "left"),
        # landscape.pov, balcony.pov: +Z up, right x -> right-handed
        ("camera { direction y sky z up z right x*image_width/image_height look_at 0 }", "right"),
        ("camera { direction <0, 0, 2> up <0, 1, 0> right x*image_width/image_height }", "left"),  # chess2
        ("sphere { 0, 1 }", "left"),  # no camera: POV-Ray's default
    ],
)
def test_scene_handedness_is_povrays_look_at_rule(camera, expected):
    assert scene_handedness(camera)[0] == expected


def test_scene_handedness_says_why_it_cannot_tell():
    assert "is not a literal vector expression: 'R" in scene_handedness("camera { right R look_at 0 }")[1]
    assert "has a scale" in scene_handedness("camera { right x scale <-1, 1, 1> }")[1]
    assert "after look_at" in scene_handedness("camera { look_at 0 right -x }")[1]
    assert "differ in handedness" in scene_handedness("camera { right x } camera { right -x }")[1]
    assert "declared camera" in scene_handedness("#declare C = camera { }\ncamera { C }")[1]


#: A scene with what the reader must get right: comments, strings with braces, a declared
#: camera, a macro that makes an object (called at top level and inside an object), a loop, an
#: #if, an include of the scene's own that places an object and sets a camera.
READER = """// camera { in a comment }
/* sphere { 0, 1 } in a block comment */
#version 3.7;
global_settings { assumed_gamma 1.0 }
#declare Title = "union { not an object";
#declare Cam = camera { location -5*z }
camera { Cam }
background { rgb 0.1 }
#macro Ball(R) sphere { 0, R } #end
#declare Thing = union { Ball(1) box { -1, 1 } }
object { Thing translate x }
#declare I = 0;
#while (I < 3)
  object { Ball(0.2) translate <I, 2, 0> }
  #declare I = I + 1;
#end
#if (0) box { 0, 1 } #end
Ball(0.5)
#include "own.inc"
#include "colors.inc"
light_source { <0, 9, -9> rgb 1 }
fog { distance 100 }
"""


def test_objects_text_finds_every_top_level_object_statement():
    included = {"own.inc": "camera { location 9 }\nplane { y, -1 }\n"}
    copy, left_out, parts = external_sdl.objects_text(READER, included.get)
    assert left_out == ["global_settings (line 4)", "camera (line 7)", "background (line 8)",
                        "camera (line 1 of own.inc)", "fog (line 22)"]  # fmt: skip
    assert [label for _, label, _ in parts] == [
        "object (line 11)", "object (line 14)", "box (line 17)", "Ball() (line 18)", "plane (line 2 of own.inc)"
    ]  # fmt: skip
    assert copy.count("\n") >= READER.count("\n")  # line numbers of the file kept (the include added)
    assert '"union { not an object"' in copy and "#declare Cam = camera" in copy  # a string, a declaration
    assert "#macro Ball(R) sphere { 0, R } #end" in copy  # a macro body is no statement
    assert "light_source { <0, 9, -9> rgb 1 }" in copy  # no geometry: stays as it is
    assert "#declare Pushbroom_part_2 = union { #ifdef (Pushbroom_previous)" in copy  # the loop's passes add up


#: Ids below one statement (#22): a union's children, and the children of a declared union an
#: object statement places (woodbox.pov's union, chess2.pov's object { Pieces }), each its own part.
UNIONS = """#declare Pair = union { sphere { <1, 0, 0>, 0.5 } box { -1, 1 translate 3*y } }
#declare Twice = union { sphere { 0, 1 } }
#declare Twice = union { sphere { 0, 2 } }
#macro Ball(R) sphere { 0, R } #end
union { sphere { <0, 0, 0>, 1 } // the first
  sphere { <0, 3, 0>, 1 } rotate -y*35 translate x }
object { Pair scale 2 }
merge { sphere { 0, 1 } sphere { x, 1 } }
union { sphere { 0, 1 } #if (1) box { 0, 1 } #end }
union { Ball(1) sphere { 0, 2 } }
object { Twice }
#declare Stream = seed(7);
union { sphere { 0, 1 } sphere { x, 1 } rotate 360*rand(Stream)*y }
#declare Shaken = union { sphere { 0, 1 } box { 0, 1 } translate rand(Stream)*x }
object { Shaken }
"""


def test_objects_text_gives_each_child_of_a_union_its_own_part():
    copy, _, parts = external_sdl.objects_text(UNIONS, lambda name: None)
    assert [(label, sdl) for _, label, sdl in parts] == [
        ("union (line 5) > sphere (line 5)", "object { sphere { <0, 0, 0>, 1 } rotate -y*35 translate x  }"),
        ("union (line 5) > sphere (line 6)", "object { sphere { <0, 3, 0>, 1 } rotate -y*35 translate x  }"),
        ("object (line 7) > Pair > sphere (line 1)", "object { sphere { <1, 0, 0>, 0.5 } scale 2  }"),
        ("object (line 7) > Pair > box (line 1)", "object { box { -1, 1 translate 3*y } scale 2  }"),
        ("merge (line 8)", "merge { sphere { 0, 1 } sphere { x, 1 } }"),  # its children do not render apart
        ("union (line 9)", "union { sphere { 0, 1 } #if (1) box { 0, 1 } #end }"),  # a directive: one part
        ("union (line 10)", "union { Ball(1) sphere { 0, 2 } }"),  # a macro call: one part
        ("object (line 11)", "object { Twice }"),  # declared twice: its value is not read from the text
        # a draw of random numbers: split, each part would draw again and move the scene's later draws
        ("union (line 13)", "union { sphere { 0, 1 } sphere { x, 1 } rotate 360*rand(Stream)*y }"),
        ("object (line 15)", "object { Shaken }"),
    ]  # fmt: skip
    assert copy.count("\n") == UNIONS.count("\n")  # line numbers kept


def test_materials_follow_the_identifiers_an_object_uses():
    text = """#declare F_Mirror = finish { reflection { 0.3 } }
#declare T_Shiny = texture { pigment { rgb 1 } finish { F_Mirror specular 0.4 } }
#declare T_Matte = texture { pigment { rgb 0.5 } finish { specular 0 reflection 0 } }
#declare Glass = material { texture { pigment { rgbf <1, 1, 1, 0.9> } } interior { ior 1.5 } }
"""
    table = external_sdl.declarations([text])
    assert external_sdl.materials("sphere { 0, 1 texture { T_Shiny } }", table) == {
        "reflection": "F_Mirror",
        "specular": "T_Shiny",
    }
    assert external_sdl.materials("box { 0, 1 texture { T_Matte } }", table) == {}  # literal zeros
    assert external_sdl.materials("sphere { 0, 1 material { Glass } }", table) == {"refraction": "Glass"}
    assert external_sdl.materials("sphere { 0, 1 finish { phong 1 } }", table) == {"phong": "the statement"}
    lights, problem = external_sdl.scene_lights("light_source { <1, 2, 3>*10 rgb 1 }\nlight_source { <0, 5, 0> rgb 1 }")
    assert lights == [[10.0, 20.0, 30.0], [0.0, 5.0, 0.0]] and problem is None
    assert "is moved (translate)" in external_sdl.scene_lights("light_source { <0, 0, 0> rgb 1 translate y }")[1]


def _part_extents(folder, povray_executable, head: str, parts) -> dict:
    """POV-Ray's extents of the trace copy's ``Pushbroom_part_<k>`` after ``head`` (``"part<k>" -> "min max"``),
    and any other ``#debug`` line starting with ``part``; the probe must parse."""
    import subprocess

    probe = "".join(
        f'#debug concat("part{k} ", vstr(3, min_extent(Pushbroom_part_{k}), " ", 0, 3), " ", '
        f'vstr(3, max_extent(Pushbroom_part_{k}), " ", 0, 3), "\\n")\n'
        for k in parts
    )
    (folder / "probe.pov").write_text(head + probe)
    run = subprocess.run(
        [povray_executable, "+W1", "+H1", "-D", "+Iprobe.pov", "+Oprobe.png"],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    assert "Parse Error" not in run.stderr, run.stderr[-2000:]
    return dict(line.split(" ", 1) for line in run.stderr.splitlines() if line.startswith("part"))


@pytest.mark.povray
def test_objects_text_is_the_scene_povray_renders(tmp_path, povray_executable):
    """Parsed after the scene, the parts hold what it instantiates: the loop's three balls, the
    box of the false #if not; the copy parses (no camera in it, no redeclared function)."""

    (tmp_path / "own.inc").write_text("plane { y, -1 }\n")
    (tmp_path / "scene.pov").write_text(READER + "#declare F = function(x) { x * 2 }\n")
    copy, _, parts = external_sdl.objects_text((tmp_path / "scene.pov").read_text(), lambda name: None)
    head = f'#include "scene.pov"\n{copy}\n#ifndef (Pushbroom_part_3) #debug "part3 none\\n" #end\n'
    lines = _part_extents(tmp_path, povray_executable, head, (1, 2))
    assert lines["part1"] == "0.000 -1.000 -1.000 2.000 1.000 1.000"  # Thing, translated
    assert lines["part2"] == "-0.200 1.800 -0.200 2.200 2.200 0.200"  # three balls at x = 0, 1, 2
    assert lines["part3"] == "none"  # in the #if (0): never instantiated


@pytest.mark.povray
def test_the_children_of_a_union_are_placed_as_rendered(tmp_path, povray_executable):
    """Parsed by POV-Ray, each child part of UNIONS is where the union places it: turned and moved."""

    copy, _, parts = external_sdl.objects_text(UNIONS, lambda name: None)
    head = f"#version 3.7;\nglobal_settings {{ assumed_gamma 1 }}\n{copy}\n"
    lines = _part_extents(tmp_path, povray_executable, head, (1, 2, 3))
    assert lines["part1"] == "0.000 -1.000 -1.000 2.000 1.000 1.000"  # the first ball, turned, then moved +x
    assert lines["part2"] == "0.000 2.000 -1.000 2.000 4.000 1.000"  # the second, alone
    assert lines["part3"] == "1.000 -1.000 -1.000 3.000 1.000 1.000"  # Pair's ball, scaled by the object


@pytest.mark.parametrize(
    ("camera", "horizontal", "vertical"),
    [
        ("camera { location <0, 0, -5> angle 90 right x*image_width/image_height look_at 0 }", 90.0, 73.7398),
        ("camera { direction <0, 0, 2> up <0, 1, 0> right x*image_width/image_height }", 36.8699, 28.0725),  # chess2
        ("camera { location <0, 0, -5> }", 67.2478, 53.1301),  # POV-Ray's default: right 1.33, direction 1
    ],
)
def test_scene_view_is_povrays_field_of_view(camera, horizontal, vertical):
    view = external_sdl.scene_view(camera, aspect=4 / 3)
    assert view["problem"] is None
    assert np.degrees([view["horizontal"], view["vertical"]]) == pytest.approx([horizontal, vertical], abs=1e-4)


def test_scene_view_says_why_it_cannot_tell():
    assert "orthographic" in external_sdl.scene_view("camera { orthographic location -5*z }")["problem"]
    assert "angle" in external_sdl.scene_view("camera { angle A }")["problem"]
    assert "2 camera statements" in external_sdl.scene_view("camera { } camera { }")["problem"]
    assert "right" in external_sdl.scene_view("camera { right x/0 }")["problem"]  # not a ZeroDivisionError
    assert "between 0 and 180" in external_sdl.scene_view("camera { angle 0 }")["problem"]
    assert "between 0 and 180" in external_sdl.scene_view("camera { angle 180 }")["problem"]


def test_framing_is_suggested_from_the_scene_camera(scenario_file, capsys):
    """SCENE's camera: angle 60 (right 1.33), 1.5524 m from its look_at: f gives its vertical field
    of view to 48 rows, travel sweeps its horizontal one at look_at, width = 1.33 x 48."""
    from scenes import suggest
    from scenes.external_trajectory import suggest_framing

    found = suggest_framing(load_scenario(scenario_file).scene, 48)
    direction = 0.665 / np.tan(np.radians(30))
    assert found["f"] == pytest.approx(48 * direction, abs=0.05)
    assert found["travel"] == pytest.approx(2 * np.hypot(0.4, 1.5) * np.tan(np.radians(30)), abs=5e-4)
    assert found["width"] == 64 and found["problem"] is None
    assert suggest.main([str(scenario_file), "--height", "48"]) == 0
    assert f"[cameras.camN] f = {found['f']}" in capsys.readouterr().out
    scenario_file.parent.joinpath("scene", "room.pov").write_text(SCENE.replace("angle 60", "angle A"))
    assert suggest.main([str(scenario_file)]) == 1
    assert "cannot suggest f and travel: its camera's angle (line 5) is not a literal number" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        suggest.main([str(scenario_file), "--aspect", "nan"])
    scenario_file.parent.joinpath("scene", "room.pov").write_text(
        SCENE.replace("look_at <0.0, 0, 0>", "look_at <0, 40, -150>")
    )
    assert suggest.main([str(scenario_file)]) == 2  # the scenario itself is refused, by name
    assert "trajectory.look_at: expected a point other than location" in capsys.readouterr().err


def test_the_handedness_is_read_from_the_scene_camera_or_stated(scenario_file):
    room = scenario_file.parent / "scene" / "room.pov"
    scene = load_scenario(scenario_file).scene
    assert (scene.params["handedness"], scene.params["handedness_from"]) == ("left", "the scene camera (line 5)")
    position = scene.features[0].position  # scene (-20, 10, 0) cm: left, up
    room.write_text(SCENE.replace("look_at <0.0", "right -x*image_width/image_height look_at <0.0"))
    mirrored = load_scenario(scenario_file).scene
    assert mirrored.params["handedness"] == "right"
    np.testing.assert_allclose(mirrored.features[0].position, position * [-1, 1, 1])  # x turned, up kept
    room.write_text(SCENE.replace("look_at <0.0", "right R look_at <0.0"))
    with pytest.raises(
        ScenarioError,
        match=r"mine\.toml: scene\.handedness: missing, and its camera's right \(line 5\) is not a literal "
        r"vector expression: 'R'.*give handedness = \"left\"",
    ):
        load_scenario(scenario_file)
    scenario_file.write_text(SCENARIO.replace('up = "+y"', 'up = "+y"\nhandedness = "right"'))
    stated = load_scenario(scenario_file).scene
    assert (stated.params["handedness"], stated.params["handedness_from"]) == ("right", "stated")
    scenario_file.write_text(SCENARIO.replace('up = "+y"', 'up = "+y"\nhandedness = "mirror"'))
    with pytest.raises(ScenarioError, match=r"scene\.handedness"):
        load_scenario(scenario_file)


def test_frame_sdl_is_povrays_row_vector_matrix():
    frame = SceneFrame(0.5, "+z")
    numbers = [float(x) for x in frame.sdl().split("<")[1].split(">")[0].split(",")]
    matrix = np.array(numbers[:9]).reshape(3, 3)  # POV-Ray: p' = p @ matrix (+ the last row)
    p = np.array([1.0, -2.0, 3.0])
    np.testing.assert_allclose(p @ matrix, frame.to_scene(p))
    assert numbers[9:] == [0.0, 0.0, 0.0]


# --- parsing the scene's text


def test_scene_camera_reads_literal_location_and_look_at():
    camera = scene_camera(SCENE)
    assert camera == {"line": 5, "location": [0.0, 40.0, -150.0], "look_at": [0.0, 0.0, 0.0], "problem": None}


def test_scene_camera_says_why_a_value_is_missing():
    camera = scene_camera("#declare CamLoc = <5, 10, -10>;\ncamera { location CamLoc look_at <0, 0, 0> }\n")
    assert camera["location"] is None and camera["look_at"] == [0.0, 0.0, 0.0]
    assert "location (line 2) is not a literal vector: 'CamLoc" in camera["problem"]
    two = scene_camera("#if (A) camera { location <1, 2, 3> } #else camera { location <4, 5, 6> } #end")
    assert two["location"] is None and "2 camera statements" in two["problem"]
    assert scene_camera("sphere { 0, 1 }")["problem"] == "the scene file has no camera statement"
    # POV-Ray's Tango.pov: the transforms move the camera after its literal location and look_at
    moved = scene_camera("camera {ultra_wide_angle location <0,0,-55> look_at <0,0,0> angle 100 rotate <0,32,45>}")
    assert moved["location"] is None and moved["look_at"] is None and moved["line"] == 1
    assert "its camera (line 1) is moved by 'rotate' after its location and look_at" in moved["problem"]


@pytest.mark.parametrize(
    "text, expected",
    [
        ("#version 3.7;\nglobal_settings { assumed_gamma 2.2 }", (2.2, None)),
        ("#version 3.6;\n", ("off", None)),
        ("#version 3.7;\n", (1.0, None)),
        ("// assumed_gamma 2.2\n#version 3.7;", (1.0, None)),
    ],
)
def test_scene_gamma(text, expected):
    assert scene_gamma(text) == expected


def test_scene_gamma_refuses_to_guess():
    assert "[1.0, 2.2]" in scene_gamma("global_settings { assumed_gamma 1.0 } global_settings { assumed_gamma 2.2 }")[1]
    assert "literal" in scene_gamma("global_settings { assumed_gamma G }")[1]


@pytest.mark.parametrize("gamma", [1.0, 2.2, 1.3, "off"])
def test_marker_pigment_is_stored_as_the_palette_colour(gamma):
    """POV-Ray stores srgb(c ** G) (or c, gamma off), measured: the pigment undoes it."""
    for entry in PALETTE:
        pigment = np.array(marker_pigment(entry.rgb, gamma))
        stored = srgb_from_linear(pigment) if gamma == "off" else srgb_from_linear(pigment ** float(gamma))
        stored = np.round(255 * (pigment if gamma == "off" else stored)).astype(int)
        assert tuple(stored) == entry.srgb8
    assert srgb8_from_linear(marker_pigment(PALETTE[0].rgb, 2.2)) == (255, 0, 0)


# --- loading


def test_load_puts_features_in_the_world_frame(scenario_file):
    scenario = load_scenario(scenario_file)
    features = scenario.scene.features
    np.testing.assert_allclose(features[0].position, [-0.2, -0.1, 0.0])  # +Y up centimetres -> metres, +Y down
    assert features[0].marker.radius == pytest.approx(0.03)
    assert [f.marker.hue for f in features] == [HUES[0], 240.0, HUES[1]]  # own hue, else the next free one
    text = scene_text(scenario.scene)
    assert f'#include "{scenario_file.parent / "scene" / "room.pov"}"' in text
    after = external_sdl._strip_comments(text.split("#version Pushbroom_version")[0].split("room.pov")[-1])
    assert "Pushbroom_scene_from_world" in text and not re.search(r"(?<![#\w])camera\s*\{", after)
    assert "#declare Pushbroom_part_1 = union { #ifdef (Pushbroom_previous)" in text  # the plane, a part for trace()


def test_around_scene_camera_starts_at_the_scene_camera(scenario_file):
    scenario = load_scenario(scenario_file)
    cam1, cam2 = scenario.cameras
    spec = scenario.camera_specs[0]["trajectory"]
    assert spec["class"] == "LinearPushbroom"  # plain data that the sidecar rebuilds
    middle = (cam1.width - 1) / 2
    cam_from_world, centre = cam1.frames(np.array([middle]))
    np.testing.assert_allclose(centre[0], [0.0, -0.4, -1.5], atol=1e-12)  # <0, 40, -150> cm, +Y up
    # With look = 0 the optical axis k would point at look_at; look turns it by phi only.
    k0 = rotation(spec["theta"], spec["phi"] - 0.12, 0.0)[2]
    np.testing.assert_allclose(k0, np.array([0.0, 0.4, 1.5]) / math.hypot(0.4, 1.5), atol=1e-12)
    np.testing.assert_allclose(cam_from_world[0, 0, 1], 0.0, atol=1e-15)  # i horizontal: a vertical view plane
    assert cam2.trajectory.phi == pytest.approx(spec["phi"] - 0.24)


def test_around_scene_camera_6dof_and_given_location(scenario_file):
    text = SCENARIO.replace(
        "travel = 1.2\nlook = 0.12",
        'travel = 1.2\nmotion = "6dof"\nlocation = [10.0, 40.0, -150.0]\namplitude = { psi = 0.02 }',
    )
    scenario_file.write_text(text)
    spec = load_scenario(scenario_file).camera_specs[0]["trajectory"]
    assert spec["class"] == "General6DOF"
    middle = np.array(spec["offset"][3:]) + 0.5 * np.array(spec["rate"][3:])  # s = 0.5: the given location
    np.testing.assert_allclose(middle, [0.1, -0.4, -1.5], atol=1e-12)
    assert spec["amplitude"][2] == 0.02


BAD = [
    ('file = "scene/room.pov"', 'file = "scene/nothere.pov"', r"mine\.toml: scene\.file: no such file: .*nothere\.pov"),
    ('file = "scene/room.pov"', 'file = "scene"', r"mine\.toml: scene\.file: expected a file, got a folder"),
    ('up = "+y"', 'up = "y"', r"mine\.toml: scene\.up: expected one of '\+y', '\+z', '-y', got 'y'"),
    ("metres_per_unit = 0.01", "metres_per_unit = 0", r"mine\.toml: scene\.metres_per_unit: expected a value > 0\.0"),
    ("hue = 240", "hue = 245", r"mine\.toml: scene\.features\[1\]\.hue: expected one of the palette's hues"),
    ("hue = 240", "hue = [240]", r"mine\.toml: scene\.features\[1\]\.hue: expected a number, got an array"),
    (
        "id = 3\n",
        'id = 3\nname = "lamp"\nhue = 240\n',
        r"mine\.toml: scene\.features\[2\]\.hue: hue 240 is named by feature 2 \(f2\) and by feature 3 \(lamp\): "
        r"each feature needs a hue of its own",
    ),
    (
        "[[scene.features]]\nid = 1\n",
        'include_paths = ["lib"]\n[[scene.features]]\nid = 1\n',
        r"mine\.toml: scene\.include_paths\[0\]: no such folder: .*lib",
    ),
    ("travel = 1.2\nlook = 0.12", "look = 0.12", r"mine\.toml: cameras\.cam1\.trajectory\.travel: missing"),
    (
        "travel = 1.2\nlook = 0.12",
        "travel = 1.2\namplitude = { psi = 0.1 }",
        r'cameras\.cam1\.trajectory\.amplitude: only with motion = "6dof"',
    ),
    (
        "travel = 1.2\nlook = 0.12",
        'travel = 1.2\nmotion = "6dof"\namplitude = { pis = 0.1 }',
        r"cameras\.cam1\.trajectory\.amplitude\.pis: unknown key \(did you mean 'psi'\?\)",
    ),
    ("[scene]\n", '[scene]\ngenerator = "room"\n', r"mine\.toml: scene\.generator: unknown key"),
    (
        "[scene.features]]\nid = 1\nposition = [-20.0, 10.0, 0.0]",
        "[scene.features]]\nid = 1\nposition = [-20.0, 10.0, 0.0]\nradius = -1",
        r"mine\.toml: scene\.features\[0\]\.radius: expected a value > 0\.0",
    ),
    (
        "[cameras.cam1]\n",
        "[scene.sandbox]\ncpu_seconds = 0\n[cameras.cam1]\n",
        r"mine\.toml: scene\.sandbox\.cpu_seconds: expected a value >= 1\.0",
    ),
    (
        "[cameras.cam1]\n",
        "[scene.sandbox]\nwall_second = 5\n[cameras.cam1]\n",
        r"mine\.toml: scene\.sandbox\.wall_second: unknown key \(did you mean 'wall_seconds'\?\)",
    ),
    (
        "position = [0.0, 30.0, 20.0]",
        "position = [0.0, 30.0, 2000.0]",
        r"mine\.toml: cameras\.cam1\.not_seen: feature 3 \(f3\) .* is not cleanly seen by cam1",
    ),
    ('up = "+y"\n', 'up = "+y"\nobjects = "Wall"\n', r"mine\.toml: scene\.objects: expected an array of the names"),
    (
        'up = "+y"\n',
        'up = "+y"\nobjects = ["Wall", "9x"]\n',
        r"mine\.toml: scene\.objects\[1\]: expected a POV-Ray identifier .* got '9x'",
    ),
    (
        'up = "+y"\n',
        'up = "+y"\nobjects = ["Pushbroom_scene"]\n',
        r"mine\.toml: scene\.objects\[0\]: 'Pushbroom_scene': names starting with Pushbroom_ or Feature_ are",
    ),
    (
        'up = "+y"\n',
        'up = "+y"\nobjects = ["Wall", "Wall"]\n',
        r"mine\.toml: scene\.objects\[1\]: 'Wall' is listed twice",
    ),
    (
        'up = "+y"\n',
        'up = "+y"\nobjects = ["Wall"]\nfeature_count = 3\n',
        r"mine\.toml: scene\.features: expected either \[\[scene\.features\]\] or feature_count, not both",
    ),
    ('up = "+y"\n', 'up = "+y"\nseed = 3\n', r"mine\.toml: scene\.seed: only with feature_count"),
]


@pytest.mark.parametrize("old, new, message", BAD, ids=[b[2].split(": ")[1] for b in BAD])
def test_bad_scene_file_scenarios_name_file_and_field(scenario_file, old, new, message):
    text = SCENARIO
    assert old in text, old
    scenario_file.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=message):
        load_scenario(scenario_file)


def test_a_non_literal_scene_camera_asks_for_the_location(scenario_file):
    (scenario_file.parent / "scene" / "room.pov").write_text(SCENE.replace("<0, 40, -150>", "CamLoc"))
    with pytest.raises(
        ScenarioError,
        match=r"mine\.toml: cameras\.cam1\.trajectory\.location: missing: its camera's "
        r"location \(line 5\) is not a literal vector: 'CamLoc",
    ):
        load_scenario(scenario_file)


def test_an_unknown_gamma_asks_for_assumed_gamma(scenario_file):
    (scenario_file.parent / "scene" / "room.pov").write_text(SCENE.replace("assumed_gamma 1.0", "assumed_gamma G"))
    with pytest.raises(ScenarioError, match=r"mine\.toml: scene\.assumed_gamma: missing, and the scene file sets"):
        load_scenario(scenario_file)
    scenario_file.write_text(SCENARIO.replace('up = "+y"', 'up = "+y"\nassumed_gamma = 2.2'))
    assert load_scenario(scenario_file).scene.params["assumed_gamma"] == 2.2


def test_the_readme_example_loads(tmp_path):
    """README.md "Render your own scene": its scenario is a valid file (rendered by hand, it passes validation)."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    text = readme.split("## Render your own scene")[1].split("```toml\n")[1].split("```")[0]
    if not Path("/usr/share/doc/povray/examples/advanced/desk/desk.pov").is_file():
        pytest.skip("povray-examples is not installed")
    path = tmp_path / "mydesk.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    assert len(scenario.scene.features) == 3 and scenario.camera_specs[0]["trajectory"]["class"] == "LinearPushbroom"


# --- declared objects and automatic features (what needs no POV-Ray) --------------------------


def _without_features(text: str) -> str:
    return text.split("[[scene.features]]")[0] + "[cameras.cam1]" + text.split("[cameras.cam1]")[1]


@pytest.mark.parametrize(
    "extra, message",
    [
        ("feature_count = 13\n", r"mine\.toml: scene\.feature_count: expected a value <= 12"),  # no objects needed
        ('objects = ["Wall"]\nfeature_count = 13\n', r"mine\.toml: scene\.feature_count: expected a value <= 12"),
        (
            'objects = ["Wall"]\nfeature_count = 3\nhues = [0, 180]\n',
            r"mine\.toml: scene\.hues: expected an array of at least feature_count = 3 palette hues",
        ),
        (
            'objects = ["Wall"]\nfeature_count = 2\nhues = [0, 0]\n',
            r"mine\.toml: scene\.hues\[1\]: hue 0 is hues\[0\] too: features 1 and 2 would have one colour",
        ),
        (
            'objects = ["Wall"]\nfeature_count = 2\nhues = [0, 5]\n',
            r"mine\.toml: scene\.hues\[1\]: expected one of the palette",
        ),
        ("", r"mine\.toml: scene\.features: missing: give \[\[scene\.features\]\], or feature_count \(features"),
    ],
)
def test_bad_automatic_features_name_the_field(scenario_file, extra, message):
    scenario_file.write_text(_without_features(SCENARIO).replace('up = "+y"\n', 'up = "+y"\n' + extra))
    with pytest.raises(ScenarioError, match=message):
        load_scenario(scenario_file)


def test_declared_objects_get_the_object_table_in_the_world_frame(scenario_file):
    from render.dense import has_object_table
    from scenes import scene_objects

    plain_scene = load_scenario(scenario_file).scene
    plain = scene_text(plain_scene)
    assert has_object_table(plain)  # every object the scene instantiates, without any declared
    assert [(o.identifier, o.id, o.whole) for o in scene_objects(plain_scene)][:1] == [("Pushbroom_part_1", -1, True)]
    assert "#declare Pushbroom_scene = union { object { Pushbroom_objects[0] } object { Pushbroom_objects[1] }" in plain
    assert "#ifdef (Pushbroom_tracing)" in plain  # renders do not parse the copy
    scenario_file.write_text(SCENARIO.replace('up = "+y"\n', 'up = "+y"\nobjects = ["Wall", "Lamp"]\n'))
    scene = load_scenario(scenario_file).scene
    text = scene_text(scene)
    assert has_object_table(text)
    table = scene_objects(scene)
    assert [(o.identifier, o.id) for o in table] == [
        ("Wall", -1),
        ("Lamp", -2),
        ("Pushbroom_part_1", -3),
        ("Feature_1", 1),
        ("Feature_2", 2),
        ("Feature_3", 3),
    ]
    assert "object { Wall transform { Pushbroom_world_from_scene } }" in text
    assert "#declare Pushbroom_object_ids = array[6] { -1, -2, -3, 1, 2, 3 }" in text
    # the declared objects only name ids: the traced scene is the scene's objects and the markers
    assert (
        "#declare Pushbroom_declared = union { object { Pushbroom_objects[0] } object { Pushbroom_objects[1] } }"
        in text
    )
    assert "#declare Pushbroom_scene = union { object { Pushbroom_objects[2] } object { Pushbroom_objects[3] }" in text
    assert "#ifndef (Lamp) #error" in text  # a name the file does not declare stops the parse, naming it
    # the markers are declared in the world frame and placed once, in the scene's frame
    assert text.count("object { Feature_1 }") == 1 and "#declare Feature_1 = sphere { <-0.2, -0.1, 0.0>" in text
    # the frame of the table is the inverse of the one the markers and the camera go through
    assert "#declare Pushbroom_world_from_scene = transform { Pushbroom_scene_from_world inverse }" in text
    assert text.index("#declare Pushbroom_scene_from_world") < text.index("Pushbroom_world_from_scene")


def test_an_include_edited_within_one_process_is_read_again(scenario_file):
    """The scene's parts are cached by what they are read from: the file and its own includes
    (#22: an edited include file left stale parts while the scene file's hash was the same)."""
    from scenes import scene_objects

    room = scenario_file.parent / "scene" / "room.pov"
    room.write_text(SCENE + '#include "own.inc"\n')
    (room.parent / "own.inc").write_text("sphere { <0, 20, 0>, 5 }\n")
    before = scene_objects(load_scenario(scenario_file).scene)
    assert [o.description for o in before if o.whole] == [
        "plane (line 8) of room.pov",
        "sphere (line 1 of own.inc) of room.pov",
    ]
    (room.parent / "own.inc").write_text("sphere { <0, 20, 0>, 5 }\nbox { -1, 1 }\n")  # the scene file unchanged
    after = load_scenario(scenario_file)
    parts = [o.description for o in scene_objects(after.scene) if o.whole]
    assert parts[-1] == "box (line 2 of own.inc) of room.pov", parts
    assert "box { -1, 1 }" in scene_text(after.scene)  # the trace parses the new copy


#: Guarded includes (#22): an include guard in the included file (included twice: its objects once),
#: a guard around the #include itself, and an include made only when its file exists.
GUARDED = """#version 3.7;
plane { y, 0 }
#include "self.inc"
#include "self.inc"
#ifndef (Site_Inc) #declare Site_Inc = 1; #include "site.inc" #end
#if (file_exists("opt.inc")) #include "opt.inc" #end
#if (file_exists("absent.inc")) #include "absent.inc" #end
"""
GUARDED_FILES = {
    "self.inc": "#ifndef (Self_Inc)\n#declare Self_Inc = 1;\nsphere { <-40, 20, 0>, 15 }\n#end\n",
    "site.inc": "box { <20, 0, -10>, <50, 30, 20> }\n",
    "opt.inc": "cylinder { <0, 0, 60>, <0, 50, 60>, 8 }\n",
}


@pytest.mark.povray
def test_guarded_includes_are_traced_as_rendered(tmp_path, povray_executable):
    """Parsed after the scene, the copy's guards go as they went in the render: the guarded sphere once
    (its second include renders nothing), the box behind a guard at its #include, the cylinder whose file
    exists (before, both guards were already declared when the copy was parsed: sphere and box missing)."""
    for name, text in GUARDED_FILES.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "scene.pov").write_text(GUARDED + "global_settings { assumed_gamma 1 }\n")
    copy, _, parts = external_sdl.objects_text(GUARDED, lambda name: GUARDED_FILES.get(name))
    assert [label for _, label, _ in parts] == [
        "plane (line 2)", "sphere (line 3 of self.inc)", "sphere (line 3 of self.inc)", "box (line 1 of site.inc)",
        "cylinder (line 1 of opt.inc)",
    ]  # fmt: skip
    head = f'#include "scene.pov"\n{copy}\n#ifndef (Pushbroom_part_3) #debug "part3 none\\n" #end\n'
    lines = _part_extents(tmp_path, povray_executable, head, (2, 4, 5))
    assert lines["part2"] == "-55.000 5.000 -15.000 -25.000 35.000 15.000"  # the sphere, the first time
    assert lines["part3"] == "none"  # the second include of self.inc: its guard is set, as in the render
    assert lines["part4"] == "20.000 0.000 -10.000 50.000 30.000 20.000"
    assert lines["part5"] == "-8.000 0.000 52.000 8.000 50.000 68.000"
    assert copy.startswith("#ifdef (Self_Inc) #undef Self_Inc #end #ifdef (Site_Inc) #undef Site_Inc #end ")


def test_include_hashes_see_guarded_includes_and_a_computed_name_is_refused_by_name(scenario_file):
    """include_hashes follows every literal #include, guarded or not (a file that does not exist is not
    hashed); an #include of a computed name it cannot see, and the traced copy cannot read: dense truth
    refuses it, naming the file, the line and [scene] dense (a markers-only render takes it)."""
    from scenes.external import include_hashes, read_folders

    folder = scenario_file.parent / "scene"
    for name, text in GUARDED_FILES.items():
        (folder / name).write_text(text)
    (folder / "room.pov").write_text(SCENE + GUARDED.split("\n", 1)[1])
    scene = load_scenario(scenario_file).scene
    hashed = [p.rsplit("/", 1)[1] for p, _ in include_hashes(scene.params["file"], read_folders(scene))]
    assert hashed == ["opt.inc", "self.inc", "site.inc"]
    assert "box { <20, 0, -10>, <50, 30, 20> }" in scene_text(scene)
    (folder / "extra.inc").write_text("sphere { 0, 5 }\n")
    (folder / "room.pov").write_text(SCENE + '#declare Extra = "extra.inc";\n#include Extra\n')
    scene = load_scenario(scenario_file).scene
    assert include_hashes(scene.params["file"], read_folders(scene)) == ()  # not seen: its edits are not either
    with pytest.raises(
        ValueError,
        match=r"room\.pov: #include of a computed file name: Extra \(line 10\): the copy that is traced cannot read "
        r"it, .* write the file name as a literal string \(.* a markers-only render takes it: "
        r"\[scene\] dense = false\)",
    ):
        scene_text(scene)
    # inside an #if the render does not take, too: the reader does not evaluate conditions (conservative,
    # documented in docs/scenes.md: a refusal by name, never an object silently missing from the truth)
    (folder / "room.pov").write_text(SCENE + '#declare Extra = "extra.inc";\n#if (0)\n#include Extra\n#end\n')
    with pytest.raises(ValueError, match=r"room\.pov: #include of a computed file name: Extra \(line 11\)"):
        scene_text(load_scenario(scenario_file).scene)
    scenario_file.write_text(SCENARIO.replace('up = "+y"\n', 'up = "+y"\ndense = false\n'))
    assert '#include "' + str(folder / "room.pov") in scene_text(load_scenario(scenario_file).scene)


@pytest.mark.povray
@pytest.mark.parametrize(
    "guard, twice", [(False, False), (True, False), (True, True)], ids=["unguarded", "guarded", "twice"]
)
def test_an_include_of_declarations_with_a_function_parses_again_in_the_copy(tmp_path, povray_executable, guard, twice):
    """An own include that declares a function is put in the copy's place of its ``#include`` with ``#undef``
    before the declaration (POV-Ray refuses to redeclare a function), inside its guard: kept as an
    ``#include`` it was parsed a second time and the copy failed to parse (always without a guard, and with
    one since the guard reset undeclares it); included again through another declarations-only include,
    the guard skips it there and the function stays declared."""
    body = "#declare F = function(x) { x * 2 }\n"
    lib = f"#ifndef (Lib_Inc)\n#declare Lib_Inc = 1;\n{body}#end\n" if guard else body
    files = {"lib.inc": lib, "more.inc": '#include "lib.inc"\n#declare More = 1;\n'}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    scene = '#version 3.7;\n#include "lib.inc"\n' + '#include "more.inc"\n' * twice + "box { 0, F(3) }\n"
    (tmp_path / "scene.pov").write_text(scene + "global_settings { assumed_gamma 1 }\n")
    copy, _, parts = external_sdl.objects_text((tmp_path / "scene.pov").read_text(), files.get)
    assert [label for _, label, _ in parts] == [f"box (line {3 + twice})"]
    lines = _part_extents(tmp_path, povray_executable, f'#include "scene.pov"\n{copy}\n', (1,))
    assert lines["part1"] == "0.000 0.000 0.000 6.000 6.000 6.000"


def test_a_computed_include_is_named_with_its_whole_argument():
    """The refusal quotes the computed name as written, calls inside it too (before: cut at the first ')')."""
    text = '#version 3.7;\n#include concat("part", str(N, 0, 0), ".inc")\n#include Name\nsphere { 0, 1 }\n'
    assert external_sdl.objects_text(text, lambda name: None)[1] == [
        f'{external_sdl.COMPUTED_INCLUDE} concat("part", str(N, 0, 0), ".inc") (line 2)',
        f"{external_sdl.COMPUTED_INCLUDE} Name (line 3)",
    ]
