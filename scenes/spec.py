"""The scenario data model: frozen dataclasses, plain data in, no POV-Ray inside.

A :class:`Scenario` is what :func:`scenes.load_scenario` returns from a TOML file (see
``docs/scenes.md``): the scene to generate (:class:`SceneSpec`), the two pushbroom cameras
of the stereo pair, the panorama width and the render settings. Its features are :class:`core.features.Feature`
(the one feature type of the project, docs/INTERFACES.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import core
from core.features import Feature, read_only
from core.fields import ScenarioError
from pushbroom import PushbroomCamera

__all__ = ["Feature", "RenderSettings", "Scenario", "ScenarioError", "SceneSpec", "read_only"]


@dataclass(frozen=True)
class SceneSpec:
    """A generated scene: ``generator`` name, ``seed``, its ``params`` and the features.

    ``params`` holds every generator parameter, defaults filled in (plain data, read-only
    mapping); :func:`scenes.scene_text` turns the spec into POV-Ray SDL. ``generator =
    "file"`` is a POV-Ray scene file of the user's instead (``params``: scenes/external.py).
    """

    generator: str
    seed: int
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    features: tuple[Feature, ...] = ()


@dataclass(frozen=True)
class RenderSettings:
    """Render quality and default mode.

    Attributes
    ----------
    antialias : bool               average ``supersample x supersample`` sub-pixels per pixel
    supersample : int              sub-pixels per pixel side when antialiasing (2 .. 8); the
                                   renderer traces them itself, in both modes (docs/render.md)
    image_format : str             ``"png"`` (16 bit when antialiased) or ``"exr"``
    mode : str                     ``"single-pass"`` (mesh_camera) or ``"slits"``
    max_memory_gib, max_hours      size limits (:mod:`scenes.limits`), None: the environment's
                                   or the default
    sampling : str                 ``"uniform"`` (every pixel ``supersample x supersample``) or
                                   ``"adaptive"`` (the sub-pixels only where POV-Ray's method-1
                                   test finds contrast, render/adaptive.py); antialiasing only
    adaptive_threshold : float     the contrast threshold of ``"adaptive"`` (``+A<threshold>``)
    """

    antialias: bool = True
    supersample: int = 3
    image_format: str = "png"
    mode: str = "single-pass"
    max_memory_gib: float | None = None
    max_hours: float | None = None
    sampling: str = "uniform"
    adaptive_threshold: float = 0.02


@dataclass(frozen=True)
class Scenario:
    """A stereo pair to render, with its scene.

    Attributes
    ----------
    name : str                         file stem unless the file says ``name``
    path : Path                        the TOML file
    width : int                        panorama columns (both cameras)
    scene : SceneSpec
    cameras : (PushbroomCamera, PushbroomCamera)   ``cam1``, ``cam2``
    camera_specs : (dict, dict)        each camera's table as canonical plain data (every
                                       default filled in, at the effective size);
                                       ``trajectory_from_spec(spec["trajectory"], width)``
                                       rebuilds its trajectory exactly
    render : RenderSettings
    not_seen : dict                    camera name -> tuple of feature ids it does not see
    own_size : (int, int) or None      the file's own ``(width, cam1 height)``; differs from
                                       ``(width, cameras[0].height)`` after a size override
                                       (None: this is the file's own size)
    """

    name: str
    path: Path
    width: int
    scene: SceneSpec
    cameras: tuple[PushbroomCamera, PushbroomCamera]
    camera_specs: tuple[dict, dict]
    render: RenderSettings
    not_seen: Mapping[str, tuple[int, ...]]
    own_size: tuple[int, int] | None = None

    #: Camera names in the file and in the sidecars (``cam1.png``, ``cam2.png``): :data:`core.CAMERA_NAMES`.
    CAMERA_NAMES = core.CAMERA_NAMES
