"""The names of the render modes and sampling methods: what a scenario may ask for.

The scenario loader (``[render] mode``, ``[render] sampling``) and the command lines
(``choices=``) read these; ``render.modes`` maps each mode to its adapter.

>>> NAMES
('single-pass', 'slits')
"""

from __future__ import annotations

#: The render modes, in the order the command lines list them (``render.modes.REGISTRY``'s keys).
NAMES: tuple[str, ...] = ("single-pass", "slits")

#: Sampling methods of ``[render] sampling`` (docs/scenes.md): adaptive is a variant of the
#: antialiasing of every mode (single pass samples adaptively, slits trace every sub-pixel).
SAMPLINGS: tuple[str, ...] = ("uniform", "adaptive")
