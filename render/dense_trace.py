r"""Tracing the dense ground truth: for every pixel centre, what its ray hits, by POV-Ray itself.

Per camera, per pixel ``(u, v) = (column, row)``, the pixel-centre ray of the panorama,

.. math::  x(\lambda) = t(u) + \lambda d, \qquad d = f k(u) + (v - p_v) j(u)

(``i, j, k`` the rows of ``cam_from_world(u)``, Eq. 2 inverted in the view plane), is traced
by POV-Ray's ``trace()`` on ``Pushbroom_scene``, the union of the scene's named objects
(``scenes.text.object_table_text``): the same geometry that is rendered, in double
precision. One POV-Ray parse per band of columns loops over the band's rays and ``#write``\ s
each hit point and surface normal with 17 decimals; bands run concurrently (``jobs``) as the
render's do. Which object was hit (the object id) is found from the objects' bounding boxes
(``min_extent`` / ``max_extent``), and where several boxes hold the hit, by tracing each of
those objects alone along the same ray in a second, small parse: the object whose own hit is
the union's hit.

:func:`correspond` maps every hit pixel of one camera into the other: all observations of
its point (``PushbroomCamera.project``, all roots of Eq. 6) with a status each: behind
(``z_k <= 0``), outside (off the detector or outside the time range), occluded or visible;
occlusion is decided by tracing, again in POV-Ray, from the other camera's centre ``t(u')``
at the observation's time ``u'`` toward the point.

POV-Ray runs in a per-run scratch folder ``.dense-<pid>/``. A scene file of the user's
(``[scene] file`` with ``[scene] objects``) is traced in its sandbox (``render/sandbox.py``):
each parse writes its one output file in the sandbox's scratch folder, which
:meth:`render.sandbox.Sandbox.run` moves out after the run. The results are
:mod:`render.dense`'s types.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import cli
from pushbroom.checks import whole

from . import povray
from .dense import (
    BEHIND,
    EXTENT_MARGIN_M,
    MAX_BAND,
    NO_POINT,
    OCCLUDED,
    OCCLUSION_TOLERANCE_M,
    OUTSIDE,
    RAYS_PER_RUN,
    SAMPLES_PER_COLUMN,
    VISIBLE,
    Correspondence,
    DenseError,
    DenseTruth,
    has_object_table,
)
from .single_pass import band_ranges

logger = logging.getLogger(__package__)


# --- POV-Ray runs ------------------------------------------------------------------------

#: One hit: point and normal, 17 decimals (a miss leaves the normal zero, which marks it).
_WRITE_HIT = """  #write (Out, vstr(3, P, " ", 0, 17), " ", vstr(3, Nrm, " ", 0, 17), "\\n")
"""
#: Numbers per traced ray in the output files.
_ROW = 6
#: Every trace parse starts so: ``Pushbroom_tracing`` lets a scene file's object table copy
#: the scene's objects (``scenes.external.object_table_text``), which renders skip.
TRACE_HEAD = '#version 3.7;\n#declare Pushbroom_tracing = 1;\n#include "scene.inc"\n'


def sdl_array(name: str, rows) -> str:
    """``#declare name = array[N] { <x, y, z>, ... }`` of ``(N, 3)`` rows, each double written exactly (``repr``)."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 3)
    body = ",\n".join(f"<{x!r}, {y!r}, {z!r}>" for x, y, z in rows.tolist())
    return f"#declare {name} = array[{len(rows)}] {{\n{body} }}\n"


def _columns_sdl(camera, columns: range, output: str, extents: bool) -> str:
    """The parse that traces every pixel-centre ray of ``columns`` and writes the hits (then the extents)."""
    cam_from_world, centre = camera.frames(np.asarray(columns, dtype=np.float64))
    text = [
        TRACE_HEAD,
        f"#declare Fk = {float(camera.f)!r};\n#declare Pv = {float(camera.p_v)!r};\n",
        sdl_array("T", centre),
        sdl_array("J", cam_from_world[:, 1]),
        sdl_array("K", cam_from_world[:, 2]),
    ]
    text.append(f"""#fopen Out "{output}" write
#declare Nrm = <0, 0, 0>;
#for (C, 0, {len(columns) - 1})
 #declare Tc = T[C]; #declare FKc = Fk * K[C]; #declare Jc = J[C];
 #for (Row, 0, {camera.height - 1})
  #declare Nrm = <0, 0, 0>;
  #declare P = trace(Pushbroom_scene, Tc, FKc + (Row - Pv) * Jc, Nrm);
{_WRITE_HIT} #end
#end
#write (Out, "end\\n")
{_EXTENTS if extents else ""}#fclose Out
""")
    return "".join(text)


#: Each object's bounding box, after the hits, in the same file (a sandboxed run moves out one file).
_EXTENTS = """#for (O, 0, Pushbroom_object_count - 1)
  #write (Out, vstr(3, min_extent(Pushbroom_objects[O]), " ", 0, 17), " ",
          vstr(3, max_extent(Pushbroom_objects[O]), " ", 0, 17), "\\n")
#end
#write (Out, "end\\n")
"""


def _rays_sdl(origins, directions, output: str, objects=None, target: str = "Pushbroom_scene") -> str:
    """The parse that traces ``origins + lambda directions`` (on object ``objects[n]`` or ``target``)."""
    text = [TRACE_HEAD, sdl_array("O", origins), sdl_array("D", directions)]
    if objects is not None:
        text.append(f"#declare Idx = array[{len(objects)}] {{ {', '.join(str(int(n)) for n in objects)} }}\n")
        target = "Pushbroom_objects[Idx[I]]"
    text.append(f"""#fopen Out "{output}" write
#declare Nrm = <0, 0, 0>;
#for (I, 0, {len(origins) - 1})
  #declare Nrm = <0, 0, 0>;
  #declare P = trace({target}, O[I], D[I], Nrm);
{_WRITE_HIT}#end
#write (Out, "end\\n")
#fclose Out
""")
    return "".join(text)


def _may_block_sdl(origins, directions, limits, output: str) -> str:
    """The occlusion parse: the rays ``origins + lambda directions`` that hit nearer than ``limits``, written.

    One statement per ray (no array, no loop: POV-Ray's parser re-reads a loop's body at
    every pass, and this parse's cost is its tokens): the ray's origin and direction,
    ``trace()`` without a normal, and the range to the hit against the ray's limit. Where it
    is less (a miss returns the zero vector, whose range may pass too: these are only
    candidates) the ray is traced again with its normal and its index, hit point and normal
    (17 decimals, as :func:`_rays_sdl` writes them) are written; the other rays write nothing.
    """
    count = len(origins)
    rows = np.column_stack([origins, directions, limits, np.arange(count)]).ravel().tolist()
    line = "#declare O=<%r,%r,%r>;#declare D=<%r,%r,%r>;#if(vlength(trace(S,O,D)-O)<%r)W(%d)#end\n"
    return "".join(
        [
            TRACE_HEAD + "#declare S = Pushbroom_scene;\n",
            f'#fopen F "{output}" write\n',
            "#macro W(K)\n  #local N = <0, 0, 0>;\n  #local P = trace(S, O, D, N);\n",
            '  #write (F, str(K, 0, 0), " ", vstr(3, P, " ", 0, 17), " ", vstr(3, N, " ", 0, 17), "\\n")\n#end\n',
            (line * count) % tuple(rows),
            '#write (F, "end\\n")\n#fclose F\n',
        ]
    )


def _read_candidates(path: Path, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The rays (``0 .. count - 1``) a :func:`_may_block_sdl` parse wrote before 'end', and their ``(M, 7)`` hits.

    DenseError when the file is missing or incomplete, or an index is not one of the rays.
    """
    try:
        tokens = path.read_text().split()
    except OSError as error:
        raise DenseError(f"{path}: cannot be read ({error.strerror or error})") from None
    if not tokens or tokens[-1] != "end" or (len(tokens) - 1) % (_ROW + 1):
        raise DenseError(f"{path}: expected rows of {_ROW + 1} numbers and 'end', got {len(tokens)} tokens in all")
    rows = np.array(tokens[:-1], dtype=np.float64).reshape(-1, _ROW + 1)
    index = rows[:, 0].astype(np.int64)
    if len(index) and (np.any(index != rows[:, 0]) or index.min() < 0 or index.max() >= count):
        raise DenseError(f"{path}: a ray index outside 0..{count - 1}")
    return index, _flagged(rows[:, 1:])


def _read_blocks(path: Path, shapes) -> list:
    """The numbers POV-Ray wrote, one ``(rows, columns)`` array per block of ``shapes``, each closed by 'end'.

    DenseError when the file is missing or incomplete.
    """
    try:
        tokens = path.read_text().split()
    except OSError as error:
        raise DenseError(f"{path}: cannot be read ({error.strerror or error})") from None
    blocks, start = [], 0
    for columns, rows in shapes:
        stop = start + rows * columns
        if len(tokens) <= stop or tokens[stop] != "end":
            raise DenseError(
                f"{path}: expected {rows} rows of {columns} numbers and 'end' from token {start}, "
                f"got {len(tokens)} tokens in all"
            )
        blocks.append(np.array(tokens[start:stop], dtype=np.float64).reshape(rows, columns))
        start = stop + 1
    if start != len(tokens):
        raise DenseError(f"{path}: {len(tokens) - start} tokens after the last block")
    return blocks


def _flagged(rows: np.ndarray) -> np.ndarray:
    """``(N, 7)``: hit flag (1: the normal is not zero), point, normal, from ``(N, 6)`` point, normal."""
    hit = np.any(rows[:, 3:6] != 0, axis=1)
    return np.concatenate([hit[:, None].astype(np.float64), rows], axis=1)


class Runner:
    """Runs parses in the scratch folder, ``jobs`` at a time; an interrupt stops them all.

    ``box``: the :class:`render.sandbox.Sandbox` of a scene the project did not write. Each
    parse then runs in the sandbox's own scratch folder, the only place it may write; its one
    output file (the traced rows) is moved out into ``workdir`` by :meth:`Sandbox.run` after
    the run, everything else it wrote (the 1 x 1 image) is removed with that folder.
    """

    def __init__(self, scene_text: str, workdir: Path, executable: str, jobs: int, box=None):
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        (self.workdir / "scene.inc").write_text(scene_text)
        self.executable = executable
        self.jobs = jobs
        self.box = box
        self.children = povray.Children()
        self.count = 0
        self._lock = threading.Lock()

    def one(self, name: str, sdl: str, shapes) -> list:
        """Run one parse that writes ``<name>.txt``: one block per ``(columns, rows)`` of ``shapes``; the arrays."""
        (self.workdir / f"{name}.pov").write_text(sdl)
        self._run(name)
        return _read_blocks(self.workdir / f"{name}.txt", shapes)

    def _run(self, name: str) -> None:
        """Run the parse ``<name>.pov``, which writes ``<name>.txt`` (in the sandbox, moved out after)."""
        image, output = f"{name}.part-{os.getpid()}.png", f"{name}.txt"
        if self.box is None:
            povray.run(self.executable, self.workdir, f"{name}.pov", image, 1, 1, ("-A",), children=self.children)
            (self.workdir / image).unlink(missing_ok=True)
        else:
            argv = povray.render_argv(self.executable, f"{name}.pov", image, 1, 1, ("-A",))
            self.box.run(argv, self.workdir, f"{name}.pov", output, self.children)

    def map(self, tasks, call=None) -> list:
        """Run ``tasks`` concurrently, ``jobs`` at a time; results in order.

        Each task is ``(name, sdl, shapes)`` for :meth:`one`, or any argument of ``call``.
        """
        pool = ThreadPoolExecutor(max_workers=self.jobs)
        call = call or (lambda task: self.one(*task))
        try:
            with cli.sigterm_interrupts():
                return list(pool.map(call, tasks))
        except BaseException as error:
            self.children.abandon(pool, self.workdir, "")
            if isinstance(error, KeyboardInterrupt):
                raise cli.Interrupted(
                    "dense ground truth: interrupted: nothing of this camera is kept; run the same command again",
                    cli.signal_of(error),  # 143 for SIGTERM, as the render's own stages say it
                ) from None
            raise
        finally:
            pool.shutdown(wait=True)

    def trace(
        self,
        origins,
        directions,
        objects=None,
        label: str = "rays",
        serial: bool = False,
        target: str = "Pushbroom_scene",
    ) -> np.ndarray:
        """``(N, 7)`` hits (flag, point, normal) of rays, on ``target`` (the union) or on ``objects[n]``.

        ``serial``: run the parses one after the other in this thread (inside a :meth:`map` task).
        """
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if len(origins) == 0:
            return np.zeros((0, 7))
        tasks = [
            (
                name,
                _rays_sdl(
                    origins[start:stop],
                    directions[start:stop],
                    f"{name}.txt",
                    None if objects is None else objects[start:stop],
                    target,
                ),
                [(_ROW, stop - start)],
            )
            for name, start, stop in self._chunks(len(origins), label)
        ]
        results = [self.one(*task) for task in tasks] if serial else self.map(tasks)
        return _flagged(np.concatenate([r[0] for r in results]))

    def _chunks(self, count: int, label: str):
        """``(name, start, stop)`` of each parse of :data:`RAYS_PER_RUN` of ``count`` rays, named uniquely."""
        for start in range(0, count, RAYS_PER_RUN):
            with self._lock:
                self.count += 1
                name = f"{label}{self.count:04d}"
            yield name, start, min(start + RAYS_PER_RUN, count)

    def blocked(self, origins, directions, tolerance: float, label: str = "occl") -> np.ndarray:
        """``(N,)`` bool: the ray ``origins + lambda directions`` hits something more than ``tolerance`` before its end.

        The same decision as ``hit and |hit - origin| < |direction| - tolerance`` on
        :meth:`trace`'s hits, on the same hit points and normals, but each parse
        (:func:`_may_block_sdl`, :data:`RAYS_PER_RUN` rays) writes only the rays whose hit
        lies nearer than ``|direction| - tolerance / 2`` (POV-Ray's double arithmetic, off by
        ~1e-15 m: no ray that the exact test blocks is left out). The rays that reach their
        point (nearly all) write nothing and are read back as nothing.
        """
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        distance = np.linalg.norm(directions, axis=1)
        tasks = list(self._chunks(len(origins), label))

        def one(task):
            name, start, stop = task
            limits = distance[start:stop] - 0.5 * tolerance
            sdl = _may_block_sdl(origins[start:stop], directions[start:stop], limits, f"{name}.txt")
            (self.workdir / f"{name}.pov").write_text(sdl)
            self._run(name)
            index, hits = _read_candidates(self.workdir / f"{name}.txt", stop - start)
            return index + start, hits

        result = np.zeros(len(origins), dtype=bool)
        for index, hits in self.map(tasks, one) if tasks else []:
            result[index] = (hits[:, 0] == 1) & (
                np.linalg.norm(hits[:, 1:4] - origins[index], axis=1) < distance[index] - tolerance
            )
        return result


def trace_rays(scene_text: str, origins, directions, *, executable: str, box=None, jobs: int = 2) -> np.ndarray:
    """``(N, 7)`` hits (flag, world point, normal) of the rays ``origins + lambda directions`` on ``Pushbroom_scene``.

    ``origins``, ``directions``: ``(N, 3)``, world metres. Runs in a scratch folder of its own
    (system temporary folder, removed after), in ``box`` (a :class:`render.sandbox.Sandbox`)
    for a scene the project did not write. Used to place features on traced surfaces
    (``scenes.external.place_features``).
    """

    if not has_object_table(scene_text):
        raise DenseError("scene text: declares no Pushbroom_scene (the object table); nothing to trace")
    workdir = Path(tempfile.mkdtemp(prefix="pushbroom-trace-"))
    try:
        return Runner(scene_text, workdir, executable, whole(jobs, "jobs", 1), box).trace(
            origins, directions, label="surface"
        )
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


#: Along each of these rays from a point, the object's surfaces are counted (:func:`_counts_sdl`).
INSIDE_DIRECTIONS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
#: How far past a hit the next ``trace()`` of a ray starts, metres; and at most how many hits a ray counts.
INSIDE_STEP_M, INSIDE_MAX_HITS = 1e-6, 256
#: ``Pushbroom_net(Obj, From, Dir)``: ``Pushbroom_count`` is the surfaces of ``Obj`` the ray ``From + t Dir``
#: leaves minus those it enters (:func:`_counts_sdl`; 0 past :data:`INSIDE_MAX_HITS` hits). Also
#: ``render.external_paths``'s.
INSIDE_NET_SDL = f"""#macro Pushbroom_net(Obj, From, Dir)
  #local Q = From; #declare Pushbroom_count = 0; #local K = 0;
  #while (K <= {INSIDE_MAX_HITS})
    #local Nrm = <0, 0, 0>;
    #local Hit = trace(Obj, Q, Dir, Nrm);
    #if (vlength(Nrm) = 0)
      #local K = {INSIDE_MAX_HITS + 2};
    #else
      #if (vdot(Nrm, Dir) > 0) #declare Pushbroom_count = Pushbroom_count + 1;
      #else #declare Pushbroom_count = Pushbroom_count - 1; #end
      #local Q = Hit + {INSIDE_STEP_M!r} * Dir;
      #local K = K + 1;
    #end
  #end
  #if (K = {INSIDE_MAX_HITS + 1}) #declare Pushbroom_count = 0; #end
#end
"""


#: A part whose world bounding box reaches farther than this from the origin, metres, is
#: unbounded (POV-Ray gives an infinite plane a box of +-1e10 scene units): its six counts are
#: always traced (``render.external_paths`` reads its side from them).
UNBOUNDED_M = 1.0e6


def _counts_sdl(points, objects, output: str, centres: bool) -> str:
    """The parse of :func:`surface_counts`: per part, unbounded or not; per point and part, in its box and six counts.

    Each part's bounding box is read once (not per point). Along each ray of
    :data:`INSIDE_DIRECTIONS` every surface of the part is traced in turn (``trace()`` gives the
    surface's own normal, outward for a solid, inward for ``inverse``; for a plane along its
    normal), counting +1 where the ray leaves (normal along the ray) and -1 where it enters
    (``Pushbroom_net``). A bounded part is traced only from a point inside its box, and only
    until a ray's count is not positive (then the point is not inside it; the counts after
    that one are written 0); an unbounded part's six counts are always traced.
    ``centres``: a second block, row ``k`` the counts from the centre of part ``objects[k]``'s
    box for each unbounded part (0 elsewhere, and in the row of an unbounded part ``k``).
    """
    indices = ", ".join(str(int(n)) for n in objects)
    directions = ", ".join(f"<{x}, {y}, {z}>" for x, y, z in INSIDE_DIRECTIONS)
    rays, parts = len(INSIDE_DIRECTIONS), len(objects)
    block = f"""#for (K, 0, {parts - 1})
  #for (J, 0, {parts - 1})
    #if (Unb[K] | !Unb[J]) #write (Out, "0 0 0 0 0 0 0 ") #else Pushbroom_counts(J, (Lo[K] + Hi[K]) / 2) #end
  #end
  #write (Out, "\\n")
#end
#write (Out, "end\\n")
"""
    return "".join(
        [
            TRACE_HEAD,
            sdl_array("P", points),
            f"#declare Idx = array[{parts}] {{ {indices} }}\n",
            f"#declare Dirs = array[{rays}] {{ {directions} }}\n",
            INSIDE_NET_SDL,
            f"""#declare Lo = array[{parts}]; #declare Hi = array[{parts}]; #declare Unb = array[{parts}];
#fopen Out "{output}" write
#for (J, 0, {parts - 1})
  #declare Lo[J] = min_extent(Pushbroom_objects[Idx[J]]); #declare Hi[J] = max_extent(Pushbroom_objects[Idx[J]]);
  #declare Unb[J] = (max(max(max(abs(Lo[J].x), abs(Lo[J].y)), max(abs(Lo[J].z), abs(Hi[J].x))),
    max(abs(Hi[J].y), abs(Hi[J].z))) > {UNBOUNDED_M!r});
  #write (Out, str(Unb[J], 0, 0), " ")
#end
#write (Out, "\\nend\\n")
#macro Pushbroom_counts(N, X)
  #local In = (X.x > Lo[N].x & X.x < Hi[N].x & X.y > Lo[N].y & X.y < Hi[N].y & X.z > Lo[N].z & X.z < Hi[N].z);
  #write (Out, str(In, 0, 0), " ")
  #local Go = (In | Unb[N]); #local D = 0;
  #while (D < {rays})
    #if (Go)
      Pushbroom_net(Pushbroom_objects[Idx[N]], X, Dirs[D])
      #write (Out, str(Pushbroom_count, 0, 0), " ")
      #if (!Unb[N] & Pushbroom_count <= 0) #local Go = 0; #end
    #else
      #write (Out, "0 ")
    #end
    #local D = D + 1;
  #end
#end
#for (I, 0, {len(points) - 1})
  #for (J, 0, {parts - 1}) Pushbroom_counts(J, P[I]) #end
  #write (Out, "\\n")
#end
#write (Out, "end\\n")
{block if centres else ""}#fclose Out
""",
        ]
    )


@dataclass(frozen=True)
class SurfaceCounts:
    """What :func:`surface_counts` measured: per part, per point and part, per ray.

    ``unbounded``: ``(M,)`` bool (:data:`UNBOUNDED_M`); ``in_box``: ``(N, M)`` bool, the point
    strictly inside the part's bounding box; ``counts``: ``(N, M, 6)`` int, the part's surfaces
    the ray :data:`INSIDE_DIRECTIONS` ``[d]`` from the point leaves minus those it enters (0
    past :data:`INSIDE_MAX_HITS` hits; a bounded part's only as far as :func:`_counts_sdl`
    traces); ``centres``: ``(M, M, 6)`` int or None, row ``k`` the counts from the centre of
    part ``k``'s box (unbounded parts only; 0 elsewhere).
    """

    unbounded: np.ndarray
    in_box: np.ndarray
    counts: np.ndarray
    centres: np.ndarray | None = None

    @property
    def inside(self) -> np.ndarray:
        """``(N, M)`` bool: the point is inside the part (in its box, the count positive along all six rays).

        Not POV-Ray's ``inside()``, which refuses (a parse error) any object with a triangle, a
        mesh without ``inside_vector`` or a patch in it, and calls a disc's or a plane's half-space
        inside: for a closed surface the count is how many times the part encloses the point, the
        same along every ray; an open surface (a floor plane, a disc) is met along some rays only.
        """
        return self.in_box & np.all(self.counts > 0, axis=-1)


def surface_counts(scene_text: str, points, objects, *, executable: str, box=None, centres: bool = False):
    """:class:`SurfaceCounts` of points (world metres) and parts ``Pushbroom_objects[objects[m]]``.

    The parse is :func:`_counts_sdl`.

    One parse in a scratch folder of its own (removed after), in ``box`` for a scene the project
    did not write, as :func:`trace_rays`. It serves both ``render.pipeline.path_insides``
    (:attr:`SurfaceCounts.inside`) and ``render.external_paths`` (the side of an unbounded part).
    """
    if not has_object_table(scene_text):
        raise DenseError("scene text: declares no Pushbroom_scene (the object table); nothing to test")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    objects = [int(n) for n in objects]
    rays, parts = len(INSIDE_DIRECTIONS), len(objects)
    if len(points) == 0 or not objects:
        return SurfaceCounts(
            np.zeros(parts, dtype=bool),
            np.zeros((len(points), parts), dtype=bool),
            np.zeros((len(points), parts, rays), dtype=np.int64),
            np.zeros((parts, parts, rays), dtype=np.int64) if centres else None,
        )
    shapes = [(parts, 1), ((rays + 1) * parts, len(points))] + [((rays + 1) * parts, parts)] * centres
    workdir = Path(tempfile.mkdtemp(prefix="pushbroom-counts-"))
    try:
        runner = Runner(scene_text, workdir, executable, 1, box)
        blocks = runner.one("counts", _counts_sdl(points, objects, "counts.txt", centres), shapes)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not all(np.all(b == np.round(b)) for b in blocks):
        raise DenseError("surface counts: POV-Ray wrote a value that is not a whole number")
    rows = blocks[1].astype(np.int64).reshape(len(points), parts, rays + 1)
    around = blocks[2].astype(np.int64).reshape(parts, parts, rays + 1) if centres else None
    flags = [blocks[0], rows[..., 0]] + ([] if around is None else [around[..., 0]])  # unbounded; in the box
    if not all(np.all(np.isin(f, (0, 1))) for f in flags):
        raise DenseError("surface counts: POV-Ray wrote a flag (unbounded, in the box) other than 0 or 1")
    unbounded = blocks[0][0] == 1
    around = None if around is None else around[..., 1:]
    return SurfaceCounts(unbounded, rows[..., 0] == 1, rows[..., 1:], around)


# --- the dense pass ----------------------------------------------------------------------


def pixel_rays(camera) -> tuple[np.ndarray, np.ndarray]:
    """Origins ``t(u)`` and directions ``f k(u) + (v - p_v) j(u)`` of every pixel centre, ``(H, W, 3)``.

    The same doubles as the parse computes (one multiply-add per component, no scaling).
    """
    cam_from_world, centre = camera.frames(np.arange(camera.width, dtype=np.float64))
    rows = np.arange(camera.height, dtype=np.float64)
    direction = (
        camera.f * cam_from_world[None, :, 2, :] + (rows[:, None, None] - camera.p_v) * cam_from_world[None, :, 1, :]
    )
    return np.broadcast_to(centre[None], direction.shape), direction


def trace_camera(
    scene_text: str,
    objects,
    camera,
    workdir: Path,
    *,
    executable: str,
    jobs: int = 2,
    band: int | None = None,
    camera_name: str = "cam1",
    key: str = "",
    box=None,
    explain=None,
) -> DenseTruth:
    """Trace every pixel centre of ``camera`` in POV-Ray: the camera's :class:`DenseTruth`.

    ``band``: columns per parse; default ``ceil(width / jobs)`` (at most :data:`MAX_BAND`), so
    that the ``jobs`` parses run at once and each resolves its own object ids right after.

    ``objects`` is the scene's object table (``scenes.scene_objects``), in the order of the
    text's ``Pushbroom_objects``; ``scene_text`` must end with that table. ``box``: the
    sandbox of a scene the project did not write (:func:`render.sandbox.for_scene`).

    A scene file's table holds the copy of all its objects (``whole``) and its declared
    objects, which only name ids: a declared object whose own trace is nearer than the scene's
    hit on any pixel is not placed as declared and is refused (:func:`_refuse_misplaced`;
    ``explain(identifier)`` says why, read from the scene file).
    """
    if not has_object_table(scene_text):
        raise DenseError(
            "scene text: declares no Pushbroom_scene (the object table of scenes.text); "
            "dense ground truth needs the scene's objects as named objects (docs/scenes.md)"
        )
    jobs = whole(jobs, "jobs", 1)
    band = min(-(-camera.width // jobs), MAX_BAND) if band is None else whole(band, "band", 1)
    runner = Runner(scene_text, workdir, executable, jobs, box)
    bands = band_ranges(camera.width, band)
    height, width = camera.height, camera.width
    origin, direction = pixel_rays(camera)
    ids = np.array([o.id for o in objects], dtype=np.int32)
    copies = np.array([bool(getattr(o, "whole", False)) for o in objects], dtype=bool)

    def one_band(n):
        """Trace band ``n``, then resolve its object ids (in the same worker: bands overlap)."""
        columns = bands[n]
        name = f"band{n:03d}"
        hits, extents = runner.one(
            name, _columns_sdl(camera, columns, f"{name}.txt", True), [(_ROW, len(columns) * height), (6, len(objects))]
        )
        rows = _flagged(hits).reshape(len(columns), height, 7).transpose(1, 0, 2)
        hit = rows[..., 0] == 1
        cut = slice(columns.start, columns.stop)
        band_ids = np.zeros((height, len(columns)), dtype=np.int32)
        band_ids[hit] = _object_ids(
            runner,
            rows[..., 1:4][hit],
            origin[:, cut][hit],
            direction[:, cut][hit],
            extents.reshape(-1, 2, 3),
            ids,
            copies,
        )
        return rows, band_ids

    raw = np.empty((height, width, 7))
    object_id = np.zeros((height, width), dtype=np.int32)
    for columns, (rows, band_ids) in zip(bands, runner.map(range(len(bands)), one_band), strict=True):
        raw[:, columns.start : columns.stop] = rows
        object_id[:, columns.start : columns.stop] = band_ids
    hit = raw[..., 0] == 1
    point = np.where(hit[..., None], raw[..., 1:4], np.nan)
    normal = np.where(hit[..., None], raw[..., 4:7], np.nan)
    # POV-Ray keeps a smooth height_field's normals in 16-bit integers: trace() returns them up to
    # 4e-5 off unit length (measured, scenes/terrain.py). Only those are normalised (others: bitwise kept).
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    normal = np.where(np.abs(length - 1.0) > 1e-9, normal / length, normal)
    cam_from_world, _ = camera.frames(np.arange(width, dtype=np.float64))
    offset = point - origin
    z_k = np.einsum("hwa,wa->hw", offset, cam_from_world[:, 2, :])
    ray_range = np.linalg.norm(offset, axis=-1)
    declared = [n for n, o in enumerate(objects) if o.id < 0 and not copies[n]]
    if copies.any() and declared:
        scene_range = np.where(hit, ray_range, np.inf)
        _refuse_misplaced(runner, objects, declared, origin, direction, scene_range, camera_name, explain)
    return DenseTruth(
        point=point,
        hit=hit,
        z_k=z_k,
        ray_range=ray_range,
        normal=normal,
        object_id=object_id,
        object_ids=ids,
        object_names=np.array([o.identifier for o in objects]),
        camera=camera_name,
        key=key,
    )


#: Metres (plus 1e-9 of the range): a declared object's own hit this near the scene's hit is the
#: scene's hit (the two traces of one surface agree to ~1e-12 m).
COINCIDE_M = 1e-6


def _refuse_misplaced(runner, objects, declared, origin, direction, scene_range, camera_name, explain) -> None:
    """Raise :class:`DenseError` naming each declared object whose own trace is nearer than the scene's hit.

    An object placed in the scene as declared is never hit nearer than the scene itself (it is
    part of it): every pixel ray is traced on ``Pushbroom_declared`` (the union of the declared
    objects), and where that is nearer by more than :data:`COINCIDE_M`, on each declared object.
    """
    origins, directions = origin.reshape(-1, 3), direction.reshape(-1, 3)
    limit = scene_range.reshape(-1)

    def nearer(hits, rows):
        own = np.where(hits[:, 0] == 1, np.linalg.norm(hits[:, 1:4] - origins[rows], axis=1), np.inf)
        return own < limit[rows] - (COINCIDE_M + 1e-9 * np.where(np.isfinite(own), own, 0.0))

    every = np.arange(len(origins))
    rows = every[nearer(runner.trace(origins, directions, label="declared", target="Pushbroom_declared"), every)]
    if not len(rows):
        return
    pixel = np.repeat(rows, len(declared))
    which = np.tile(np.array(declared), len(rows))
    bad = nearer(runner.trace(origins[pixel], directions[pixel], objects=which, label="placed"), pixel)
    problems = []
    for n in declared:
        count = int(np.count_nonzero(bad & (which == n)))
        if count:
            name = objects[n].identifier
            reason = explain(name) if explain else "the scene does not place it as declared"
            problems.append(
                f"{name}: its own trace is nearer than the rendered surface on {count} of {len(origins)} "
                f"pixels of {camera_name}: {reason} - declare the placed object, or leave it out of objects"
            )
    raise DenseError("scene.objects: " + "; ".join(problems or ["the declared objects are not placed as declared"]))


def _object_ids(runner: Runner, points, origins, directions, extents, ids, whole=None) -> np.ndarray:
    """The id of the object each hit ``point`` lies on (bounding boxes, then per-object traces).

    ``whole``: per object, whether it is a scene file's copy of all its objects; its id is
    given only where no other candidate's own hit is within :data:`COINCIDE_M` of the hit.
    """
    margin = EXTENT_MARGIN_M + 1e-6 * np.abs(points).max(axis=1)
    inside = np.ones((len(points), len(extents)), dtype=bool)  # (M, N): hit inside object n's box
    for n, (lo, hi) in enumerate(extents):
        for axis in range(3):
            inside[:, n] &= (
                np.abs(points[:, axis] - 0.5 * (lo[axis] + hi[axis])) <= 0.5 * (hi[axis] - lo[axis]) + margin
            )
    inside[~inside.any(axis=1)] = True  # in no box (cannot happen): try every object
    result = np.zeros(len(points), dtype=np.int32)
    single = inside.sum(axis=1) == 1
    result[single] = ids[np.argmax(inside[single], axis=1)]
    pixel, candidate = np.nonzero(inside & ~single[:, None])
    if len(pixel):
        hits = runner.trace(origins[pixel], directions[pixel], objects=candidate, label="ids", serial=True)
        gap = np.where(hits[:, 0] == 1, np.linalg.norm(hits[:, 1:4] - points[pixel], axis=1), np.inf)
        if whole is not None and whole.any():
            gap = gap + np.where(whole[candidate], COINCIDE_M + 1e-9 * np.abs(points[pixel]).max(axis=1), 0.0)
        best = np.full(len(points), np.inf)
        np.minimum.at(best, pixel, gap)
        chosen = (gap == best[pixel]) & np.isfinite(gap)
        # the first candidate (scene order) whose own hit is the union's hit
        first = {}
        for p, c in zip(pixel[chosen].tolist(), candidate[chosen].tolist(), strict=True):
            first.setdefault(p, c)
        for p, c in first.items():
            result[p] = ids[c]
    return result


# --- correspondence ----------------------------------------------------------------------


def correspond(source: DenseTruth, target_camera, runner: Runner, target_name: str) -> Correspondence:
    """Every observation of ``source``'s points by ``target_camera``, with its status (traced)."""
    height, width = source.hit.shape
    rows, cols = np.nonzero(source.hit)
    points = source.point[rows, cols]
    obs = target_camera.project(points, samples_per_column=SAMPLES_PER_COLUMN)
    status = np.where(~obs.in_front, BEHIND, np.where(obs.visible, VISIBLE, OUTSIDE)).astype(np.uint8)
    candidates = np.nonzero(status == VISIBLE)[0]
    _, centre = target_camera.frames(obs.u[candidates])
    toward = points[obs.point[candidates]] - centre
    blocked = runner.blocked(centre, toward, OCCLUSION_TOLERANCE_M)
    status[candidates[blocked]] = OCCLUDED
    count = np.bincount(obs.point, minlength=len(points))
    slots = max(1, int(count.max()) if len(count) else 1)
    slot = np.arange(len(obs.point)) - np.concatenate([[0], np.cumsum(count)[:-1]])[obs.point]
    all_u = np.full((height, width, slots), np.nan)
    all_v, all_depth = all_u.copy(), all_u.copy()
    all_status = np.zeros((height, width, slots), dtype=np.uint8)
    r, c = rows[obs.point], cols[obs.point]
    all_u[r, c, slot], all_v[r, c, slot], all_depth[r, c, slot] = obs.u, obs.v, obs.depth
    all_status[r, c, slot] = status
    # primary: the first visible, else occluded, else outside, else behind
    rank = np.select([all_status == s for s in (VISIBLE, OCCLUDED, OUTSIDE, BEHIND)], [0, 1, 2, 3], 9)
    best = np.argmin(rank, axis=2)
    pick = lambda a: np.take_along_axis(a, best[..., None], axis=2)[..., 0]
    primary = pick(all_status)
    u, v = np.where(primary > 0, pick(all_u), np.nan), np.where(primary > 0, pick(all_v), np.nan)
    pixel_status = np.where(source.hit, np.where(primary > 0, primary, OUTSIDE), NO_POINT).astype(np.uint8)
    counts = np.zeros((height, width), dtype=np.int16)
    counts[rows, cols] = count
    return Correspondence(
        u=u,
        v=v,
        status=pixel_status,
        count=counts,
        all_u=all_u,
        all_v=all_v,
        all_depth=all_depth,
        all_status=all_status,
        source=source.camera,
        target=target_name,
        key=source.key,
    )
