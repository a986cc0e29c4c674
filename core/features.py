"""Feature points and their markers: what a scene places, render records and validate finds.

A :class:`Feature` is a point of the scene, in world coordinates (metres, ``+Y`` down,
CONVENTIONS.md), marked by a flat emissive sphere (:class:`Marker`) whose stored colour the
detector looks for. ``scenes`` makes them (``scenes.markers.PALETTE``, ``scenes.load_scenario``),
``render`` writes them into the sidecar (:mod:`core.sidecar`), ``validate`` reads them back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushbroom.checks import read_only

__all__ = ["Feature", "Marker", "read_only"]


@dataclass(frozen=True)
class Marker:
    """How a feature looks: a sphere of ``radius`` metres in one palette colour.

    Attributes
    ----------
    radius : float               metres
    rgb : (3,) float             linear pigment colour, 0..1 (what the SDL says)
    srgb8 : (3,) int             the 8-bit value stored in the rendered PNG
    hue : float or None          HSV hue of ``srgb8`` in degrees, ``[0, 360)`` (None: a sidecar
                                 that does not record it)
    """

    radius: float
    rgb: tuple[float, float, float]
    srgb8: tuple[int, int, int]
    hue: float | None = None

    def as_dict(self) -> dict:
        """The sidecar's ``marker`` table (``hue`` only when known)."""
        data = {
            "radius": float(self.radius),
            "rgb": [float(x) for x in self.rgb],
            "srgb8": [int(x) for x in self.srgb8],
        }
        if self.hue is not None:
            data["hue"] = float(self.hue)
        return data


@dataclass(frozen=True)
class Feature:
    """A feature point: a marker centred at ``position`` (world, metres).

    Attributes
    ----------
    id : int               the number drawn beside it in Figure 4 (1, 2, ...)
    name : str             a short label (``"crate-corner"``)
    position : (3,) float  world coordinates of the marker centre, metres (+Y down)
    marker : Marker        radius and colour
    """

    id: int
    name: str
    position: np.ndarray
    marker: Marker

    @property
    def rgb(self) -> np.ndarray:
        """``(3,)`` float64: the marker's linear pigment colour (what the detector looks for)."""
        return np.asarray(self.marker.rgb, dtype=np.float64)

    def as_dict(self) -> dict:
        """``id``, ``name``, ``position``, ``marker`` as the sidecar writes them."""
        return {
            "id": int(self.id),
            "name": str(self.name),
            "position": [float(x) for x in self.position],
            "marker": self.marker.as_dict(),
        }
