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
