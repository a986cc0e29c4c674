r"""Marker hues that the scene's own colours do not have (``[scene] hues = "auto"``, #22).

Detection (``validate/detect.py``) takes a pixel as a seed of a marker when its sRGB-encoded
colour has HSV saturation at least :data:`SEED_MIN_SATURATION`, value at least
:data:`SEED_MIN_VALUE` and a hue within the hue tolerance of the marker's:
``min(MAX_HUE_TOLERANCE, HUE_TOLERANCE_FRACTION x`` the smallest hue difference between two
markers ``)``. These constants are detection's defaults (it reads them from here), so what is
measured here is exactly what detection would take.

:func:`candidate_histogram` counts, per whole degree of hue, the pixels of marker-free
renders that would be seeds of *some* marker; :func:`choose_hues` picks the free palette hues
(``scenes.markers.PALETTE``, 30 degrees apart) for the features that name none, by trying every
subset of the free hues (at most ``C(12, 6) = 924``) and keeping, in this order of priority:

1. the fewest colliding pixels: pixels within the tolerance the chosen set will be detected
   with, plus :data:`MARGIN_DEG` (a full-size or antialiased render shades and mixes the
   scene's colours a little differently from the small probe), of any chosen hue;
2. the largest smallest hue difference among all markers (named hues included): antialiased
   rims mix a marker with its background, and a wider spacing widens the tolerance less
   than it separates the hues;
3. the palette order (:data:`scenes.markers.HUE_ORDER`), so that ties are broken the same way
   every time.

>>> import numpy as np
>>> counts = np.zeros(360, dtype=np.int64); counts[0] = counts[358] = 50  # a red object
>>> choose(counts, 3).hues  # red avoided; three hues 120 degrees apart
(180.0, 60.0, 300.0)
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .markers import HUE_ORDER

#: Detection's seed thresholds (HSV of the sRGB-encoded colour): ``validate.detect`` defaults.
SEED_MIN_SATURATION = 0.6
SEED_MIN_VALUE = 0.2
#: Detection's hue tolerance: ``min(MAX_HUE_TOLERANCE, HUE_TOLERANCE_FRACTION * smallest separation)``.
MAX_HUE_TOLERANCE = 20.0
HUE_TOLERANCE_FRACTION = 0.4
#: Degrees added to the tolerance when counting a hue's collisions with the scene.
MARGIN_DEG = 5.0


def hue_distance(a, b) -> np.ndarray:
    """Distance round the hue circle, degrees ``[0, 180]``."""
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) % 360.0
    return np.minimum(d, 360.0 - d)


def hsv_of(encoded) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(hue degrees [0, 360), saturation, value)`` of sRGB-encoded colours ``(..., 3)`` in ``[0, 1]``.

    The HSV hexcone, as detection computes it (grey: hue 0, saturation 0).
    """
    rgb = np.asarray(encoded, dtype=np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    top = rgb.max(axis=-1)
    spread = top - rgb.min(axis=-1)
    safe = np.where(spread > 0, spread, 1.0)
    hue = np.where(top == r, ((g - b) / safe) % 6.0, np.where(top == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
    hue = np.where(spread > 0, hue * 60.0, 0.0) % 360.0
    saturation = np.where(top > 0, spread / np.where(top > 0, top, 1.0), 0.0)
    return hue, saturation, top


def seed_candidates(encoded) -> np.ndarray:
    """``(...)`` bool: the pixels detection could take as a marker's seed (saturated and bright enough)."""
    _, saturation, value = hsv_of(encoded)
    return (saturation >= SEED_MIN_SATURATION) & (value >= SEED_MIN_VALUE)


def candidate_histogram(images: Sequence[np.ndarray]) -> np.ndarray:
    """``(360,)`` int64: per whole degree of hue, the seed candidates (:func:`seed_candidates`) of ``images``.

    ``images``: sRGB-encoded ``(H, W, 3)`` floats in ``[0, 1]`` (marker-free renders).
    """
    counts = np.zeros(360, dtype=np.int64)
    for image in images:
        image = np.asarray(image, dtype=np.float64)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"images: expected (H, W, 3) RGB images, got shape {image.shape}")
        hue, _, _ = hsv_of(image)
        picked = hue[seed_candidates(image)]
        counts += np.bincount(np.floor(picked).astype(np.int64) % 360, minlength=360)
    return counts


def tolerance(hues: Sequence[float]) -> float:
    """The hue tolerance detection uses for markers of ``hues`` (degrees)."""
    hues = list(hues)
    gaps = [float(hue_distance(a, b)) for a, b in itertools.combinations(hues, 2)]
    return min([MAX_HUE_TOLERANCE] + [HUE_TOLERANCE_FRACTION * g for g in gaps])


def collisions(counts: np.ndarray, hue: float, within: float) -> int:
    """Seed candidates of ``counts`` (:func:`candidate_histogram`) whose hue is within ``within`` degrees of ``hue``.

    A bin ``d`` holds hues ``[d, d + 1)``: it counts when any part of it is within reach.
    """
    degrees = np.arange(360, dtype=np.float64)
    near = np.minimum(hue_distance(degrees, hue), hue_distance(degrees + 1.0, hue)) <= within
    near |= (hue >= degrees) & (hue < degrees + 1.0)
    return int(np.asarray(counts)[near].sum())


@dataclass(frozen=True)
class HueChoice:
    """What :func:`choose` decided: ``hues`` (one per feature to colour, in order), and why.

    ``tolerance``: the hue tolerance detection will use for all the markers; ``collisions``:
    per chosen hue, the probe's pixels within ``tolerance + MARGIN_DEG`` of it;
    ``named_collisions``: the same for the named hues; ``separation``: the smallest hue difference of all markers.
    """

    hues: tuple[float, ...]
    tolerance: float
    collisions: tuple[int, ...]
    named_collisions: tuple[int, ...]
    separation: float

    def as_dict(self) -> dict:
        return {
            "hues": list(self.hues),
            "tolerance_deg": self.tolerance,
            "collisions": list(self.collisions),
            "named_collisions": list(self.named_collisions),
            "separation_deg": self.separation,
        }


def choose(counts: np.ndarray, count: int, named: Sequence[float] = ()) -> HueChoice:
    """``count`` palette hues for the features that name none, far from the scene's colours and each other.

    ``counts``: :func:`candidate_histogram` of the marker-free renders; ``named``: the hues
    features name (kept, and not chosen again). The rules are the module docstring's.
    """
    counts = np.asarray(counts, dtype=np.int64)
    if counts.shape != (360,):
        raise ValueError(f"counts: expected a (360,) histogram of hues, got shape {counts.shape}")
    named = [float(h) for h in named]
    free = [float(h) for h in HUE_ORDER if float(h) not in named]
    if not 0 <= count <= len(free):
        raise ValueError(f"count: expected 0 .. {len(free)} hues to choose (the free palette hues), got {count}")
    best, known = None, {}  # known: (hue, reach) -> collisions, the few tolerances a palette gives
    for subset in itertools.combinations(range(len(free)), count):  # in palette order: the first best wins
        hues = [free[n] for n in subset]
        every = named + hues
        separation = min((float(hue_distance(a, b)) for a, b in itertools.combinations(every, 2)), default=180.0)
        tol = min(MAX_HUE_TOLERANCE, HUE_TOLERANCE_FRACTION * separation)  # tolerance(every)
        within = tol + MARGIN_DEG
        for h in hues:
            if (h, within) not in known:
                known[h, within] = collisions(counts, h, within)
        hits = [known[h, within] for h in hues]
        score = (sum(hits), -separation)
        if best is None or score < best[0]:
            best = (score, hues, tol, hits, separation)
    _, hues, tol, hits, separation = best
    return HueChoice(
        hues=tuple(hues),
        tolerance=tol,
        collisions=tuple(hits),
        named_collisions=tuple(collisions(counts, h, tol + MARGIN_DEG) for h in named),
        separation=separation,
    )


__all__ = [
    "HUE_TOLERANCE_FRACTION",
    "MARGIN_DEG",
    "MAX_HUE_TOLERANCE",
    "SEED_MIN_SATURATION",
    "SEED_MIN_VALUE",
    "HueChoice",
    "candidate_histogram",
    "choose",
    "collisions",
    "hsv_of",
    "hue_distance",
    "seed_candidates",
    "tolerance",
]
