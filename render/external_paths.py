"""A camera path on the far side of an unbounded open surface of a scene file (a floor plane it goes below), #22.

:func:`render.pipeline.path_crossings` warns where a camera's centre crosses a surface and
:func:`render.pipeline.path_insides` where it is inside a closed object; a path wholly below
an open floor (``plane { y, 0 }``) does neither: it crosses nothing, and a plane encloses
nothing. Yet every ray of that camera meets the floor's underside first, and the scene
above it is hidden.

:func:`paths_behind` finds it. For each centre of :func:`render.pipeline.path_centres`
(:data:`render.pipeline.PATH_SAMPLES` per camera) and each **unbounded** part of the scene
(POV-Ray's own bounding box of the part, in the world frame, reaches past
:data:`UNBOUNDED_M`: an infinite ``plane``, a ``poly``/``quadric`` without ``clipped_by``,
CSG made of them), each part's surfaces are counted along the six axis rays from the point
(``render.dense_trace.surface_counts``; ``trace()`` gives a surface's own normal: outward for
a solid, for a plane along its normal; +1 where the ray leaves, -1 where it enters). That one
parse serves :func:`render.pipeline.path_insides` too (:func:`path_counts`). The point's
**side** of the part is 1 when some ray leaves it on balance and none enters it, -1 when
some enters and none leaves, else 0 (a point inside a closed part, positive along all six,
is :func:`render.pipeline.path_insides`'s, and 0 here). An infinite plane
``plane { N, d }`` is met by every axis ray not parallel to it, each leaving where the point
is on the side opposite ``N`` (POV-Ray's inside of the plane) and entering where it is on
``N``'s side: the side is exactly POV-Ray's half-space test of the plane as placed
(transformed, ``inverse``). Which side is the scene's is the side of the scene's own camera
(its literal ``location``: where its author looks from; a camera under water looking up at a
water plane is fine): a centre on the other side (both non-zero, and different) is warned
about. When the scene file's camera is not literal, the scene's side of a part is the side
most of the bounded parts' bounding-box centres are on (:func:`_scene_side`: the objects stand
above their floor, in front of their back wall, below their sky plane; a tie warns about
nothing), and POV-Ray's inside of it (side 1: below ``plane { y, 0 }``) only when no bounded
part is on either side. (Before, a centre on the inside was warned about whatever the
objects: every path inside a back wall ``plane { z, 500 }`` or a sky ``plane { y, 1000 }``
was, #22 review.) Bounded open surfaces
(a disc, a triangle) are not warned about: the scene around them stays in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import scenes

from . import dense_trace
from .dense import has_object_table
from .dense_trace import UNBOUNDED_M, SurfaceCounts


def sides(counts: np.ndarray, unbounded: np.ndarray) -> np.ndarray:
    """``(..., M)`` int: a point's side of each part from its six counts ``(..., M, 6)`` (module docstring).

    1 behind (some ray leaves the part on balance, none enters it, not all six leave), -1 in front
    (some enters, none leaves), 0 neither; 2 where the part is bounded (``unbounded`` ``(M,)`` False).
    """
    leaves, enters = (counts > 0).sum(axis=-1), (counts < 0).sum(axis=-1)
    rays = counts.shape[-1]
    side = ((leaves > 0) & (enters == 0) & (leaves < rays)).astype(np.int64) - ((enters > 0) & (leaves == 0))
    return np.where(unbounded, side, 2)


def sides_of(scene_text: str, points, objects, *, executable: str, box=None, centres: bool = False):
    """``(N, M)`` int: the side of point ``n`` of part ``objects[m]`` (:func:`sides`: 1, -1, 0; 2: bounded).

    ``centres``: also ``(M, M)`` int, row ``k`` the sides of the centre of part ``objects[k]``'s
    bounding box (2 throughout for an unbounded part ``k``); then a pair is returned.
    One parse (``render.dense_trace.surface_counts``).
    """
    counts = dense_trace.surface_counts(scene_text, points, objects, executable=executable, box=box, centres=centres)
    flags = sides(counts.counts, counts.unbounded)
    return (flags, _centre_sides(counts)) if centres else flags


def _centre_sides(counts: SurfaceCounts) -> np.ndarray:
    """``(M, M)``: the sides of each bounded part's box centre (rows of 2 for an unbounded part)."""
    return np.where(counts.unbounded[:, None], 2, sides(counts.centres, counts.unbounded))


def _scene_side(centres: np.ndarray) -> np.ndarray:
    """``(M,)``: the scene's side of each part, from ``(M, M)`` sides of the parts' centres (:func:`sides_of`).

    The side most of the bounded parts' centres are on (1 or -1; 0 on a tie: nothing is warned
    about); 1 where no bounded part's centre is on either side (POV-Ray's inside of the surface).
    """
    ahead, behind = (centres == -1).sum(axis=0), (centres == 1).sum(axis=0)
    return np.where(ahead + behind == 0, 1, np.sign(behind - ahead))


@dataclass(frozen=True)
class PathCounts:
    """One parse's :class:`~render.dense_trace.SurfaceCounts` of a scene file's camera paths (:func:`path_counts`).

    ``table``: the scene's object table (``scenes.scene_objects``), whose parts (its statements,
    :attr:`parts`) were counted; ``where``, ``own``: as ``render.pipeline.path_centres``;
    ``counts``: of the path centres, then (a last row) of the scene's own camera when it is
    literal; its ``centres`` block only when it is not.
    """

    table: tuple
    where: list
    own: np.ndarray | None
    counts: SurfaceCounts

    @property
    def parts(self) -> list[int]:
        """The table's indices of the scene's parts (:func:`_statements`)."""
        return _statements(self.table)


def _statements(table) -> list[int]:
    """The indices in an object table of the scene's statements (declared objects are in them)."""
    return [n for n, o in enumerate(table) if o.whole]


def path_counts(scenario: scenes.Scenario, scene_text: str, executable: str, box=None) -> PathCounts | None:
    """The surface counts both path tests read, in one POV-Ray parse; None for a generated scene or no dense truth.

    ``render.pipeline.path_insides`` (inside a closed part) and :func:`paths_behind` (behind an
    unbounded one) count the same parts' surfaces along the same six rays from the same centres.
    """
    from .pipeline import path_centres

    if scenario.scene.generator != scenes.external.GENERATOR or not has_object_table(scene_text):
        return None
    table = tuple(scenes.scene_objects(scenario.scene))
    points, where, own = path_centres(scenario)
    if own is not None:
        points = np.concatenate([points, own.reshape(1, 3)])
    counts = dense_trace.surface_counts(
        scene_text, points, _statements(table), executable=executable, box=box, centres=own is None
    )
    return PathCounts(table, where, own, counts)


def paths_behind(
    scenario: scenes.Scenario, scene_text: str, executable: str, box=None, counts: PathCounts | None = None
) -> list[str]:
    """Where each camera's centre is behind an unbounded open surface of a scene file (module docstring), as lines.

    Each line names the scenario file, the camera's trajectory field, the part and the columns.
    Empty for a generated scene or a scene file without dense truth (nothing to trace).
    ``counts``: :func:`path_counts`' (its parse is run here when not given).
    """
    from .pipeline import path_spans

    counts = path_counts(scenario, scene_text, executable, box) if counts is None else counts
    if counts is None:
        return []
    table, parts, where, own = counts.table, counts.parts, counts.where, counts.own
    flags = sides(counts.counts.counts, counts.counts.unbounded)
    if own is not None:  # the scene's side: its own camera's
        reference, flags = flags[-1], flags[:-1]
    else:  # the scene's side: its objects' (_scene_side)
        reference = _scene_side(_centre_sides(counts.counts))
    behind = (np.abs(flags) == 1) & (np.abs(reference) == 1) & (flags != reference)
    side = (
        "from the scene's own camera"
        if own is not None
        else "from the scene's objects (the scene file's camera is not literal)"
    )
    return [
        f"{scenario.path}: cameras.{name}.trajectory: its centre is on the far side of the unbounded surface "
        f"{table[part].identifier} ({table[part].description}) {side}, at columns {spans}"
        f"{' (the whole path)' * all_of_it}: a path below a floor plane or behind a wall plane sees that surface's "
        "back, not the scene beyond it"
        for name, part, spans, all_of_it in path_spans(behind, where, parts)
    ]


__all__ = ["UNBOUNDED_M", "PathCounts", "path_counts", "paths_behind", "sides", "sides_of"]
