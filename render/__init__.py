"""POV-Ray rendering of pushbroom panoramas with exact ground truth (see docs/render.md).

``python -m render SCENARIO.toml ... --out DIR [--mode slits|single-pass] [--force]``
mirrors :func:`main`. The render modes are adapters behind one interface
(:mod:`render.adapters`, registered by name in :mod:`render.modes`) that must agree:
``slits`` (one 1 x H ``perspective`` render per column, resumable) and ``single-pass``
(``mesh_camera`` distribution type 3 in column bands). :func:`render_scenario` returns a
:class:`RenderedScenario` (the paths it wrote), :func:`outputs` the same for what is on disk,
:func:`session` either one while holding the scenario's folder; how to render is one
:class:`RenderOptions`. The ground-truth sidecars it writes are :class:`core.sidecar.Sidecar`'s.
"""

from __future__ import annotations

from core.cli import Interrupted

from . import (
    adapters,
    dense,
    dense_stage,
    dense_trace,
    folders,
    images,
    locks,
    modes,
    options,
    pipeline,
    placement,
    povray,
    sandbox,
    single_pass,
    slits,
    tempfiles,
    uptodate,
)
from .adapters import CameraRender, Quality, RenderAdapter
from .folders import RenderedCamera, RenderedScenario, outputs, scenario_folder
from .images import read_image, write_image
from .options import RenderOptions
from .pipeline import MODES, main, render_camera, render_scenario, session
from .povray import PovrayError, PovrayMissingError, find_povray, povray_version
from .single_pass import MeshCameraBehaviour, ProbeError, SinglePassUnsupported, probe, render_single_pass
from .slits import render_slits, slit_camera_vectors

__all__ = [
    "MODES",
    "CameraRender",
    "Interrupted",
    "MeshCameraBehaviour",
    "PovrayError",
    "PovrayMissingError",
    "ProbeError",
    "Quality",
    "RenderAdapter",
    "RenderOptions",
    "RenderedCamera",
    "RenderedScenario",
    "SinglePassUnsupported",
    "adapters",
    "dense",
    "dense_stage",
    "dense_trace",
    "folders",
    "find_povray",
    "images",
    "locks",
    "main",
    "modes",
    "options",
    "outputs",
    "pipeline",
    "placement",
    "povray",
    "povray_version",
    "probe",
    "read_image",
    "render_camera",
    "render_scenario",
    "render_single_pass",
    "render_slits",
    "sandbox",
    "scenario_folder",
    "session",
    "single_pass",
    "slit_camera_vectors",
    "slits",
    "tempfiles",
    "uptodate",
    "write_image",
]
