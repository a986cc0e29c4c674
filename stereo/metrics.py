"""Scores of one matcher's estimate against the dense ground truth of one pair (pure NumPy).

Pixel groups (camera 1, ``(H1, W)``), by the truth's status of each pixel's point in
camera 2 (render.dense): **visible** (what is scored), **occluded** and **outside** (in
front of camera 2 but off its detector or time range, or behind it): a matcher should call
those invalid, and how many it calls valid is counted. Pixels that hit nothing are left out.

On the visible pixels (``n_visible``), a pixel is **matched** when the estimate is valid
there. Its **end-point error** (EPE) is the distance in camera-2 pixels from the estimate
``(u2, v2)`` to the nearest *visible* observation of the pixel's point (a turning camera may
see a point twice; either is a right answer):

- ``epe_mean_px``, ``epe_median_px``: over the matched pixels;
- ``bad_<t>_pct`` (``t`` = 0.5, 1, 2 px): the percentage of the matched pixels with EPE
  above ``t`` (an unmatched pixel is neither good nor bad: completeness says how many there
  are, and a matcher is judged on both); ``bad_<t>_of_visible_pct``: matched with EPE above
  ``t``, of all visible pixels; ``bad_<t>_or_missing_pct``: bad or not matched, of the
  visible pixels (the score of a map whose holes are filled with wrong values);
- ``depth_median_rel_pct``: median of ``|z_est - z_true| / z_true`` (camera 1's ``z_k``)
  over the matched pixels with a finite estimated depth, in percent; a matched pixel whose
  estimate has no real structure (Eq. 11 degenerate, or behind a camera) counts as an
  infinite error; ``depth_within_1pct``: the percentage of matched pixels within 1 %;
- ``completeness_pct``: matched / visible.

Each group of scores is given for all visible pixels, for the textured ones and for the
textureless ones apart, and for each region of the visible pixels (``regions``: away from
depth edges at about the same scale in both cameras, near a depth edge, seen compressed;
:mod:`stereo.truth`).
"""

from __future__ import annotations

import numpy as np

from .truth import BEHIND, OCCLUDED, OUTSIDE, REGIONS, PairTruth

#: Pixels: the ``bad-t`` thresholds.
BAD_THRESHOLDS_PX = (0.5, 1.0, 2.0)
#: Relative depth error counted as "within" (1 %).
DEPTH_WITHIN = 0.01


def bad_key(threshold: float) -> str:
    """``bad_0.5``, ``bad_1``, ``bad_2``: the name stem of a threshold's scores."""
    return f"bad_{threshold:g}"


def end_point_error(truth: PairTruth, u2: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """``(H1, W)`` distance in camera-2 pixels to the nearest visible observation; NaN where there is none."""
    du = truth.all_u - np.asarray(u2, dtype=np.float64)[..., None]
    dv = truth.all_v - np.asarray(v2, dtype=np.float64)[..., None]
    distance = np.hypot(du, dv)
    out = np.full(truth.shape, np.nan)
    some = np.isfinite(distance).any(axis=-1)
    out[some] = np.nanmin(distance[some], axis=-1)
    return out


def relative_depth_error(truth: PairTruth, z_k: np.ndarray) -> np.ndarray:
    """``|z_est - z_true| / z_true`` ``(H1, W)``; inf where the estimate is not finite, NaN without truth."""
    z_true = truth.z_k
    with np.errstate(invalid="ignore", divide="ignore"):
        error = np.abs(np.asarray(z_k, dtype=np.float64) - z_true) / z_true
    return np.where(np.isfinite(z_true), np.where(np.isfinite(z_k), error, np.inf), np.nan)


def _percent(part, whole) -> float | None:
    return None if whole == 0 else round(100.0 * float(part) / float(whole), 4)


def _stat(fn, values) -> float | None:
    return None if len(values) == 0 else round(float(fn(values)), 6)


def group_scores(mask, valid, epe, depth_error) -> dict:
    """The scores of the visible pixels in ``mask`` (module docstring), all ``(H1, W)``."""
    n = int(mask.sum())
    matched = mask & valid
    m = int(matched.sum())
    errors = epe[matched]
    errors = np.where(np.isfinite(errors), errors, np.inf)
    out = {
        "n_visible": n,
        "n_matched": m,
        "completeness_pct": _percent(m, n),
        "epe_mean_px": _stat(np.mean, errors),
        "epe_median_px": _stat(np.median, errors),
    }
    for t in BAD_THRESHOLDS_PX:
        bad = int((errors > t).sum())
        key = bad_key(t)
        out[f"n_{key}"] = bad
        out[f"{key}_pct"] = _percent(bad, m)
        out[f"{key}_of_visible_pct"] = _percent(bad, n)
        out[f"{key}_or_missing_pct"] = _percent(bad + n - m, n)
    depth = depth_error[matched]
    depth = depth[~np.isnan(depth)]
    finite = depth[np.isfinite(depth)]
    out["depth_median_rel_pct"] = None if len(depth) == 0 else _finite_or_none(100.0 * np.median(depth))
    out["n_depth_within"] = int((depth <= DEPTH_WITHIN).sum())
    out["depth_within_1pct"] = _percent(out["n_depth_within"], m)
    out["depth_n_finite"] = int(len(finite))
    return out


def _finite_or_none(value) -> float | None:
    return round(float(value), 6) if np.isfinite(value) else None


def score(truth: PairTruth, u2, v2, valid, z_k) -> dict:
    """Every score of one estimate: ``u2, v2`` (camera-2 pixels), ``valid`` (bool), ``z_k`` (m), all ``(H1, W)``.

    Returns ``{"visible": {...}, "textured": {...}, "textureless": {...}, "occluded": {...},
    "outside": {...}}``; the first three are :func:`group_scores`, the last two count the
    pixels of that status and how many the estimate calls valid. With the truth's regions,
    also ``"regions"``: :func:`group_scores` of each of :data:`stereo.truth.REGIONS` (they
    partition the visible pixels; a region without pixels is left out). With the truth's surfaces,
    also ``"surfaces"``: per group of scene objects (floor, walls, props, ...) the visible
    pixels, completeness, bad-1 and median EPE.
    """
    valid = np.asarray(valid, dtype=bool)
    shape = truth.shape
    for name, array in (("u2", u2), ("v2", v2), ("valid", valid), ("z_k", z_k)):
        if np.shape(array) != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {np.shape(array)}")
    epe = end_point_error(truth, u2, v2)
    depth_error = relative_depth_error(truth, z_k)
    visible = truth.visible
    result = {
        "visible": group_scores(visible, valid, epe, depth_error),
        "textured": group_scores(visible & ~truth.textureless, valid, epe, depth_error),
        "textureless": group_scores(visible & truth.textureless, valid, epe, depth_error),
    }
    if truth.region is not None:
        result["regions"] = {
            name: group_scores(visible & (truth.region == index), valid, epe, depth_error)
            for index, name in enumerate(REGIONS)
            if (visible & (truth.region == index)).any()
        }
    if truth.surface is not None:
        result["surfaces"] = {}
        for index, name in enumerate(truth.surfaces):
            mask = visible & (truth.surface == index)
            if mask.any():
                g = group_scores(mask, valid, epe, depth_error)
                result["surfaces"][name] = {
                    k: g[k] for k in ("n_visible", "completeness_pct", "bad_1_pct", "epe_median_px")
                }
    for name, codes in (("occluded", (OCCLUDED,)), ("outside", (OUTSIDE, BEHIND))):
        mask = np.isin(truth.status, codes)
        n, wrong = int(mask.sum()), int((mask & valid).sum())
        result[name] = {"n": n, "called_valid": wrong, "called_valid_pct": _percent(wrong, n)}
    return result


def error_maps(truth: PairTruth, u2, v2, valid) -> tuple[np.ndarray, np.ndarray]:
    """``(epe, bad1)`` ``(H1, W)``: the EPE on matched visible pixels (NaN elsewhere) and its ``> 1 px`` mask."""
    matched = truth.visible & np.asarray(valid, dtype=bool)
    epe = np.where(matched, end_point_error(truth, u2, v2), np.nan)
    bad = matched & ~(np.nan_to_num(epe, nan=np.inf) <= 1.0)
    return epe, bad


def combine(groups: list[dict]) -> dict:
    """Pool several pairs' :func:`group_scores` counts: percentages re-weighted by pixel counts.

    Counts add up exactly; the EPE mean is weighted by matched pixels. Medians cannot be
    pooled from summaries: ``*_median_of_pairs`` is the median of the pairs' medians.
    """
    n = sum(g["n_visible"] for g in groups)
    m = sum(g["n_matched"] for g in groups)
    out = {"n_visible": n, "n_matched": m, "pairs": len(groups), "completeness_pct": _percent(m, n)}
    weights = [g["n_matched"] for g in groups]
    means = [g["epe_mean_px"] for g in groups]
    usable = [(w, x) for w, x in zip(weights, means, strict=True) if x is not None and w]
    out["epe_mean_px"] = (
        round(sum(w * x for w, x in usable) / sum(w for w, _ in usable), 6)
        if usable and all(np.isfinite(x) for _, x in usable)
        else None
    )
    for key in ("epe_median_px", "depth_median_rel_pct"):
        values = [g[key] for g in groups if g[key] is not None]
        out[f"{key}_median_of_pairs"] = _stat(np.median, values)
    for t in BAD_THRESHOLDS_PX:
        key = bad_key(t)
        bad = sum(g[f"n_{key}"] for g in groups)
        out[f"{key}_pct"] = _percent(bad, m)
        out[f"{key}_of_visible_pct"] = _percent(bad, n)
        out[f"{key}_or_missing_pct"] = _percent(bad + n - m, n)
    within = sum(g["n_depth_within"] for g in groups)
    out["depth_within_1pct"] = _percent(within, m)
    return out
