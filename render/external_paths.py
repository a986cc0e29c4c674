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
as ``render.dense_trace.inside_objects`` counts them (``trace()`` gives a surface's own
normal: outward for a solid, for a plane along its normal; +1 where the ray leaves, -1 where
it enters). The point's **side** of the part is 1 when some ray leaves it on balance and none
enters it, -1 when some enters and none leaves, else 0 (a point inside a closed part, positive
along all six, is :func:`render.pipeline.path_insides`'s, and 0 here). An infinite plane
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

import shutil
import tempfile
from pathlib import Path

import numpy as np

import scenes

from . import dense_trace
from .dense import DenseError, has_object_table

#: A part whose world bounding box reaches farther than this from the origin, metres, is
#: unbounded (POV-Ray gives an infinite plane a box of +-1e10 scene units).
UNBOUNDED_M = 1.0e6


def _behind_sdl(points, objects, output: str, centres: bool = False) -> str:
    """The parse that writes, per point, for each ``Pushbroom_objects[n]`` of ``objects``: its side (module docstring).

    1 behind (rays leave it, none enters), -1 in front (rays enter, none leaves), 0 neither, 2: the part is bounded.
    ``centres``: a second block, row ``k`` the sides of the centre of part ``objects[k]``'s bounding
    box (a row of 2 for an unbounded part ``k``): the scene's side when its camera is not literal.
    """
    indices = ", ".join(str(int(n)) for n in objects)
    directions = ", ".join(f"<{x}, {y}, {z}>" for x, y, z in dense_trace.INSIDE_DIRECTIONS)
    rays = len(dense_trace.INSIDE_DIRECTIONS)
    block = f"""#for (K, 0, {len(objects) - 1})
  #local Of = Pushbroom_objects[Idx[K]];
  Pushbroom_far(Of)
  #local Bounded = (Pushbroom_far_value <= {UNBOUNDED_M!r});
  #local C = (min_extent(Of) + max_extent(Of)) / 2;
  #for (J, 0, {len(objects) - 1})
    #if (Bounded) Pushbroom_side(Pushbroom_objects[Idx[J]], C) #else #declare Pushbroom_side_value = 2; #end
    #write (Out, str(Pushbroom_side_value, 0, 0), " ")
  #end
  #write (Out, "\\n")
#end
#write (Out, "end\\n")
"""
    return "".join(
        [
            dense_trace._HEAD,
            dense_trace._array("P", points),
            f"#declare Idx = array[{len(objects)}] {{ {indices} }}\n",
            f"#declare Dirs = array[{rays}] {{ {directions} }}\n",
            dense_trace.INSIDE_NET_SDL,
            f"""#macro Pushbroom_far(Obj)
  #local Lo = min_extent(Obj); #local Hi = max_extent(Obj);
  #declare Pushbroom_far_value = max(max(max(abs(Lo.x), abs(Lo.y)), max(abs(Lo.z), abs(Hi.x))),
    max(abs(Hi.y), abs(Hi.z)));
#end
#macro Pushbroom_side(Obj, X)
  Pushbroom_far(Obj)
  #if (Pushbroom_far_value > {UNBOUNDED_M!r})
    #local Leaves = 0; #local Enters = 0; #local D = 0;
    #while (D < {rays})
      Pushbroom_net(Obj, X, Dirs[D])
      #if (Pushbroom_count > 0) #local Leaves = Leaves + 1; #end
      #if (Pushbroom_count < 0) #local Enters = Enters + 1; #end
      #local D = D + 1;
    #end
    #declare Pushbroom_side_value = (Leaves > 0 & Enters = 0 & Leaves < {rays}) - (Enters > 0 & Leaves = 0);
  #else
    #declare Pushbroom_side_value = 2;
  #end
#end
#fopen Out "{output}" write
#for (I, 0, {len(points) - 1})
  #for (J, 0, {len(objects) - 1})
    Pushbroom_side(Pushbroom_objects[Idx[J]], P[I])
    #write (Out, str(Pushbroom_side_value, 0, 0), " ")
  #end
  #write (Out, "\\n")
#end
#write (Out, "end\\n")
{block if centres else ""}#fclose Out
""",
        ]
    )


def sides_of(scene_text: str, points, objects, *, executable: str, box=None, centres: bool = False):
    """``(N, M)`` int: the side of point ``n`` of part ``objects[m]`` (:func:`_behind_sdl`: 1, -1, 0; 2: bounded).

    ``centres``: also ``(M, M)`` int, row ``k`` the sides of the centre of part ``objects[k]``'s
    bounding box (2 throughout for an unbounded part ``k``); then a pair is returned.
    One parse in a scratch folder of its own (removed after), in ``box`` for a scene the project
    did not write, as ``render.dense_trace.inside_objects``.
    """
    if not has_object_table(scene_text):
        raise DenseError("scene text: declares no Pushbroom_scene (the object table); nothing to test")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    objects = [int(n) for n in objects]
    if len(points) == 0 or not objects:
        flags = np.full((len(points), len(objects)), 2, dtype=np.int64)
        return (flags, np.full((len(objects), len(objects)), 2, dtype=np.int64)) if centres else flags
    shapes = [(len(objects), len(points))] + [(len(objects), len(objects))] * centres
    workdir = Path(tempfile.mkdtemp(prefix="pushbroom-behind-"))
    try:
        runner = dense_trace.Runner(scene_text, workdir, executable, 1, box)
        blocks = runner.one("behind", _behind_sdl(points, objects, "behind.txt", centres), shapes)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not all(np.all(np.isin(flags, (-1, 0, 1, 2))) for flags in blocks):
        raise DenseError("behind test: POV-Ray wrote a value other than -1, 0, 1 or 2")
    blocks = [flags.astype(np.int64) for flags in blocks]
    return tuple(blocks) if centres else blocks[0]


def _scene_side(centres: np.ndarray) -> np.ndarray:
    """``(M,)``: the scene's side of each part, from ``(M, M)`` sides of the parts' centres (:func:`sides_of`).

    The side most of the bounded parts' centres are on (1 or -1; 0 on a tie: nothing is warned
    about); 1 where no bounded part's centre is on either side (POV-Ray's inside of the surface).
    """
    ahead, behind = (centres == -1).sum(axis=0), (centres == 1).sum(axis=0)
    return np.where(ahead + behind == 0, 1, np.sign(behind - ahead))


def paths_behind(scenario: scenes.Scenario, scene_text: str, executable: str, box=None) -> list[str]:
    """Where each camera's centre is behind an unbounded open surface of a scene file (module docstring), as lines.

    Each line names the scenario file, the camera's trajectory field, the part and the columns.
    Empty for a generated scene or a scene file without dense truth (nothing to trace).
    """
    from .pipeline import path_centres, path_spans

    if scenario.scene.generator != scenes.external.GENERATOR or not has_object_table(scene_text):
        return []
    table = scenes.scene_objects(scenario.scene)
    parts = [n for n, o in enumerate(table) if o.whole]
    points, where, own = path_centres(scenario)
    if own is not None:  # the scene's side: its own camera's
        sides = sides_of(scene_text, np.concatenate([points, own.reshape(1, 3)]), parts, executable=executable, box=box)
        reference, sides = sides[-1], sides[:-1]
    else:  # the scene's side: its objects' (_scene_side)
        sides, centres = sides_of(scene_text, points, parts, executable=executable, box=box, centres=True)
        reference = _scene_side(centres)
    behind = (np.abs(sides) == 1) & (np.abs(reference) == 1) & (sides != reference)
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


__all__ = ["UNBOUNDED_M", "paths_behind", "sides_of"]
