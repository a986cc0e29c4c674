"""No file outside --out is touched; clear errors for the file system.

These run without POV-Ray: ``POVRAY`` points at a path that does not exist, so a run that got
past the checks would stop with exit 1 ("POV-Ray ... does not exist") instead of the exit the
test expects.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

import render
import scenes
from core import files
from render import images, tempfiles
from tests.reliability_helpers import TINY, cli_render, cli_validate, error_lines, snapshot, temporaries, tiny_variant


@pytest.fixture(autouse=True)
def no_povray(monkeypatch, tmp_path):
    monkeypatch.setenv("POVRAY", str(tmp_path / "no-such-povray"))


# --- 1. the name is one safe folder name ---------------------------------------------


@pytest.mark.parametrize(
    "name",
    ["/some/abs/dir", "../escape", "", ".", "..", "a/b", "x y", "tiny\\cam", "é", "-dash-first", "figures", "n" * 65],
)
def test_an_unsafe_name_is_refused_at_load(tmp_path, name):
    path = tiny_variant(tmp_path, name=name)
    with pytest.raises(scenes.ScenarioError, match=r"tiny\.toml: name: "):
        scenes.load_scenario(path)


@pytest.mark.parametrize("name", ["../escape", "VICTIM", "/abs"])
def test_an_escaping_name_touches_nothing_outside_out(tmp_path, capsys, name):
    """The issue's reproduction: a folder beside --out holding cam1.png and bands/cam1/* is left alone."""
    victim = tmp_path / "VICTIM"
    (victim / "bands" / "cam1").mkdir(parents=True)
    (victim / "cam1.png").write_bytes(b"precious")
    (victim / "bands" / "cam1" / "keep.txt").write_text("mine")
    name = str(victim) if name == "/abs" else name
    path = tiny_variant(tmp_path / "in", name=name.replace("VICTIM", "../VICTIM"))
    before = snapshot(tmp_path)
    out = tmp_path / "out"
    for cli in (cli_render, cli_validate):
        assert cli([path, "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(error_lines(err)) == 1 and "name:" in err and "Traceback" not in err
    assert snapshot(tmp_path) == before  # out was not even created


def test_a_file_stem_that_is_not_a_safe_name_needs_a_name(tmp_path):
    path = tiny_variant(tmp_path, "my scenario.toml")
    with pytest.raises(scenes.ScenarioError, match=r"name: missing, and the file name 'my scenario' cannot"):
        scenes.load_scenario(path)
    assert scenes.load_scenario(tiny_variant(tmp_path, "my scenario.toml", name="mine")).name == "mine"


def test_scenario_folder_refuses_a_scenario_built_with_an_unsafe_name(tmp_path, tiny_scenario):
    bad = dataclasses.replace(tiny_scenario, name="../escape")
    with pytest.raises(ValueError, match=r"scenario name: expected a single folder name"):
        render.scenario_folder(tmp_path, bad)


def test_a_run_folder_is_removed_file_by_file_and_foreign_files_stay(tmp_path):
    run = tempfiles.run_folder(tmp_path / "bands" / "cam1")
    (run / "probe").mkdir(parents=True)
    for name in ("scene.inc", "band000.pov", f"band001.part-{os.getpid()}.png", "probe/probe.pov"):
        (run / name).write_text("x")
    (run / "notes.txt").write_text("not ours")
    removed = tempfiles.remove_run_folder(run)
    assert (run / "notes.txt").read_text() == "not ours"
    assert {p.name for p in removed} == {
        "scene.inc",
        "band000.pov",
        f"band001.part-{os.getpid()}.png",
        "probe.pov",
        "probe",
    }
    (run / "notes.txt").unlink()
    assert [p.name for p in tempfiles.remove_run_folder(run)] == [run.name]
    assert not run.exists()


def test_stale_run_folders_are_only_those_of_dead_processes(tmp_path):
    parent = tmp_path / "bands" / "cam1"
    mine, dead = tempfiles.run_folder(parent), parent / "run-999999999"
    for folder in (mine, dead):
        folder.mkdir(parents=True)
        (folder / "band000.pov").write_text("x")
    assert tempfiles.remove_stale_runs(parent) == [(dead, 999999999)]
    assert (mine / "band000.pov").exists() and not dead.exists()


# --- 2. two scenarios with one name in a run --------------------------------------------


@pytest.mark.parametrize("second", ["other.toml", "again"])
def test_two_scenarios_with_one_name_are_refused_naming_both(tmp_path, capsys, second):
    first = tiny_variant(tmp_path, "one.toml", name="pair")
    other = (
        first if second == "again" else tiny_variant(tmp_path, second, name="PAIR", replace={"seed = 1": "seed = 2"})
    )
    with pytest.raises(scenes.ScenarioError) as caught:
        render.main([first, other], tmp_path / "out")
    message = str(caught.value)
    assert message.startswith(f"{other}: name: ")
    assert ("given twice" in message) if other == first else (str(first) in message)
    if other != first:  # the folder they would share, under the real --out
        assert f"would write one folder {tmp_path / 'out' / 'PAIR'}/" in message
    out = tmp_path / "out"
    for cli in (cli_render, cli_validate):
        assert cli([first, other, "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(error_lines(err)) == 1 and str(other) in err
    assert not out.exists()


# --- 12. every scenario is checked before any work -------------------------------------


def test_a_bad_scenario_later_on_the_command_line_stops_the_run_before_any_work(tmp_path, capsys):
    from tests.synthetic_render import write_synthetic_render

    out = tmp_path / "out"
    write_synthetic_render(TINY, out)
    bad = tiny_variant(tmp_path, "bad.toml", replace={"f = 70.0": "f = -70.0"})
    before = snapshot(tmp_path)
    assert cli_validate([TINY, bad, "--out", out, "--no-render"]) == 2
    err = capsys.readouterr().err
    assert error_lines(err) == [f"validate: error: {bad}: cameras.cam1.f: expected a value > 0.0, got -70.0"]
    assert "checking" not in err
    assert snapshot(tmp_path) == before  # no figure, no report.json, nothing
    assert cli_render([TINY, bad, "--out", tmp_path / "out2"]) == 2
    assert not (tmp_path / "out2").exists()


# --- 5. file-system errors: one line, exit 3, nothing left behind ------------------------


def test_out_that_is_a_regular_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("a file")
    for cli, prefix in ((cli_render, "error"), (cli_validate, "validate: error")):
        assert cli([TINY, "--out", out]) == 3
        err = capsys.readouterr().err
        assert error_lines(err) == [f"{prefix}: {out}: is a file, not a folder; remove it, or choose another --out"]
    assert out.read_text() == "a file"


def test_a_scenario_folder_that_is_a_symlink_is_refused_and_its_target_untouched(tmp_path, capsys):
    """``--out/tiny -> elsewhere/``: nothing written there, nothing of it removed."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / ".cam1.tmp-999999999.png").write_text("a crafted file named like a stale temporary")
    before = snapshot(elsewhere)
    out = tmp_path / "out"
    out.mkdir()
    (out / "tiny").symlink_to(elsewhere)
    for cli, prefix, flags in (
        (cli_render, "error", []),
        (cli_validate, "validate: error", []),
        (cli_render, "error", ["--preview"]),  # a preview writes its picture there too
    ):
        assert cli([TINY, "--out", out, *flags]) == 3
        lines = error_lines(capsys.readouterr().err)
        assert lines == [
            f"{prefix}: {out / 'tiny'}: is a symbolic link (to {elsewhere}), where the scenario's own folder is "
            "written; remove the link, or choose another --out"
        ]
    assert snapshot(elsewhere) == before


@pytest.mark.parametrize("target", ["cam1.png", "cam1.json", "scene.pov"])
def test_a_folder_where_an_output_file_goes_is_reported_before_any_render(tmp_path, capsys, target):
    """Exit 3 (not 1, which POV-Ray's absence would give): the check comes before any work."""
    out = tmp_path / "out"
    (out / "tiny" / target).mkdir(parents=True)
    assert cli_render([TINY, "--out", out]) == 3
    err = capsys.readouterr().err
    assert error_lines(err) == [
        f"error: {out / 'tiny' / target}: is a folder (or not a regular file), where a "
        "file is written; remove it, or choose another --out"
    ]
    assert not temporaries(out)


def test_an_image_written_onto_a_folder_leaves_no_temporary(tmp_path):
    (tmp_path / "cam1.png").mkdir()
    with pytest.raises(IsADirectoryError):
        images.write_image(tmp_path / "cam1.png", np.zeros((4, 5, 3), np.uint16), {}, bits=8)
    assert [p.name for p in tmp_path.iterdir()] == ["cam1.png"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_out_folder(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir(mode=0o555)
    assert cli_render([TINY, "--out", out]) == 3
    assert "permission denied" in capsys.readouterr().err.lower()


def test_filesystem_errors_are_described_with_the_path_and_what_to_do():
    describe = files.describe
    assert (
        describe(PermissionError(13, "Permission denied", "/srv/out"))
        == "/srv/out: permission denied; make it writable, or choose another --out"
    )
    assert describe(NotADirectoryError(20, "Not a directory", "/srv/out/x")).startswith(
        "/srv/out/x: not a directory; a file stands where a folder is needed"
    )
    assert (
        describe(OSError(28, "No space left on device", "/srv/out/cam1.png"))
        == "/srv/out/cam1.png: no space left on device; free some space, or choose another --out"
    )
    assert describe(OSError("col00001.png: cannot read the image")) == "col00001.png: cannot read the image"


def test_a_lock_file_that_is_a_symlink_is_not_followed(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (tmp_path / "out" / "tiny").mkdir(parents=True)
    (tmp_path / "out" / "tiny" / ".lock").symlink_to(victim)
    assert cli_render([TINY, "--out", tmp_path / "out"]) == 3
    assert error_lines(capsys.readouterr().err) == [
        f"error: {tmp_path / 'out' / 'tiny' / '.lock'}: too many levels of symbolic links; check the path, "
        "or choose another --out"
    ]
    assert victim.read_text() == "keep"
