"""Validating ahead (``validate.ahead``): the scenarios rendered and checked in worker processes give
the same report, dense files and figures as one after another, and the workers did the work."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import validate
import validate.pipeline
from tests.reliability_helpers import tiny_variant

pytestmark = pytest.mark.povray


def _report(out: Path) -> dict:
    """``out/report.json`` with ``out`` written as ``OUT`` (the only thing that differs between two folders)."""
    return json.loads((out / "report.json").read_text().replace(str(out), "OUT"))


def test_workers_give_what_one_after_another_gives(tmp_path, monkeypatch):
    scenarios = [
        tiny_variant(tmp_path / "scenarios", "a.toml", name="ahead-a"),
        tiny_variant(tmp_path / "scenarios", "b.toml", name="ahead-b", replace={"width = 160": "width = 128"}),
    ]
    plain, ahead = tmp_path / "plain", tmp_path / "ahead"
    validate.main(scenarios, plain, ahead=0)

    def not_here(*args, **kwargs):
        raise AssertionError("a scenario was validated in the parent: its worker failed or never ran")

    # the workers are spawned processes: this process's _validate_one is not theirs
    monkeypatch.setattr(validate.pipeline, "_validate_one", not_here)
    validate.main(scenarios, ahead, ahead=2)
    assert _report(ahead) == _report(plain)
    names = sorted(p.relative_to(plain) for p in plain.rglob("*.npz") if "ids" not in p.parts)
    assert len(names) >= 8  # two cameras' dense truth and both directions' correspondences, per scenario
    assert names == sorted(p.relative_to(ahead) for p in ahead.rglob("*.npz") if "ids" not in p.parts)
    for name in names:
        with np.load(plain / name) as a, np.load(ahead / name) as b:
            assert sorted(a.files) == sorted(b.files), name
            for key in a.files:
                nan = a[key].dtype.kind in "fc"
                assert np.array_equal(a[key], b[key], equal_nan=nan), (name, key)
    for figure in sorted((plain / "figures").glob("*.png")):
        assert (ahead / "figures" / figure.name).read_bytes() == figure.read_bytes(), figure.name


def test_a_scenario_whose_worker_fails_is_run_again_here_and_fails_as_without_workers(tmp_path, monkeypatch):
    good = tiny_variant(tmp_path / "scenarios", "good.toml", name="ahead-good")
    bad = tiny_variant(tmp_path / "scenarios", "bad.toml", name="ahead-bad")
    monkeypatch.setenv("PATH", "/nonexistent")  # the workers find no POV-Ray; nor does this process
    errors = []
    for workers in (0, 2):
        with pytest.raises(Exception) as caught:
            validate.main([good, bad], tmp_path / f"out{workers}", ahead=workers)
        errors.append((type(caught.value), str(caught.value).replace(f"out{workers}", "OUT")))
    assert errors[0] == errors[1] and "povray" in errors[0][1].lower()
