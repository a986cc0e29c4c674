r"""Renderer bugs to measure the validator with: a documented injection hook, for tests and sensitivity only.

``with render_bug(kind, delta):`` makes both render modes trace wrong rays, the same error in
every camera (a bug of the renderer, common to both cameras), while everything else (the
sidecar, the dense ground truth, the checks) stays right. It replaces, for the time of the
``with`` block and in this process only, the two functions through which the adapters
(``render.adapters``) hand a camera to POV-Ray, ``render.single_pass.render_single_pass`` and
``render.slits.render_slits``, by wrappers that pass them a :class:`BuggyCamera`. No
production code path tests for it: outside the block the functions are the originals.

Kinds (``delta`` in the unit named):

- ``column`` (columns): column ``k`` is rendered at pose ``u = k + delta`` (a timing error);
- ``row`` (px): the renderer uses the principal point ``p_v + delta``;
- ``focal`` (px at the detector's edge): the renderer uses ``f (1 + delta / e)``, ``e`` the
  distance of the farther detector edge from ``p_v``, so the edge rows move by ``delta``;
- ``jitter`` (columns): column ``k`` at ``u = k + delta s_k``, ``s_k = +-1`` drawn per column
  (``seed``): a per-column pose error of RMS ``delta`` along the trajectory that averages out.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np

from render import single_pass, slits

#: The kinds of :func:`render_bug` and the unit of their ``delta``.
KINDS = {"column": "columns", "row": "px", "focal": "px", "jitter": "columns"}


class BuggyCamera:
    """A camera as a buggy renderer would use it: ``f``, ``p_v``, ``height``, ``width``, ``frames(u)``."""

    def __init__(self, camera, kind: str, delta: float, seed: int = 0):
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {sorted(KINDS)}, got {kind!r}")
        self.camera, self.kind, self.delta = camera, kind, float(delta)
        self.height, self.width = camera.height, camera.width
        self.p_v = camera.p_v + (self.delta if kind == "row" else 0.0)
        edge = max(camera.p_v + 0.5, camera.height - 0.5 - camera.p_v)
        self.f = camera.f * (1.0 + self.delta / edge) if kind == "focal" else camera.f
        signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=camera.width)
        self._jitter = self.delta * signs if kind == "jitter" else np.zeros(camera.width)

    def frames(self, u):
        u = np.asarray(u, dtype=np.float64)
        if self.kind == "column":
            u = u + self.delta
        elif self.kind == "jitter":
            u = u + self._jitter[np.clip(np.round(u).astype(int), 0, self.width - 1)]
        return self.camera.frames(u)


@contextlib.contextmanager
def render_bug(kind: str, delta: float, *, seed: int = 0) -> Iterator[None]:
    """Within the block, both render modes render every camera as :class:`BuggyCamera` ``(kind, delta)``."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {sorted(KINDS)}, got {kind!r}")
    originals = single_pass.render_single_pass, slits.render_slits, single_pass.detector_extent

    def buggy_single_pass(scene_text, camera, *args, **kwargs):
        return originals[0](scene_text, BuggyCamera(camera, kind, delta, seed), *args, **kwargs)

    def buggy_slits(scene_text, camera, *args, **kwargs):
        return originals[1](scene_text, BuggyCamera(camera, kind, delta, seed), *args, **kwargs)

    def extent(height, p_v):  # the quad about the true p_v; the normals then carry p_v + delta
        return originals[2](height, round(2 * (p_v - (delta if kind == "row" else 0.0))) / 2)

    single_pass.render_single_pass, slits.render_slits, single_pass.detector_extent = (
        buggy_single_pass,
        buggy_slits,
        extent,
    )
    try:
        yield
    finally:
        single_pass.render_single_pass, slits.render_slits, single_pass.detector_extent = originals


__all__ = ["KINDS", "BuggyCamera", "render_bug"]
