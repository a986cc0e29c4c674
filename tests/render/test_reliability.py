"""Concurrent runs, POV-Ray failures, damaged slits, size limits, crashes.

The POV-Ray cases render with the real POV-Ray. Where a test needs POV-Ray to crash or to
fail, ``POVRAY`` points at a small shell script that runs the real POV-Ray (after crashing
on purpose once, or with an input file that does not exist): the renderer is real, only
its fate is arranged.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import render
import scenes
from core.sidecar import Sidecar
from render import locks, povray, slits
from tests.reliability_helpers import (
    ROOT,
    TINY,
    cli_render,
    cli_validate,
    error_lines,
    lock_held_elsewhere,
    temporaries,
    tiny_variant,
)


def _script(path, body: str):
    path.write_text("#!/bin/bash\n" + textwrap.dedent(body))
    path.chmod(0o755)
    return path


# --- 3. concurrent runs ------------------------------------------------------------------


@pytest.mark.povray
def test_two_renders_of_one_scenario_into_one_folder_both_succeed(tmp_path, povray_executable):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "render", str(TINY), "--out", str(out)]
    first = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = out / "tiny" / locks.LOCK_NAME
    deadline = time.monotonic() + 60
    while not lock.exists() or not lock.read_text().strip():  # the first one holds the folder
        assert first.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    second = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = [process.communicate(timeout=120) for process in (first, second)]
    assert (first.returncode, second.returncode) == (0, 0), results
    assert "Traceback" not in results[0][1] + results[1][1]
    assert results[0][0] == results[1][0] == ""  # every message of render is on stderr
    second_out = results[1][1]
    assert f"is rendering or validating this folder (lock {lock}); waiting for it" in second_out
    assert "tiny/cam1: up to date" in second_out and "tiny/cam2: up to date" in second_out
    for camera in ("cam1", "cam2"):
        truth = Sidecar.load(out / "tiny" / f"{camera}.json")
        assert render.images.image_problem(truth) is None
    assert not temporaries(out) and not (out / "tiny" / "bands").exists()


def test_a_busy_folder_is_refused_with_a_timeout(tmp_path, monkeypatch, capsys):
    """PUSHBROOM_LOCK_TIMEOUT=0: a folder another holder has is refused at once (exit 3, one line)."""
    from tests.synthetic_render import write_synthetic_render

    out = tmp_path / "out"
    folder = write_synthetic_render(TINY, out)
    monkeypatch.setenv(locks.ENV_TIMEOUT, "0")
    with lock_held_elsewhere(folder, 30):
        assert cli_render([TINY, "--out", out]) == 3
        assert error_lines(capsys.readouterr().err) == [
            f"error: {folder}: process {os.getpid()} is rendering or validating this folder (lock "
            f"{folder / locks.LOCK_NAME}); run again when it has finished, or unset {locks.ENV_TIMEOUT} to wait for it"
        ]
        monkeypatch.setenv(locks.ENV_TIMEOUT, "0.3")
        start = time.monotonic()
        with pytest.raises(locks.FolderBusy, match=r"still holds the lock .* after 0\.3 s"):
            with locks.folder_lock(folder):
                pass
        assert time.monotonic() - start >= 0.3
    with locks.folder_lock(folder, timeout=0):  # free again
        with locks.folder_lock(folder, timeout=0):  # and re-entrant in one thread
            pass


def test_a_killed_holder_releases_the_lock(tmp_path):
    folder = tmp_path / "tiny"
    folder.mkdir()
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from render import locks
        with locks.folder_lock({str(folder)!r}):
            print("held", flush=True)
            time.sleep(60)
        """),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout.readline().strip() == "held"
    with pytest.raises(locks.FolderBusy):
        with locks.folder_lock(folder, timeout=0):
            pass
    child.send_signal(signal.SIGKILL)
    child.wait(30)
    with locks.folder_lock(folder, timeout=0):
        pass


def test_a_bad_lock_timeout_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv(locks.ENV_TIMEOUT, "soon")
    with pytest.raises(ValueError, match=r"PUSHBROOM_LOCK_TIMEOUT: expected seconds >= 0, got 'soon'"):
        locks.lock_timeout()


# --- 4. validate when POV-Ray is missing or fails ----------------------------------------


def test_validate_without_povray_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("POVRAY", "/nonexistent")
    assert cli_validate([TINY, "--out", tmp_path / "out"]) == 1
    err = capsys.readouterr().err
    assert error_lines(err) == [
        "validate: error: POV-Ray: POVRAY=/nonexistent does not exist; point POVRAY at the "
        "povray executable, or install POV-Ray with:  apt-get install -y povray povray-includes"
    ]
    assert "Traceback" not in err


@pytest.mark.povray
def test_validate_when_povray_fails_is_one_line_exit_1(tmp_path, monkeypatch, capsys, povray_executable):
    failing = _script(
        tmp_path / "povray",
        f"""
        [ "$1" = --version ] && exec {povray_executable} --version
        exec {povray_executable} "$@" +Ino-such-scene.pov
        """,
    )
    monkeypatch.setenv("POVRAY", str(failing))
    assert cli_validate([TINY, "--out", tmp_path / "out", "--mode", "slits", "--width", "24", "--height", "16"]) == 1
    err = capsys.readouterr().err
    (line,) = error_lines(err)
    assert line.startswith("validate: error: POV-Ray failed (exit status ")
    assert "Parse Error: Cannot open input file" in line and "scene kept: " in line and "Traceback" not in err


# --- 6. a damaged finished slit -------------------------------------------------------


@pytest.mark.povray
def test_a_damaged_finished_slit_is_rendered_again_alone(tmp_path, povray_executable, caplog):
    scenario = scenes.load_scenario(TINY, width=24, height=16)
    written = render.render_scenario(scenario, tmp_path, mode="slits")
    folder = written.camera("cam1").sidecar.parent
    good = render.read_image(folder / "cam1.png")[0]
    workdir = folder / "slits" / "cam1"
    before = {p.name: p.stat().st_mtime_ns for p in workdir.glob("col*.png")}
    (workdir / slits.slit_name(5)).write_bytes(b"")  # ": > col00005.png"
    data = bytearray((workdir / slits.slit_name(11)).read_bytes())
    data[60] ^= 0xFF
    (workdir / slits.slit_name(11)).write_bytes(bytes(data))
    written.camera("cam1").sidecar.unlink()  # cam1 is rendered again, from its slits
    caplog.clear()
    render.render_scenario(scenario, tmp_path, mode="slits")
    err = caplog.text  # the render logger's messages (tests/render/conftest.py)
    assert f"the finished slit {workdir / 'col00005.png'} is damaged (the file is empty); rendering it again" in err
    assert f"the finished slit {workdir / 'col00011.png'} is damaged (the PNG is corrupt" in err
    truth = Sidecar.load(written.camera("cam1").sidecar)
    assert truth.render.details["slits_rendered"] == 2 and truth.render.details["slits_reused"] == 24
    np.testing.assert_array_equal(render.read_image(folder / "cam1.png")[0], good)
    after = {p.name: p.stat().st_mtime_ns for p in workdir.glob("col*.png")}
    assert {name for name in after if after[name] != before[name]} == {"col00005.png", "col00011.png"}


@pytest.mark.povray
def test_force_re_renders_slits_without_deleting_other_files(tmp_path, povray_executable):
    scenario = scenes.load_scenario(TINY, width=8, height=6)
    written = render.render_scenario(scenario, tmp_path, mode="slits")
    workdir = written.camera("cam1").sidecar.parent / "slits" / "cam1"
    (workdir / "notes.txt").write_text("mine")
    render.render_scenario(scenario, tmp_path, mode="slits", force=True)
    assert (workdir / "notes.txt").read_text() == "mine"
    assert Sidecar.load(written.camera("cam1").sidecar).render.details["slits_rendered"] == 8


@pytest.mark.povray
def test_a_single_pass_render_removes_only_its_own_scratch(tmp_path, povray_executable, caplog):
    scenario = scenes.load_scenario(TINY, width=24, height=16)
    folder = render.scenario_folder(tmp_path, scenario)
    foreign = folder / "bands" / "cam1" / "notes.txt"
    foreign.parent.mkdir(parents=True)
    foreign.write_text("mine")
    dead = folder / "bands" / "cam2" / "run-999999999"
    dead.mkdir(parents=True)
    (dead / "band000.pov").write_text("left by a killed run")
    caplog.clear()
    render.render_scenario(scenario, tmp_path, mode="single-pass")
    assert foreign.read_text() == "mine"
    assert f"removed the scratch folder {dead} of process 999999999" in caplog.text
    assert not (folder / "bands" / "cam2").exists() and not temporaries(folder)


# --- 7. size limits -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "replace, estimate",
    [
        ({"width = 160": "width = 1000000000"}, r"1000000000 columns x 96 and 96 rows is estimated to need [\d.]+ GiB"),
        (
            {"height = 96": "height = 1000000000"},
            r"160 columns x 1000000000 and 96 rows is estimated to need [\d.]+ GiB",
        ),
        (
            {"width = 160": "width = 1000000"},
            r"1000000 columns x 96 and 96 rows is estimated to need 21\.9 GiB of memory "
            r"\(limit 4 GiB\)",
        ),
    ],
)
def test_a_size_over_the_limits_is_refused_before_any_work(tmp_path, capsys, replace, estimate):
    path = tiny_variant(tmp_path, replace=replace)
    with pytest.raises(scenes.ScenarioError, match=rf"tiny\.toml: width: a pair of {estimate}"):
        scenes.load_scenario(path)
    assert cli_render([path, "--out", tmp_path / "out"]) == 2
    (line,) = error_lines(capsys.readouterr().err)
    assert "PUSHBROOM_MAX_MEMORY_GIB" in line and "max_memory_gib" in line
    assert not (tmp_path / "out").exists()


def test_the_limits_are_overridable(tmp_path, monkeypatch):
    """Environment over the defaults, the scenario's [render] keys over the environment."""
    from scenes import limits

    wide = tiny_variant(tmp_path, replace={"width = 160": "width = 1000000"})
    monkeypatch.setenv("PUSHBROOM_MAX_MEMORY_GIB", "64")
    with pytest.raises(scenes.ScenarioError, match=r"estimated to need 1\.\d h \(limit 1 h\)"):
        scenes.load_scenario(wide)
    monkeypatch.setenv("PUSHBROOM_MAX_HOURS", "3")
    assert limits.over_limit(limits.estimate(1000000, (96, 96)), *limits.limits()) is None
    monkeypatch.setenv("PUSHBROOM_MAX_MEMORY_GIB", "0.1")
    with pytest.raises(scenes.ScenarioError, match=r"MiB of memory \(limit 0\.1 GiB\)"):
        scenes.load_scenario(TINY)
    own = tiny_variant(tmp_path, "own.toml", replace={"antialias = false": "antialias = false\nmax_memory_gib = 1"})
    assert scenes.load_scenario(own).render.max_memory_gib == 1.0
    monkeypatch.delenv("PUSHBROOM_MAX_MEMORY_GIB")
    with pytest.raises(scenes.ScenarioError, match=r"estimated to need 21\.9 GiB of memory \(limit 4 GiB\)"):
        scenes.load_scenario(TINY, width=1000000)  # validate --width: the override is checked too
    monkeypatch.setenv("PUSHBROOM_MAX_HOURS", "-1")
    with pytest.raises(scenes.ScenarioError, match=r"PUSHBROOM_MAX_HOURS: expected a number > 0, got '-1'"):
        scenes.load_scenario(TINY)


def test_the_estimate_grows_with_the_size():
    from scenes import limits

    small, big = limits.estimate(160, (96, 96)), limits.estimate(1600, (96, 96))
    assert big.memory_bytes > small.memory_bytes and big.seconds > small.seconds
    assert limits.estimate(160, (96, 96), 3).seconds > small.seconds
    assert limits.estimate(160, (96, 96), mode="slits").seconds > small.seconds


# --- 8. a crashed POV-Ray run is retried -------------------------------------------------

SCENE = "#version 3.7;\ncamera { location <0, 0, -3> look_at 0 }\nsphere { 0, 1 pigment { rgb 1 } }\n"


def _crashing(tmp_path, povray_executable, crashes: int):
    """POV-Ray that dies of SIGSEGV on its first ``crashes`` renders, then renders."""
    count = tmp_path / "crashes"
    return _script(
        tmp_path / "povray",
        f"""
        [ "$1" = --version ] && exec {povray_executable} --version
        n=$(cat {count} 2>/dev/null || echo 0)
        if [ "$n" -lt {crashes} ]; then echo $((n + 1)) > {count}; kill -SEGV $$; fi
        exec {povray_executable} "$@"
        """,
    )


@pytest.mark.povray
def test_a_crashed_run_is_retried_with_the_signal_in_the_log(tmp_path, povray_executable, caplog):
    executable = str(_crashing(tmp_path, povray_executable, crashes=2))
    (tmp_path / "scene.pov").write_text(SCENE)
    povray.run(executable, tmp_path, "scene.pov", "out.png", 8, 6)
    assert povray.read_png16(tmp_path / "out.png").shape == (6, 8, 3)
    err = caplog.text
    assert "POV-Ray was killed by SIGSEGV (signal 11) rendering" in err
    assert "(retry 1 of 2)" in err and "(retry 2 of 2)" in err


@pytest.mark.povray
def test_a_run_that_keeps_crashing_fails_naming_the_signal(tmp_path, povray_executable):
    executable = str(_crashing(tmp_path, povray_executable, crashes=99))
    (tmp_path / "scene.pov").write_text(SCENE)
    with pytest.raises(povray.PovrayError) as caught:
        povray.run(executable, tmp_path, "scene.pov", "out.png", 8, 6)
    assert caught.value.one_line().startswith(f"POV-Ray was killed by SIGSEGV (signal 11) rendering {tmp_path}")
    assert (tmp_path / "crashes").read_text().strip() == str(povray.RETRIES + 1)
    assert not (tmp_path / "out.png").exists()


@pytest.mark.povray
def test_a_slit_render_survives_one_crash(tmp_path, povray_executable, caplog):
    scenario = scenes.load_scenario(TINY, width=12, height=8)
    executable = str(_crashing(tmp_path, povray_executable, crashes=1))
    run = slits.render_slits(
        scenes.scene_text(scenario.scene),
        scenario.cameras[0],
        tmp_path / "slits",
        povray.QUALITY_OPTIONS,
        executable,
        jobs=4,
    )
    assert len(run.rendered) == 12 and run.image.shape == (8, 12, 3)
    assert "killed by SIGSEGV" in caplog.text


def test_povray_error_messages_say_what_happened(tmp_path):
    """Exit status 0 without an image, a signal, a scene file that is gone: each said as it is."""
    scene = tmp_path / "scene.pov"
    argv = ["povray", "+Iscene.pov", "+Oout.png"]
    assert (
        povray.PovrayError(scene, 0, [], argv).headline()
        == f"POV-Ray exited with status 0 but wrote no image rendering {scene}"
    )
    assert (
        povray.PovrayError(scene, -9, [], argv).headline()
        == f"POV-Ray was killed by SIGKILL (signal 9) rendering {scene}"
    )
    scene.write_text("#version 3.7;\nsphere { 0, 1\n  pigment { rgb oops }\n")
    gone = povray.PovrayError(scene, 1, [povray.PovrayMessage("scene.pov", 3, "Parse Error: x")], argv)
    kept_text = str(gone)  # while the file is there: named as kept, its failing line quoted
    assert f"The scene file is kept for inspection: {scene}" in kept_text
    assert "The failing line:\n    scene.pov:3: pigment { rgb oops }" in kept_text
    scene.unlink()  # as a scratch folder is removed after a failed run: the message follows (#22)
    assert f"The scene file {scene} was a scratch copy and has been removed with its folder" in str(gone)
    assert "kept for inspection" not in str(gone) and "scene.pov:3: pigment { rgb oops }" in str(gone)
    assert gone.one_line() == (
        f"POV-Ray failed (exit status 1) rendering {scene}: scene.pov:3: Parse Error: x "
        "(the scene was a scratch copy, removed; failing line: scene.pov:3: pigment { rgb oops }; "
        f"command run in {tmp_path}: povray +Iscene.pov +Oout.png)"
    )
    scene.write_text("#version 3.7;\n")
    kept = povray.PovrayError(scene, 1, [], argv)
    assert "kept for inspection" in str(kept) and "\n" not in kept.one_line()
    assert povray.quote_lines(tmp_path, [povray.PovrayMessage("scene.pov", 99, "x")]) == []  # past its end
    warned = [povray.PovrayMessage("scene.pov", 1, "Parse Warning: w"), povray.PovrayMessage("scene.pov", 1, "x")]
    assert povray.quote_lines(tmp_path, warned) == ["scene.pov:1: #version 3.7;"]  # no error named: what there is
    error = povray.PovrayMessage("other.pov", 2, "Parse Error: e")
    (tmp_path / "other.pov").write_text("a\nb\n")
    assert povray.quote_lines(tmp_path, [*warned, error]) == ["other.pov:2: b"]  # the error's line, not warnings'
