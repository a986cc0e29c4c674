"""The registry of render modes: the one list of their names, each with its adapter class.

A render mode is an adapter (:class:`render.adapters.RenderAdapter`) that turns a scene's
text and a pushbroom camera into a panorama and a :class:`render.adapters.CameraRender`.
This module names them and nothing else, so that the command lines (``choices=``) and the
scenario loader (``[render] mode`` in scenes/scenario.py) read the list without importing
POV-Ray's or OpenImageIO's modules; :func:`adapter_class` imports the adapter when it is used.

>>> NAMES
('single-pass', 'slits')
>>> adapter_class("slits").__name__
'SlitsAdapter'
"""

from __future__ import annotations

import importlib
from types import MappingProxyType

#: Mode name -> ``"module:class"`` of its adapter (docs/INTERFACES.md, "Render adapters").
REGISTRY = MappingProxyType(
    {
        "single-pass": "render.adapters:SinglePassAdapter",
        "slits": "render.adapters:SlitsAdapter",
    }
)

#: The render modes, in the order the command lines list them.
NAMES: tuple[str, ...] = tuple(REGISTRY)

#: Sampling methods of ``[render] sampling`` (docs/scenes.md): adaptive is a variant of the
#: antialiasing of every mode (single pass samples adaptively, slits trace every sub-pixel).
SAMPLINGS: tuple[str, ...] = ("uniform", "adaptive")


def adapter_class(name: str) -> type:
    """The adapter class registered as ``name``; ValueError naming the modes when there is none."""
    if name not in REGISTRY:
        raise ValueError(f"mode: expected one of {NAMES}, got {name!r}")
    module, _, attribute = REGISTRY[name].partition(":")
    return getattr(importlib.import_module(module), attribute)
