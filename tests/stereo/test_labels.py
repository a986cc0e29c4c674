"""stereo.labels: the candidate columns of a depth range, the label set, the default depth range."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stereo import StereoError
from stereo import labels as L

from . import synthetic_plane


def test_column_range_holds_the_projection_of_every_depth_in_the_range():
    cam1, cam2 = synthetic_plane.cameras()
    z_min, z_max = 3.0, 9.0
    lo, hi = L.camera_column_range(cam1, cam2, (z_min, z_max), step=2.0)
    rng = np.random.default_rng(3)
    v1 = rng.uniform(0, cam1.height - 1, 400)
    u1 = rng.uniform(0, cam1.width - 1, 400)
    z = rng.uniform(z_min, z_max, 400)
    origin, direction = cam1.ray(u1, v1)
    observed = cam2.project(origin + z[:, None] * direction)
    seen = observed.visible
    assert seen.sum() > 100
    k = observed.point[seen]
    row, column = np.rint(v1[k]).astype(int), np.rint(u1[k]).astype(int)
    # the range is of the pixel centre; a point of the sample lies within a pixel of it
    assert np.all(observed.u[seen] >= lo[row, column] - 3) and np.all(observed.u[seen] <= hi[row, column] + 3)
    labels = L.labels(lo, hi, 1.0)
    columns = np.arange(cam1.width)[None, :]
    assert np.nanmin(lo - columns) >= labels[0] and np.nanmax(hi - columns) <= labels[-1]
    assert np.allclose(np.diff(labels), 1.0)
    base = L.base_columns(lo, hi)
    shifted = L.labels(lo, hi, 0.5, base)
    assert np.nanmin(lo - base) >= shifted[0] and np.nanmax(hi - base) <= shifted[-1]
    assert np.allclose(np.diff(shifted), 0.5)


def test_a_narrower_depth_range_gives_a_narrower_column_range():
    cam1, cam2 = synthetic_plane.cameras()
    wide = L.camera_column_range(cam1, cam2, (3.0, 9.0))
    narrow = L.camera_column_range(cam1, cam2, (4.5, 5.5))
    both = np.isfinite(wide[0]) & np.isfinite(narrow[0])
    assert both.mean() > 0.5
    assert np.all(narrow[0][both] >= wide[0][both]) and np.all(narrow[1][both] <= wide[1][both])
    assert np.median((narrow[1] - narrow[0])[both]) < 0.5 * np.median((wide[1] - wide[0])[both])
    assert np.isnan(L.camera_column_range(cam1, cam2, (20.0, 40.0))[0]).all()


def test_depth_ranges_are_checked():
    assert L.check_depth_range([1, 2]) == (1.0, 2.0)
    for bad in ((2.0, 1.0), (0.0, 1.0), (1.0, np.inf), "x", (1.0,)):
        with pytest.raises(StereoError, match="depth_range"):
            L.check_depth_range(bad)


def test_default_depth_range_from_sparse_matches_brackets_the_plane():
    stereo_pair, depth, _, _ = synthetic_plane.pair()
    matches = L.sparse_matches(stereo_pair)
    assert len(matches) >= 12
    z_min, z_max = L.depth_range(stereo_pair)
    assert z_min < depth.min() and depth.max() < z_max
    assert z_max / z_min < 10
    flat = tuple(np.full_like(image, 0.5) for image in stereo_pair.images)
    blank = dataclasses.replace(stereo_pair, name="blank", images=flat)
    with pytest.raises(StereoError, match="sparse matches"):
        L.depth_range(blank)
