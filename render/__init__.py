"""POV-Ray rendering of pushbroom panoramas with exact ground truth (see docs/render.md).

``python -m render SCENARIO.toml ... --out DIR [--mode slits|single-pass] [--force]``
mirrors :func:`main`. Two render modes that must agree: ``slits`` (one 1 x H ``perspective``
render per column, resumable) and ``single-pass`` (``mesh_camera`` distribution type 3 in
column bands). :func:`load_sidecar` reads a ground-truth sidecar back.
"""

from .groundtruth import FeatureTruth, GroundTruth, SidecarError, load_sidecar
from .images import read_image, write_image
from .pipeline import MODES, main, render_camera, render_scenario, scenario_folder
from .povray import Interrupted, PovrayError, PovrayMissingError, find_povray, povray_version
from .single_pass import MeshCameraBehaviour, ProbeError, SinglePassUnsupported, probe, render_single_pass
from .slits import render_slits, slit_camera_vectors

__all__ = [
    "MODES",
    "FeatureTruth",
    "Interrupted",
    "GroundTruth",
    "MeshCameraBehaviour",
    "PovrayError",
    "PovrayMissingError",
    "ProbeError",
    "SidecarError",
    "SinglePassUnsupported",
    "find_povray",
    "load_sidecar",
    "main",
    "povray_version",
    "probe",
    "read_image",
    "render_camera",
    "render_scenario",
    "render_single_pass",
    "render_slits",
    "scenario_folder",
    "slit_camera_vectors",
    "write_image",
]
