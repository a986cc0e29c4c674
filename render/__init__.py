"""POV-Ray rendering of pushbroom panoramas with exact ground truth (see docs/render.md).

``python -m render SCENARIO.toml ... --out DIR [--mode slits|single-pass] [--force]``
mirrors :func:`main`. The render modes are adapters behind one interface
(:mod:`render.adapters`, registered by name in :mod:`render.modes`) that must agree:
``slits`` (one 1 x H ``perspective`` render per column, resumable) and ``single-pass``
(``mesh_camera`` distribution type 3 in column bands). :func:`render_scenario` returns a
:class:`RenderedScenario` (the paths it wrote), :func:`outputs` the same for what is on disk;
the ground-truth sidecars it writes are :class:`core.sidecar.Sidecar`'s.

The names below are imported when first used (PEP 562), so that ``import render.modes``
(the scenario loader's list of modes) stays light.
"""

from __future__ import annotations

import importlib

#: Public name -> the submodule that defines it.
_EXPORTS = {
    "read_image": "images",
    "write_image": "images",
    "CameraRender": "adapters",
    "RenderAdapter": "adapters",
    "Quality": "adapters",
    "RenderOptions": "options",
    "MODES": "pipeline",
    "RenderedCamera": "pipeline",
    "RenderedScenario": "pipeline",
    "main": "pipeline",
    "outputs": "pipeline",
    "render_camera": "pipeline",
    "render_scenario": "pipeline",
    "scenario_folder": "pipeline",
    "session": "pipeline",
    "PovrayError": "povray",
    "PovrayMissingError": "povray",
    "find_povray": "povray",
    "povray_version": "povray",
    "MeshCameraBehaviour": "single_pass",
    "ProbeError": "single_pass",
    "SinglePassUnsupported": "single_pass",
    "probe": "single_pass",
    "render_single_pass": "single_pass",
    "render_slits": "slits",
    "slit_camera_vectors": "slits",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """A public name from its submodule, or a submodule itself (``render.pipeline``), on first use."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    elif not name.startswith("__"):
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
