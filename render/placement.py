"""Automatic features of a scene file (``[scene] feature_count``): placed on the traced surfaces, by render.

The scenario loader reads the placement's table but traces nothing (loading a scenario never
starts POV-Ray); :func:`place` is the first step of a render of such a scenario. It traces
about 600 pixel-centre rays of cam1 on the declared objects with POV-Ray's ``trace()``, in
the scene's sandbox (:func:`render.dense_trace.trace_rays`), and chooses the features on the
visible surfaces with :func:`scenes.visibility.place_on_surfaces` (seeded, pure NumPy), at
the file's own size, then checks both cameras see them as the loader checks declared
features. The result depends only on the scene file, the scenario and POV-Ray, and is
recorded in the sidecars with the features (docs/scenes.md, "Automatic features").
"""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np

import scenes
from core.fields import Table
from scenes import external
from scenes.visibility import check_visibility, place_on_surfaces

from . import dense, dense_trace, povray, sandbox

#: Concurrent POV-Ray processes of the placement's trace when ``--jobs`` is not given.
TRACE_JOBS = 2

#: Placements already traced in this process: key -> features (a run renders a scenario more than once).
_PLACED: dict[str, tuple] = {}


def pending(scenario: scenes.Scenario) -> bool:
    """Whether ``scenario``'s features are still to be placed (a scene file with ``feature_count``)."""
    scene = scenario.scene
    return scene.generator == external.GENERATOR and bool(scene.params.get("placement")) and not scene.features


def place(scenario: scenes.Scenario, out=None, unsafe: bool = False, jobs: int | None = None) -> scenes.Scenario:
    """``scenario`` with its automatic features placed (itself when it has none to place), then
    their hues chosen where the scene asks for it (``hues = "auto"``: :func:`render.hue_choice.apply`,
    kept in ``out``'s scenario folder when ``out`` is given; its probe render without the sandbox
    when ``unsafe``, as ``--unsafe-no-sandbox`` asks; the placement's trace always needs the sandbox).
    ``jobs``: concurrent POV-Ray processes of the placement's trace and of the hue probe's
    renders (``--jobs``, as the render's; None: :data:`TRACE_JOBS` for the trace, the mode's
    default for the probe). Neither changes what is placed or chosen (docs/scenes.md).

    A caller that passes ``out`` holds that scenario folder's lock (:mod:`render.locks`), as
    :func:`render.pipeline.render_scenario` and ``render --preview`` do: ``hues.json`` is
    written there.

    Raises ``scenes.ScenarioError`` naming the scenario file and ``scene.feature_count`` (no
    sandbox on this machine) or ``scene.objects`` (the trace failed), or a camera's
    ``not_seen`` that does not fit the placed features.
    """
    from . import hue_choice
    from .folders import scenario_folder

    folder = None if out is None else scenario_folder(out, scenario)
    if not pending(scenario):
        return hue_choice.apply(scenario, folder, unsafe, jobs)
    source = str(scenario.path)
    size = (int(scenario.width), int(scenario.cameras[0].height))
    own = scenario if tuple(scenario.own_size or size) == size else scenes.load_scenario(scenario.path)
    cameras = own.cameras  # features are placed and checked at the file's own size
    scene = scenario.scene
    table = Table({}, source, "scene")
    text = external.scene_text(replace(scene, features=()), lambda feature: "")
    poses = [
        np.concatenate([*(a.ravel() for a in c.frames(np.arange(c.width, dtype=np.float64))), [c.f, c.p_v, c.height]])
        for c in cameras
    ]  # what the placement depends on
    key = hashlib.sha256(
        text.encode() + repr(sorted(scene.params["placement"].items())).encode() + b"".join(x.tobytes() for x in poses)
    ).hexdigest()
    if key not in _PLACED:
        executable = povray.find_povray()
        try:
            box = sandbox.for_scene(scene, source, executable)
        except sandbox.SandboxUnavailable as error:
            table.fail("feature_count", f"cannot trace the scene to place the features: {error}")

        def trace(origins, directions):
            return dense_trace.trace_rays(
                text, origins, directions, executable=executable, box=box, jobs=jobs or TRACE_JOBS
            )

        try:
            _PLACED[key] = place_on_surfaces(scene, scene.params["placement"], cameras, trace, table)
        except (povray.PovrayError, dense.DenseError) as error:  # the scratch folder is gone: one line
            table.fail(
                "objects",
                "tracing the declared objects failed: "
                + (error.one_line() if isinstance(error, povray.PovrayError) else str(error)),
            )
    placed = replace(scene, features=_PLACED[key])
    cams = Table({}, source, "cameras")
    for name, camera in zip(scenario.CAMERA_NAMES, cameras, strict=True):
        check_visibility(placed, camera, name, scenario.not_seen.get(name, ()), (), cams)
    return hue_choice.apply(replace(scenario, scene=placed), folder, unsafe, jobs)
