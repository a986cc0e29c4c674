"""Session-scoped render fixtures (loaded as a pytest plugin by tests/conftest.py).

``rendered_tiny`` renders ``scenes/scenarios/tiny.toml`` once per test session, with the
real POV-Ray, through ``render.main`` (the scenario's own settings: single pass, no
antialiasing), into a temporary folder; other parts' tests (``validate/``) reuse it.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

TINY = Path(__file__).resolve().parents[1] / "scenes" / "scenarios" / "tiny.toml"


@dataclass(frozen=True)
class RenderedTiny:
    """A rendered scenario: ``out`` folder, ``folder = out/<name>``, what render handed over, Scenario."""

    out: Path
    folder: Path
    rendered: object  # render.RenderedScenario
    scenario: object

    def sidecar(self, camera: str = "cam1") -> Path:
        return self.rendered.camera(camera).sidecar


@pytest.fixture(scope="session")
def povray_executable() -> str:
    """The POV-Ray executable (tests using it are marked ``povray``)."""
    path = shutil.which("povray")
    if path is None:
        pytest.skip("povray is not installed (apt-get install -y povray povray-includes)")
    return path


@pytest.fixture(scope="session")
def tiny_scenario():
    """``scenes/scenarios/tiny.toml``, loaded."""
    import scenes

    return scenes.load_scenario(TINY)


def shared_folder(tmp_path_factory, name: str, make: Callable[[Path], object]) -> Path:
    """A folder that ``make(folder)`` fills once per test run, whichever process asks first.

    Run alone, ``make`` fills a fresh temporary folder. Under pytest-xdist every worker is a
    process with its own session fixtures; the folder is then one folder beside the workers'
    own (``getbasetemp().parent``), and a lock file makes the first worker fill it while
    the others wait, then read it. A ``make`` that fails leaves no done-mark: the next
    worker tries again (and fails the same way, with its own error).
    """
    if "PYTEST_XDIST_WORKER" not in os.environ:
        folder = tmp_path_factory.mktemp(name)
        make(folder)
        return folder
    root = tmp_path_factory.getbasetemp().parent
    folder, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)  # a worker that died while making it
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


@pytest.fixture(scope="session")
def rendered_tiny(tmp_path_factory, povray_executable, tiny_scenario) -> RenderedTiny:
    """The tiny scenario rendered once per test run (single pass, its own settings) into a temp folder."""
    import render

    out = shared_folder(tmp_path_factory, "render-out", lambda folder: render.main([TINY], folder))
    rendered = render.outputs(out, tiny_scenario)
    return RenderedTiny(out=out, folder=rendered.folder, rendered=rendered, scenario=tiny_scenario)


@pytest.fixture(scope="session")
def ci_run(tmp_path_factory, povray_executable):
    """The scenarios under golden regression rendered and validated at the CI size: ``(out, report)``.

    One run per test run (renders, dense ground truth, checks, figures), shared by the
    pytest-xdist workers; ``report`` is its ``report.json``. Read it, do not change it.
    """
    from validate import golden
    from validate.report import load_report

    out = shared_folder(tmp_path_factory, "validate-ci", golden.validate_at_ci_size)
    return out, load_report(out / "report.json")


@pytest.fixture(scope="session")
def stereo_kernels(tmp_path_factory) -> None:
    """The stereo matcher's numba kernels compiled once per test run, whichever process asks first.

    ``numba.njit(cache=True)`` writes each compiled kernel to ``stereo/__pycache__``, where later
    processes load it (~0.5 s); a fresh clone has none, and compiling them all costs ~36 s of CPU
    in each process that gets there before the cache is written. Under pytest-xdist the
    workers (and the benchmark's subprocess) would compile them side by side; here the first
    compiles them (one ``match`` on the analytic plane of tests/stereo/synthetic_plane.py, which
    needs every kernel the rendered pairs need; ~2 s when they are cached) while the others wait.
    """
    from stereo import matcher
    from tests.stereo import synthetic_plane

    def compile_kernels(folder: Path) -> None:
        pair = synthetic_plane.pair()[0]
        matcher.match(pair, depth_range=synthetic_plane.DEPTH_RANGE)

    shared_folder(tmp_path_factory, "stereo-kernels", compile_kernels)


# --- helpers for render tests ---------------------------------------------------------

#: A scene whose plane z = 1 shows (x, y) as (red, green) (to be read with file gamma 1.0).
ENCODING_SCENE = """#version 3.7;
global_settings { assumed_gamma 1.0 }
plane { z, 1 pigment { average pigment_map {
   [1 function { min(max(x * 0.5 + 0.5, 0), 1) } color_map { [0 rgb 0] [1 rgb <2, 0, 0>] }]
   [1 function { min(max(y * 0.5 + 0.5, 0), 1) } color_map { [0 rgb 0] [1 rgb <0, 2, 0>] }] } }
  finish { emission 1 diffuse 0 ambient 0 specular 0 } }
"""


def marker_centroid(pixels16: np.ndarray, marker_rgb, u: float, v: float, window: int = 3):
    """Centroid ``(u, v)`` of a saturated marker of linear colour ``marker_rgb`` near ``(u, v)``.

    Weights: linear chroma (max - min) of pixels whose hue matches the marker's and whose
    saturation is high (the environment is low in saturation); None when nothing matches.
    """
    from core.colour import linear_from_srgb

    linear = linear_from_srgb(np.asarray(pixels16, dtype=np.float64) / 65535.0)
    c0, r0 = int(round(u)), int(round(v))
    rows = slice(max(r0 - window, 0), r0 + window + 1)
    cols = slice(max(c0 - window, 0), c0 + window + 1)
    patch = linear[rows, cols]
    marker = np.asarray(marker_rgb, dtype=np.float64)
    hue = (marker - marker.min()) / (marker.max() - marker.min())
    chroma = patch.max(-1) - patch.min(-1)
    shape = (patch - patch.min(-1, keepdims=True)) / np.maximum(chroma[..., None], 1e-12)
    saturation = chroma / np.maximum(patch.max(-1), 1e-12)
    weight = np.where((np.linalg.norm(shape - hue, axis=-1) < 0.35) & (chroma > 0.02) & (saturation > 0.5), chroma, 0.0)
    if weight.sum() == 0:
        return None
    rr, cc = np.mgrid[rows, cols]
    return float((weight * cc).sum() / weight.sum()), float((weight * rr).sum() / weight.sum())
