"""The dataset card gains the built-in matchers' scores per motion class when ``stereo.json`` is beside it."""

from __future__ import annotations

import json

from dataset import card

CARD = "# Pushbroom stereo dataset (seed 1)\n\n## Checks\n\n| check | pairs passed | of |\n\n## Loading\n\ncode\n"


def _stereo_json(folder, grouping="motion class"):
    group = {
        "pairs": 2,
        "pairs_failed": 0,
        "completeness_pct": 93.25,
        "bad_1_pct": 4.5,
        "epe_median_px_median_of_pairs": 0.31,
        "depth_median_rel_pct_median_of_pairs": 0.21,
    }
    result = {
        "format": card.STEREO_FORMAT,
        "version": 1,
        "grouping": grouping,
        "machine": {"date_utc": "2026-01-01 00:00:00"},
        "matchers": {"curve": "stereo.matcher:match", "mine.module:fn": "mine.module:fn"},
        "classes": {"6dof": {"curve": group, "mine.module:fn": group}, "5dof": {"curve": {"pairs": 0}}},
    }
    (folder / card.STEREO_JSON).write_text(json.dumps(result))


def test_no_stereo_json_no_section(tmp_path):
    assert card.stereo_lines(tmp_path) == []
    (tmp_path / "README.md").write_text(CARD)
    card.update_stereo(tmp_path)
    assert (tmp_path / "README.md").read_text() == CARD


def test_the_section_lists_builtins_per_class_before_loading_and_is_replaced_not_repeated(tmp_path):
    (tmp_path / "README.md").write_text(CARD)
    _stereo_json(tmp_path)
    card.update_stereo(tmp_path)
    text = (tmp_path / "README.md").read_text()
    assert text.index(card.STEREO_HEADING) < text.index("## Loading") and text.index("## Checks") < text.index(
        card.STEREO_HEADING
    )
    assert "| `6dof` | `curve` | 2 | 93.2 % | 4.5 % | 0.31 px | 0.2 % |" in text
    assert "| `5dof` | `curve` | 0 | - | - | - | - |" in text
    assert "mine.module:fn" not in text  # a user's matcher is not a built-in
    card.update_stereo(tmp_path)
    assert (tmp_path / "README.md").read_text() == text  # idempotent
    _stereo_json(tmp_path)
    data = json.loads((tmp_path / card.STEREO_JSON).read_text())
    data["classes"]["6dof"]["curve"]["bad_1_pct"] = 7.0
    (tmp_path / card.STEREO_JSON).write_text(json.dumps(data))
    card.update_stereo(tmp_path)
    again = (tmp_path / "README.md").read_text()
    assert again.count(card.STEREO_HEADING) == 1 and "| 7.0 % |" in again
    assert again.replace("| 7.0 % |", "| 4.5 % |") == text


def test_a_stereo_json_of_scenarios_is_named_not_used(tmp_path):
    _stereo_json(tmp_path, grouping="scenario")
    lines = card.stereo_lines(tmp_path)
    assert lines[1] == card.STEREO_HEADING and "cannot be used (not a stereo evaluation of a dataset)" in lines[-1]
