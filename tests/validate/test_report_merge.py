"""#22: out/report.{json,md} keep every scenario's latest result; dense figure titles are never cut."""

from __future__ import annotations

import json

import cv2
import numpy as np

from validate.dense_figure import FONT, text_block, wrapped_lines
from validate.report import FORMAT, VERSION, merged_with_previous


def _report(*scenarios):
    return {
        "format": FORMAT,
        "version": VERSION,
        "passed": all(passed for _, passed in scenarios),
        "scenarios": [{"name": name, "passed": passed} for name, passed in scenarios],
    }


def test_the_report_keeps_every_scenarios_latest_record(tmp_path):
    (tmp_path / "report.json").write_text(json.dumps(_report(("desk", False), ("fig4a", True))))
    merged = merged_with_previous(_report(("desk", True), ("woodbox", False)), tmp_path)
    assert [(s["name"], s["passed"]) for s in merged["scenarios"]] == [
        ("desk", True),
        ("fig4a", True),
        ("woodbox", False),
    ]
    assert merged["passed"] is False  # over all of them
    assert merged_with_previous(_report(("desk", True)), tmp_path / "none")["scenarios"] == [
        {"name": "desk", "passed": True}
    ]  # no earlier report
    (tmp_path / "report.json").write_text('{"format": "something else"}')
    assert len(merged_with_previous(_report(("desk", True)), tmp_path)["scenarios"]) == 1  # not ours: replaced


def test_a_long_title_is_wrapped_not_cut():
    title = "cam1 -> cam2: correspondence (u'-u, v'-v) of a panel far narrower than its title"
    lines = wrapped_lines(title, 160)
    assert len(lines) > 1 and " ".join(lines) == title
    assert all(cv2.getTextSize(line, FONT, 0.42, 1)[0][0] <= 160 - 4 for line in lines)
    block = text_block(title, 160)
    assert block.shape == (16 * len(lines) + 2, 160, 3)
    assert (block[-8:] < 128).any()  # the last line is drawn
    assert text_block("depth", 480).shape == (18, 480, 3)  # one line: as before
    assert np.array_equal(text_block("depth", 480)[:, 200:], np.full((18, 280, 3), 255, np.uint8))


def test_an_unexpected_blob_gets_the_scene_colour_that_caused_it_and_a_hue_that_would_not():
    from validate.pipeline import describe_unexpected

    image = np.full((20, 30, 3), 0.2)
    image[8:13, 14:17] = (1.0, 0.75, 0.0)  # gold: hue 45 degrees
    blob = {"camera": "cam2", "id": 3, "u": 15.0, "v": 10.0, "touches_border": False}
    (described,) = describe_unexpected([blob], [np.zeros_like(image), image], used_hues=[0.0, 60.0, 180.0])
    assert described["colour_srgb8"] == [255, 191, 0] and described["colour_hue_deg"] == 45.0
    assert described["colour_saturation"] == 1.0
    assert described["suggested_hue"] == 240.0  # 165 degrees from 45, the farthest free one (210 ties: palette order)
    assert describe_unexpected([], [image, image], [0.0]) == []


def test_the_stray_blob_hint_says_to_leave_the_hue_out_as_auto_is_the_default():
    """Since #22 ``hues = "auto"`` is a scene file's default wherever a feature names no ``hue``, and it
    never changes a named one: report.md's hint says to leave the ``hue`` out, not only to set "auto"."""
    import json
    from pathlib import Path

    from validate.report import markdown

    report = json.loads((Path(__file__).parents[1] / "golden" / "report.json").read_text())
    blob = {"camera": "cam1", "id": 1, "u": 3.0, "v": 4.0, "touches_border": False, "beside_marker": None}
    blob.update(colour_srgb8=[255, 0, 0], colour_hue_deg=0.0, colour_saturation=1.0, suggested_hue=180.0)
    report["scenarios"][0]["unexpected_detections"] = [blob]
    text = markdown(report)
    line = next(line for line in text.splitlines() if line.startswith("Unexpected marker blobs: 1"))
    assert "features that name no `hue`" in line and '`[scene] hues = "auto"`, the default then' in line
