"""validate.sensitivity on a real render (tiny, the session fixture): the reported threshold
is where the image-based checks start failing; bad parameter names are refused."""

from __future__ import annotations

import json
import shutil

import pytest

from validate import sensitivity
from validate.pipeline import load_pair

#: The ladder of the theta run starts at 1e-3 rad, not at the default 1e-5 (as in
#: tests/validate/test_pose_fit.py's dense run): on tiny every image check passes up to 3e-3 and
#: the first is caught at 5e-3 (2026-12-21: the same ``caught_at``, ``caught_by`` and per-check
#: deltas as the whole default ladder; 12 rungs, not 24, about half the CPU; docs/bench.md, CI time,
#: seventh round). The test checks for itself that a quarter of the threshold passes.
LADDER = (1e-3, sensitivity.ANGLE_RANGE[1])


@pytest.fixture(scope="module")
def theta_run(rendered_tiny, tmp_path_factory):
    """``sensitivity.measure`` for theta on a copy of the tiny render (no rendering: it is on disk)."""
    out = tmp_path_factory.mktemp("sensitivity")
    shutil.copytree(rendered_tiny.folder, out / rendered_tiny.folder.name)
    result = sensitivity.measure(
        [rendered_tiny.scenario.path], out, parameters=("theta",), render_missing=False, angle_range=LADDER
    )
    return out, result


@pytest.mark.povray
def test_the_theta_threshold_is_where_the_image_checks_start_failing(theta_run, rendered_tiny):
    out, result = theta_run
    (record,) = result["scenarios"]
    assert all(c["passed"] for c in record["baseline"].values()), record["baseline"]
    theta = record["parameters"]["theta"]
    delta = theta["caught_at"]
    assert delta is not None and 0 < delta < sensitivity.ANGLE_RANGE[1]
    assert delta > LADDER[0]  # the ladder's first rung passed: the threshold is not below the ladder
    assert theta["caught_by"] and set(theta["caught_by"]) <= set(sensitivity.IMAGE_CHECKS)

    pair, _ = load_pair([rendered_tiny.sidecar("cam1"), rendered_tiny.sidecar("cam2")])
    for sign in (1, -1):
        at = sensitivity.image_failures(pair, "theta", sign * delta)
        assert any(not at[k]["passed"] for k in theta["caught_by"]), (sign, at)
        quarter = sensitivity.image_failures(pair, "theta", sign * delta / 4)
        assert all(c["passed"] for c in quarter.values()), (sign, quarter)

    written = json.loads((out / "sensitivity.json").read_text())
    assert written == result
    assert written["format"] == sensitivity.FORMAT
    table = (out / "sensitivity.md").read_text()
    assert "| `theta` |" in table and f"{delta:g}" in table


def test_an_unknown_parameter_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="'omega'"):
        sensitivity.measure(["does-not-matter.toml"], tmp_path, parameters=("theta", "omega"))
    assert not list(tmp_path.iterdir())  # refused before anything is rendered or written
    with pytest.raises(ValueError, match="range"):
        sensitivity.ladder(1e-2, 1e-3)


def test_the_command_line_refuses_an_unknown_parameter(capsys):
    with pytest.raises(SystemExit) as exit_:
        sensitivity.parse_args(["x.toml", "--parameters", "omega"])
    assert exit_.value.code == 2
    assert "omega" in capsys.readouterr().err
    args = sensitivity.parse_args(["x.toml", "--width", "480", "--height", "180"])
    assert (args.width, args.height, tuple(args.parameters)) == (480, 180, sensitivity.POSE_FIELDS)
