r"""Feature markers: flat emissive spheres in fully saturated, distinct hues.

A marker is a sphere of ``radius`` metres whose finish is ``emission 1 diffuse 0 specular 0``
with ``no_shadow`` (and ``no_reflection``): its pixels show the pigment colour unshaded. The
scene is rendered with ``global_settings { assumed_gamma 1.0 }`` and POV-Ray's default sRGB
output gamma, so a pigment ``rgb`` (linear, 0..1) is stored in an 8-bit file as
``round(255 * srgb_from_linear(rgb))`` (:mod:`core.colour`); :attr:`Marker.srgb8` is that value
(:class:`core.features.Marker`).

The palette is defined in the *stored* (sRGB) space, where ``validate/`` looks for the
markers: hue ``h`` is the 8-bit colour of HSV ``(h, 1, 1)`` rounded to integers, and its
pigment is the linear value of those integers. Every entry therefore has HSV saturation 1 and
value 1 in the stored image, and the 12 hues are evenly spaced by 30 degrees.

Feature ``n`` (in file order) gets ``PALETTE[n]``, and Figure 4 draws each feature in its
marker's colour, so the palette is in :data:`HUE_ORDER`, not in hue order: consecutive
entries differ by 90-180 degrees (60 for the 11th and 12th), and the first six are the
primaries and secondaries (red, cyan, yellow, blue, green, magenta), the most distinct hues.

>>> len(PALETTE), PALETTE[0].srgb8, PALETTE[1].srgb8
(12, (255, 0, 0), (0, 255, 255))
>>> [round(float(c), 6) for c in PALETTE[4].rgb]
[0.0, 1.0, 0.0]
"""

from __future__ import annotations

import colorsys

import numpy as np

from core.colour import linear_from_srgb, srgb8_from_linear
from core.features import Marker

__all__ = [
    "HUE_ORDER",
    "PALETTE",
    "Marker",
    "hsv_saturation",
    "marker",
]


def hsv_saturation(rgb) -> np.ndarray:
    """HSV saturation ``1 - min / max`` of colours ``(..., 3)`` (0 for black)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    top = rgb.max(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(top > 0, 1.0 - rgb.min(axis=-1) / np.where(top > 0, top, 1.0), 0.0)


#: Hues of the palette in its order, degrees: red, cyan, yellow, blue, green, magenta, orange,
#: violet, chartreuse, azure, spring green, rose. Neighbours are far apart (90-180 degrees
#: but the last pair, 60), so neighbouring feature ids never get similar colours.
HUE_ORDER = (0, 180, 60, 240, 120, 300, 30, 270, 90, 210, 150, 330)


def _palette(hues) -> tuple[Marker, ...]:
    entries = []
    for hue in hues:
        hue = float(hue)
        encoded = np.round(255.0 * np.array(colorsys.hsv_to_rgb(hue / 360.0, 1.0, 1.0)))
        srgb8 = tuple(int(c) for c in encoded)
        rgb = tuple(float(c) for c in linear_from_srgb(encoded / 255.0))
        assert srgb8_from_linear(rgb) == srgb8  # the transfer round trip is exact at 8 bits
        entries.append(Marker(radius=0.0, rgb=rgb, srgb8=srgb8, hue=hue))
    return tuple(entries)


#: Twelve hues 30 degrees apart, in :data:`HUE_ORDER` (radius 0: a feature sets its own).
PALETTE: tuple[Marker, ...] = _palette(HUE_ORDER)


def marker(index: int, radius: float) -> Marker:
    """Palette entry ``index`` (0-based) as a marker of ``radius`` metres."""
    if not 0 <= index < len(PALETTE):
        raise ValueError(f"marker index: expected 0 .. {len(PALETTE) - 1}, got {index}")
    entry = PALETTE[index]
    return Marker(radius=float(radius), rgb=entry.rgb, srgb8=entry.srgb8, hue=entry.hue)
