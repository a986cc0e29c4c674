"""``python -m stereo``: end to end on the CI pair, and bad input as one line naming what is wrong.

The end-to-end run is the session fixture ``ci_evaluation`` (fig4a at 320 x 120 with the
real POV-Ray, every built-in matcher); bad input runs on copies of that pair's folder.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stereo
import stereo.baselines
from stereo.__main__ import main
from stereo.registry import MATCHERS

from .conftest import CI_SIZE, ROOT

pytestmark = pytest.mark.povray


def wrong_shape(pair):
    """A user's matcher that drops the last column."""
    h, w = pair.shape
    return np.zeros((h, w - 1)), np.zeros((h, w - 1))


def nan_on_valid(pair):
    """A user's matcher that calls a NaN valid."""
    h, w = pair.shape
    u2, v2 = np.zeros((h, w)), np.zeros((h, w))
    u2[3, 5] = np.nan
    return u2, v2, np.ones((h, w), bool)


def raises(pair):
    raise KeyError("no such thing")


def _copy_pair(folder: Path, target: Path, dense: bool = True) -> Path:
    target.mkdir(parents=True)
    for path in folder.iterdir():
        if path.is_file() and (dense or not (path.name.endswith(".dense.npz") or "_to_" in path.name)):
            shutil.copy2(path, target / path.name)
    return target


def _one_error_line(captured) -> str:
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert "Traceback" not in captured.err
    return lines[-1]


def test_evaluate_end_to_end_writes_the_reports_and_the_figure(ci_evaluation):
    status, out, result = ci_evaluation
    assert status == 0
    assert result["format"] == "pushbroom-stereo-evaluation" and result["version"] == 1
    assert list(result["matchers"]) == list(MATCHERS)
    (pair,) = result["pairs"]
    assert pair["name"] == "fig4a" and pair["shape"] == [CI_SIZE[1], CI_SIZE[0]]
    assert pair["depth_range_source"].startswith("sparse matches")
    for name in MATCHERS:
        scores = pair["matchers"][name]["scores"]
        assert set(scores) == {"visible", "textured", "textureless", "occluded", "outside", "surfaces", "regions"}
        assert scores["visible"]["n_visible"] == pair["visible"] > 0
        assert sum(g["n_visible"] for g in scores["regions"].values()) == pair["visible"]
        assert pair["matchers"][name]["seconds"] > 0
    assert set(result["classes"]) == {"fig4a"} and set(result["overall"]) == set(MATCHERS)
    text = (out / "stereo.md").read_text()
    assert "## Per pair" in text and all(f"| `{name}` |" in text for name in MATCHERS)
    assert "per region of the visible pixels" in text and "per region, all pairs pooled" in text
    assert all("regions" in result["overall"][name] for name in MATCHERS)
    import cv2

    figure = cv2.imread(pair["figure"])
    assert figure is not None and figure.shape[1] >= 3 * 480 and figure.shape[0] > (1 + len(MATCHERS)) * 180


def test_match_saves_the_estimate_beside_the_pair(ci_render, tmp_path):
    folder = _copy_pair(ci_render[2], tmp_path / "pair")
    assert main(["match", str(folder), "--out", str(tmp_path), "--matcher", "sgbm", "--depth-range", "1.5", "15"]) == 0
    estimate = stereo.load_estimate(folder / "stereo" / "sgbm.npz")
    assert estimate.shape == (CI_SIZE[1], CI_SIZE[0]) and estimate.valid.any()
    assert (folder / "stereo" / "sgbm.exr").is_file()


def test_a_pair_without_dense_ground_truth_is_one_line_exit_2(ci_render, tmp_path, capsys):
    folder = _copy_pair(ci_render[2], tmp_path / "no-dense", dense=False)
    assert main(["evaluate", str(folder), "--out", str(tmp_path / "out"), "--matcher", "sgbm"]) == 2
    line = _one_error_line(capsys.readouterr())
    assert line.startswith("stereo evaluate: error: ") and f"{folder}: no dense ground truth" in line
    assert not (tmp_path / "out" / "stereo.json").exists()
    # the same as a separate process: nothing but that line, no traceback
    process = subprocess.run(
        [sys.executable, "-m", "stereo", "evaluate", str(folder), "--out", str(tmp_path / "out")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert process.returncode == 2 and "Traceback" not in process.stderr
    assert process.stderr.strip().splitlines()[-1] == line


@pytest.mark.parametrize(
    ("function", "expected"),
    [
        ("wrong_shape", r"u2: expected shape \(H, W\) = \(120, 320\), got \(120, 319\)"),
        ("nan_on_valid", r"u2, v2: 1 valid pixels are not finite \(first at row 3, column 5\)"),
        ("raises", r"<call>: raised KeyError: 'no such thing'"),
    ],
)
def test_a_bad_user_matcher_is_reported_by_name(ci_render, tmp_path, capsys, function, expected):
    import re

    name = f"{__name__}:{function}"
    argv = ["evaluate", str(ci_render[2]), "--out", str(tmp_path), "--matcher", name, "--depth-range", "1.5", "15"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr())
    assert f"matcher {name!r}" in line and re.search(expected, line), line


def test_bad_arguments_are_one_line(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 2
    assert "nothing: <input>: not found" in _one_error_line(capsys.readouterr())
    assert main(["evaluate", str(tmp_path), "--out", str(tmp_path), "--matcher", "nope"]) == 2
    assert "matcher 'nope': <name>" in _one_error_line(capsys.readouterr())
    for command in ("evaluate", "match"):  # a size for folders, which have their own: said, not ignored
        assert main([command, str(tmp_path), "--out", str(tmp_path), "--width", "400"]) == 2
        assert f"{tmp_path}: --width/--height: the size of a scenario's render" in _one_error_line(capsys.readouterr())
        # a mistyped scenario with a size is "not found", not that
        assert main([command, str(tmp_path / "fig4a.tom"), "--out", str(tmp_path), "--width", "400"]) == 2
        assert "fig4a.tom: <input>: not found" in _one_error_line(capsys.readouterr())
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", str(tmp_path), "--depth-range", "2", "-1"])
    assert exit_info.value.code == 2


def test_stereo_json_is_strict_json(ci_evaluation):
    _, out, _ = ci_evaluation
    json.loads((out / "stereo.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))


def test_a_dataset_folder_is_scored_per_motion_class_and_its_card_gains_the_scores(ci_render, tmp_path):
    from dataset import card, manifest

    out = tmp_path / "dataset"
    records = []
    for index, klass in enumerate(("6dof", "5dof", "6dof")):
        name = f"pair-{index:06d}"
        _copy_pair(ci_render[2], out / "pairs" / name)
        records.append(
            {"name": name, "index": index, "folder": f"pairs/{name}", "status": "passed", "motion_class": klass}
        )
    records.append({"name": "pair-000003", "folder": "failed/pair-000003", "status": "failed", "motion_class": "6dof"})
    (out / manifest.MANIFEST).write_text("".join(json.dumps(r) + "\n" for r in records))
    (out / "README.md").write_text("# card\n\n## Checks\n\n## Loading\n\nimport dataset\n")
    assert main(["evaluate", str(out), "--out", str(out), "--matcher", "sgbm", "--no-figures"]) == 0
    result = json.loads((out / "stereo.json").read_text())
    assert result["grouping"] == "motion class" and len(result["pairs"]) == 3  # the failed pair is left out
    assert set(result["classes"]) == {"6dof", "5dof"}
    assert result["classes"]["6dof"]["sgbm"]["pairs"] == 2 and result["overall"]["sgbm"]["pairs"] == 3
    six = result["classes"]["6dof"]["sgbm"]
    assert six["n_visible"] == 2 * result["classes"]["5dof"]["sgbm"]["n_visible"]  # the same pair twice
    text = (out / "README.md").read_text()
    assert text.index(card.STEREO_HEADING) < text.index("## Loading")
    assert "| `6dof` | `sgbm` | 2 |" in text and "| `5dof` | `sgbm` | 1 |" in text


def test_a_pair_named_twice_is_refused_before_any_matcher(ci_render, tmp_path, capsys):
    folder = ci_render[2]
    assert main(["evaluate", str(folder), str(folder), "--out", str(tmp_path), "--matcher", "sgbm"]) == 2
    captured = capsys.readouterr()
    assert f"{folder}: <input>: this pair is named twice" in _one_error_line(captured)
    assert "running matcher" not in captured.err and not (tmp_path / "stereo.json").exists()
    assert main(["match", str(folder), str(folder), "--out", str(tmp_path), "--matcher", "sgbm"]) == 2
    assert "named twice" in _one_error_line(capsys.readouterr())


def test_an_out_that_is_a_file_is_refused_before_any_matcher(ci_render, tmp_path, capsys):
    out = tmp_path / "afile"
    out.write_text("a file")
    assert main(["evaluate", str(ci_render[2]), "--out", str(out), "--matcher", "sgbm"]) == 3
    captured = capsys.readouterr()
    assert (
        _one_error_line(captured)
        == f"stereo evaluate: error: {out}: is a file, not a folder; remove it, or choose another --out"
    )
    assert "running matcher" not in captured.err and out.read_text() == "a file"


def test_pairs_of_one_name_get_a_figure_each(ci_render, tmp_path):
    first, second = (
        _copy_pair(ci_render[2], tmp_path / "a" / "fig4a"),
        _copy_pair(ci_render[2], tmp_path / "b" / "fig4a"),
    )
    out = tmp_path / "out"
    argv = ["evaluate", str(first), str(second), "--out", str(out), "--matcher", "sgbm", "--depth-range", "1.5", "15"]
    assert main(argv) == 0
    result = json.loads((out / "stereo.json").read_text())
    figures = [Path(entry["figure"]) for entry in result["pairs"]]
    assert [entry["name"] for entry in result["pairs"]] == ["fig4a", "fig4a"]
    assert [f.name for f in figures] == ["a-fig4a-stereo.png", "b-fig4a-stereo.png"] and all(
        f.is_file() for f in figures
    )


def test_figure_stems_are_the_folder_names_made_unique():
    from stereo.evaluate import figure_stems

    assert figure_stems([Path("out/fig4b"), Path("out/fig4b@160x60")]) == ["fig4b", "fig4b@160x60"]
    assert figure_stems([Path("d1/pairs/pair-000000"), Path("d2/pairs/pair-000000"), Path("d1/pairs/pair-000001")]) == [
        "d1-pair-000000",
        "d2-pair-000000",
        "pair-000001",
    ]
    assert figure_stems([Path("x/p"), Path("x/p")]) == ["x-p", "x-p-1"]  # the same folder (refused before: _once)
    # an absolute path's root is never part of a name; a suffix never takes another pair's name
    assert figure_stems([Path("/x/fig4b"), Path("out/x/fig4b")]) == ["x-fig4b", "out-x-fig4b"]
    stems = figure_stems([Path("pairs/p"), Path("p"), Path("p-1")])
    assert len(set(stems)) == 3 and stems[2] == "p-1" and all("/" not in stem for stem in stems)
    assert figure_stems([Path("a/pairs"), Path("b/pairs")]) == ["a-pairs", "b-pairs"]


def test_a_scenario_whose_render_is_of_another_version_is_refused(ci_render, tmp_path, capsys):
    out = tmp_path / "out"
    _copy_pair(ci_render[2], out / ci_render[2].name)
    changed = tmp_path / "fig4a.toml"
    text = (ROOT / "scenes" / "scenarios" / "fig4a.toml").read_text()
    assert "offset = { theta = -0.1, phi = -0.3, tx = -5.5, tz = -0.5 }" in text
    changed.write_text(text.replace("tx = -5.5, tz = -0.5", "tx = -5.4, tz = -0.5"))  # camera 2 moved 10 cm
    size = ["--width", str(CI_SIZE[0]), "--height", str(CI_SIZE[1])]
    assert main(["evaluate", str(changed), "--out", str(out), "--matcher", "sgbm", *size]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured)
    assert f"{out / ci_render[2].name / 'cam1.json'}: the render is not up to date with {changed}" in line, line
    assert f"python -m render {changed} --out {out} --width {CI_SIZE[0]} --height {CI_SIZE[1]}" in line
    assert "running matcher" not in captured.err
    # the scenario it was rendered from is scored
    assert (
        main(
            [
                "evaluate",
                str(ROOT / "scenes" / "scenarios" / "fig4a.toml"),
                "--out",
                str(out),
                "--matcher",
                "sgbm",
                "--depth-range",
                "1.5",
                "15",
                *size,
            ]
        )
        == 0
    )


_SGBM = stereo.baselines.sgbm_rectified  # the built-in, before a test replaces it


def _fails_on_b(pair, depth_range=None):
    """A built-in stand-in that cannot work on the pair in folder ``b`` (as one without sparse matches cannot)."""
    if pair.folder.parent.name == "b":
        raise stereo.StereoError(f"{pair.folder}: depth_range: only 2 sparse matches on the epipolar curves (need 12)")
    return _SGBM(pair, depth_range=(1.5, 15.0))


def test_a_built_in_that_fails_on_a_pair_leaves_the_others_and_exits_2(ci_render, tmp_path, capsys, monkeypatch):
    good, bad = _copy_pair(ci_render[2], tmp_path / "a" / "fig4a"), _copy_pair(ci_render[2], tmp_path / "b" / "fig4a")
    monkeypatch.setattr(stereo.baselines, "sgbm_rectified", _fails_on_b)
    # match: the other pairs are matched and saved; the run says how many failed, and exits 2
    assert main(["match", str(bad), str(good), "--out", str(tmp_path), "--matcher", "sgbm"]) == 2
    line = _one_error_line(capsys.readouterr())
    assert f"1 of 2 pairs has no estimate of sgbm (the others are saved); the first: {bad}: depth_range" in line
    assert (good / "stereo" / "sgbm.npz").is_file() and not (bad / "stereo").exists()
    # evaluate: recorded and scored where it worked (exit 0); nothing scored at all is exit 2
    out = tmp_path / "out"
    assert main(["evaluate", str(bad), str(good), "--out", str(out), "--matcher", "sgbm", "--no-figures"]) == 0
    result = json.loads((out / "stereo.json").read_text())
    assert "error" in result["pairs"][0]["matchers"]["sgbm"] and "scores" in result["pairs"][1]["matchers"]["sgbm"]
    assert main(["evaluate", str(bad), "--out", str(out), "--matcher", "sgbm", "--no-figures"]) == 2
    line = _one_error_line(capsys.readouterr())
    assert f"{out / 'stereo.json'}: no matcher gave an estimate on any pair (the first: fig4a: sgbm: {bad}" in line
