"""The render modes: one registry (render/modes.py), adapters behind one interface, one result type."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import render
from render import adapters, modes, pipeline, povray
from tests.reliability_helpers import ROOT, tiny_variant


def test_every_registered_mode_has_its_adapter():
    assert modes.NAMES == pipeline.MODES == render.MODES
    for name in modes.NAMES:
        cls = modes.adapter_class(name)
        assert issubclass(cls, adapters.RenderAdapter) and cls.name == name
    with pytest.raises(ValueError, match=r"^mode: expected one of \('single-pass', 'slits'\), got 'raster'$"):
        modes.adapter_class("raster")


def test_the_scenario_loader_reads_the_registry(tmp_path, monkeypatch):
    """[render] mode is checked against core.modes.NAMES (render.modes' keys): a mode added there is accepted."""
    import core.modes
    import scenes

    path = tiny_variant(tmp_path, replace={'mode = "single-pass"': 'mode = "raster"'})
    with pytest.raises(scenes.ScenarioError, match=r"mode.*raster"):
        scenes.load_scenario(path)
    monkeypatch.setattr(core.modes, "NAMES", (*core.modes.NAMES, "raster"))
    assert scenes.load_scenario(path).render.mode == "raster"


@pytest.mark.parametrize("module", ["render", "validate", "validate.sensitivity"])
def test_the_command_lines_offer_the_registered_modes(module):
    result = subprocess.run(
        [sys.executable, "-m", module, "x.toml", "--out", "o", "--mode", "raster"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert "invalid choice: 'raster' (choose from" in result.stderr
    assert all(repr(name) in result.stderr or name in result.stderr for name in modes.NAMES)


def test_the_scenario_loader_does_not_import_the_renderer():
    """scenes imports no module of render (the mode names are core.modes'), nor OpenImageIO."""
    code = (
        "import sys, scenes; print(sorted(m for m in sys.modules if m.startswith('render')), "
        "'OpenImageIO' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[] False"


def test_quality_is_the_same_for_every_mode():
    quality = adapters.Quality(antialias=True, supersample=3, sampling="adaptive", adaptive_threshold=0.05, threads=2)
    assert quality.n == 3 and quality.adaptive and quality.options == ("-A", "+WT2")
    assert quality.settings("slits") == {
        "mode": "slits",
        "antialias": True,
        "supersample": 3,
        "samples_per_pixel": 9,
        "povray_options": ["-A", "+WT2"],
        "antialias_method": "supersample",
        "sampling": "adaptive",
        "adaptive_threshold": 0.05,
    }
    plain = adapters.Quality(antialias=False, supersample=3)
    assert plain.n == 1 and not plain.adaptive and plain.settings("single-pass")["samples_per_pixel"] == 1


def test_outputs_of_a_folder_never_rendered(tmp_path, tiny_scenario):
    """render.outputs: the paths a render would have, marked as not there, without rendering."""
    found = render.outputs(tmp_path, tiny_scenario)
    assert found.folder == tmp_path / "tiny" and found.name == "tiny" and found.dense == ()
    assert [c.name for c in found.cameras] == ["cam1", "cam2"]
    assert found.camera("cam2").sidecar == tmp_path / "tiny" / "cam2.json"
    assert found.sidecars == (tmp_path / "tiny" / "cam1.json", tmp_path / "tiny" / "cam2.json")
    assert not any(c.exists() or c.rendered for c in found.cameras)
    with pytest.raises(KeyError, match="no camera 'cam3'"):
        found.camera("cam3")
    assert not list(tmp_path.iterdir())


def test_render_scenario_checks_its_arguments_before_any_work(tmp_path, tiny_scenario):
    """One check at the public edge: a bad count is refused with its name, and nothing is written."""
    with pytest.raises(ValueError, match=r"^jobs: expected a whole number >= 1 or None, got 0$"):
        render.render_scenario(tiny_scenario, tmp_path, jobs=0)
    with pytest.raises(TypeError, match="colour"):
        render.render_scenario(tiny_scenario, tmp_path, colour="red")
    assert not list(tmp_path.iterdir())


def test_vecs_writes_every_row_as_vec_does():
    """``povray.vecs`` (the mesh camera's vertices and normals, vectorised) writes the same text as
    ``povray.vec`` row by row: exact doubles (``repr``), signed zeros, subnormals, the extremes."""
    rng = np.random.default_rng(7)
    rows = rng.normal(size=(2000, 3)) * 10.0 ** rng.integers(-300, 300, (2000, 3))
    rows[:3] = [[0.0, -0.0, 5e-324], [0.1, 0.2, 0.3], [1.7976931348623157e308, -2.2250738585072014e-308, 1.0]]
    assert povray.vecs(rows) == [povray.vec(row) for row in rows]
    assert povray.vecs(rows[:1].reshape(3)) == [povray.vec(rows[0])]  # one vector: one line
    assert povray.vecs(rows[1]) == ["<0.1, 0.2, 0.3>"]
