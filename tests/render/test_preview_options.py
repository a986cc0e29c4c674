"""``python -m render --preview`` and the render's other options (#22 leftovers), real POV-Ray, a small scene.

``--jobs`` sets the trace's concurrent POV-Ray processes, the placement's trace's too (in a render
as well); the folder's lock is held as a render holds it, and a render takes it before it
chooses and writes ``hues.json`` (a preview beside a render of the same scenario waits, or refuses under
``PUSHBROOM_LOCK_TIMEOUT=0``); ``--mode``, ``--force``, ``--band`` and ``--no-dense`` mean
nothing to a preview, which says it ignores each one given: none is dropped silently.
"""

from __future__ import annotations

import pytest

import render
import render.__main__
import scenes
from render import dense_trace, locks, preview
from render.folders import scenario_folder
from tests.reliability_helpers import lock_held_elsewhere
from tests.render.test_hues_preview import _scenario

pytestmark = pytest.mark.povray

SIZE = ("--width", "48", "--height", "32")


@pytest.fixture
def scenario_path(tmp_path):
    return _scenario(tmp_path, "fixed", 'hues = "palette"')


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
    assert render.__main__.main([*argv, "--band", str(render.__main__.DEFAULT_BAND)]) == 0  # given, if the default
    assert "--preview renders nothing: ignoring --band" in caplog.text
    caplog.clear()
    assert render.__main__.main(argv) == 0
    assert "ignoring" not in caplog.text
    assert traced == [preview.TRACE_JOBS] * 3  # one trace a preview; no --jobs: the default
    assert (out / "fixed@48x32" / preview.FILE_NAME).is_file()


def test_jobs_sets_the_trace_processes(tmp_path, scenario_path, traced):
    argv = ["--preview", str(scenario_path), "--out", str(tmp_path / "out"), *SIZE, "--jobs", "3"]
    assert render.__main__.main(argv) == 0
    assert traced == [3]


def _placed(folder):
    """The scenario with ``feature_count = 3`` (its features placed on the traced surfaces) and dense truth."""
    path = _scenario(folder, "placed", 'hues = "palette"')
    text = path.read_text()
    text = text[: text.index("[[scene.features]]")] + "feature_count = 3\n" + text[text.index("[cameras.cam1]") :]
    path.write_text(text.replace("dense = false\n", ""))
    return path


def test_jobs_sets_the_placement_trace_processes_in_a_preview_and_a_render(tmp_path, traced, monkeypatch):
    """``--jobs`` reaches the trace that places automatic features, as it reaches the render's (#22: it was
    always 2); the features placed are the same at every ``--jobs``."""
    from render import placement

    path = _placed(tmp_path)
    placement._PLACED.clear()
    argv = ["--preview", str(path), "--out", str(tmp_path / "out"), *SIZE, "--jobs", "3"]
    assert render.__main__.main(argv) == 0
    assert traced == [3, 3, 3]  # the placement's two traces (surfaces, then lines of sight), the preview's own
    (three,) = placement._PLACED.values()
    traced.clear()
    placement._PLACED.clear()  # trace again in this process
    real, placed = placement.place, []

    class Placed(Exception):
        """Raised once the render's placement is done: what comes after it is not this test's."""

    def place(*args, **kwargs):
        placed.append(real(*args, **kwargs))
        raise Placed

    monkeypatch.setattr(placement, "place", place)
    with pytest.raises(Placed):
        render.render_scenario(scenes.load_scenario(path, width=48, height=32), tmp_path / "out", jobs=1)
    assert traced == [1, 1]  # the render's placement: its two traces
    one = placed[0].scene.features
    assert len(one) == 3 and [f.position.tolist() for f in one] == [f.position.tolist() for f in three]


def test_a_preview_holds_the_folder_lock_as_a_render_does(tmp_path, scenario_path, monkeypatch, capsys):
    """Another holder of ``out/<name>/.lock`` (a render): under PUSHBROOM_LOCK_TIMEOUT=0 the preview refuses, exit 3."""
    out = tmp_path / "out"
    folder = scenario_folder(out, scenes.load_scenario(scenario_path, width=48, height=32))
    folder.mkdir(parents=True)
    with lock_held_elsewhere(folder):  # another thread waits like another process (render/locks.py)
        monkeypatch.setenv(locks.ENV_TIMEOUT, "0")
        status = render.__main__.main(["--preview", str(scenario_path), "--out", str(out), *SIZE])
    assert status == 3
    assert "is rendering or validating this folder" in capsys.readouterr().err
    assert not (folder / preview.FILE_NAME).exists()


def test_a_render_takes_the_folder_lock_before_it_chooses_and_writes_the_hues(tmp_path, monkeypatch, capsys):
    """``hues = "auto"``: the hue choice writes ``hues.json`` in the scenario folder, so a render takes the
    folder's lock first (#22: it probed and wrote the file beside another holder, then waited for the lock)."""
    from render import hue_choice

    path = _scenario(tmp_path, "auto", 'hues = "auto"')
    out = tmp_path / "out"
    folder = scenario_folder(out, scenes.load_scenario(path, width=48, height=32))
    folder.mkdir(parents=True)
    monkeypatch.setattr(hue_choice, "_PROBED", {})

    def probe(*args):
        raise AssertionError("the hue probe ran before the folder's lock was taken")

    monkeypatch.setattr(hue_choice, "probe", probe)
    with lock_held_elsewhere(folder):  # another thread waits like another process (render/locks.py)
        monkeypatch.setenv(locks.ENV_TIMEOUT, "0")
        status = render.__main__.main([str(path), "--out", str(out), *SIZE, "--no-dense"])
    assert status == 3
    assert "is rendering or validating this folder" in capsys.readouterr().err
    assert not (folder / hue_choice.FILE_NAME).exists()  # nothing chosen or written unlocked


def test_jobs_reaches_the_hue_probe_renders(tmp_path, monkeypatch):
    """``--jobs`` sets the processes of the marker-free probe's renders too (the real renders run)."""
    from render import hue_choice, pipeline, povray

    seen, real = [], pipeline.render_camera

    def render_camera(*args, **kwargs):
        seen.append(kwargs["options"].jobs)
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "render_camera", render_camera)
    scenario = scenes.load_scenario(_scenario(tmp_path, "auto", 'hues = "auto"'))
    counts, _ = hue_choice.probe(scenario, povray.find_povray(), jobs=3)
    assert seen == [3, 3] and counts[0] > 0  # both cameras; the red block seen
