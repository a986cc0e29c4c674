"""One POV-Ray parse counts a scene file's parts' surfaces for both path tests (#22), with the real POV-Ray.

``render.dense_trace.surface_counts`` writes, per point and part, whether the point is in the
part's box and the six counts (leaving minus entering) along the axis rays; ``path_insides``
reads "inside" from them and ``render.external_paths.paths_behind`` the side of an unbounded part.
"""

from __future__ import annotations

import numpy as np
import pytest

import scenes
from render import dense_trace, external_paths, pipeline, povray, sandbox
from tests.render.test_external import TURNED, _moved, _turned

pytestmark = pytest.mark.povray


def _parts(scenario):
    table = scenes.scene_objects(scenario.scene)
    return {o.identifier: n for n, o in enumerate(table) if o.whole}


def test_the_six_counts_of_a_ball_and_a_floor_plane(tmp_path):
    """TURNED (centimetres, +Y up): the ball (centre <0, 55, 0>, radius 15) encloses its centre once
    along all six rays; the floor ``plane { y, 0 }`` is unbounded, met only by the vertical ray,
    left (+1) from below and entered (-1) from above; a point outside the ball's box is not traced."""
    path = _turned(tmp_path, [])
    scenario = scenes.load_scenario(path)
    executable = povray.find_povray()
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    parts = _parts(scenario)
    ball, floor = parts["Pushbroom_part_2"], parts["Pushbroom_part_3"]
    frame = scenes.external.SceneFrame.of(scenario.scene.params)
    points = frame.to_world(np.array([[0.0, 55.0, 0.0], [0.0, -20.0, -160.0], [0.0, 120.0, -160.0]]))
    counts = dense_trace.surface_counts(
        scenes.scene_text(scenario.scene), points, [ball, floor], executable=executable, box=box, centres=True
    )
    assert counts.unbounded.tolist() == [False, True]
    assert counts.in_box[:, 0].tolist() == [True, False, False]
    assert counts.counts[0, 0].tolist() == [1] * 6  # inside the ball: +1 along every ray
    assert counts.counts[1:, 0].tolist() == [[0] * 6] * 2  # outside its box: not traced
    # the world frame is +Y down: the scene's up (+y) is the world's -Y, the fourth ray
    assert counts.counts[1, 1].tolist() == [0, 0, 0, 1, 0, 0]  # below the floor: the upward ray leaves it
    assert counts.counts[2, 1].tolist() == [0, 0, -1, 0, 0, 0]  # above: the downward ray enters it
    assert counts.inside.tolist() == [[True, False], [False, False], [False, False]]
    assert external_paths.sides(counts.counts, counts.unbounded).tolist() == [[2, -1], [2, 1], [2, -1]]
    # the ball's box centre is above the floor; the floor's own row is 2 (an unbounded part has no centre)
    assert external_paths.sides_of(
        scenes.scene_text(scenario.scene), points, [ball, floor], executable=executable, box=box, centres=True
    )[1].tolist() == [[2, -1], [2, 2]]


def test_one_parse_serves_the_inside_and_the_behind_tests(tmp_path, monkeypatch):
    """A path below the floor plane: ``warn_if_paths_cross_the_scene`` counts the surfaces once, and
    ``path_insides`` and ``paths_behind`` given those counts run no POV-Ray parse of their own, with the
    lines each gives alone."""
    wall = TURNED + "plane { z, 500 pigment { rgb 0.5 } }\n"
    path = _turned(tmp_path, [], text=wall)
    executable = povray.find_povray()
    below = _moved(path, 0.6, (0, -20, -160), (0, -20, 0))
    box = sandbox.for_scene(below.scene, str(path), executable)
    text = scenes.scene_text(below.scene)
    insides = pipeline.path_insides(below, text, executable, box)
    alone = (insides, external_paths.paths_behind(below, text, executable, box))
    assert alone[0] == [] and len(alone[1]) == 2, alone
    counted = []
    real = dense_trace.surface_counts
    monkeypatch.setattr(dense_trace, "surface_counts", lambda *a, **k: counted.append(1) or real(*a, **k))
    counts = external_paths.path_counts(below, text, executable, box)

    def no_parse(*args, **kwargs):
        raise AssertionError("a second parse")

    monkeypatch.setattr(dense_trace.Runner, "one", no_parse)
    shared = (
        pipeline.path_insides(below, text, executable, box, counts),
        external_paths.paths_behind(below, text, executable, box, counts),
    )
    assert shared == alone and counted == [1]
    monkeypatch.undo()
    monkeypatch.setattr(dense_trace, "surface_counts", lambda *a, **k: counted.append(1) or real(*a, **k))
    pipeline.warn_if_paths_cross_the_scene(below, text, executable, box)
    assert counted == [1, 1]  # one more parse for both tests (path_crossings traces rays, not counts)


def test_an_in_box_flag_other_than_0_or_1_is_refused(tmp_path, monkeypatch):
    """The parse's flags are read strictly, as ``inside_objects`` read its 0/1 before the one parse:
    the real parse's output with one in-box flag turned to 2 is refused, not read as "outside"."""
    path = _turned(tmp_path, [])
    scenario = scenes.load_scenario(path)
    executable = povray.find_povray()
    box = sandbox.for_scene(scenario.scene, str(path), executable)
    parts = _parts(scenario)
    points = scenes.external.SceneFrame.of(scenario.scene.params).to_world(np.array([[0.0, 55.0, 0.0]]))
    real = dense_trace.Runner.one

    def corrupted(self, *args):
        blocks = real(self, *args)
        blocks[1] = blocks[1].copy()
        blocks[1].reshape(-1)[0] = 2  # the first point's in-box flag of the ball
        return blocks

    monkeypatch.setattr(dense_trace.Runner, "one", corrupted)
    with pytest.raises(dense_trace.DenseError, match=r"surface counts: .*flag \(unbounded, in the box\) other than 0"):
        dense_trace.surface_counts(
            scenes.scene_text(scenario.scene), points, [parts["Pushbroom_part_2"]], executable=executable, box=box
        )
