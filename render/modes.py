"""The registry of render modes: the one list of their names, each with its adapter class.

A render mode is an adapter (:class:`render.adapters.RenderAdapter`) that turns a scene's
text and a pushbroom camera into a panorama and a :class:`render.adapters.CameraRender`.
The names are :data:`core.modes.NAMES` (the scenario loader reads them there); this module
maps each to its adapter class, which :func:`adapter_class` imports when it is used (an
adapter names itself in ``REGISTRY`` as ``"module:class"``, so the registry imports no adapter).

>>> NAMES
('single-pass', 'slits')
>>> adapter_class("slits").__name__
'SlitsAdapter'
"""

from __future__ import annotations

import importlib
from types import MappingProxyType

from core.modes import NAMES, SAMPLINGS

__all__ = ["NAMES", "REGISTRY", "SAMPLINGS", "adapter_class"]

#: Mode name -> ``"module:class"`` of its adapter (docs/INTERFACES.md, "Render adapters").
REGISTRY = MappingProxyType(
    {
        "single-pass": "render.adapters:SinglePassAdapter",
        "slits": "render.adapters:SlitsAdapter",
    }
)

assert tuple(REGISTRY) == NAMES, "every mode of core.modes.NAMES has one adapter, in order"


def adapter_class(name: str) -> type:
    """The adapter class registered as ``name``; ValueError naming the modes when there is none."""
    if name not in REGISTRY:
        raise ValueError(f"mode: expected one of {NAMES}, got {name!r}")
    module, _, attribute = REGISTRY[name].partition(":")
    return getattr(importlib.import_module(module), attribute)
