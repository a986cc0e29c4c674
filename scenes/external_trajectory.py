"""Trajectories from a scene file's own camera (``class = "around_scene_camera"``, docs/scenes.md).

:func:`expand_trajectory` turns such a table into a plain ``LinearPushbroom`` or
``General6DOF`` table starting from the scene camera's ``location`` and ``look_at`` (literal
vectors parsed from the scene's text, :func:`scenes.external_sdl.scene_camera`, or given in
the table), in the world frame; :func:`expand_trajectories` does it for every camera of a scenario.
"""

from __future__ import annotations

import math

import numpy as np

from core.fields import Table, check_numbers

from .external import SceneFrame
from .spec import SceneSpec

# --- trajectories from the scene's camera ---------------------------------------------------

#: ``class`` of a trajectory table that starts from the scene's camera.
AROUND_SCENE_CAMERA = "around_scene_camera"
_AROUND_KEYS = ("class", "motion", "travel", "look", "tilt", "location", "look_at", "amplitude", "period", "phase")


def expand_trajectory(raw, scene: SceneSpec, source: str, prefix: str):
    """An ``around_scene_camera`` table as the plain trajectory table it stands for; others as given.

    Keys: ``motion`` (``"linear"``, default, or ``"6dof"``), ``travel`` (metres the centre
    moves along the scene camera's horizontal right axis, centred on its ``location``),
    ``look`` and ``tilt`` (radians added to the heading ``phi`` and the pitch ``theta`` of
    the scene camera's view direction; default 0), ``location`` / ``look_at`` (scene
    units; default: the scene's camera), and for ``"6dof"`` ``amplitude``, ``period``,
    ``phase`` as in ``General6DOF``. ``linear`` gives ``LinearPushbroom``, ``6dof``
    ``General6DOF`` (``psi`` = 0 in the offset, so the view plane starts vertical).
    """
    if not isinstance(raw, dict) or raw.get("class") != AROUND_SCENE_CAMERA:
        return raw
    table = Table(raw, source, prefix)
    table.expect(_AROUND_KEYS, required=("travel",))
    table.string("class")
    motion = table.string("motion", "linear", choices=("linear", "6dof"))
    travel = table.number("travel", lo=0.0, lo_open=True)
    look, tilt = table.number("look", 0.0), table.number("tilt", 0.0)
    camera = scene.params["camera"]
    points = {}
    for key in ("location", "look_at"):
        if table.has(key):
            points[key] = np.array(check_numbers(table.raw(key), table, key, 3))
        elif camera[key] is not None:
            points[key] = np.array(camera[key])
        else:
            table.fail(key, f"missing: {camera['problem']}; give {key} = [x, y, z] in scene units")
    frame = SceneFrame.of(scene.params)
    centre = frame.to_world(points["location"])
    direction = frame.to_world(points["look_at"]) - centre
    if not np.linalg.norm(direction) > 0:
        table.fail("look_at", "expected a point other than location")
    direction /= np.linalg.norm(direction)
    # Eq. 20 with psi = 0: k = (cos theta sin phi, -sin theta, cos theta cos phi).
    phi = math.atan2(direction[0], direction[2])
    theta = math.atan2(-direction[1], math.hypot(direction[0], direction[2]))
    right = np.array([math.cos(phi), 0.0, -math.sin(phi)])  # Eq. 18 with psi = 0: i
    origin = centre - 0.5 * travel * right
    velocity = travel * right
    if motion == "linear":
        for key in ("amplitude", "period", "phase"):
            if table.has(key):
                table.fail(key, 'only with motion = "6dof"')
        table.done()
        return {
            "class": "LinearPushbroom",
            "velocity": velocity.tolist(),
            "origin": origin.tolist(),
            "theta": theta + tilt,
            "phi": phi + look,
            "psi": 0.0,
        }
    spec = {
        "class": "General6DOF",
        "offset": [theta + tilt, phi + look, 0.0, *origin.tolist()],
        "rate": [0.0, 0.0, 0.0, *velocity.tolist()],
    }
    for key in ("amplitude", "period", "phase"):
        if table.has(key):
            spec[key] = table.raw(key)  # checked by the General6DOF reader, which names the field
    table.done()
    return spec


def expand_trajectories(cams: Table, scene: SceneSpec) -> None:
    """Replace every camera's ``around_scene_camera`` trajectory table in ``cams.data`` by its plain table."""
    for name, camera in cams.data.items():
        if isinstance(camera, dict) and "trajectory" in camera:
            camera["trajectory"] = expand_trajectory(
                camera["trajectory"], scene, cams.source, cams.where(f"{name}.trajectory")
            )


# --- framing suggested from the scene's camera (#22) -----------------------------------------


def suggest_framing(scene: SceneSpec, height: int, aspect: float = 4.0 / 3.0) -> dict:
    """``f``, ``travel`` and ``width`` that frame what the scene file's own camera shows, or why not.

    For a camera of ``height`` rows: ``f = height / (2 tan(v / 2))`` gives the scene camera's
    vertical field of view ``v``; ``travel = 2 D tan(h / 2)`` (metres, ``D`` the distance from
    its ``location`` to its ``look_at``) sweeps the width its horizontal field of view ``h``
    covers at ``look_at``; ``width = travel f / D`` columns (``= aspect x height``) samples that
    sweep as finely as a row does at ``D``. ``h`` and ``v`` come from the literal camera
    (:func:`scenes.external_sdl.scene_view`; ``aspect``: the width / height the author rendered,
    for ``right x*image_width/image_height``). Returns ``{"f", "travel", "width", "distance_m",
    "horizontal_deg", "vertical_deg", "problem"}`` (the numbers None when ``problem``).
    """
    from pathlib import Path

    from .external_sdl import scene_view

    params = scene.params
    text = Path(params["file"]).read_text(errors="replace")
    view = scene_view(text, aspect)
    camera = params["camera"]
    empty = {"f": None, "travel": None, "width": None, "distance_m": None, "horizontal_deg": None, "vertical_deg": None}
    if view["problem"]:
        return {**empty, "problem": view["problem"]}
    if camera["location"] is None or camera["look_at"] is None:
        return {**empty, "problem": camera["problem"]}
    frame = SceneFrame.of(params)
    distance = float(np.linalg.norm(frame.to_world(camera["look_at"]) - frame.to_world(camera["location"])))
    f = height / (2 * math.tan(view["vertical"] / 2))
    travel = 2 * distance * math.tan(view["horizontal"] / 2)
    return {
        "f": round(f, 1),
        "travel": round(travel, 3),
        "width": int(round(travel * f / distance)),
        "distance_m": round(distance, 3),
        "horizontal_deg": round(math.degrees(view["horizontal"]), 2),
        "vertical_deg": round(math.degrees(view["vertical"]), 2),
        "problem": None,
    }
