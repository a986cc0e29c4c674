"""The render's up-to-date key of a scene file covers the files it ``#include``\\ s (#22 leftovers).

The key of every cache made from a scene file (the render's ``scene.sha256``, the dense
truth's, the placement's, the hue probe's) is made from the driver text
(``scenes.external.scene_text``), which held the scene file's hash only: an edited include
file was not rendered again. The driver now names each file the scene includes from its own
folders (recursively) with its hash; POV-Ray's own include files are left out.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import render.__main__
import scenes
from scenes import external

SCENE = """#version 3.7;
global_settings { assumed_gamma 1.0 }
#include "colors.inc"
camera { location <0, 60, -160> look_at <0, 20, 0> angle 50 }
light_source { <100, 300, -200> rgb 1 }
#include "part.inc"
"""
PART = '#include "deeper.inc"\nplane { y, 0 pigment { checker rgb 0.25 rgb 0.6 scale 20 } }\n'
DEEPER = "box { <-70, 0, 10>, <-30, 50, 40> pigment { rgb <0.2, 0.3, 0.9> } }\n"


def _scenario(folder: Path) -> Path:
    (folder / "scene").mkdir()
    (folder / "scene" / "main.pov").write_text(SCENE)
    (folder / "scene" / "part.inc").write_text(PART)
    (folder / "lib").mkdir()
    (folder / "lib" / "deeper.inc").write_text(DEEPER)
    (folder / "outside.inc").write_text("// not the scene's\n")
    cameras = "".join(
        f'[cameras.{cam}]\nf = 40.0\nheight = 16\n[cameras.{cam}.trajectory]\nclass = "around_scene_camera"\n'
        f"travel = 1.8\nlook = {look}\n"
        for cam, look in (("cam1", 0.05), ("cam2", -0.05))
    )
    path = folder / "inc.toml"
    path.write_text(
        'width = 24\n[render]\nantialias = false\nmode = "single-pass"\n[scene]\nfile = "scene/main.pov"\n'
        'include_paths = ["lib"]\nmetres_per_unit = 0.01\nup = "+y"\nmarker_radius = 4.0\ndense = false\n'
        "[[scene.features]]\nid = 1\nposition = [-10.0, 30.0, 0.0]\n" + cameras
    )
    return path


def test_the_driver_names_every_include_of_the_scenes_folders_with_its_hash(tmp_path):
    path = _scenario(tmp_path)
    scene = scenes.load_scenario(path).scene
    found = dict(external.include_hashes(scene.params["file"], external.read_folders(scene)))
    assert sorted(Path(p).name for p in found) == ["deeper.inc", "part.inc"]  # not colors.inc, POV-Ray's own
    before = scenes.scene_text(scene)
    assert f"// include: {tmp_path / 'lib' / 'deeper.inc'}\n// sha256: " in before
    (tmp_path / "lib" / "deeper.inc").write_text(DEEPER.replace("0.9", "0.8"))  # two levels down, an include path
    assert scenes.scene_text(scenes.load_scenario(path).scene) != before
    (tmp_path / "scene" / "part.inc").write_text(PART + '#include "../outside.inc"\n')
    names = [Path(p).name for p, _ in external.include_hashes(scene.params["file"], external.read_folders(scene))]
    assert "outside.inc" not in names  # outside the folders the sandbox shows: never the scene's


@pytest.mark.povray
def test_an_edited_include_file_is_rendered_again(tmp_path, caplog):
    path = _scenario(tmp_path)
    argv = [str(path), "--out", str(tmp_path / "out"), "--no-dense"]
    assert render.__main__.main(argv) == 0
    caplog.clear()
    assert render.__main__.main(argv) == 0
    assert caplog.text.count("up to date") == 2 and "rendering again" not in caplog.text
    caplog.clear()
    (tmp_path / "scene" / "part.inc").write_text(PART.replace("0.25", "0.3"))
    assert render.__main__.main(argv) == 0
    assert caplog.text.count("rendering again: the scene changed") == 2, caplog.text
