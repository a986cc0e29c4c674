"""Scenario files and POV-Ray scene text for the pushbroom stereo renders.

A scenario (``scenes/scenarios/*.toml``, format in ``docs/scenes.md``) names a generated
scene with its feature points, the two pushbroom cameras of a stereo pair, the panorama
width and the render settings. :func:`load_scenario` validates it; :func:`scene_text` writes
the scene as POV-Ray 3.7 SDL without a camera (``render/`` adds the camera).
"""

#: The scenarios shipped with the package.
from pathlib import Path as _Path

from core.trajectories import trajectory_from_spec

from . import markers
from .markers import PALETTE, Marker
from .scenario import load_scenario, load_scenarios
from .spec import Feature, RenderSettings, Scenario, ScenarioError, SceneSpec
from .text import (
    GENERATORS,
    SceneObject,
    environment_text,
    has_object_table,
    id_codes,
    id_colour,
    id_scene_text,
    markers_text,
    scene_lights,
    scene_objects,
    scene_text,
)
from .visibility import sighting

SCENARIOS_DIR = _Path(__file__).parent / "scenarios"

__all__ = [
    "GENERATORS",
    "PALETTE",
    "SCENARIOS_DIR",
    "Feature",
    "Marker",
    "RenderSettings",
    "Scenario",
    "SceneObject",
    "ScenarioError",
    "SceneSpec",
    "environment_text",
    "has_object_table",
    "id_codes",
    "id_colour",
    "id_scene_text",
    "load_scenario",
    "load_scenarios",
    "markers",
    "markers_text",
    "scene_lights",
    "scene_objects",
    "scene_text",
    "sighting",
    "trajectory_from_spec",
]
