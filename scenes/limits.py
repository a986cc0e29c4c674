"""Size limits: refuse a scenario whose render would need too much memory or time, before any work.

The estimate covers rendering a pair and validating it (``python -m validate``), per
camera of ``W`` columns and ``H`` detector rows with ``n x n`` supersampling:

- memory, bytes: ``BASE_BYTES + BYTES_PER_PIXEL * W * (H1 + H2) + BYTES_PER_COLUMN * W``.
  ``BYTES_PER_PIXEL`` covers validate holding both panoramas as float64 RGB twice (sRGB and
  linear) with the detector's temporaries, which is more than render's own peak (one
  ``uint16`` panorama and its float conversion while writing); ``BYTES_PER_COLUMN`` covers
  the per-column poses and rotation rows of both sidecars as Python lists and JSON text
  (about 500 bytes of JSON per column and camera) and the projections of the features;
- time, seconds, per camera: ``runs * SECONDS_PER_RUN / jobs + rays / RAYS_PER_SECOND`` with
  ``rays = n^2 W H`` and ``runs`` the POV-Ray runs (``W`` slits, or one per band of
  ``BAND`` columns in single pass, 2 at a time); the constants were measured on the
  project's 2-core machine (tiny.toml at 640 x 384 single pass: 2 s per camera; 64 slits:
  2 s with 32 jobs).

The limits (docs/scenes.md, "Size limits"): :data:`DEFAULT_MAX_MEMORY_GIB` and
:data:`DEFAULT_MAX_HOURS`, overridden by the environment variables ``PUSHBROOM_MAX_MEMORY_GIB``
and ``PUSHBROOM_MAX_HOURS``, which a scenario's ``[render] max_memory_gib`` and ``max_hours``
override in turn.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

DEFAULT_MAX_MEMORY_GIB = 4.0
DEFAULT_MAX_HOURS = 1.0
ENV_MEMORY, ENV_HOURS = "PUSHBROOM_MAX_MEMORY_GIB", "PUSHBROOM_MAX_HOURS"

BASE_BYTES = 256 * 2**20  # the interpreter with NumPy, OpenCV and OpenImageIO loaded
BYTES_PER_PIXEL = 100  # per pixel of both cameras (see the module doc)
BYTES_PER_COLUMN = 4096  # per column of the pair
SECONDS_PER_RUN = 0.7  # one POV-Ray run's start-up and parse, wall time
RAYS_PER_SECOND = 2.0e5  # POV-Ray's rays per second on the room scene, 2 cores
SLIT_JOBS, BAND_JOBS, BAND = 32, 2, 256


class LimitError(ValueError):
    """A limit from the environment that is not a positive number (names the variable)."""


@dataclass(frozen=True)
class Estimate:
    """What a render and validation of a pair is estimated to take: bytes of memory, seconds."""

    memory_bytes: float
    seconds: float

    def __str__(self) -> str:
        return f"{format_bytes(self.memory_bytes)} of memory and {format_seconds(self.seconds)}"


def format_bytes(count: float) -> str:
    return f"{count / 2**30:.1f} GiB" if count >= 2**30 else f"{count / 2**20:.0f} MiB"


def format_seconds(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def estimate(width: int, heights: Sequence[int], supersample: int = 1, mode: str = "single-pass") -> Estimate:
    """The estimate for a pair of ``width`` columns, detector heights ``heights`` (see module doc)."""
    width, heights, n = int(width), [int(h) for h in heights], int(supersample)
    memory = BASE_BYTES + BYTES_PER_PIXEL * width * sum(heights) + BYTES_PER_COLUMN * width
    if mode == "slits":
        runs, jobs = width, SLIT_JOBS
    else:
        runs, jobs = math.ceil(width / BAND), BAND_JOBS
    seconds = sum(runs * SECONDS_PER_RUN / jobs + n * n * width * h / RAYS_PER_SECOND for h in heights)
    return Estimate(float(memory), float(seconds))


def _from_environment(name: str, default: float) -> float:
    text = os.environ.get(name)
    if text is None or text == "":
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise LimitError(f"environment variable {name}: expected a number > 0, got {text!r}")
    return value


def limits(max_memory_gib: float | None = None, max_hours: float | None = None) -> tuple[float, float]:
    """The limits in force, ``(GiB, hours)``: the scenario's, else the environment's, else the defaults."""
    memory = max_memory_gib if max_memory_gib is not None else _from_environment(ENV_MEMORY, DEFAULT_MAX_MEMORY_GIB)
    hours = max_hours if max_hours is not None else _from_environment(ENV_HOURS, DEFAULT_MAX_HOURS)
    return float(memory), float(hours)


def over_limit(found: Estimate, max_memory_gib: float, max_hours: float) -> str | None:
    """Why ``found`` exceeds the limits, or None when it does not."""
    problems = []
    if found.memory_bytes > max_memory_gib * 2**30:
        problems.append(f"{format_bytes(found.memory_bytes)} of memory (limit {max_memory_gib:g} GiB)")
    if found.seconds > max_hours * 3600:
        problems.append(f"{format_seconds(found.seconds)} (limit {max_hours:g} h)")
    return " and ".join(problems) or None
