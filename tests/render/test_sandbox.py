"""The sandbox of foreign scenes (render/sandbox.py), with the real POV-Ray and bwrap.

First the reason for it: Debian's POV-Ray alone lets a scene write outside its folder and
read a file outside its permitted paths. Then each hostile scene, run through the sandbox,
fails cleanly: a clear error, nothing written outside the scratch folder (which is gone
afterwards), no secret in any output.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

import numpy as np
import pytest

from core.colour import srgb_from_linear
from render import povray, sandbox

pytestmark = pytest.mark.povray

LIMITS = sandbox.Limits(wall_seconds=60, cpu_seconds=60, memory_mib=2048)


def _tree(root: Path) -> dict:
    """Every file under ``root`` with its bytes (to prove nothing changed)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def layout(tmp_path):
    """``scene/`` (the scene's folder), ``outside/secret.txt`` (planted), ``work/`` (the render's folder)."""
    for name in ("scene", "outside", "work"):
        (tmp_path / name).mkdir()
    (tmp_path / "outside" / "secret.txt").write_text('"TOPSECRET", 0.75,\n')
    (tmp_path / "outside" / "evil.inc").write_text("#declare Evil = 1;\n")
    return tmp_path


def _driver(work: Path, scene_file: Path) -> None:
    """What the project writes for a foreign scene: a driver that includes it, then a camera."""
    (work / "scene.inc").write_text(f'#include "{scene_file}"\n')
    (work / "run.pov").write_text(
        '#version 3.7;\n#include "scene.inc"\ncamera { location <0, 0, -5> look_at <0, 0, 0> }\n'
    )


def _scene(layout: Path, body: str, sphere: bool = True) -> Path:
    path = layout / "scene" / "hostile.pov"
    path.write_text(
        "#version 3.7;\nglobal_settings { assumed_gamma 1.0 }\n"
        + body
        + ("\nsphere { 0, 1 pigment { rgb 1 } finish { emission 1 } }\n" if sphere else "\n")
    )
    _driver(layout / "work", path)
    return path


def _run(layout: Path, box: sandbox.Sandbox | None, timeout=None):
    return povray.run(
        povray.find_povray(), layout / "work", "run.pov", "out.png", 8, 8, ("-A",), sandbox=box, timeout=timeout
    )


def _box(layout: Path, limits=LIMITS) -> sandbox.Sandbox:
    return sandbox.Sandbox(read=(layout / "scene",), limits=limits)


def test_the_sandbox_can_be_built_here():
    assert sandbox.check_available(povray.find_povray()) is None


def test_povray_alone_ignores_its_own_io_restrictions(layout):
    """Without the sandbox a scene writes ``../x`` and reads a planted file into the image."""
    _scene(
        layout,
        f'#fopen W "../escaped.txt" write #write (W, "escaped\\n") #fclose W\n'
        f'#fopen R "{layout}/outside/secret.txt" read #read (R, Word, Level) #fclose R\n'
        "background { rgb Level }",
        sphere=False,
    )
    _run(layout, None)
    assert (layout / "escaped.txt").read_text() == "escaped\n"  # outside the scene's and the work folder
    pixels = povray.read_png16(layout / "work" / "out.png")  # only the background: the planted number
    assert abs(pixels.mean() / 65535 - float(srgb_from_linear(0.75))) < 0.002


HOSTILE = {
    "write /tmp": ('#fopen W "/tmp/{token}" write #write (W, "x") #fclose W', "Cannot open"),
    "write ../x": ('#fopen W "../x-{token}" write #write (W, "x") #fclose W', "Cannot open"),
    "write beside the scene": ('#fopen W "{scene}/x-{token}" write #write (W, "x") #fclose W', "Cannot open"),
    "read /etc/passwd": ('#fopen R "/etc/passwd" read #read (R, Line) #declare Leak = Line;', "Cannot open"),
    "read a planted file into the image": (
        '#fopen R "{layout}/outside/secret.txt" read #read (R, Word, Level) #fclose R\nbackground {{ rgb Level }}',
        "Cannot open",
    ),
    "include outside the allowed paths": ('#include "{layout}/outside/evil.inc"', "Cannot open"),
    "include ../outside": ('#include "../outside/evil.inc"', "Cannot open"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_scene_fails_cleanly(layout, name):
    token = f"pushbroom-hostile-{uuid.uuid4().hex}"
    body, expected = HOSTILE[name]
    _scene(layout, body.format(token=token, layout=layout, scene=layout / "scene"))
    before = _tree(layout)
    with pytest.raises(povray.PovrayError, match=expected) as caught:
        _run(layout, _box(layout))
    assert not isinstance(caught.value, sandbox.SandboxLimitError)
    assert _tree(layout) == before  # nothing written anywhere under the test's folder, no scratch left
    assert not Path(f"/tmp/{token}").exists()
    assert "TOPSECRET" not in str(caught.value)


LOOP = "#declare I = 0; #while (1) #declare I = I + 1; #end"
#: Scenes that run away, the limits they meet and how the error names the limit.
RUNAWAY = {
    "endless loop, CPU time": (
        LOOP,
        sandbox.Limits(wall_seconds=60, cpu_seconds=2, memory_mib=2048),
        "cpu_seconds",
        r"CPU-time limit of 2 s.*scene\.sandbox\.cpu_seconds",
    ),
    "endless loop, wall time": (
        LOOP,
        sandbox.Limits(wall_seconds=2, cpu_seconds=600, memory_mib=2048),
        "wall_seconds",
        r"wall-time limit of 2 s.*scene\.sandbox\.wall_seconds",
    ),
    "huge array, memory": (
        "#declare A = array[2000000000]; #declare A[5] = 1;",
        sandbox.Limits(wall_seconds=60, cpu_seconds=60, memory_mib=1024),
        "memory_mib",
        r"memory limit of 1024 MiB.*scene\.sandbox\.memory_mib",
    ),
}


@pytest.mark.parametrize("name", sorted(RUNAWAY))
def test_runaway_scene_hits_its_limit(layout, name):
    body, limits, limit, message = RUNAWAY[name]
    _scene(layout, body)
    before = _tree(layout)
    with pytest.raises(sandbox.SandboxLimitError, match=message) as caught:
        _run(layout, _box(layout, limits))
    assert caught.value.limit == limit
    assert _tree(layout) == before


def test_a_good_scene_renders_with_its_includes_and_povrays(layout):
    """Its own include folder, POV-Ray's includes and fonts are readable; the image lands in work/."""
    (layout / "scene" / "lib").mkdir()
    (layout / "scene" / "lib" / "mine.inc").write_text("#declare Mine = rgb <0, 1, 0>;\n")
    _scene(
        layout,
        '#include "colors.inc"\n#include "mine.inc"\n'
        'text { ttf "timrom.ttf" "A" 0.1, 0 pigment { Mine } translate <-3, 0, 0> }\n'
        '#fopen W "cache.txt" write #write (W, "fine\\n") #fclose W',
    )
    box = sandbox.Sandbox(read=(layout / "scene", layout / "scene" / "lib"), limits=LIMITS)
    _run(layout, box)
    assert sorted(os.listdir(layout / "work")) == ["out.png", "run.pov", "scene.inc"]  # scratch (cache.txt) gone
    assert povray.read_png16(layout / "work" / "out.png").shape == (8, 8, 3)


def test_a_stale_scratch_folder_is_removed(layout):
    _scene(layout, "")
    stale = layout / "work" / ".sandbox-999999999-abc"
    stale.mkdir()
    (stale / "left.png").write_bytes(b"x")
    _run(layout, _box(layout))
    assert not stale.exists()


def test_a_relative_work_folder_works(layout, monkeypatch):
    """``--out out`` gives relative work folders; the binds and the scratch folder must still match."""
    _scene(layout, "")
    monkeypatch.chdir(layout)
    povray.run(povray.find_povray(), Path("work"), "run.pov", "out.png", 8, 8, ("-A",), sandbox=_box(layout))
    assert (layout / "work" / "out.png").is_file()


def _inside(tmp_path, *command) -> str:
    """Run ``command`` (its executable bound like POV-Ray's) in the sandbox's namespaces and binds."""
    import subprocess

    argv = sandbox.bwrap_argv(shutil.which("bwrap"), command[0], (tmp_path,), tmp_path) + list(command)
    result = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_the_sandbox_has_no_network_its_own_pids_and_a_bare_root(tmp_path):
    """What a run sees: only the loopback device, PID 1 as itself, no /tmp, /etc/passwd or $HOME."""
    interfaces = [
        line.split(":")[0].strip() for line in _inside(tmp_path, "/usr/bin/cat", "/proc/net/dev").splitlines()[2:]
    ]
    assert interfaces == ["lo"]
    pids = sorted(int(name) for name in _inside(tmp_path, "/usr/bin/ls", "/proc").split() if name.isdigit())
    assert pids[0] == 1 and len(pids) <= 2  # bwrap's init and the command itself
    root = set(_inside(tmp_path, "/usr/bin/ls", "-a", "/").split())
    top = tmp_path.parts[1]  # the scratch folder's own path (its parents are empty, read-only folders)
    assert root <= {".", "..", "dev", "etc", "lib", "lib32", "lib64", "proc", "usr", top}, root
    assert _inside(tmp_path, "/usr/bin/ls", "-a", f"/{top}").split() == [".", "..", tmp_path.parts[2]]
    assert set(_inside(tmp_path, "/usr/bin/ls", "/etc").split()) <= {"ld.so.cache", "povray"}


# --- the sandbox is a runner like the plain one (render/povray.py Runner) ---------------------


def test_a_batch_of_frames_gets_the_time_limits_of_its_frames():
    """A slit batch of m frames is one run: m times the per-image wall and CPU limits, the same memory."""
    box = sandbox.Sandbox(read=(), limits=sandbox.Limits(wall_seconds=2, cpu_seconds=3, memory_mib=512))
    batch = box.for_frames(10)
    assert batch.run_limits() == sandbox.Limits(wall_seconds=20, cpu_seconds=30, memory_mib=512)
    assert box.run_limits() == box.limits and batch.limits == box.limits  # the per-image limits stay
    assert "--cpu=30:35" in batch.command(["povray", "+Ix.pov"], Path("/tmp"))
    assert povray.PLAIN.for_frames(10) is povray.PLAIN
    assert box.crash_signal(128 + 11) == 11 and box.crash_signal(-11) == 11  # bwrap reports 128 + the signal
    assert box.crash_signal(128 + 24) is None  # SIGXCPU is a limit, not a crash


def test_the_default_wall_time_limit_scales_with_the_image():
    """[scene.sandbox] wall_seconds unset: 60 s + 10 ms per pixel of the run's image, at most 1800 s (#22)."""
    box = sandbox.Sandbox(read=(), limits=sandbox.Limits(wall_seconds=None, cpu_seconds=3, memory_mib=512))
    run = box.for_argv(["povray", "+Iband.pov", "+W160", "+H96"])
    assert run.size == (160, 96) and run.run_limits().wall_seconds == pytest.approx(60 + 0.01 * 160 * 96)
    assert run.for_frames(4).run_limits().wall_seconds == pytest.approx(4 * (60 + 0.01 * 160 * 96))
    assert box.for_argv(["povray", "+W1", "+H1"]).run_limits().wall_seconds == pytest.approx(60.01)  # a trace parse
    assert box.for_argv(["povray", "+W4000", "+H3000"]).run_limits().wall_seconds == 1800.0
    assert "the default for a 160 x 96 image: 60 s + 10 ms per pixel" in run._said("wall_seconds")
    stated = sandbox.Sandbox(read=(), limits=sandbox.Limits(wall_seconds=5, cpu_seconds=3, memory_mib=512))
    assert stated.for_argv(["povray", "+W160", "+H96"]).run_limits().wall_seconds == 5


def test_a_refused_file_is_told_it_is_the_sandbox_and_the_command_is_the_sandboxed_one(layout):
    """A file outside the folders the sandbox shows: the error says so, names include_paths and
    gives the command that ran (prlimit, bwrap, then POV-Ray with its +L folders)."""
    _scene(layout, '#include "../outside/evil.inc"')
    with pytest.raises(povray.PovrayError, match="Cannot open") as caught:
        _run(layout, _box(layout))
    message = str(caught.value)
    assert "the sandbox (render/sandbox.py) lets a scene read only its own folder and [scene] include_paths" in message
    assert str(layout / "scene") in message and "add its folder to [scene] include_paths" in message
    command = message.split("Command (run in")[1]
    assert "prlimit" in command and "bwrap" in command and f"+L{layout / 'scene'}" in command
    with pytest.raises(povray.PovrayError) as plain:  # without the sandbox: POV-Ray's own words only
        _scene(layout, '#include "missing.inc"')
        _run(layout, None)
    assert "the sandbox" not in str(plain.value)


#: Scenes that fail in the sandbox, and whether the error adds the sandbox-refusal text: only for
#: a file of the scene's that POV-Ray could not open (POV-Ray 3.7's words, measured), never for
#: POV-Ray's warning of every run, "povray: cannot open the user configuration file ...".
FAILING = {
    "syntax error": ("sphere { 0, 1 pigment { rgb 1 }", False),
    "undeclared identifier": ("sphere { 0, Radius }", False),
    "missing include": ('#include "missing.inc"', True),
    "missing image map": ('plane { z, 1 pigment { image_map { png "missing.png" } } }', True),
    "missing font": ('text { ttf "missing.ttf" "a" 1, 0 }', True),
    "#fopen of a missing file": ('#fopen F "missing.txt" read', True),
}


@pytest.mark.parametrize("name", sorted(FAILING))
def test_only_a_file_povray_could_not_open_gets_the_sandbox_text(layout, name):
    body, refused = FAILING[name]
    _scene(layout, body)
    with pytest.raises(povray.PovrayError) as caught:
        _run(layout, _box(layout))
    message = str(caught.value)
    assert "cannot open the user configuration file" not in message  # POV-Ray's warning is no error line
    assert ("the sandbox (render/sandbox.py) lets a scene read only" in message) is refused, message
    assert caught.value.messages and not isinstance(caught.value, sandbox.SandboxLimitError)


def test_a_sandboxed_slit_render_goes_in_batches_and_matches_the_plain_one(tmp_path, tiny_scenario):
    """Sandboxed scenes render slits as batches (not one run per slit), pixel for pixel as without it."""
    import scenes
    from render import slits

    scenario = scenes.load_scenario(tiny_scenario.path, width=12, height=8)
    text, camera = scenes.scene_text(scenario.scene), scenario.cameras[0]
    executable = povray.find_povray()
    plain = slits.render_slits(text, camera, tmp_path / "plain", povray.QUALITY_OPTIONS, executable, jobs=3)
    boxed = slits.render_slits(
        text,
        camera,
        tmp_path / "boxed",
        povray.QUALITY_OPTIONS,
        executable,
        jobs=3,
        sandbox=sandbox.Sandbox(read=(), limits=LIMITS),
    )
    assert boxed.batches == plain.batches == 3 and len(boxed.rendered) == 12
    assert boxed.image.std() > 0
    np.testing.assert_array_equal(boxed.image, plain.image)
    assert not list((tmp_path / "boxed").glob(".sandbox-*"))  # every scratch folder is gone


def test_a_runaway_slit_batch_hits_the_wall_time_of_its_frames(layout):
    from render import slit_batches

    _scene(layout, LOOP)
    work = layout / "work"
    vectors = {
        name: np.tile(value, (2, 1))
        for name, value in {"location": [0, 0, -5], "direction": [0, 0, 1], "up": [0, 8, 0], "right": [1, 0, 0]}.items()
    }
    box = _box(layout, sandbox.Limits(wall_seconds=1, cpu_seconds=600, memory_mib=2048))
    with pytest.raises(sandbox.SandboxLimitError, match=r"wall-time limit of 2 s \(1 s per frame x 2 frames\)"):
        slit_batches.render_batch(
            povray.find_povray(),
            work,
            0,
            [0, 1],
            slit_batches.batch_driver_text(vectors, [0, 1]),
            1,
            8,
            ("-A",),
            lambda k: f"col{k:05d}.png",
            lambda k: None,
            povray.Children(),
            box,
        )
    assert not list(work.glob("col*")) and not list(work.glob(".sandbox-*")) and not list(work.glob("batch*"))


def test_a_crashed_sandboxed_run_is_retried(tmp_path, caplog):
    """Crash retries are the runner's, for sandboxed runs too (here the unconfined sandbox of --unsafe-no-sandbox,
    which runs a wrapper script that bwrap's bare root could not: limits and scratch folder as usual)."""
    import logging

    caplog.set_level(logging.INFO, logger="render")
    count = tmp_path / "crashes"
    script = tmp_path / "povray"
    script.write_text(
        f'#!/bin/bash\n[ "$1" = --version ] && exec {povray.find_povray()} --version\n'
        f"n=$(cat {count} 2>/dev/null || echo 0)\n"
        f'if [ "$n" -lt 2 ]; then echo $((n + 1)) > {count}; kill -SEGV $$; fi\n'
        f'exec {povray.find_povray()} "$@"\n'
    )
    script.chmod(0o755)
    work = tmp_path / "work"
    work.mkdir()
    (work / "scene.pov").write_text(
        "#version 3.7;\ncamera { location <0, 0, -3> look_at 0 }\nsphere { 0, 1 pigment { rgb 1 } }\n"
    )
    box = sandbox.Sandbox(read=(), limits=LIMITS, confine=False)
    povray.run(str(script), work, "scene.pov", "out.png", 8, 6, sandbox=box)
    assert povray.read_png16(work / "out.png").shape == (6, 8, 3)
    assert "killed by SIGSEGV (signal 11)" in caplog.text and "(retry 2 of 2)" in caplog.text
    assert count.read_text().strip() == "2" and not list(work.glob(".sandbox-*"))


def test_the_run_inputs_are_found_behind_guards(tmp_path):
    """A driver's guarded includes (``#ifndef ... #include ... #end`` on one line, ``#if (file_exists(...))``)
    are copied into the scratch folder with it (#22: only an include at a line's start was); an absolute
    path (the user's scene file, read in place) and a missing file are not."""
    (tmp_path / "a.inc").write_text('#include "b.inc"\n')
    (tmp_path / "b.inc").write_text("sphere { 0, 1 }\n")
    (tmp_path / "c.inc").write_text("box { 0, 1 }\n")
    (tmp_path / "main.pov").write_text(
        '#ifndef (A_Inc) #declare A_Inc = 1; #include "a.inc" #end\n'
        '#if (file_exists("c.inc")) #include "c.inc" #end #include "missing.inc"\n'
        f'#include "{tmp_path / "c.inc"}"\n'
    )
    assert sorted(sandbox._inputs(tmp_path, "main.pov")) == ["a.inc", "b.inc", "c.inc", "main.pov"]


#: bubblewrap's words on a kernel without unprivileged user namespaces (its die() text).
NO_NAMESPACES = (
    "bwrap: No permissions to creating new namespace, likely because the kernel does not allow non-privileged "
    "user namespaces. On e.g. debian this can be enabled with 'sysctl kernel.unprivileged_userns_clone=1'."
)


def test_a_failure_of_the_sandbox_itself_is_told_apart_from_the_scene(layout, monkeypatch):
    """bwrap stopping before POV-Ray starts is the sandbox's failure, said so (#22: it showed through as
    POV-Ray's): the real bwrap refused a bind whose source is gone, and bwrap's words on a kernel without
    user namespaces (a stand-in bwrap on PATH); a scene that prints "bwrap: ..." itself is still the scene's."""
    _scene(layout, "")
    real = sandbox.bwrap_argv

    def gone(bwrap, executable, read, scratch):
        argv = real(bwrap, executable, read, scratch)
        return [*argv[:-1], "--ro-bind", str(layout / "gone"), str(layout / "gone"), "--"]

    monkeypatch.setattr(sandbox, "bwrap_argv", gone)
    with pytest.raises(sandbox.SandboxFailure) as caught:
        _run(layout, _box(layout))
    error = caught.value
    assert (error.tool, error.said) == ("bwrap", f"Can't find source path {layout / 'gone'}: No such file or directory")
    assert str(error).startswith(
        "the sandbox itself failed, not the scene: bwrap stopped before POV-Ray started (a folder it binds was "
        "removed while the run started); fix the sandbox (docs/render.md, 'The sandbox'), or render without it "
        "explicitly with --unsafe-no-sandbox\nThe sandbox (bwrap) failed before POV-Ray started, rendering "
    ), str(error)
    assert "the sandbox (render/sandbox.py) lets a scene read only" not in str(error)  # not a refused file
    assert error.one_line().startswith("the sandbox itself failed, not the scene: bwrap stopped")
    monkeypatch.setattr(sandbox, "bwrap_argv", real)
    tools = layout / "tools"
    tools.mkdir()
    (tools / "bwrap").write_text(f'#!/bin/sh\necho "{NO_NAMESPACES}" >&2\nexit 1\n')
    (tools / "bwrap").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tools}:{os.environ['PATH']}")
    with pytest.raises(sandbox.SandboxFailure, match=r"may not allow unprivileged user namespaces") as caught:
        _run(layout, _box(layout))
    assert caught.value.said == NO_NAMESPACES.removeprefix("bwrap: ")
    monkeypatch.setenv("PATH", os.environ["PATH"].split(":", 1)[1])
    _scene(layout, '#debug "bwrap: not me\\n"\n#error "the scene\'s own"\n')
    with pytest.raises(povray.PovrayError, match="the scene's own") as caught:
        _run(layout, _box(layout))
    assert not isinstance(caught.value, sandbox.SandboxFailure)


def test_a_bind_source_bwrap_cannot_reach_is_not_blamed_on_user_namespaces(tmp_path):
    """bwrap's missing-bind line ends in the errno's words, "Permission denied" among them (an unreadable
    parent folder): that is the bind's hint, not the user-namespace one its words would also match."""
    said = "Can't find source path /data/scenes: Permission denied"
    error = sandbox.SandboxFailure("bwrap", said, tmp_path / "scene.pov", 1, ["bwrap"])
    assert "(a folder it binds was removed while the run started)" in error.one_line(), error.one_line()
    assert "user namespaces" not in error.one_line()
    assert (
        "may not allow unprivileged user namespaces"
        in sandbox.SandboxFailure(
            "bwrap", "Creating new namespace failed: Operation not permitted", tmp_path / "scene.pov", 1, ["bwrap"]
        ).one_line()
    )
