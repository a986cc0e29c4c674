"""What a render writes: sidecar round trip, image metadata, skipping, errors, atomic writes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import render
from core import sidecar as core_sidecar
from core.sidecar import Sidecar, SidecarError, observe
from render import images, pipeline, povray
from render.adapters import Quality

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.povray
def test_sidecar_round_trip(rendered_tiny):
    for name in ("cam1", "cam2"):
        truth = Sidecar.load(rendered_tiny.sidecar(name))
        assert truth.camera_name == name and truth.image.is_file()
        assert len(truth.features) == len(rendered_tiny.scenario.scene.features)
        again = [[o.as_dict() for o in f.observations] for f in observe(truth.camera, truth.features)]
        for feature, observations in zip(truth.features, again, strict=True):
            assert len(observations) == len(feature.observations)
            for stored, recomputed in zip(feature.observations, observations, strict=True):
                stored = stored.as_dict()  # core.observations.Observation, as the sidecar holds it
                for key in ("u", "v", "depth"):
                    assert recomputed[key] == pytest.approx(stored[key], abs=1e-9)
                for key in ("visible", "in_front", "on_detector", "in_time"):
                    assert recomputed[key] == stored[key]
        assert sum(len(f.visible) for f in truth.features) >= 3
        poses = np.array(truth.camera_record.block["trajectory"]["column_poses"])
        np.testing.assert_allclose(truth.camera.trajectory.column_poses(), poses, rtol=0, atol=1e-12)
        rows = np.array(truth.camera_record.block["trajectory"]["cam_from_world_rows"])
        np.testing.assert_allclose(truth.camera.frames(np.arange(truth.camera.width, dtype=float))[0], rows, atol=1e-12)


@pytest.mark.povray
def test_sidecar_records_render_and_scene(rendered_tiny):
    data = json.loads(rendered_tiny.sidecar("cam1").read_text())
    assert data["format"] == core_sidecar.FORMAT and data["version"] == core_sidecar.VERSION
    scene_file = rendered_tiny.folder / data["scene"]["file"]
    assert scene_file.read_text() == data["scene"]["text"]
    assert core_sidecar.sha256_text(data["scene"]["text"]) == data["scene"]["sha256"]
    assert data["povray"]["version"].startswith("3.7")
    assert any(arg.startswith("+I") for arg in data["povray"]["command_line"])
    assert data["render"]["mode"] == rendered_tiny.scenario.render.mode
    pixels, metadata = images.read_image(rendered_tiny.folder / data["image"]["file"])
    assert pixels.shape == (data["image"]["height"], data["image"]["width"], 3)
    assert pixels.dtype == (np.uint16 if data["image"]["bits"] == 16 else np.uint8)
    assert metadata["intrinsics"] == data["camera"]["intrinsics"]
    assert metadata["trajectory_spec"] == data["camera"]["trajectory"]["spec"]


@pytest.mark.povray
def test_sidecar_command_line_names_the_output_not_a_temporary(rendered_tiny, tmp_path, povray_executable):
    """The recorded command writes band000.png / col00000.png, never a pid-stamped temporary name."""

    data = json.loads(rendered_tiny.sidecar("cam1").read_text())
    assert data["render"]["mode"] == "single-pass"
    argv = data["povray"]["command_line"]
    assert argv[-1] == "+Oband000.png" and argv[-2] == "+Iband000.pov"
    assert not any(".part-" in arg for arg in argv)
    assert not Path(data["povray"]["working_directory"]).exists()  # bands are scratch, removed after success
    written = render.render_scenario(_small_tiny(8, 6), tmp_path, mode="slits")
    argv = json.loads(written.camera("cam1").sidecar.read_text())["povray"]["command_line"]
    assert argv[-1] == "+Ocol00000.png" and not any(".part-" in arg for arg in argv)


@pytest.mark.povray
def test_second_run_skips_what_is_on_disk(rendered_tiny, caplog):
    before = {p: p.stat().st_mtime_ns for p in rendered_tiny.folder.glob("cam*")}
    rendered = render.render_scenario(rendered_tiny.scenario.path, rendered_tiny.out)
    assert caplog.text.count("up to date") == 2  # the render logger (stderr from the command line)
    assert not any(camera.rendered for camera in rendered.cameras)
    assert rendered == render.outputs(rendered_tiny.out, rendered_tiny.scenario)  # what is on disk, the same
    assert {p: p.stat().st_mtime_ns for p in rendered_tiny.folder.glob("cam*")} == before


def test_missing_sidecar_names_the_file(tmp_path):
    with pytest.raises(SidecarError, match=r"nothere\.json.*missing"):
        Sidecar.load(tmp_path / "nothere.json")


@pytest.mark.povray
def test_malformed_sidecar_names_the_field(tmp_path, rendered_tiny):
    data = json.loads(rendered_tiny.sidecar("cam1").read_text())
    del data["camera"]["intrinsics"]["f"]
    bad = tmp_path / "cam1.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"cam1\.json: camera\.intrinsics\.f: missing"):
        Sidecar.load(bad)
    data = json.loads(rendered_tiny.sidecar("cam1").read_text())
    data["features"][0]["position"] = "here"
    bad.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"features\[0\]\.position: expected list, got str"):
        Sidecar.load(bad)
    bad.write_text("{ not json")
    with pytest.raises(SidecarError, match=r"cam1\.json: <json>"):
        Sidecar.load(bad)


def test_missing_povray_says_how_to_install():
    with pytest.raises(render.PovrayMissingError, match=r"apt-get install -y povray povray-includes"):
        render.find_povray("no-such-povray-executable")


@pytest.mark.povray
@pytest.mark.parametrize("mode", pipeline.MODES)
def test_povray_error_surfaces_its_message(tmp_path, povray_executable, tiny_scenario, mode):
    broken = "#version 3.7;\nsphere { <0, 0, 5>, 1 pigment { rgb 1 }\nbox { oops }\n"
    camera = tiny_scenario.cameras[0]
    from pushbroom import PushbroomCamera, SampledTrajectory

    camera = PushbroomCamera(
        f=camera.f, height=camera.height, trajectory=SampledTrajectory(camera.trajectory.column_poses()[:3])
    )
    with pytest.raises(render.PovrayError) as caught:
        pipeline.render_camera(
            broken, camera, tmp_path, mode=mode, quality=Quality(False), executable=povray_executable
        )
    error = caught.value
    assert any(m.line is not None and m.file and "Parse Error" in m.message for m in error.messages)
    assert "Parse Error" in str(error) and "kept for inspection" in str(error)
    assert error.scene.is_file()
    assert (error.scene.parent / "scene.inc").read_text() == broken


def test_parse_messages_joins_wrapped_lines():
    stderr = (
        "==== [Parsing...] ====\n"
        "File 'slits.pov' line 12: Parse Error: Expected 'object or directive', } found\n"
        " instead\n"
        "Fatal error in parser: Cannot parse input.\n"
        "Render failed\n"
    )
    messages = povray.parse_messages(stderr)
    assert messages[0] == povray.PovrayMessage(
        "slits.pov", 12, "Parse Error: Expected 'object or directive', } found instead"
    )
    assert [m.message for m in messages[1:]] == ["Fatal error in parser: Cannot parse input.", "Render failed"]


def test_a_failure_without_an_error_line_keeps_povrays_last_lines():
    stderr = (
        "povray: cannot open the user configuration file /x/.povray/3.7/povray.conf: No such file\n"
        "==== [Parsing...] ====\n"
        "  Clock value:    0.000  (Animation off)\n"
        "something POV-Ray said before it stopped\n"
    )
    assert povray.parse_messages(stderr) == []
    (message,) = povray.failure_messages(stderr)
    assert message.file is None and message.message.startswith("POV-Ray printed no error line")
    assert "something POV-Ray said before it stopped" in message.message and "Clock value" not in message.message
    error = povray.Runner().failure(1, stderr, Path("/nowhere/run.pov"), ["povray"], False)
    assert "something POV-Ray said before it stopped" in str(error)
    assert povray.failure_messages("File 'a.pov' line 2: Parse Error: x\n") == povray.parse_messages(
        "File 'a.pov' line 2: Parse Error: x\n"
    )
    assert povray.failure_messages("") == []


def test_parse_messages_joins_a_file_name_povray_broke_at_80_columns():
    """POV-Ray breaks a long ``File '...'`` name mid-word with no space: it is one name again (#22)."""
    stderr = (  # as POV-Ray 3.7 printed it for a scene in a long folder
        "File '/work/tmp-user3/a-very-long-folder-name-to-make-povray-wrap-the-file-name-\n"
        "line/scene/red.pov' line 3: Parse Error: No matching } in 'finish', undeclared\n"
        " identifier 'bad' found instead\n"
        "Fatal error in parser: Cannot parse input.\n"
    )
    first, second = povray.parse_messages(stderr)
    assert first == povray.PovrayMessage(
        "/work/tmp-user3/a-very-long-folder-name-to-make-povray-wrap-the-file-name-line/scene/red.pov",
        3,
        "Parse Error: No matching } in 'finish', undeclared identifier 'bad' found instead",
    )
    assert second.message == "Fatal error in parser: Cannot parse input."


WRITER = """
import sys, numpy as np
from render import images
pixels = (np.arange(1200 * 1600 * 3) % 65536).astype(np.uint16).reshape(1200, 1600, 3)
print("ready", flush=True)
while True:
    images.write_image(sys.argv[1], pixels, {"n": 1}, bits=16)
    print("wrote", flush=True)
"""


def test_killed_image_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "cam1.png"
    for attempt in range(3):
        child = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(target)], cwd=ROOT, stdout=subprocess.PIPE, text=True
        )
        try:
            assert child.stdout.readline().strip() == "ready"
            if attempt:  # after one whole write (a loaded machine may take over a second for it), kill in a later one
                assert child.stdout.readline().strip() == "wrote"
            time.sleep(0.3 + 0.37 * attempt)
            child.send_signal(signal.SIGKILL)
            child.wait(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        if target.exists():  # the old file or the new one: always complete
            pixels, metadata = images.read_image(target)
            assert pixels.shape == (1200, 1600, 3) and metadata == {"n": 1}
    assert target.exists()
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == ["cam1.png"]


def test_write_image_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match=r"x\.tif: image format"):
        images.write_image(tmp_path / "x.tif", np.zeros((2, 2, 3), np.uint16), {})
    with pytest.raises(ValueError, match=r"pixels: expected \(H, W, 3\) uint16"):
        images.write_image(tmp_path / "x.png", np.zeros((2, 2), np.uint16), {})
    assert not list(tmp_path.iterdir())


# --- which render on disk is up to date, and stale temporary files ----------------------

TINY = ROOT / "scenes" / "scenarios" / "tiny.toml"


def _small_tiny(width=24, height=16):
    import scenes

    return scenes.load_scenario(TINY, width=width, height=height)


def _stamps(folder):
    """Modification times of the panoramas and sidecars (the dense files depend on geometry only)."""
    return {
        p.name: p.stat().st_mtime_ns
        for p in sorted(folder.glob("cam?.*"))
        if p.suffix in (".png", ".exr", ".json") and p.stem.count(".") == 0
    }


@pytest.mark.povray
def test_a_render_in_the_other_mode_is_up_to_date_unless_a_mode_is_asked(tmp_path, povray_executable, caplog):
    """mode=None keeps a finished slits render; an explicit different mode re-renders."""

    scenario = _small_tiny()
    assert scenario.render.mode == "single-pass"  # the scenario's default differs from what is on disk
    render.render_scenario(scenario, tmp_path, mode="slits")
    folder = render.scenario_folder(tmp_path, scenario)
    before = _stamps(folder)
    caplog.clear()
    render.render_scenario(scenario, tmp_path, mode=None)
    assert _stamps(folder) == before
    assert caplog.text.count("up to date (slits)") == 2
    render.render_scenario(scenario, tmp_path, mode="slits")
    assert _stamps(folder) == before
    render.render_scenario(scenario, tmp_path, mode="single-pass")
    for name in ("cam1", "cam2"):
        assert json.loads((folder / f"{name}.json").read_text())["render"]["mode"] == "single-pass"
    assert all(_stamps(folder)[name] != before[name] for name in before)


def test_a_size_override_has_its_own_folder(tmp_path, tiny_scenario):
    import scenes

    assert render.scenario_folder(tmp_path, tiny_scenario) == tmp_path / "tiny"
    own_size = scenes.load_scenario(TINY, width=tiny_scenario.width, height=tiny_scenario.cameras[0].height)
    assert render.scenario_folder(tmp_path, own_size) == tmp_path / "tiny"
    assert render.scenario_folder(tmp_path, _small_tiny()) == tmp_path / "tiny@24x16"
    assert render.scenario_folder(tmp_path, _small_tiny(width=160, height=48)) == tmp_path / "tiny@160x48"


@pytest.mark.povray
def test_a_render_of_another_size_or_quality_is_not_up_to_date(tmp_path, povray_executable, caplog):
    """A size override renders beside the other size (its own folder); a quality change re-renders."""
    import dataclasses

    scenario = _small_tiny()
    render.render_scenario(scenario, tmp_path)
    folder = render.scenario_folder(tmp_path, scenario)
    before = _stamps(folder)
    wider = _small_tiny(width=28)  # same file, another size (as validate's CI size override)
    render.render_scenario(wider, tmp_path)
    assert _stamps(folder) == before  # the other size's render is kept
    wide_folder = render.scenario_folder(tmp_path, wider)
    assert wide_folder != folder
    assert json.loads((wide_folder / "cam1.json").read_text())["image"]["width"] == 28
    assert json.loads((folder / "cam1.json").read_text())["image"]["width"] == 24
    caplog.clear()
    render.render_scenario(scenario, tmp_path)
    assert _stamps(folder) == before and caplog.text.count("up to date") == 2
    before = _stamps(wide_folder)
    antialiased = dataclasses.replace(wider, render=dataclasses.replace(wider.render, antialias=True, supersample=2))
    render.render_scenario(antialiased, tmp_path)
    data = json.loads((wide_folder / "cam1.json").read_text())
    assert data["render"]["antialias"] and data["render"]["samples_per_pixel"] == 4
    assert all(_stamps(wide_folder)[name] != before[name] for name in before)


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


@pytest.mark.povray
def test_stale_temporary_files_are_removed_and_reported(tmp_path, povray_executable, caplog):
    import os

    scenario = _small_tiny()
    render.render_scenario(scenario, tmp_path, mode="slits")
    folder = render.scenario_folder(tmp_path, scenario)
    dead, alive = _dead_pid(), os.getppid()
    stale = [
        folder / f".cam1.tmp-{dead}.png",
        folder / f".cam2.json.tmp-{dead}",
        tmp_path / f".povray-probe.json.tmp-{dead}",
        folder / "slits" / "cam1" / f"col00003.part-{dead}.png",
    ]
    kept = [
        folder / f".cam1.tmp-{alive}.png",  # a live writer's file
        folder / f"notes.tmp-{dead}.png",
        folder / f".cam1.tmp-x{dead}.png",  # not our pattern
        folder / "slits" / "cam1" / "col00003.png",
    ]
    for path in stale + kept[:-1]:
        path.write_bytes(b"partial")
    caplog.clear()
    render.render_scenario(scenario, tmp_path)
    assert not any(path.exists() for path in stale)
    assert all(path.exists() for path in kept)
    for path in stale:
        assert f"removed stale temporary file {path}" in caplog.text
    assert caplog.text.count("removed stale") == len(stale)
    assert caplog.text.count("up to date") == 2  # cleaning up did not re-render


def test_temporary_names_are_recognised():
    import os

    from render import tempfiles

    for path in (ROOT / "cam1.png", ROOT / "cam1.exr"):
        assert tempfiles.writer_pid(tempfiles.temporary_name(path).name) == os.getpid()
    assert tempfiles.writer_pid(tempfiles.temporary_name(ROOT / "cam1.json", keep_suffix=False).name) == os.getpid()
    assert tempfiles.writer_pid("col00012.part-77.png") == 77
    assert tempfiles.writer_pid("band003.part-78.png") == 78
    for name in ("cam1.png", ".cam1.png", "cam1.tmp-5.png", ".cam1.tmp-.png", "col1.part-x.png"):
        assert tempfiles.writer_pid(name) is None
    assert tempfiles.pid_alive(os.getpid()) and not tempfiles.pid_alive(_dead_pid())


@pytest.mark.povray
def test_cli_reports_a_p_v_single_pass_cannot_render(tmp_path, povray_executable, capsys):
    """Exit status 2 and the reason (no traceback) for a p_v off the half-pixel grid."""
    from render.__main__ import main

    text = TINY.read_text().replace(
        "[cameras.cam1]\nf = 70.0\nheight = 96\n", "[cameras.cam1]\nf = 70.0\nheight = 96\np_v = 40.3\n"
    )
    assert "p_v = 40.3" in text
    scenario = tmp_path / "tiny.toml"
    scenario.write_text(text)
    assert main([str(scenario), "--out", str(tmp_path / "out"), "--mode", "single-pass"]) == 2
    message = capsys.readouterr().err
    assert "error: p_v: single-pass mode needs 2 p_v to be a whole number" in message and "--mode slits" in message
    assert not list((tmp_path / "out").glob("*/cam1.*"))


@pytest.mark.parametrize("command", ["render", "validate"])
def test_cli_missing_scenario_file_exits_2_with_one_line(tmp_path, command):
    """A scenario file that does not exist: exit 2 and one line naming the path as given."""
    missing = tmp_path / "nonexist.toml"
    result = subprocess.run(
        [sys.executable, "-m", command, str(missing), "--out", str(tmp_path / "out")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith(f"{missing}: cannot read: no such file"), result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    "flag, value, problem",
    [
        ("--band", "0", "expected a whole number >= 1, got 0"),
        ("--jobs", "-4", "expected a whole number >= 1, got -4"),
        ("--jobs", "0", "expected a whole number >= 1, got 0"),
        ("--jobs", "many", "expected a whole number >= 1, got 'many'"),
        ("--width", "1", "expected a whole number >= 2, got 1"),
        ("--height", "tall", "expected a whole number >= 2, got 'tall'"),
    ],
)
def test_cli_rejects_bad_counts(tmp_path, capsys, flag, value, problem):
    from render.__main__ import main

    with pytest.raises(SystemExit) as exited:
        main([str(TINY), "--out", str(tmp_path), flag, value])
    assert exited.value.code == 2
    assert f"argument {flag}: {problem}" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.povray
def test_cli_size_override_renders_into_its_own_folder(tmp_path):
    """``python -m render --width W --height H``: the scenario at that size, in ``<name>@WxH/``, as validate does."""
    from render.__main__ import main

    assert main([str(TINY), "--out", str(tmp_path), "--width", "40", "--height", "24", "--no-dense"]) == 0
    folder = tmp_path / "tiny@40x24"
    camera = Sidecar.load(folder / "cam1.json").camera
    assert camera.width == 40 and camera.height == 24
    assert not (tmp_path / "tiny").exists()


@pytest.mark.parametrize(
    "keyword, value", [("band", 0), ("band", None), ("jobs", -4), ("jobs", 0), ("jobs", 2.5), ("jobs", True)]
)
def test_render_parameters_are_checked(tmp_path, keyword, value):
    for call in (
        lambda: render.main([TINY], tmp_path, **{keyword: value}),
        lambda: render.render_scenario(TINY, tmp_path, **{keyword: value}),
    ):
        with pytest.raises(ValueError, match=rf"^{keyword}: expected a whole number >= 1.*, got {value!r}$"):
            call()
    assert not list(tmp_path.iterdir())


@pytest.mark.povray
def test_a_corrupt_or_wrong_image_is_rendered_again_and_the_log_says_why(tmp_path, povray_executable, caplog):
    """The up-to-date check reads the image header: a corrupt cam1.png with an intact sidecar is not skipped."""

    scenario = _small_tiny()
    written = render.render_scenario(scenario, tmp_path)
    folder = written.camera("cam1").sidecar.parent
    good = images.read_image(folder / "cam1.png")[0]
    cases = {
        "corrupt": (lambda path: path.write_bytes(b"not a png at all"), "cannot be read"),
        "wrong size": (
            lambda path: images.write_image(path, np.zeros((5, 7, 3), np.uint16), {}, bits=8),
            "is 7 x 5 with 3 channels, the sidecar records 24 x 16 with 3",
        ),
        "missing": (lambda path: path.unlink(), "is missing"),
    }
    for damage, reason in cases.values():
        damage(folder / "cam1.png")
        caplog.clear()
        render.render_scenario(scenario, tmp_path)
        assert f"{folder.name}/cam1: rendering again: the image {folder / 'cam1.png'} {reason}" in caplog.text
        assert f"{folder.name}/cam2: up to date" in caplog.text
        np.testing.assert_array_equal(images.read_image(folder / "cam1.png")[0], good)
