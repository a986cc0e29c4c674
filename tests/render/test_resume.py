"""An interrupted slit render resumes: it re-renders only what is missing, same result."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from render import povray, slits
from tests.reliability_helpers import default_sigint

pytestmark = pytest.mark.povray

ROOT = Path(__file__).resolve().parents[2]
WIDTH, HEIGHT = 64, 48

#: The child: render the tiny scenario's cam1 at WIDTH x HEIGHT as slits into argv[1].
CHILD = f"""
import sys
import scenes
from render import povray, slits
scenario = scenes.load_scenario({str(ROOT / "scenes/scenarios/tiny.toml")!r}, width={WIDTH}, height={HEIGHT})
slits.render_slits(scenes.scene_text(scenario.scene), scenario.cameras[0], sys.argv[1],
                   povray.QUALITY_OPTIONS, povray.find_povray(), jobs=4)
"""


def _camera_and_text():
    import scenes

    scenario = scenes.load_scenario(ROOT / "scenes/scenarios/tiny.toml", width=WIDTH, height=HEIGHT)
    return scenario.cameras[0], scenes.scene_text(scenario.scene)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, povray_executable):
    camera, text = _camera_and_text()
    run = slits.render_slits(
        text, camera, tmp_path_factory.mktemp("fresh"), povray.QUALITY_OPTIONS, povray_executable, jobs=32
    )
    assert len(run.rendered) == WIDTH
    return run.image


@pytest.mark.parametrize("signal_number", [signal.SIGKILL, signal.SIGINT])
def test_killed_slit_render_resumes(tmp_path, povray_executable, signal_number, uninterrupted):
    workdir = tmp_path / "slits"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(workdir)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=default_sigint,
    )
    deadline = time.monotonic() + 120
    try:
        while len(list(workdir.glob("col?????.png"))) < 8:
            assert child.poll() is None, "the render finished before it could be interrupted"
            assert time.monotonic() < deadline
            time.sleep(0.05)
        child.send_signal(signal_number)
        child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    time.sleep(0.5)  # POV-Ray children of a SIGKILLed parent die with it (PR_SET_PDEATHSIG)
    finished = {int(p.stem[3:]) for p in workdir.glob("col?????.png")}
    assert 8 <= len(finished) < WIDTH, "interrupt midway"

    camera, text = _camera_and_text()
    options = povray.QUALITY_OPTIONS
    resumed = slits.render_slits(text, camera, workdir, options, povray_executable, jobs=32)
    assert set(resumed.rendered) == set(range(WIDTH)) - finished
    assert resumed.reused == len(finished)
    assert not list(workdir.glob("*.part-*"))

    np.testing.assert_array_equal(resumed.image, uninterrupted)

    again = slits.render_slits(text, camera, workdir, options, povray_executable, jobs=32)
    assert again.rendered == () and again.reused == WIDTH


def test_changed_camera_invalidates_slits(tmp_path, povray_executable):
    """Slits of another camera are not reused (the manifest differs)."""
    from pushbroom import PushbroomCamera, SampledTrajectory

    camera, text = _camera_and_text()
    short = PushbroomCamera(
        f=camera.f, height=HEIGHT, trajectory=SampledTrajectory(camera.trajectory.column_poses()[:6])
    )
    options = povray.QUALITY_OPTIONS
    first = slits.render_slits(text, short, tmp_path, options, povray_executable)
    assert len(first.rendered) == 6
    moved = PushbroomCamera(
        f=camera.f, height=HEIGHT, trajectory=SampledTrajectory(camera.trajectory.column_poses()[10:16])
    )
    second = slits.render_slits(text, moved, tmp_path, options, povray_executable)
    assert len(second.rendered) == 6 and second.reused == 0
    assert not np.array_equal(first.image, second.image)


@pytest.mark.parametrize("signal_number", [signal.SIGTERM, signal.SIGINT])
def test_cli_interrupt_stops_running_slits_and_says_how_many_are_done(tmp_path, povray_executable, signal_number):
    """SIGINT / SIGTERM: the running POV-Ray jobs are stopped, not waited for; partial slits removed."""
    tiny = ROOT / "scenes/scenarios/tiny.toml"
    argv = [sys.executable, "-m", "render", str(tiny), "--out", str(tmp_path), "--mode", "slits", "--jobs", "32"]
    workdir = tmp_path / "tiny" / "slits" / "cam1"
    child = subprocess.Popen(
        argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    deadline = time.monotonic() + 120
    try:
        while len(list(workdir.glob("col?????.png"))) < 8:
            assert child.poll() is None, "the render finished before it could be interrupted"
            assert time.monotonic() < deadline
            time.sleep(0.02)
        at_signal = len(list(workdir.glob("col?????.png")))
        child.send_signal(signal_number)
        _, stderr = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 128 + signal_number, stderr
    finished = len(list(workdir.glob("col?????.png")))
    # With --jobs 32 the 160 slits run as 32 batches of 5 frames, all at once (render/slit_batches.py):
    # waiting for the running jobs would finish every slit. Stopped, not waited for: fewer than
    # half of the remaining slits finish after the signal (as the bound was half of the 32
    # single-slit jobs when each run rendered one slit; frames now finish within milliseconds,
    # so a fixed count of 16 flaked under load: 25 of 160 seen).
    assert at_signal <= finished < at_signal + (160 - at_signal) // 2, (at_signal, finished)
    assert (
        f"tiny/cam1 slits: interrupted: {finished} of 160 slits are done in {workdir}; run the same command "
        "again to resume" in stderr.strip().splitlines()[-1]
    )
    assert "Traceback" not in stderr
    assert not list(workdir.glob("*.part-*"))
    assert not (tmp_path / "tiny" / "cam1.json").exists()
    if signal_number == signal.SIGTERM:
        subprocess.run(argv, cwd=ROOT, check=True, capture_output=True, timeout=300)
        import json

        sidecar = json.loads((tmp_path / "tiny" / "cam1.json").read_text())
        assert sidecar["render"]["slits_reused"] == finished
        assert sidecar["render"]["slits_rendered"] == 160 - finished
