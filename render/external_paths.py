"""A camera path on the far side of an unbounded open surface of a scene file (a floor plane it goes below), #22.

:func:`render.pipeline.path_crossings` warns where a camera's centre crosses a surface and
:func:`render.pipeline.path_insides` where it is inside a closed object; a path wholly below
an open floor (``plane { y, 0 }``) does neither: it crosses nothing, and a plane encloses
nothing. Yet every ray of that camera meets the floor's underside first, and the scene
above it is hidden.

:func:`paths_behind` finds it. For each centre of :func:`render.pipeline.path_crossings`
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
about. When the scene file's camera is not literal, a centre on the plane's inside (side 1:
below a floor plane whose normal points up, ``plane { y, 0 }``) is. Bounded open surfaces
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


def _behind_sdl(points, objects, output: str) -> str:
    """The parse that writes, per point, for each ``Pushbroom_objects[n]`` of ``objects``: its side (module docstring).

    1 behind (rays leave it, none enters), -1 in front (rays enter, none leaves), 0 neither, 2: the part is bounded.
    """
    indices = ", ".join(str(int(n)) for n in objects)
    directions = ", ".join(f"<{x}, {y}, {z}>" for x, y, z in dense_trace.INSIDE_DIRECTIONS)
    steps, most, rays = dense_trace.INSIDE_STEP_M, dense_trace.INSIDE_MAX_HITS, len(dense_trace.INSIDE_DIRECTIONS)
    return "".join(
        [
            dense_trace._HEAD,
            dense_trace._array("P", points),
            f"#declare Idx = array[{len(objects)}] {{ {indices} }}\n",
            f"#declare Dirs = array[{len(dense_trace.INSIDE_DIRECTIONS)}] {{ {directions} }}\n",
            f"""#macro Pushbroom_net(Obj, From, Dir)
  #local Q = From; #declare Pushbroom_count = 0; #local K = 0;
  #while (K <= {most})
    #local Nrm = <0, 0, 0>;
    #local Hit = trace(Obj, Q, Dir, Nrm);
    #if (vlength(Nrm) = 0)
      #local K = {most + 2};
    #else
      #if (vdot(Nrm, Dir) > 0) #declare Pushbroom_count = Pushbroom_count + 1;
      #else #declare Pushbroom_count = Pushbroom_count - 1; #end
      #local Q = Hit + {steps!r} * Dir;
      #local K = K + 1;
    #end
  #end
  #if (K = {most + 1}) #declare Pushbroom_count = 0; #end
#end
#fopen Out "{output}" write
#for (I, 0, {len(points) - 1})
  #for (J, 0, {len(objects) - 1})
    #local Obj = Pushbroom_objects[Idx[J]];
    #local Lo = min_extent(Obj); #local Hi = max_extent(Obj);
    #local Far = max(max(max(abs(Lo.x), abs(Lo.y)), max(abs(Lo.z), abs(Hi.x))), max(abs(Hi.y), abs(Hi.z)));
    #if (Far > {UNBOUNDED_M!r})
      #local Leaves = 0; #local Enters = 0; #local D = 0;
      #while (D < {len(dense_trace.INSIDE_DIRECTIONS)})
        Pushbroom_net(Obj, P[I], Dirs[D])
        #if (Pushbroom_count > 0) #local Leaves = Leaves + 1; #end
        #if (Pushbroom_count < 0) #local Enters = Enters + 1; #end
        #local D = D + 1;
      #end
      #local Side = (Leaves > 0 & Enters = 0 & Leaves < {rays}) - (Enters > 0 & Leaves = 0);
      #write (Out, str(Side, 0, 0), " ")
    #else
      #write (Out, "2 ")
    #end
  #end
  #write (Out, "\\n")
#end
#write (Out, "end\\n")
#fclose Out
""",
        ]
    )


def sides_of(scene_text: str, points, objects, *, executable: str, box=None) -> np.ndarray:
    """``(N, M)`` int: the side of point ``n`` of part ``objects[m]`` (:func:`_behind_sdl`: 1, -1, 0; 2: bounded).

    One parse in a scratch folder of its own (removed after), in ``box`` for a scene the project
    did not write, as ``render.dense_trace.inside_objects``.
    """
    if not has_object_table(scene_text):
        raise DenseError("scene text: declares no Pushbroom_scene (the object table); nothing to test")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    objects = [int(n) for n in objects]
    if len(points) == 0 or not objects:
        return np.full((len(points), len(objects)), 2, dtype=np.int64)
    workdir = Path(tempfile.mkdtemp(prefix="pushbroom-behind-"))
    try:
        runner = dense_trace.Runner(scene_text, workdir, executable, 1, box)
        (flags,) = runner.one("behind", _behind_sdl(points, objects, "behind.txt"), [(len(objects), len(points))])
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not np.all(np.isin(flags, (-1, 0, 1, 2))):
        raise DenseError("behind test: POV-Ray wrote a value other than -1, 0, 1 or 2")
    return flags.astype(np.int64)


def paths_behind(scenario: scenes.Scenario, scene_text: str, executable: str, box=None) -> list[str]:
    """Where each camera's centre is behind an unbounded open surface of a scene file (module docstring), as lines.

    Each line names the scenario file, the camera's trajectory field, the part and the columns.
    Empty for a generated scene or a scene file without dense truth (nothing to trace).
    """
    from .pipeline import PATH_SAMPLES

    if scenario.scene.generator != scenes.external.GENERATOR or not has_object_table(scene_text):
        return []
    table = scenes.scene_objects(scenario.scene)
    parts = [n for n, o in enumerate(table) if o.whole]
    points, where = [], []
    for name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        u = np.linspace(-0.5, camera.width - 0.5, PATH_SAMPLES)
        points.append(camera.frames(u)[1])
        where.append((name, u))
    location = scenario.scene.params["camera"].get("location")
    own = None
    if location is not None:
        own = scenes.external.SceneFrame.of(scenario.scene.params).to_world(np.asarray(location, dtype=np.float64))
        points.append(own.reshape(1, 3))
    sides = sides_of(scene_text, np.concatenate(points), parts, executable=executable, box=box)
    if own is not None:  # the other side from the scene's own camera
        reference, sides = sides[-1], sides[:-1]
        behind = (np.abs(sides) == 1) & (np.abs(reference) == 1) & (sides != reference)
    else:  # POV-Ray's inside of the surface: below a floor plane whose normal points up
        behind = sides == 1
    side = "from the scene's own camera" if own is not None else "(its inside: the scene file's camera is not literal)"
    lines = []
    for c, (name, u) in enumerate(where):
        rows = behind[c * PATH_SAMPLES : (c + 1) * PATH_SAMPLES]
        for m, part in enumerate(parts):
            at = np.flatnonzero(rows[:, m])
            if at.size == 0:
                continue
            runs = np.split(at, np.flatnonzero(np.diff(at) > 1) + 1)
            spans = ", ".join(f"{u[r[0]]:.1f} to {u[r[-1]]:.1f}" for r in runs)
            whole = " (the whole path)" if at.size == PATH_SAMPLES else ""
            lines.append(
                f"{scenario.path}: cameras.{name}.trajectory: its centre is on the far side of the unbounded "
                f"surface {table[part].identifier} ({table[part].description}) {side}, at columns {spans}{whole}: "
                "a path below a floor plane or behind a wall plane sees that surface's back, not the scene beyond it"
            )
    return lines


__all__ = ["UNBOUNDED_M", "paths_behind", "sides_of"]
