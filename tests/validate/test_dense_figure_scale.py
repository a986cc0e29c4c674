"""The dense figure's depth colours span the scene, not its outliers (#22 section 5: robust percentiles)."""

from types import SimpleNamespace

import numpy as np

from validate import dense_figure


def _truth(name, z):
    h, w = z.shape
    return SimpleNamespace(camera=name, width=w, height=h, z_k=z, hit=np.isfinite(z), object_id=np.ones((h, w), int))


def test_a_few_far_hits_do_not_flatten_the_depth_colours(monkeypatch):
    """0.5 % of the hits at 1e4 m (a sky sphere, a far wall): the depth scale runs from the 1st to the 99th
    percentile of the hit depths, 1-2 m, so the scene keeps its colours; min/max would give 1-10000 m (more
    than 1 % of far hits would set the top: the 99th percentile is then one of them, measured at 2 %)."""
    rng = np.random.default_rng(0)
    z = rng.uniform(1.0, 2.0, (40, 60))
    z.flat[rng.choice(z.size, z.size // 200, replace=False)] = 1e4
    truths = [_truth("cam1", z), _truth("cam2", z[:, ::-1].copy())]
    v, u = np.mgrid[0:40, 0:60].astype(float)
    maps = [SimpleNamespace(target=t, status=np.ones((40, 60), int), u=u + 1.0, v=v) for t in ("cam2", "cam1")]
    scales = []
    real = dense_figure.depth_colours
    monkeypatch.setattr(dense_figure, "depth_colours", lambda z, lo, hi: scales.append((lo, hi)) or real(z, lo, hi))
    figure = dense_figure.draw_dense_figure(truths, maps, [np.zeros((40, 60))] * 2, title="scale", min_width=120)
    assert figure.ndim == 3 and figure.dtype == np.uint8
    assert len(scales) == 2 and scales[0] == scales[1]
    lo, hi = scales[0]
    assert 1.0 <= lo < 1.05 and 1.95 < hi <= 2.0, (lo, hi)


def test_the_summary_prints_rounding_level_geometry_checks_as_below_the_floor():
    """Checks 1 and 2 at rounding level print as "< 1e-08" (their digits are the root solver's last
    bits, and changed the golden figures with every change of rounding); at or above the floor,
    and for the other checks, the value; the report keeps the value either way."""
    from validate.dense import summary_line
    from validate.rules import CheckResult
    from validate.thresholds import DENSE

    def checks(reprojection, epipolar):
        return {
            "dense_reprojection": CheckResult(True, reprojection, 1e-6, "px", 10),
            "dense_epipolar": CheckResult(True, epipolar, 1e-6, "px", 10),
            "dense_photometric": CheckResult(
                True, 3.3e-12, 0.06, "px", 10, {"fraction_within": 0.7, "tolerance": 0.01}
            ),
            "dense_consistency": CheckResult(True, 0.5, 2.0, "cells", 10),
            "dense_markers": CheckResult(True, 0.0, 0.0, "fraction off", 8, {"on_own_id": 8}),
            "dense_absolute": CheckResult(True, 0.001, 0.3, "px", 8),
        }

    assert DENSE.figure_floor_px == 1e-8
    # below both thresholds: a value the figure hides is one that passes
    assert DENSE.figure_floor_px < min(DENSE.reprojection_px, DENSE.epipolar_px)
    line = summary_line(checks(1.1e-13, 7.7e-10))
    assert "1 reprojection < 1e-08 px ok" in line and "2 epipolar < 1e-08 px ok" in line
    assert summary_line(checks(2.3e-11, 3.4e-11)) == line  # another rounding: the same line
    line = summary_line(checks(1e-8, 2.5e-7))
    assert "1 reprojection 1e-08 px ok" in line and "2 epipolar 2.5e-07 px ok" in line
    assert "3 misalignment 3.3e-12 px ok" in line  # only checks 1 and 2 have the floor
