"""``scenes.hues``: the scene's colours measured as detection sees them, and hues chosen far from them (#22).

- the histogram counts exactly the pixels detection's thresholds take (saturation, value), by hue;
- the choice avoids a hue the scene has, keeps named hues, spreads the chosen ones, is
  deterministic, and counts collisions with detection's own tolerance for the set;
- detection's defaults are the constants the choice uses (one source);
- ``[scene] hues = "auto"`` is read for a features list and for feature_count; a wrong value is
  refused by name.
"""

from __future__ import annotations

import inspect
import itertools
from pathlib import Path

import numpy as np
import pytest

import scenes
from scenes import hues
from scenes.markers import HUE_ORDER
from validate import detect


def test_the_histogram_counts_what_detection_would_seed_by_hue():
    image = np.full((4, 5, 3), 0.5)  # grey: never a seed
    image[0, 0] = (1.0, 0.0, 0.0)  # red, hue 0
    image[0, 1] = (1.0, 0.75, 0.0)  # gold, hue 45
    image[0, 2] = (1.0, 0.5, 0.5)  # saturation 0.5 < 0.6: not a seed
    image[0, 3] = (0.15, 0.0, 0.0)  # value 0.15 < 0.2: not a seed
    image[1, 0] = (0.0, 0.3, 0.0)  # dark but over both thresholds: green, hue 120
    counts = hues.candidate_histogram([image, image])
    assert counts.sum() == 6 and counts[0] == 2 and counts[45] == 2 and counts[120] == 2
    with pytest.raises(ValueError, match="expected \\(H, W, 3\\)"):
        hues.candidate_histogram([np.zeros((3, 3))])


def test_detection_uses_the_thresholds_the_choice_measures_with():
    defaults = inspect.signature(detect.detect_markers).parameters
    assert defaults["min_saturation"].default == hues.SEED_MIN_SATURATION
    assert defaults["min_value"].default == hues.SEED_MIN_VALUE
    assert hues.tolerance([0.0, 30.0]) == 12.0 and hues.tolerance([0.0, 120.0, 240.0]) == 20.0


def test_the_choice_avoids_the_scene_hues_keeps_named_ones_and_spreads_the_rest():
    counts = np.zeros(360, dtype=np.int64)
    counts[40:50] = 30  # gold
    counts[250] = 5  # a violet-blue pixel or two
    choice = hues.choose(counts, 3)
    assert all(hues.hue_distance(h, 45) > 20 + hues.MARGIN_DEG for h in choice.hues)
    assert all(hues.hue_distance(h, 250) > 20 + hues.MARGIN_DEG for h in choice.hues)
    assert choice.collisions == (0, 0, 0) and choice.separation == 120.0  # three hues 120 degrees apart
    assert hues.choose(counts, 3) == choice  # deterministic
    named = hues.choose(counts, 2, named=[60.0])  # 60 is 15 degrees from gold: kept, and its collisions said
    assert 60.0 not in named.hues and named.named_collisions[0] > 0
    assert named.separation == 120.0 and set(named.hues) == {180.0, 300.0}
    with pytest.raises(ValueError, match="count: expected 0 .. 11"):
        hues.choose(counts, 12, named=[60.0])
    with pytest.raises(ValueError, match="counts: expected a \\(360,\\)"):
        hues.choose(np.zeros(10), 1)


def test_with_no_free_clean_hue_the_fewest_collisions_win():
    counts = np.full(360, 10, dtype=np.int64)
    counts[175:186] = 0  # only around cyan is the scene free of saturated colour
    choice = hues.choose(counts, 1)
    # 25 degrees (tolerance 20 + margin 5) each side: bins 154 .. 205, of which 175 .. 185 are free
    assert choice.hues == (180.0,) and choice.collisions == ((206 - 154 - 11) * 10,)
    assert hues.choose(np.zeros(360, dtype=np.int64), 12).hues == tuple(float(h) for h in HUE_ORDER)


SCENE = "#version 3.7;\nglobal_settings { assumed_gamma 1.0 }\nsphere { <0, 0, 0>, 10 pigment { rgb 0.5 } }\n"


def _scenario(folder: Path, scene_lines: str) -> Path:
    (folder / "s.pov").write_text(SCENE)
    path = folder / "s.toml"
    path.write_text(
        f"""width = 64
[scene]
file = "s.pov"
metres_per_unit = 0.01
up = "+y"
dense = false
{scene_lines}
[cameras.cam1]
f = 60.0
height = 48
[cameras.cam1.trajectory]
class = "around_scene_camera"
location = [0.0, 0.0, -200.0]
look_at = [0.0, 0.0, 0.0]
travel = 1.5
look = 0.05
[cameras.cam2]
f = 60.0
height = 48
[cameras.cam2.trajectory]
class = "around_scene_camera"
location = [0.0, 0.0, -200.0]
look_at = [0.0, 0.0, 0.0]
travel = 1.5
look = -0.05
"""
    )
    return path


FEATURES = """[[scene.features]]
id = 1
position = [0.0, 0.0, -30.0]
[[scene.features]]
id = 2
position = [15.0, 10.0, -30.0]
hue = 0
"""


def test_hues_auto_is_read_with_a_features_list_and_refused_when_misspelt(tmp_path):
    scene = scenes.load_scenario(_scenario(tmp_path, 'hues = "auto"\n' + FEATURES)).scene
    assert scene.params["hue_choice"] == "auto" and scene.params["named_hues"] == [2]
    # feature 1 names no hue: it does not take 0, which feature 2 names (render chooses it later)
    assert [f.marker.hue for f in scene.features] == [180.0, 0.0]
    fixed = scenes.load_scenario(_scenario(tmp_path, 'hues = "palette"\n' + FEATURES)).scene
    assert fixed.params["hue_choice"] == "fixed" and [f.marker.hue for f in fixed.features] == [180.0, 0.0]
    with pytest.raises(scenes.ScenarioError, match=r's\.toml: scene\.hues: only with feature_count .*or "auto"'):
        scenes.load_scenario(_scenario(tmp_path, 'hues = "automatic"\n' + FEATURES))


def test_hues_are_chosen_by_default_wherever_a_feature_leaves_its_hue_open(tmp_path):
    """#22, "markers that pick themselves": a scene file's features that name no hue get hues chosen from
    the scene unless ``hues = "palette"``; when every feature names its hue there is nothing to choose (no
    probe: the shipped scenes stay as they are); automatic placement chooses by default too."""
    default = scenes.load_scenario(_scenario(tmp_path, FEATURES)).scene
    assert default.params["hue_choice"] == "auto" and default.params["named_hues"] == [2]
    named = FEATURES.replace("id = 1\n", "id = 1\nhue = 240\n")
    assert scenes.load_scenario(_scenario(tmp_path, named)).scene.params["hue_choice"] == "fixed"
    for path in sorted((scenes.SCENARIOS_DIR / "external").glob("*.toml")):  # every feature names its hue
        assert scenes.load_scenario(path).scene.params["hue_choice"] == "fixed", path
    placed = 'objects = ["Wall"]\nfeature_count = 2\n'
    assert scenes.load_scenario(_scenario(tmp_path, placed)).scene.params["hue_choice"] == "auto"
    palette = scenes.load_scenario(_scenario(tmp_path, placed + 'hues = "palette"\n')).scene
    assert palette.params["hue_choice"] == "fixed" and palette.params["placement"]["hues"][:2] == [0.0, 180.0]
    listed = scenes.load_scenario(_scenario(tmp_path, placed + "hues = [300, 60]\n")).scene
    assert listed.params["hue_choice"] == "fixed" and listed.params["placement"]["hues"] == [300.0, 60.0]


def test_the_choice_reports_detections_tolerance_and_collisions_for_the_set_it_picked():
    rng = np.random.default_rng(7)
    for count, named in ((1, ()), (4, (60.0,)), (6, ()), (3, (0.0, 210.0))):
        counts = rng.integers(0, 40, 360) * (rng.random(360) < 0.3)
        choice = hues.choose(counts, count, named)
        every = list(named) + list(choice.hues)
        assert choice.tolerance == hues.tolerance(every)
        within = choice.tolerance + hues.MARGIN_DEG
        assert choice.collisions == tuple(hues.collisions(counts, h, within) for h in choice.hues)
        assert choice.named_collisions == tuple(hues.collisions(counts, h, within) for h in named)
        # no other set of as many free hues collides less
        free = [float(h) for h in HUE_ORDER if float(h) not in named]
        fewest = min(
            sum(hues.collisions(counts, h, hues.tolerance(list(named) + list(s)) + hues.MARGIN_DEG) for h in s)
            for s in itertools.combinations(free, count)
        )
        assert sum(choice.collisions) == fewest
