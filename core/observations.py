"""Observations: where one camera of the pair sees one feature.

``pushbroom.Observations`` is the geometry's array form (every root of Eq. 6 for many points
at once); :class:`Observation` is one of its rows as a record, the form the sidecar stores
(``features[].observations[]``) and ``validate`` reads. A point may be observed several times
by one camera (a rotating camera sweeps it twice) or not at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pushbroom import Observations

from .features import Feature, Marker

if TYPE_CHECKING:
    from typing import Any


#: The fields of an observation, in the order of ``pushbroom.Observations`` and of the sidecar.
OBSERVATION_FIELDS = ("u", "v", "depth", "in_front", "on_detector", "in_time", "visible")


def finite_or_none(value: Any) -> float | None:
    """``value`` as a float, or None (JSON null) when NaN or infinite (sidecars are strict JSON)."""
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class Observation:
    """One root of Eq. 6 for one feature in one camera.

    Attributes
    ----------
    u : float           column time of the root, pixels (fractional; CONVENTIONS.md ``u = k``)
    v : float           detector coordinate, pixels (Eq. 2; row 0 at the top)
    depth : float       ``z_k`` in that camera's frame at time ``u``, metres
    in_front : bool     ``z_k > 0``
    on_detector : bool  ``in_front`` and ``v`` inside ``[-0.5, H - 0.5]``
    in_time : bool      ``u`` inside ``[-0.5, W - 0.5]``
    visible : bool      all three: the point is in the panorama

    ``u``, ``v``, ``depth`` are NaN where the geometry leaves them undefined (only where not
    visible); the sidecar stores those as null.
    """

    u: float
    v: float
    depth: float
    in_front: bool
    on_detector: bool
    in_time: bool
    visible: bool

    def as_dict(self) -> dict:
        """The sidecar's observation table (null for an undefined number)."""
        return {
            "u": finite_or_none(self.u),
            "v": finite_or_none(self.v),
            "depth": finite_or_none(self.depth),
            "in_front": bool(self.in_front),
            "on_detector": bool(self.on_detector),
            "in_time": bool(self.in_time),
            "visible": bool(self.visible),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Observation:
        """From a sidecar table already checked by :meth:`core.sidecar.Sidecar.load` (null: NaN)."""

        def number(key):
            return float("nan") if data[key] is None else float(data[key])

        return cls(
            u=number("u"),
            v=number("v"),
            depth=number("depth"),
            in_front=bool(data["in_front"]),
            on_detector=bool(data["on_detector"]),
            in_time=bool(data["in_time"]),
            visible=bool(data["visible"]),
        )


def per_point(obs: Observations, count: int) -> list[list[Observation]]:
    """``pushbroom.Observations`` of ``count`` points -> each point's observations, in root order."""
    points: list[list[Observation]] = [[] for _ in range(count)]
    for m in range(len(obs)):
        points[int(obs.point[m])].append(
            Observation(
                u=float(obs.u[m]),
                v=float(obs.v[m]),
                depth=float(obs.depth[m]),
                in_front=bool(obs.in_front[m]),
                on_detector=bool(obs.on_detector[m]),
                in_time=bool(obs.in_time[m]),
                visible=bool(obs.visible[m]),
            )
        )
    return points


@dataclass(frozen=True)
class ObservedFeature:
    """A feature and every observation of it by one camera (one entry of a sidecar's ``features``).

    ``id``, ``name``, ``position`` and ``marker`` are the feature's.
    """

    feature: Feature
    observations: tuple[Observation, ...]

    @property
    def id(self) -> int:
        return self.feature.id

    @property
    def name(self) -> str:
        return self.feature.name

    @property
    def position(self) -> np.ndarray:
        """``(3,)`` float64, world metres."""
        return self.feature.position

    @property
    def marker(self) -> Marker:
        return self.feature.marker

    @property
    def visible(self) -> tuple[Observation, ...]:
        """The observations on the detector, in front and inside the panorama."""
        return tuple(o for o in self.observations if o.visible)

    def as_dict(self) -> dict:
        """The sidecar's feature table: the feature's fields and ``observations``."""
        return {**self.feature.as_dict(), "observations": [o.as_dict() for o in self.observations]}
