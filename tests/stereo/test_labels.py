"""stereo.labels: the candidate columns of a depth range, the label set, the default depth range."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stereo import StereoError
from stereo import labels as L
from stereo.tolerances import MATCHER

from . import synthetic_plane


def _polycentric_pair():
    """Two turning cameras with their centres apart (a pair of the multiscale dataset, pair-000016).

    Many pixels' rays run nearly parallel to camera 2's view planes there: the whole depth
    range 1.06 .. 15.1 m lies within half a column of camera 2, narrower than ``range_step``.
    """
    from pushbroom import PushbroomCamera
    from pushbroom.trajectory import Polycentric

    rate = 2 * np.pi / 320
    cam1 = PushbroomCamera(102.278, 192, Polycentric(320, 0.5349, 0.2941, rate, 3.409817477042468), 95.5)
    cam2 = PushbroomCamera(
        94.679, 192, Polycentric(320, 0.3649, -0.2291, rate, 3.308417477042468, np.array([0.2528, 0.1988, 0.39])), 95.5
    )
    return cam1, cam2


def test_column_range_holds_every_candidate_even_where_the_depth_range_spans_under_a_step():
    cam1, cam2 = _polycentric_pair()
    z_min, z_max = 1.0551, 15.1376
    lo, hi = L.camera_column_range(cam1, cam2, (z_min, z_max))
    rng = np.random.default_rng(5)
    rows, columns = rng.integers(0, cam1.height, 3000), rng.integers(0, cam1.width, 3000)
    z = np.exp(rng.uniform(np.log(z_min), np.log(z_max), 3000))
    origin, direction = cam1.ray(columns.astype(float), rows.astype(float))
    observed = cam2.project(origin + z[:, None] * direction)
    seen = observed.visible
    assert seen.sum() > 1000
    k = observed.point[seen]
    u = observed.u[seen]
    r, c = rows[k], columns[k]
    inside = (u >= lo[r, c]) & (u <= hi[r, c])
    # 175 of 2939 were outside with the plain scan (stereo.resample._narrow_range)
    assert inside.all(), f"{(~inside).sum()} of {len(u)} projections outside their pixel's range"
    # the case of the docstring is there: pixels whose whole depth range spans under a step
    ends = [cam2.project(origin + depth * direction) for depth in (z_min, z_max)]
    near, far = ({p: u for p, u, ok in zip(e.point, e.u, e.visible, strict=True) if ok} for e in ends)
    spans = [abs(near[p] - far[p]) for p in near if p in far]
    assert sum(span < MATCHER.range_step for span in spans) > 20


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


def test_beside_the_far_bound_a_curve_past_infinity_cuts_nothing_off_and_a_real_point_does():
    """CurveTable.uncut: the edge rule's test of the label beside a winner (stereo.matcher, stereo.patchmatch)."""
    from stereo.resample import Curves, CurveTable

    # the turning pair: a pixel whose whole depth range 1.06 .. 15.1 m spans under a column
    cam1, cam2 = _polycentric_pair()
    curves = Curves(cam1, cam2, (1.0551, 15.1376), rows=np.array([50]), columns=np.array([187]))
    table = CurveTable(curves, -40.0, 40.0)
    offsets = np.arange(-40.0, 40.0, 0.125)
    points = [table.at(np.array([[d]])) for d in offsets]
    candidate = np.array([bool(p.candidate[0, 0]) for p in points])
    assert 0 < candidate.sum() < 8  # a stretch of under a column
    last = np.flatnonzero(candidate)[-1]
    beyond = offsets[last + 1 : last + 3]  # just past the far bound: depth1 has passed its pole
    assert all(float(table.at(np.array([[d]])).depth1[0, 0]) < 0 for d in beyond)
    assert all(table.uncut(np.array([[d]]))[0, 0] for d in beyond)
    # a candidate that was not searched is cut off; so is a real point beyond the range
    assert not table.uncut(np.array([[offsets[last]]]), searched=False)[0, 0]
    plane1, plane2 = synthetic_plane.cameras()
    near = Curves(plane1, plane2, (3.0, 4.9), rows=np.array([40]), columns=np.array([60]))
    wide = Curves(plane1, plane2, (3.0, 40.0), rows=np.array([40]), columns=np.array([60]))
    table_near, table_wide = CurveTable(near, -80.0, 80.0), CurveTable(wide, -80.0, 80.0)
    grid = np.arange(-80.0, 80.0, 0.25)
    real_beyond = [
        d
        for d in grid
        if table_wide.at(np.array([[d]])).candidate[0, 0] and not table_near.at(np.array([[d]])).candidate[0, 0]
    ]
    assert real_beyond and not any(table_near.uncut(np.array([[d]]))[0, 0] for d in real_beyond)
