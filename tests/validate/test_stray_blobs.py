"""``validate.pipeline.describe_unexpected`` (#22): a stray blob's own colour, and the marker it is the rim of."""

from __future__ import annotations

import numpy as np

from core.observations import Observation
from validate.pipeline import describe_unexpected


def _obs(u, v):
    return Observation(u=u, v=v, depth=1.0, in_front=True, on_detector=True, in_time=True, visible=True)


def test_a_blob_beside_another_marker_gets_its_own_seeds_colour_and_names_that_marker():
    image = np.full((20, 30, 3), 0.4)
    image[8:12, 16:20] = (1.0, 1.0, 0.0)  # feature 3's yellow marker (hue 60)
    image[10, 14] = image[11, 14] = (0.28, 0.13, 0.08)  # its rim on wood: hue 15, saturation 0.71 (seeds of red)
    blob = {"camera": "cam1", "id": 1, "u": 14.0, "v": 10.5, "touches_border": False}
    truth = ({3: (_obs(17.5, 9.5),), 1: (_obs(3.0, 3.0),)}, {})
    (described,) = describe_unexpected([blob], [image, image], [0.0, 180.0, 60.0], {1: 0.0, 3: 60.0}, truth)
    # the mean of feature 1's seeds (hue within 20 degrees of red), not of the yellow marker beside them
    assert described["colour_srgb8"] == [71, 33, 20] and described["colour_hue_deg"] == 15.0
    assert described["beside_marker"] == 3
    far = dict(blob, u=5.0, v=15.0)
    image[15, 5] = (0.28, 0.13, 0.08)
    (alone,) = describe_unexpected([far], [image, image], [0.0, 180.0, 60.0], {1: 0.0, 3: 60.0}, truth)
    assert alone["beside_marker"] is None and alone["colour_srgb8"] == [71, 33, 20]
