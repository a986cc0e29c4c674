"""Dense stereo for pushbroom pairs: match along the exact epipolar curves, score against the truth.

The curve matcher (:func:`stereo.matcher.match`) searches, for each pixel of camera 1, the
points of its epipolar curve in camera 2 (Eq. 14, :func:`pushbroom.curve_at`) over a range of
columns from a depth range, scores them with a windowed census cost, aggregates the cost
semi-globally and checks left against right; the depth and the world point of each match come
from Eq. 11. A *matcher* is any callable ``matcher(pair: StereoPair) -> Estimate | (u2, v2) |
(u2, v2, valid)`` (docs/stereo.md, docs/stereo-matcher.md).
"""

from .estimate import Estimate, load_estimate, save_estimate, structure
from .pair import StereoError, StereoPair, load_pair, load_scenario_pair

__all__ = [
    "Estimate",
    "StereoError",
    "StereoPair",
    "load_estimate",
    "load_pair",
    "load_scenario_pair",
    "save_estimate",
    "structure",
]
