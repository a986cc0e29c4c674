r"""A POV-Ray scene file of the user's as the scene of a scenario (``[scene] file = "..."``).

The scene keeps its own text and its own frame; the project adds its feature markers and
its camera, and every number of the project (features, trajectories, ground truth) stays in
the world frame of CONVENTIONS.md (metres, ``+X`` right, ``+Y`` down, ``+Z`` forward).

**The scene's frame, in one place** (:class:`SceneFrame`). A point ``s`` in scene units is at

.. math::  p_w = m \, U s,

with ``m = metres_per_unit`` and ``U`` fixed by ``up``, the scene's up axis, and by the
scene's handedness:

===========  =========================  ===============================================
``up``       ``U_up`` (rows)            the scene is written for
``"+y"``     ``(1,0,0) (0,-1,0) (0,0,1)``  POV-Ray's default: ``x`` right, ``y`` up, ``z`` forward
``"+z"``     ``(1,0,0) (0,0,-1) (0,1,0)``  ``x`` right, ``y`` forward, ``z`` up (``sky z``)
``"-y"``     identity                   the project's own frame
===========  =========================  ===============================================

**Never mirrored.** POV-Ray draws its camera's ``right`` to the right of the image and its
``up`` upwards, whichever way ``right x up`` points; the project's camera is right-handed
(``i = j x k`` with ``j`` down). The panorama therefore shows the scene as its author's render
does exactly when ``det U = -h``, ``h`` being the sign of POV-Ray's handedness
``(up x direction) . right`` of the scene's camera (``+1``, "left", is POV-Ray's default
``right x, up y, direction z``; ``-1``, "right", e.g. ``right -x`` in a ``+y`` scene, or
``right x`` with ``up z, direction y``). ``U = U_up`` when its determinant has that sign,
else ``U = U_up diag(-1, 1, 1)`` (the scene's ``x`` reversed, its up axis kept). ``h`` is read
from the scene file's own camera statements (:func:`scenes.external_sdl.scene_handedness`;
every camera must agree; no camera: POV-Ray's default, left) or stated as ``handedness =
"left" | "right"``; a camera whose vectors are not literal is refused unless it is stated.
POV-Ray's benchmark scene (``up z, direction y, right -x``: left-handed, +Z up) is the case
``U_up`` alone mirrored. POV-Ray gets the inverse map as
``#declare Pushbroom_scene_from_world = transform { matrix ... }``, applied to the
markers here and to the project's camera by ``render/`` (:data:`render.povray.SCENE_FRAME_SDL`).

**The driver** (:func:`scene_text`): ``#include`` of the user's file (by absolute path),
then the markers in the scene's frame (parsed as ``#version 3.7`` whatever version the scene
set, which is restored after them). ``render/`` appends its camera after this text; POV-Ray
uses the *last* camera of a scene, so the scene's own camera is ignored.

**Markers** must be stored with the palette's 8-bit values whatever ``assumed_gamma`` the
scene sets: POV-Ray 3.7 stores a pigment ``c`` of an emissive, unlit surface as
``srgb(c ** G)`` under ``assumed_gamma G`` (sRGB output file), and as ``c`` itself when gamma
correction is off (a ``#version`` < 3.7 scene without ``assumed_gamma``), both measured. So the
marker pigment is ``L ** (1 / G)``, or the stored value ``srgb(L)`` itself when off, for the
palette's linear colour ``L`` (:func:`marker_pigment`). ``G`` is the scenario's
``assumed_gamma``, else the literal one the scene file sets (:func:`scene_gamma`). A feature
may name its ``hue``, to avoid hues the scene itself has in saturated colours. The features
that name none get hues the scene lacks by default (``hues`` not given: ``"auto"``, chosen by
``render`` from a marker-free render, ``render.hue_choice``); ``hues = "palette"`` gives them
the palette's hues in its order instead, as before (#22: the markers pick themselves).

**The scene file's own SDL** (its camera, its gamma) is read in :mod:`scenes.external_sdl`;
trajectories from the scene's camera (``class = "around_scene_camera"``) are
:mod:`scenes.external_trajectory`'s.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np

from core.colour import srgb_from_linear
from core.fields import Table, check_number

from .external_sdl import COMPUTED_INCLUDE, scene_camera, scene_gamma, scene_handedness
from .markers import PALETTE, Marker
from .spec import Feature, SceneSpec, read_only

logger = logging.getLogger(__package__)

#: ``SceneSpec.generator`` of a scene read from a file.
GENERATOR = "file"

#: ``up`` -> ``U`` (world from scene, before the unit scale); see the module docstring.
UP_AXES = MappingProxyType(
    {
        "+y": ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
        "+z": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
        "-y": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    }
)

#: Hues (degrees) of the palette, in palette order (a feature's ``hue`` is one of them).
HUES = tuple(m.hue for m in PALETTE)
#: ``[scene] hues = "auto"``: the features that name no ``hue`` get hues the scene lacks (render/hue_choice.py).
#: The default of a scene file where some feature names no ``hue`` (or with ``feature_count``).
AUTO_HUES = "auto"
#: ``[scene] hues = "palette"``: those features get the palette's hues in its order (not chosen from the scene).
PALETTE_HUES = "palette"

#: Per-run limits of the sandbox (render/sandbox.py), the defaults of ``[scene.sandbox]``;
#: ``wall_seconds`` None: scaled to the run's image (``render.sandbox.auto_wall_seconds``).
SANDBOX_DEFAULTS = MappingProxyType({"wall_seconds": None, "cpu_seconds": 3600.0, "memory_mib": 4096})

#: ``handedness`` -> ``det U`` (module docstring: ``det U = -h``).
HANDEDNESS_DET = MappingProxyType({"left": -1.0, "right": 1.0})

#: The SDL name of the world -> scene transform.
TRANSFORM_NAME = "Pushbroom_scene_from_world"
#: ... and of its inverse, which puts the declared objects into the world frame for trace().
WORLD_TRANSFORM_NAME = "Pushbroom_world_from_scene"

#: A POV-Ray identifier (``[scene] objects``), and the prefixes the project's own names use.
IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
RESERVED_PREFIXES = ("Pushbroom_", "Feature_")


@dataclass(frozen=True)
class SceneFrame:
    """The scene's frame: ``p_w = metres_per_unit * U @ s`` (module docstring), ``U`` from ``up``
    and ``handedness`` (``"left"`` or ``"right"``; None: ``U_up`` as it is)."""

    metres_per_unit: float
    up: str
    handedness: str | None = None

    @classmethod
    def of(cls, params) -> SceneFrame:
        """The frame of a file scene's ``params`` (:func:`read_scene`)."""
        return cls(params["metres_per_unit"], params["up"], params.get("handedness"))

    @property
    def axes(self) -> np.ndarray:
        """``U`` (orthogonal, ``det U = -h``; module docstring)."""
        axes = np.array(UP_AXES[self.up])
        if self.handedness is not None and np.linalg.det(axes) * HANDEDNESS_DET[self.handedness] < 0:
            axes = axes @ np.diag([-1.0, 1.0, 1.0])
        return axes

    @property
    def world_from_scene(self) -> np.ndarray:
        """``(3, 3)``: world metres from scene units (directions and, as there is no offset, points)."""
        return self.metres_per_unit * self.axes

    @property
    def scene_from_world(self) -> np.ndarray:
        """``(3, 3)``: the inverse, ``U^T / m`` (``U`` is orthogonal)."""
        return self.axes.T / self.metres_per_unit

    def to_world(self, points) -> np.ndarray:
        """Scene points ``(..., 3)`` (scene units) -> world points ``(..., 3)`` (metres)."""
        return np.asarray(points, dtype=np.float64) @ self.world_from_scene.T

    def to_scene(self, points) -> np.ndarray:
        """World points ``(..., 3)`` (metres) -> scene points ``(..., 3)`` (scene units)."""
        return np.asarray(points, dtype=np.float64) @ self.scene_from_world.T

    def sdl(self) -> str:
        """``#declare Pushbroom_scene_from_world = transform { matrix <...> }`` (POV-Ray's row-vector form)."""
        m = self.scene_from_world
        entries = [m[r, c] for c in range(3) for r in range(3)] + [0.0, 0.0, 0.0]
        return (
            f"#declare {TRANSFORM_NAME} = transform {{ matrix <" + ", ".join(repr(float(x)) for x in entries) + "> }\n"
        )


# --- reading [scene] ---------------------------------------------------------------------


def read_scene(table: Table, scenario_path: Path) -> SceneSpec:
    """``[scene]`` with ``file = ...``: validated, features in world coordinates.

    ``params`` of the returned spec (plain data): ``file`` (absolute), ``sha256`` of it,
    ``include_paths`` (absolute), ``metres_per_unit``, ``up``, ``handedness`` (``"left"`` /
    ``"right"``) and ``handedness_from`` (where it was read), ``assumed_gamma`` (a number
    or ``"off"``), ``sandbox`` (the limits),
    ``camera`` (the scene camera's literal ``location`` / ``look_at`` or None, and why not).
    """
    table.expect(
        (
            "file",
            "include_paths",
            "metres_per_unit",
            "up",
            "assumed_gamma",
            "marker_radius",
            "features",
            "sandbox",
            "objects",
            "feature_count",
            "seed",
            "hues",
            "allow_system_paths",
            "handedness",
            "view_dependent",
            "dense",
        ),
        required=("file", "metres_per_unit", "up"),
    )
    base = Path(scenario_path).parent
    file = _existing(table, "file", table.string("file"), base, folder=False)
    include_paths = table.raw("include_paths", [])
    if not isinstance(include_paths, list) or not all(isinstance(p, str) for p in include_paths):
        table.fail("include_paths", f"expected an array of folder names, got {include_paths!r}")
    includes = [str(_existing(table, f"include_paths[{n}]", p, base, folder=True)) for n, p in enumerate(include_paths)]
    _check_readable_folders(table, file.parent, includes, table.boolean("allow_system_paths", False))
    mpu = table.number("metres_per_unit", lo=0.0, lo_open=True)
    up = table.string("up", choices=tuple(UP_AXES))
    radius = table.number("marker_radius", 0.03 / mpu, lo=0.0, lo_open=True)
    try:
        data = file.read_bytes()
    except OSError as error:
        table.fail("file", f"cannot read {file}: {error.strerror or error}")
    text = data.decode("utf-8", errors="replace")
    if table.has("handedness"):
        handedness, handedness_from = table.string("handedness", choices=tuple(HANDEDNESS_DET)), "stated"
    else:
        handedness, handedness_from = scene_handedness(text)
        if handedness is None:
            table.fail(
                "handedness",
                f'missing, and {handedness_from}: give handedness = "left" (POV-Ray\'s default camera, '
                '(up x direction) . right > 0) or "right" (< 0), the one of the camera the scene is rendered with',
            )
    frame = SceneFrame(mpu, up, handedness)
    if table.has("assumed_gamma"):
        gamma = table.raw("assumed_gamma")
        if gamma != "off":
            gamma = table.number("assumed_gamma", lo=0.0, lo_open=True)
    else:
        gamma, problem = scene_gamma(text)
        if problem:
            table.fail(
                "assumed_gamma",
                f"missing, and {problem}: give the assumed_gamma in effect (a number, "
                'or "off" for a #version < 3.7 scene without one)',
            )
    objects = _objects(table)
    view_dependent = table.raw("view_dependent", [])
    if not isinstance(view_dependent, list) or not all(n in objects for n in view_dependent):
        table.fail(
            "view_dependent",
            f"expected an array of names listed in objects (surfaces whose colour depends on the view), "
            f"got {view_dependent!r}",
        )
    placement = _placement(table, objects, radius * mpu)
    features = () if placement else _features(table, frame, radius)
    named_hues = [] if placement else [int(item["id"]) for item in table.raw("features") if "hue" in item]
    # the default: chosen from the scene wherever a feature's hue is left open (all named: nothing to choose)
    left_open = placement is not None or len(named_hues) < len(features)
    auto_hues = table.raw("hues", AUTO_HUES if left_open else None) == AUTO_HUES
    dense = table.boolean("dense", True)
    sandbox = table.table("sandbox", {})
    sandbox.expect(tuple(SANDBOX_DEFAULTS))
    limits = {
        "wall_seconds": sandbox.number("wall_seconds", lo=0.0, lo_open=True) if sandbox.has("wall_seconds") else None,
        "cpu_seconds": sandbox.number("cpu_seconds", SANDBOX_DEFAULTS["cpu_seconds"], lo=1.0),
        "memory_mib": sandbox.integer("memory_mib", SANDBOX_DEFAULTS["memory_mib"], lo=256),
    }
    sandbox.done()
    table.done()
    params = {
        "file": str(file),
        "sha256": hashlib.sha256(data).hexdigest(),
        "include_paths": includes,
        "metres_per_unit": mpu,
        "up": up,
        "handedness": handedness,
        "handedness_from": handedness_from,
        "assumed_gamma": gamma,
        "sandbox": limits,
        "camera": scene_camera(text),
        "objects": objects,
        "view_dependent": list(view_dependent),
        "dense": dense,
        "placement": placement,
        "hue_choice": AUTO_HUES if auto_hues else "fixed",
        "named_hues": named_hues,
    }
    return SceneSpec(
        generator=GENERATOR,
        seed=placement["seed"] if placement else 0,
        params=MappingProxyType(params),
        features=features,
    )


def _objects(table: Table) -> list[str]:
    """``objects``: the SDL identifiers of the scene's own objects that ``trace()`` may use."""
    names = table.raw("objects", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        table.fail("objects", f"expected an array of the names the scene file #declares its objects by, got {names!r}")
    for n, name in enumerate(names):
        if not IDENTIFIER.fullmatch(name):
            table.fail(
                f"objects[{n}]", f"expected a POV-Ray identifier (a letter, then letters, digits or _), got {name!r}"
            )
        if name.startswith(RESERVED_PREFIXES):
            table.fail(
                f"objects[{n}]", f"{name!r}: names starting with {' or '.join(RESERVED_PREFIXES)} are the project's own"
            )
        if name in names[:n]:
            table.fail(f"objects[{n}]", f"{name!r} is listed twice")
    return list(names)


def _placement(table: Table, objects: list[str], radius_m: float) -> dict | None:
    """``feature_count`` (and ``seed``): features to place on the visible surfaces of the scene's objects."""
    if not table.has("feature_count"):
        for key in ("seed", "hues"):
            if table.has(key) and not (key == "hues" and table.raw(key) in (AUTO_HUES, PALETTE_HUES)):
                table.fail(
                    key,
                    "only with feature_count (automatic placement)"
                    + (
                        f', or "{AUTO_HUES}" (hues chosen from a marker-free render, the default) or '
                        f'"{PALETTE_HUES}" (the palette\'s, in its order)'
                        if key == "hues"
                        else ""
                    ),
                )
        if not table.has("features"):
            table.fail(
                "features",
                "missing: give [[scene.features]], or feature_count (features placed on the "
                "visible surfaces of the scene's objects)",
            )
        return None
    if table.has("features"):
        table.fail("features", "expected either [[scene.features]] or feature_count, not both")
    count = table.integer("feature_count", lo=1, hi=len(HUES))
    hues = table.raw("hues", AUTO_HUES)
    if hues in (AUTO_HUES, PALETTE_HUES):  # auto: chosen by render from a marker-free render (render/hue_choice.py)
        hues = list(HUES)
    if not isinstance(hues, list) or len(hues) < count:
        table.fail(
            "hues",
            f'expected an array of at least feature_count = {count} palette hues (or "{AUTO_HUES}", the default, '
            f'or "{PALETTE_HUES}"), got {hues!r}',
        )
    for n, hue in enumerate(hues):
        if check_number(hue, table, f"hues[{n}]") not in HUES:
            table.fail(
                f"hues[{n}]", f"expected one of the palette's hues {sorted(HUES)} (degrees), each once, got {hue!r}"
            )
        if hue in hues[:n]:
            table.fail(
                f"hues[{n}]",
                f"hue {hue:g} is hues[{hues.index(hue)}] too: features {hues.index(hue) + 1} and {n + 1} would have "
                "one colour (each needs a palette hue of its own)",
            )
    return {
        "count": count,
        "radius_m": radius_m,
        "seed": table.integer("seed", 0, lo=0),
        "hues": [float(h) for h in hues[:count]],
    }


def _existing(table: Table, key: str, name: str, base: Path, folder: bool) -> Path:
    path = Path(name).expanduser()
    path = (path if path.is_absolute() else base / path).resolve()
    kind = "folder" if folder else "file"
    if not path.exists():
        table.fail(
            key,
            f"no such {kind}: {path}"
            + (
                " (the example scenes: apt-get install povray-examples, or make setup)"
                if "/doc/povray/examples" in str(path)
                else ""
            ),
        )
    if path.is_dir() != folder:
        table.fail(key, f"expected a {kind}, got {'a folder' if path.is_dir() else 'a file'}: {path}")
    if '"' in str(path):  # it goes into `#include "..."` and POV-Ray's `+L...`
        table.fail(key, f"expected a path without double quotes, got {str(path)!r}")
    return path


#: Folders a scene may never be given to read whole (nor anything that holds them): their
#: contents are the machine's and the user's, not the scene's.
SYSTEM_FOLDERS = (
    "/bin", "/boot", "/dev", "/etc", "/home", "/lib", "/lib32", "/lib64", "/libx32", "/media", "/mnt",
    "/opt", "/proc", "/root", "/run", "/sbin", "/srv", "/sys", "/tmp", "/usr", "/var",
)  # fmt: skip
#: System folders whose every subfolder is refused too (configuration, kernel and run-time state).
SYSTEM_TREES = ("/boot", "/dev", "/etc", "/proc", "/run", "/sys", "/var")


def system_path_problem(folder: Path, home: Path | None = None) -> str | None:
    """Why the sandbox must not let a scene read ``folder`` (resolved), or None when it may.

    Refused: the root folder; the home folder and every folder that holds it; a top-level
    system folder (:data:`SYSTEM_FOLDERS`); anything inside :data:`SYSTEM_TREES`; a hidden
    folder of the home folder (``~/.ssh``, ``~/.config``, ...) and what is inside it.

    >>> system_path_problem(Path("/"), home=Path("/home/ann"))
    'the root folder'
    >>> system_path_problem(Path("/home"), home=Path("/home/ann"))
    'a folder that holds the home folder /home/ann'
    >>> system_path_problem(Path("/home/ann/.ssh/keys"), home=Path("/home/ann"))
    'a hidden folder of the home folder (.ssh)'
    >>> system_path_problem(Path("/home/ann/scenes"), home=Path("/home/ann")) is None
    True
    """
    folder = Path(os.path.realpath(folder))
    home = Path(os.path.realpath(Path.home() if home is None else home))
    if folder == Path(folder.anchor):
        return "the root folder"
    if folder == home:
        return "the home folder"
    if folder in home.parents:
        return f"a folder that holds the home folder {home}"
    if str(folder) in SYSTEM_FOLDERS:
        return "a system folder"
    for tree in SYSTEM_TREES:
        if Path(tree) in folder.parents:
            return f"inside the system folder {tree}"
    if home in folder.parents:
        hidden = [part for part in folder.relative_to(home).parts if part.startswith(".")]
        if hidden:
            return f"a hidden folder of the home folder ({hidden[0]})"
    return None


def _check_readable_folders(table: Table, scene_folder: Path, includes: list[str], allowed: bool) -> None:
    """Refuse a scene folder or include path that would let the sandbox expose the machine.

    The sandbox binds the scene's folder and its ``include_paths`` read-only, whole: one of
    them being ``/``, ``/etc`` or the home folder would show the scene every file there.
    ``allow_system_paths = true`` accepts them, with a warning line.
    """
    for key, folder in [("file", scene_folder)] + [(f"include_paths[{n}]", Path(p)) for n, p in enumerate(includes)]:
        problem = system_path_problem(folder)
        if problem is None:
            continue
        said = f"{folder} is {problem}: the sandbox would let the scene read every file in it"
        if not allowed:
            table.fail(
                key,
                f"{said}"
                + (" (put the scene file in a folder of its own" if key == "file" else " (name the folder")
                + " that holds what it needs, or set allow_system_paths = true to accept this)",
            )
        logger.warning("%s: %s: %s (allow_system_paths = true)", table.source, table.where(key), said)


def _features(table: Table, frame: SceneFrame, radius: float) -> tuple[Feature, ...]:
    items = table.raw("features")
    if not isinstance(items, list) or not items:
        table.fail("features", f"expected an array of feature tables, got {items!r}")
    if len(items) > len(HUES):
        table.fail("features", f"expected at most {len(HUES)} features (one palette hue each), got {len(items)}")
    features, ids, hues = [], set(), {}  # hues: hue -> the feature that has it, "feature 1 (f1)"
    # the hues named (a hue that is no number is refused below, by its field: not hashed here)
    named = {item["hue"] for item in items if isinstance(item, dict) and isinstance(item.get("hue"), (int, float))}
    for n, item in enumerate(items):
        ft = Table(item, table.source, table.where(f"features[{n}]"))
        ft.expect(("id", "name", "position", "radius", "hue"), required=("id", "position"))
        fid = ft.integer("id", lo=1)
        if fid in ids:
            ft.fail("id", f"duplicate feature id {fid}")
        ids.add(fid)
        if ft.has("hue"):
            hue = check_number(ft.raw("hue"), ft, "hue")
            if hue not in HUES:
                ft.fail("hue", f"expected one of the palette's hues {sorted(HUES)} (degrees), got {hue!r}")
        else:
            hue = next((h for h in HUES if h not in hues and h not in named), None)
            hue = next(h for h in HUES if h not in hues) if hue is None else hue
        name = ft.string("name", f"f{fid}")
        if hue in hues:  # only two named hues can meet: a feature without one skips the named ones
            ft.fail(
                "hue",
                f"hue {hue:g} is named by {hues[hue]} and by feature {fid} ({name}): each feature needs a hue "
                "of its own (detection tells markers apart by hue)",
            )
        hues[hue] = f"feature {fid} ({name})"
        entry = next(m for m in PALETTE if m.hue == hue)
        r = ft.number("radius", radius, lo=0.0, lo_open=True)
        position = frame.to_world(ft.numbers("position", 3))
        features.append(
            Feature(
                id=fid,
                name=name,
                position=read_only(position),
                marker=Marker(radius=r * frame.metres_per_unit, rgb=entry.rgb, srgb8=entry.srgb8, hue=entry.hue),
            )
        )
        ft.done()
    return tuple(features)


def marker_pigment(rgb, gamma) -> tuple[float, float, float]:
    """The pigment that POV-Ray stores as ``srgb(rgb)`` on an emissive marker under ``assumed_gamma``."""
    if gamma == "off":
        return tuple(float(c) for c in srgb_from_linear(rgb))
    return tuple(float(c) ** (1.0 / float(gamma)) for c in rgb)


# --- the driver text ------------------------------------------------------------------------


def scene_text(scene: SceneSpec, marker_text) -> str:
    """The driver: the user's file, then the markers in the scene's frame; no camera.

    ``marker_text(feature)`` writes one marker in world coordinates (:func:`scenes.text.marker_sdl`);
    it gets each feature with the pigment of :func:`marker_pigment` as its colour. The markers
    are named objects (``Feature_<id>``); the text ends with the object table of ``trace()``
    in the world frame (:func:`object_table_text`): every object the scene instantiates, the
    declared ``objects`` (ids only) and the markers.
    """
    p = scene.params
    frame = SceneFrame.of(p)
    coloured = [
        replace(f, marker=replace(f.marker, rgb=marker_pigment(f.marker.rgb, p["assumed_gamma"])))
        for f in scene.features
    ]
    head = (
        f"// A POV-Ray scene the project did not write (scenes/external.py), rendered in the sandbox.\n"
        f"// file: {p['file']}\n// sha256: {p['sha256']}\n"
        + "".join(
            f"// include: {path}\n// sha256: {digest}\n"
            for path, digest in include_hashes(p["file"], read_folders(scene))
        )
        + f"// frame: up = {p['up']}, handedness = {p.get('handedness')} ({p.get('handedness_from')}), "
        f"metres_per_unit = {p['metres_per_unit']!r}; "
        f"markers for assumed_gamma {p['assumed_gamma']}\n"
        "#declare Pushbroom_start_version = version;\n"
        f'#include "{p["file"]}"\n'
        "#declare Pushbroom_version = version;\n#version 3.7;\n" + frame.sdl()
    )
    tail = (
        "#version Pushbroom_version;\n"
        "// render/ appends the project's camera here: POV-Ray uses the last camera, not the scene's own.\n"
    )
    checks = "".join(
        f'#ifndef ({name}) #error "{p["file"]} declares no {name} (scenario: [scene] objects)" #end\n'
        for name in p.get("objects") or ()
    )
    declared = "".join(f"#declare {_marker_name(f)} = {marker_text(f)}\n" for f in coloured)
    instances = "".join(f"  object {{ {_marker_name(f)} }}\n" for f in coloured)
    placed = ("union {\n" + instances + f"  transform {{ {TRANSFORM_NAME} }}\n}}\n") if coloured else ""
    return (
        head
        + checks
        + "// feature markers, declared in the world frame, placed in the scene's\n"
        + declared
        + placed
        + object_table_text(scene)
        + tail
    )


def _marker_name(feature) -> str:
    return f"Feature_{int(feature.id)}"


#: Declared only in the parses of ``trace()`` (render/dense_trace.py): the renders skip the copy.
TRACING_NAME = "Pushbroom_tracing"


#: Where POV-Ray's own include files are (for the materials of a scene: ``T_Brass_3B``, ...).
POVRAY_INCLUDE_FOLDERS = tuple(sorted(str(p) for p in Path("/usr/share").glob("povray-*/include"))) + (
    "/usr/local/share/povray-3.7/include",
)


def _objects_of(file: str, sha256: str, folders: tuple[str, ...]):
    """``(objects_text(...), declarations, lights)`` of a scene file, cached by its content.

    The key is the content the answer is read from: the file's ``sha256``, the folders its
    ``#include``\\ s are looked up in, and the hashes of the scene's own include files found
    there (:func:`include_hashes`, the same as the driver text's, so of every cache key built
    from it): an include edited, added or removed within one process is read again (#22).
    """
    return _objects_of_content(file, sha256, folders, include_hashes(file, folders))


@functools.lru_cache(maxsize=16)
def _objects_of_content(file: str, sha256: str, folders: tuple[str, ...], includes: tuple):
    """:func:`_objects_of` for the key ``(file, sha256, folders, include_hashes)``; ``includes`` only keys it."""
    del includes  # part of the key only: what is read below is what it hashes
    from .external_sdl import _INCLUDE, declarations, objects_text, scene_lights

    try:
        text = Path(file).read_text(errors="replace")
    except OSError as error:
        raise ValueError(f"{file}: cannot read: {error.strerror or error}") from None
    roots = [Path(f) for f in folders]

    def find(name: str, also=()):
        for folder in [*roots, *also]:
            path = (Path(folder) / name).resolve()
            if path.is_file() and (also or any(f == path.parent or f in path.parents for f in roots)):
                try:
                    return path.read_text(errors="replace")
                except OSError:
                    return None
        return None

    texts, queue, seen = [], [text], set()
    while queue and len(texts) < 64:  # the file and what it includes, for the identifiers of its materials
        body = queue.pop(0)
        texts.append(body)
        for name in _INCLUDE.findall(body):
            if name not in seen:
                seen.add(name)
                included = find(name, POVRAY_INCLUDE_FOLDERS)
                if included is not None:
                    queue.append(included)
    return objects_text(text, find), declarations(texts[1:] + texts[:1]), scene_lights(text)


def _scene_parts(scene: SceneSpec):
    """``(copy, left out, parts)`` of the scene file (:func:`scenes.external_sdl.objects_text`)."""
    p = scene.params
    return _objects_of(p["file"], p["sha256"], tuple(str(f) for f in read_folders(scene)))[0]


def scene_light_positions(scene: SceneSpec) -> tuple[np.ndarray | None, str | None]:
    """The scene file's light positions in the world frame ``(N, 3)``, or ``(None, why not)``."""
    p = scene.params
    lights, problem = _objects_of(p["file"], p["sha256"], tuple(str(f) for f in read_folders(scene)))[2]
    if lights is None:
        return None, problem
    return SceneFrame.of(p).to_world(np.array(lights, dtype=np.float64).reshape(-1, 3)), None


def scene_objects(scene: SceneSpec) -> list[tuple[str, str, bool, str | None, str | None]]:
    """``(identifier, description, glossy, view_dependent, found)`` of the table's scene objects, in order.

    Ids ``-1, -2, ...`` (scenes.text). The declared ``objects`` first (they only name ids:
    :func:`object_table_text`), then the parts of the scene file (``Pushbroom_part_<k>``, one
    per top-level object statement: :func:`scenes.external_sdl.objects_text`).

    **Materials** (:func:`scenes.external_sdl.materials`: the object's SDL and the identifiers
    it uses, in the file and its includes, POV-Ray's own too). ``found`` names the
    view-dependent terms read there (``"reflection (Floor_Texture)"``), or None. ``glossy``: it
    has a highlight (``specular``, ``phong``) and the scene's lights can be read, so dense check
    3 leaves out the pixels near a possible highlight, as for the project's scenes (exact:
    geometry). ``view_dependent``: why check 3 leaves out all its pixels, or None; only what
    ``[scene] view_dependent`` states. What the SDL shows is not exact per pixel (a part is a
    whole statement; a picture in a metal frame is one object), so it is reported, not used.
    """
    from .external_sdl import PART_NAME, materials

    p = scene.params
    if not p.get("dense", True):
        return []
    name = Path(p["file"]).name
    (_, _, parts), table, (lights, light_problem) = _objects_of(
        p["file"], p["sha256"], tuple(str(f) for f in read_folders(scene))
    )
    stated = set(p.get("view_dependent") or ())

    def judged(identifier: str, text: str):
        terms = materials(text, table)
        found = ", ".join(f"{t} ({terms[t]})" for t in ("reflection", "refraction", "specular", "phong") if t in terms)
        highlight = any(t in terms for t in ("specular", "phong"))
        if highlight and lights is None:
            found += f"; {light_problem}, so highlights cannot be placed"
        view = "stated in [scene] view_dependent" if identifier in stated else None
        return highlight and lights is not None, view, found or None

    out = []
    for declared in p.get("objects") or ():
        out.append((declared, f"{declared} of {name}", *judged(declared, table.get(declared, ""))))
    for k, label, text in parts:
        out.append((PART_NAME.format(k), f"{label} of {name}", *judged(PART_NAME.format(k), text)))
    return out


def object_table_text(scene: SceneSpec) -> str:
    r"""The object table of ``trace()`` (as ``scenes.text.object_table_text``), every object in the world frame.

    **What is traced is what is rendered**: a copy of the scene file, parsed after the file
    itself under the ``#version`` the file started with, in which every top-level object
    statement is a part ``Pushbroom_part_<k>`` and camera, global settings and atmosphere are
    blanked (:func:`scenes.external_sdl.objects_text`; its own ``#include``\ s likewise):
    every object the scene instantiates, where it places it, one object id per statement.
    ``Pushbroom_scene``, which the dense trace and the automatic features trace, is the union
    of the parts and the markers. The declared ``objects`` are in the table (first) only to
    name ids: a hit is given a declared object's id where that object's own trace is the
    scene's hit (``render/dense_trace.py``), and a declared object that its own trace shows
    nearer than the scene's surface is refused by name. Every member is in the world frame
    (``object { Name transform { Pushbroom_world_from_scene } }``: ``trace()``,
    ``min_extent`` and ``max_extent`` answer in world metres, ``+Y`` down). The copy is parsed
    only where ``Pushbroom_tracing`` is declared (the trace parses), so a render parses the
    scene once. Declarations only: nothing is added to the image.
    """
    from .external_sdl import PART_NAME

    p = scene.params
    if not p.get("dense", True):
        return ""  # [scene] dense = false: markers only
    copy, left_out, parts = _scene_parts(scene)
    if not parts:
        raise ValueError(f"{p['file']}: no top-level object statement found: nothing to trace")
    computed = [entry for entry in left_out if entry.startswith(COMPUTED_INCLUDE)]
    if computed:  # its objects would be rendered and not traced: dense truth silently wrong
        raise ValueError(
            f"{p['file']}: {computed[0]}: the copy that is traced cannot read it, so its objects would be "
            "rendered but not traced: write the file name as a literal string (dense truth, automatic features "
            "and the preview trace every object; a markers-only render takes it: [scene] dense = false)"
        )
    table = scene_objects(scene)
    members = [f"object {{ {entry[0]} transform {{ {WORLD_TRANSFORM_NAME} }} }}" for entry in table]
    members += [_marker_name(f) for f in scene.features]
    ids = [str(-(n + 1)) for n in range(len(table))] + [str(int(f.id)) for f in scene.features]
    count, declared = len(members), len(table) - len(parts)
    traced = list(range(declared, count))  # the parts, the markers
    empty = "".join(
        f"#ifndef ({PART_NAME.format(k)}) #declare {PART_NAME.format(k)} = union {{ }} #end\n" for k, _, _ in parts
    )
    return (
        "// named objects for trace() (render/dense.py), in the world frame; ids: docs/scenes.md\n"
        f"#ifdef ({TRACING_NAME})\n"
        f"// the objects of {p['file']}, one part per statement (scenes/external_sdl.py: objects_text), "
        "left out: " + (", ".join(left_out) or "nothing") + "\n#version Pushbroom_start_version;\n"
        f"{copy}\n"
        "#version 3.7;\n// parts in branches not taken: empty\n"
        f"{empty}"
        f"#declare {WORLD_TRANSFORM_NAME} = transform {{ {TRANSFORM_NAME} inverse }}\n"
        f"#declare Pushbroom_object_count = {count};\n"
        f"#declare Pushbroom_objects = array[{count}] {{\n  " + ",\n  ".join(members) + " }\n"
        f"#declare Pushbroom_object_ids = array[{count}] {{ {', '.join(ids)} }}\n"
        + (
            "#declare Pushbroom_declared = union { "
            + " ".join(f"object {{ Pushbroom_objects[{n}] }}" for n in range(declared))
            + " }\n"
            if declared
            else ""
        )
        + "#declare Pushbroom_scene = union { "
        + " ".join(f"object {{ Pushbroom_objects[{n}] }}" for n in traced)
        + " }\n#end\n"
    )


def include_hashes(file: str | Path, folders) -> tuple[tuple[str, str], ...]:
    """``((path, sha256), ...)``, in path order, of the files ``file`` ``#include``\\ s from ``folders``, and theirs.

    An ``#include "name"`` is looked up in ``folders`` in order, as POV-Ray's ``+L`` paths (the
    render's and the sandbox's: the scene's folder, then its include paths); one that is not in
    them (POV-Ray's own include folder: ``colors.inc``, which does not change) or cannot be read
    is left out. Part of the driver text (:func:`scene_text`), so of every key made from it: the
    render's up-to-date check (``scene.sha256``), the dense truth's key, the placement's and the
    hue probe's, and an edited include file is rendered again (#22).
    """
    from .external_sdl import _INCLUDE

    roots = [Path(os.path.realpath(f)) for f in folders]
    found: dict[str, str] = {}
    pending = [Path(file)]
    while pending:
        text = _read_or_none(pending.pop())
        for name in _INCLUDE.findall(text or ""):
            path = next((Path(os.path.realpath(f / name)) for f in roots if (f / name).is_file()), None)
            if path is None or str(path) in found or not any(r in path.parents for r in roots):
                continue
            data = _read_or_none(path, binary=True)
            if data is not None:
                found[str(path)] = hashlib.sha256(data).hexdigest()
                pending.append(path)
    return tuple(sorted(found.items()))


def _read_or_none(path: Path, binary: bool = False):
    try:
        return path.read_bytes() if binary else path.read_text(errors="replace")
    except OSError:
        return None


def read_folders(scene: SceneSpec) -> tuple[Path, ...]:
    """The folders a render of ``scene`` may read: the file's folder, then its include paths."""
    p = scene.params
    return tuple(dict.fromkeys([Path(p["file"]).parent] + [Path(f) for f in p["include_paths"]]))
