"""``python -m render --preview`` and the render's other options (#22 leftovers), real POV-Ray, a small scene.

``--jobs`` sets the trace's concurrent POV-Ray processes; the folder's lock is held as a
render holds it (a preview beside a render of the same scenario waits, or refuses under
``PUSHBROOM_LOCK_TIMEOUT=0``); ``--mode``, ``--force``, ``--band`` and ``--no-dense`` mean
nothing to a preview, which says it ignores each one given: none is dropped silently.
"""

from __future__ import annotations

import threading

import pytest

import render.__main__
import scenes
from render import dense_trace, locks, preview
from render.folders import scenario_folder
from tests.render.test_hues_preview import _scenario

pytestmark = pytest.mark.povray

SIZE = ("--width", "48", "--height", "32")


@pytest.fixture
def scenario_path(tmp_path):
    return _scenario(tmp_path, "fixed", "")


@pytest.fixture
def traced(monkeypatch):
    """The ``jobs`` of every trace the preview runs (the real trace runs)."""
    seen = []
    real = dense_trace.trace_rays

    def trace_rays(*args, **kwargs):
        seen.append(kwargs.get("jobs"))
        return real(*args, **kwargs)

    monkeypatch.setattr(dense_trace, "trace_rays", trace_rays)
    return seen


def test_a_preview_says_which_options_it_ignores(tmp_path, scenario_path, caplog, traced):
    out = tmp_path / "out"
    argv = ["--preview", str(scenario_path), "--out", str(out), *SIZE]
    assert render.__main__.main([*argv, "--mode", "slits", "--force", "--band", "8", "--no-dense"]) == 0
    assert "--preview renders nothing: ignoring --mode, --force, --band, --no-dense" in caplog.text
    caplog.clear()
    assert render.__main__.main(argv) == 0
    assert "ignoring" not in caplog.text
    assert traced == [preview.TRACE_JOBS, preview.TRACE_JOBS]  # no --jobs: the default
    assert (out / "fixed@48x32" / preview.FILE_NAME).is_file()


def test_jobs_sets_the_trace_processes(tmp_path, scenario_path, traced):
    argv = ["--preview", str(scenario_path), "--out", str(tmp_path / "out"), *SIZE, "--jobs", "3"]
    assert render.__main__.main(argv) == 0
    assert traced == [3]


def test_a_preview_holds_the_folder_lock_as_a_render_does(tmp_path, scenario_path, monkeypatch, capsys):
    """Another holder of ``out/<name>/.lock`` (a render): under PUSHBROOM_LOCK_TIMEOUT=0 the preview refuses, exit 3."""
    out = tmp_path / "out"
    folder = scenario_folder(out, scenes.load_scenario(scenario_path, width=48, height=32))
    folder.mkdir(parents=True)
    held, release = threading.Event(), threading.Event()

    def holder():  # another thread waits like another process (render/locks.py)
        with locks.folder_lock(folder):
            held.set()
            release.wait(60)

    thread = threading.Thread(target=holder)
    thread.start()
    try:
        assert held.wait(30)
        monkeypatch.setenv(locks.ENV_TIMEOUT, "0")
        status = render.__main__.main(["--preview", str(scenario_path), "--out", str(out), *SIZE])
    finally:
        release.set()
        thread.join()
    assert status == 3
    assert "is rendering or validating this folder" in capsys.readouterr().err
    assert not (folder / preview.FILE_NAME).exists()
