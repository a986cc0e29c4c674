"""What the sandbox shows a foreign scene: its own folders, never where their links point.

A symbolic link inside the scene's folder (``fonts -> /``) or a scene folder / include path
that is ``/``, a system folder or the home folder would show the scene the machine's files.
Such links are refused by name before any run, and never bound even when a run is built by
hand; such folders are refused at load unless ``allow_system_paths = true`` says otherwise.
"""

from __future__ import annotations

import logging
import os
import uuid
from pathlib import Path

import pytest

import render.__main__
from render import povray, sandbox
from scenes import ScenarioError, external, load_scenario
from tests.render.test_sandbox import LIMITS, _run, _scene, _tree, layout  # noqa: F401 (the fixture)
from tests.scenes.test_external import SCENARIO, SCENE

pytestmark = pytest.mark.povray


@pytest.mark.parametrize("target", ["outside", "/"])
def test_a_link_in_the_scene_folder_is_not_followed_out(layout, target):  # noqa: F811
    """``scene/fonts -> outside/`` (or ``-> /``): the planted secret behind it cannot be read."""
    (layout / "scene" / "fonts").symlink_to(layout / "outside" if target == "outside" else Path("/"))
    behind = layout / "scene" / "fonts" / ("secret.txt" if target == "outside" else str(layout / "outside")[1:])
    secret = behind / "secret.txt" if target == "/" else behind
    assert "TOPSECRET" in secret.read_text()  # outside the sandbox the link does lead to it
    _scene(layout, f'#fopen R "{secret}" read #read (R, Word, Level) #fclose R\nbackground {{ rgb Level }}')
    before = _tree(layout / "work")
    box = sandbox.Sandbox(read=(layout / "scene",), limits=LIMITS)
    with pytest.raises(povray.PovrayError, match="Cannot open") as caught:
        _run(layout, box)
    assert "TOPSECRET" not in str(caught.value)
    assert _tree(layout / "work") == before
    assert str(layout / "outside") not in box.command(["povray"], layout / "work")  # not bound


def test_outside_links_names_each_link_out_and_only_those(tmp_path):
    scene, lib, outside = tmp_path / "scene", tmp_path / "lib", tmp_path / "outside"
    for folder in (scene / "deep" / "er", lib, outside):
        folder.mkdir(parents=True)
    (outside / "key.txt").write_text("x")
    (scene / "root").symlink_to("/")
    (scene / "deep" / "er" / "key").symlink_to(outside / "key.txt")  # a file link, two levels down
    (scene / "dangling").symlink_to(outside / "gone")
    (scene / "own").symlink_to(scene / "deep")  # inside the scene: fine
    (scene / "library").symlink_to(lib)  # into an include path: fine
    includes = sandbox.povray_folders(povray.find_povray())
    if includes:
        (scene / "povray").symlink_to(includes[0])  # into POV-Ray's own includes: fine
    found = sandbox.outside_links((scene, lib), povray.find_povray())
    assert found == [
        (scene / "dangling", outside / "gone"),
        (scene / "deep" / "er" / "key", outside / "key.txt"),
        (scene / "root", Path("/")),
    ]
    with pytest.raises(sandbox.SandboxRefused, match=r"^mine\.toml: scene: .*dangling ->.*deep/er/key ->.*root -> /"):
        sandbox.check_links((scene, lib), povray.find_povray(), "mine.toml")


@pytest.fixture
def scenario_file(tmp_path):
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "room.pov").write_text(SCENE)
    path = tmp_path / "mine.toml"
    path.write_text(SCENARIO)
    return path


def test_a_scenario_whose_scene_folder_links_out_is_refused_by_name(scenario_file, tmp_path, capsys):
    (tmp_path / "secrets").mkdir()
    (tmp_path / "scene" / "fonts").symlink_to(tmp_path / "secrets")
    status = render.__main__.main([str(scenario_file), "--out", str(tmp_path / "out"), "--no-dense"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert f"{scenario_file}: scene: a symbolic link" in err and f"fonts -> {tmp_path / 'secrets'}" in err
    assert len(err.strip().splitlines()) == 1
    assert not list((tmp_path / "out").rglob("*.png"))


def _with(scenario_file: Path, lines: str) -> None:
    scenario_file.write_text(SCENARIO.replace('up = "+y"\n', f'up = "+y"\n{lines}\n', 1))


@pytest.mark.parametrize("folder", ["/", "/etc", "/etc/povray", "HOME", "HOME/.config"])
def test_include_paths_that_show_the_machine_are_refused(scenario_file, tmp_path, monkeypatch, folder):
    home = tmp_path / "home"
    (home / ".config").mkdir(parents=True)
    monkeypatch.setenv("HOME", str(home))
    name = folder.replace("HOME", str(home))
    _with(scenario_file, f'include_paths = ["{name}"]')
    with pytest.raises(ScenarioError, match=rf"mine\.toml: scene\.include_paths\[0\]: {name} is .*allow_system_paths"):
        load_scenario(scenario_file)


def test_a_scene_file_in_the_home_folder_itself_is_refused(scenario_file, tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "scene"))
    with pytest.raises(ScenarioError, match=r"mine\.toml: scene\.file: .* is the home folder.*a folder of its own"):
        load_scenario(scenario_file)


def test_allow_system_paths_accepts_them_with_a_warning(scenario_file, caplog):
    _with(scenario_file, 'include_paths = ["/etc"]\nallow_system_paths = true')
    with caplog.at_level(logging.WARNING, logger="scenes"):
        scenario = load_scenario(scenario_file)
    assert "/etc" in scenario.scene.params["include_paths"]
    assert [r.getMessage() for r in caplog.records if "allow_system_paths" in r.getMessage()] == [
        f"{scenario_file}: scene.include_paths[0]: /etc is a system folder: the sandbox would let the scene "
        "read every file in it (allow_system_paths = true)"
    ]


def test_unsafe_no_sandbox_warns_once_on_the_terminal(scenario_file, caplog):
    scene = load_scenario(scenario_file).scene
    source = f"{scenario_file}-{uuid.uuid4().hex}"
    with caplog.at_level(logging.WARNING, logger="render"):
        for _ in range(2):
            box = sandbox.for_scene(scene, source, povray.find_povray(), unsafe=True)
    assert box.confine is False
    warned = [r.getMessage() for r in caplog.records if "WITHOUT the sandbox" in r.getMessage()]
    assert len(warned) == 1 and warned[0].startswith(source) and sandbox.UNSAFE_FLAG in warned[0]


def test_system_path_problem_leaves_ordinary_folders_alone(tmp_path):
    for folder in (tmp_path, Path("/usr/share/povray-3.7/include"), Path(os.getcwd())):
        assert external.system_path_problem(folder, home=Path("/home/nobody")) is None
