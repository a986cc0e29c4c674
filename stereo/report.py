r"""What ``python -m stereo evaluate`` writes: ``stereo.json``, ``stereo.md`` and a figure per pair.

``stereo.json`` (format ``pushbroom-stereo-evaluation``, version 1): the machine, the
matchers (name -> ``module:function``), the thresholds, then ``pairs`` (each: name, folder,
motion class, shape, depth range, per matcher its seconds and :func:`stereo.metrics.score`),
``classes`` (per motion class, per matcher, :func:`stereo.metrics.combine` of its pairs'
visible-pixel scores) and ``overall`` (the same over every pair), and ``targets``: the curve
matcher's scores against :data:`TARGETS` per pair. ``stereo.md`` is the same as tables.

The figure ``figures/<pair>-stereo.png`` (drawn with OpenCV, in the style of the dense
figure, validate/dense_figure.py): a title and summary, then camera 1's panorama beside its
true depth ``z_k`` and its textureless pixels (:mod:`stereo.truth`); then one row per
matcher: its estimated depth (the same TURBO scale, a scale bar in metres under the first
row), its end-point error on the visible pixels it matched (0 .. :data:`EPE_RANGE_PX` px, a
scale bar), and its bad-1 mask (swatches below).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from validate.dense_figure import depth_colours, draw_text, scale_bar, swatches

from .metrics import BAD_THRESHOLDS_PX, DEPTH_WITHIN, bad_key
from .truth import REGIONS

FORMAT, VERSION = "pushbroom-stereo-evaluation", 1
#: Pixels: the end of the error map's colour scale.
EPE_RANGE_PX = 4.0
#: BGR of the bad-1 mask's classes.
MASK_BGR = {
    "good (EPE <= 1 px)": (235, 235, 235),
    "bad (EPE > 1 px)": (40, 40, 220),
    "missing (visible, not matched)": (110, 110, 110),
    "occluded or outside, called valid": (220, 120, 30),
    "occluded or outside": (0, 0, 0),
}
_NOT_MATCHED = (60, 60, 60)
#: BGR of the regions of the visible pixels (:data:`stereo.truth.REGIONS`; not visible: black).
REGION_BGR = {
    "interior": (200, 200, 200),
    "edges": (60, 60, 230),
    "scale_1.5_2.5": (235, 190, 120),
    "scale_over_2.5": (160, 60, 20),
}

#: What the curve matcher must reach on a pair at full size (docs/stereo.md): bad-1 (% of the
#: visible pixels) at most, median relative depth error (%) at most, completeness (%) at
#: least, and its bad-1 at most this fraction of the S2P-style baseline's.
TARGETS = {"bad_1_pct": 8.0, "depth_median_rel_pct": 0.5, "completeness_pct": 90.0, "vs_affine": 0.5}


def check_targets(matchers: dict) -> dict | None:
    """The curve matcher's visible-pixel scores against :data:`TARGETS`; None without a curve result."""
    if "scores" not in matchers.get("curve", {}):
        return None
    v = matchers["curve"]["scores"]["visible"]
    checks = {
        "bad_1_pct": (v["bad_1_pct"], v["bad_1_pct"] is not None and v["bad_1_pct"] <= TARGETS["bad_1_pct"]),
        "depth_median_rel_pct": (
            v["depth_median_rel_pct"],
            v["depth_median_rel_pct"] is not None and v["depth_median_rel_pct"] <= TARGETS["depth_median_rel_pct"],
        ),
        "completeness_pct": (
            v["completeness_pct"],
            v["completeness_pct"] is not None and v["completeness_pct"] >= TARGETS["completeness_pct"],
        ),
    }
    if "scores" in matchers.get("affine", {}):
        a = matchers["affine"]["scores"]["visible"]["bad_1_pct"]
        ratio = None if not a or v["bad_1_pct"] is None else round(v["bad_1_pct"] / a, 4)
        checks["bad_1_vs_affine"] = (ratio, ratio is not None and ratio <= TARGETS["vs_affine"])
    return {
        "checks": {k: {"value": value, "passed": bool(ok)} for k, (value, ok) in checks.items()},
        "passed": all(ok for _, ok in checks.values()),
    }


# --- stereo.md -----------------------------------------------------------------------------


def fmt(value, digits: int = 1, suffix: str = "") -> str:
    """``value`` with ``digits`` decimals and ``suffix``; "-" for None, "inf" for infinity."""
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "inf"
    return f"{value:.{digits}f}{suffix}"


_COLUMNS = (
    "| matcher | completeness | EPE mean | EPE median | "
    + " | ".join(f"bad-{t:g}" for t in BAD_THRESHOLDS_PX)
    + " | bad-1 or missing | bad-1 of visible | depth error (median) | depth within 1 % | "
    "textured bad-1 | textureless bad-1 | occluded called valid | seconds |"
)


def _row(name: str, result: dict) -> str:
    if "scores" not in result:
        return f"| `{name}` | no estimate: {result['error']} |"
    s = result["scores"]
    v = s["visible"]
    bads = " | ".join(fmt(v[f"{bad_key(t)}_pct"], 1, " %") for t in BAD_THRESHOLDS_PX)
    return (
        f"| `{name}` | {fmt(v['completeness_pct'], 1, ' %')} | {fmt(v['epe_mean_px'], 2)} | "
        f"{fmt(v['epe_median_px'], 2)} | "
        f"{bads} | {fmt(v['bad_1_or_missing_pct'], 1, ' %')} | {fmt(v['bad_1_of_visible_pct'], 1, ' %')} | "
        f"{fmt(v['depth_median_rel_pct'], 2, ' %')} | {fmt(v['depth_within_1pct'], 1, ' %')} | "
        f"{fmt(s['textured']['bad_1_pct'], 1, ' %')} | {fmt(s['textureless']['bad_1_pct'], 1, ' %')} | "
        f"{fmt(s['occluded']['called_valid_pct'], 1, ' %')} | {fmt(result.get('seconds'), 1)} |"
    )


def _pooled_row(name: str, g: dict) -> str:
    if not g["pairs"]:
        return f"| `{name}` | 0 (failed on {g['pairs_failed']}) |"
    bads = " | ".join(fmt(g[f"{bad_key(t)}_pct"], 1, " %") for t in BAD_THRESHOLDS_PX)
    return (
        f"| `{name}` | {g['pairs']}{f' (failed on {n})' if (n := g['pairs_failed']) else ''} | "
        f"{fmt(g['completeness_pct'], 1, ' %')} | {fmt(g['epe_mean_px'], 2)} | "
        f"{fmt(g['epe_median_px_median_of_pairs'], 2)} | {bads} | {fmt(g['bad_1_or_missing_pct'], 1, ' %')} | "
        f"{fmt(g['depth_median_rel_pct_median_of_pairs'], 2, ' %')} | {fmt(g['depth_within_1pct'], 1, ' %')} |"
    )


_POOLED = (
    "| matcher | pairs | completeness | EPE mean | EPE median (median of pairs) | "
    + " | ".join(f"bad-{t:g}" for t in BAD_THRESHOLDS_PX)
    + " | bad-1 or missing | depth error (median of pairs) | depth within 1 % |"
)


def _separator(header: str, text_columns: int = 1) -> str:
    return "|" + "|".join("---" if n < text_columns else "---:" for n in range(header.count("|") - 1)) + "|"


def _surface_table(pair: dict) -> list[str]:
    """Per group of scene objects, each matcher's bad-1 / completeness (where the errors are)."""
    scored = {n: r["scores"]["surfaces"] for n, r in pair["matchers"].items() if "surfaces" in r.get("scores", {})}
    if not scored:
        return []
    first = next(iter(scored.values()))
    surfaces = sorted({s for per in scored.values() for s in per}, key=lambda s: -first.get(s, {}).get("n_visible", 0))
    header = "| matcher | " + " | ".join(f"`{s}`" for s in surfaces) + " |"
    counts = "| visible pixels | " + " | ".join(str(first.get(s, {}).get("n_visible", "-")) for s in surfaces) + " |"
    lines = ["", "bad-1 / completeness per surface (objects grouped by name):", "", header, _separator(header), counts]
    for name, per in scored.items():
        cells = [
            f"{fmt(per[s]['bad_1_pct'], 1)} / {fmt(per[s]['completeness_pct'], 0)} %" if s in per else "-"
            for s in surfaces
        ]
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return lines


def _region_table(scores: dict, heading: str = "bad-1 / completeness per region of the visible pixels") -> list[str]:
    """Per region of the visible pixels (:data:`stereo.truth.REGIONS`), each matcher's bad-1 / completeness.

    ``scores``: matcher name -> its scores (a pair's :func:`stereo.metrics.score`, or the
    pooled scores of several pairs), each with ``regions``; nothing when none has them.
    """
    scored = {n: s["regions"] for n, s in scores.items() if s.get("regions")}
    if not scored:
        return []
    first = next(iter(scored.values()))
    total = sum(g["n_visible"] for g in first.values()) or 1
    regions = [r for r in REGIONS if any(r in per for per in scored.values())]
    header = "| matcher | " + " | ".join(f"`{r}`" for r in regions) + " |"
    shares = (
        "| share of the visible pixels | "
        + " | ".join(fmt(100.0 * first[r]["n_visible"] / total, 1, " %") if r in first else "-" for r in regions)
        + " |"
    )
    lines = ["", f"{heading} (stereo/truth.py):", "", header, _separator(header), shares]
    for name, per in scored.items():
        cells = [
            f"{fmt(per[r]['bad_1_pct'], 1)} / {fmt(per[r]['completeness_pct'], 1)} %" if r in per else "-"
            for r in regions
        ]
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return lines


def markdown(result: dict) -> str:
    """``stereo.md`` of an evaluation result (``stereo.json``'s content)."""
    m = result["machine"]
    lines = [
        "# Stereo evaluation (`python -m stereo evaluate`)",
        "",
        f"{m['date_utc']} UTC on {m['cores']} cores ({m['cpu_model'] or 'cpu unknown'}), load average "
        f"{m['load_average']} at the start: the machine may be shared, so seconds vary.",
        "",
        "Scores on the pixels of camera 1 whose point the dense ground truth says camera 2 sees "
        "(render/dense.py, `cam1_to_cam2.npz`, status visible). EPE: distance in camera-2 pixels to the "
        "nearest visible observation of the pixel's point, over the matched pixels. bad-t: % of the matched "
        "pixels with EPE > t px (bad-1 of visible: matched and bad, of the visible pixels; bad-1 or missing: "
        f"bad or not matched, of the visible). Depth error: median of |z - z_true| / z_true (camera 1's z_k, Eq. 11), "
        f"within {100 * DEPTH_WITHIN:g} %: of the matched pixels. Completeness: matched / visible. "
        "Textured / textureless: stereo/truth.py. Occluded called valid: % of camera 1's pixels whose point "
        "camera 2 does not see (occluded) that the matcher calls valid (docs/stereo.md).",
        "",
        "Matchers: " + "; ".join(f"`{n}` = {d}" for n, d in result["descriptions"].items()) + ".",
        "",
    ]
    if result["overall"]:
        lines += ["## Overall", "", _POOLED, _separator(_POOLED)]
        lines += [_pooled_row(n, g) for n, g in result["overall"].items()]
        lines += _region_table(result["overall"], "bad-1 / completeness per region, all pairs pooled")
        lines.append("")
    if len(result["classes"]) > 1 or result["grouping"] == "motion class":
        lines += [f"## Per {result['grouping']}", ""]
        for klass, per in result["classes"].items():
            header = _POOLED.replace("| matcher |", f"| {result['grouping']} | matcher |", 1)
            if klass == next(iter(result["classes"])):
                lines += [header, _separator(header, 2)]
            lines += ["| `" + klass + "` " + _pooled_row(n, g) for n, g in per.items()]
        lines.append("")
    lines += ["## Per pair", ""]
    for pair in result["pairs"]:
        depth = pair.get("depth_range")
        lines += [
            f"### {pair['name']} ({pair['class']}, {pair['shape'][1]} x {pair['shape'][0]})",
            "",
            f"Folder `{pair['folder']}`; visible pixels {pair['visible']}, of which textureless "
            f"{pair['textureless']}; depth range of the matchers "
            + (f"{depth[0]:.3f} .. {depth[1]:.3f} m ({pair['depth_range_source']})" if depth else "-")
            + (f"; figure `{pair['figure']}`" if pair.get("figure") else "")
            + ".",
            "",
            _COLUMNS,
            _separator(_COLUMNS),
        ]
        lines += [_row(n, r) for n, r in pair["matchers"].items()]
        lines += _surface_table(pair)
        lines += _region_table({n: r["scores"] for n, r in pair["matchers"].items() if "scores" in r})
        targets = pair.get("targets")
        if targets:
            parts = [
                f"{k} {fmt(c['value'], 2)} ({'ok' if c['passed'] else 'MISSED'})" for k, c in targets["checks"].items()
            ]
            lines += [
                "",
                f"Targets of the curve matcher ({', '.join(f'{k} {v:g}' for k, v in TARGETS.items())}): "
                + ", ".join(parts)
                + ".",
            ]
        lines.append("")
    return "\n".join(lines) + "\n"


# --- the figure ------------------------------------------------------------------------------


def error_colours(epe: np.ndarray, visible: np.ndarray, limit: float = EPE_RANGE_PX) -> np.ndarray:
    """``(H, W, 3)`` BGR of the EPE on INFERNO ``[0, limit]`` px; visible but unmatched dark grey, the rest black."""
    scaled = np.clip(np.nan_to_num(epe, nan=0.0) / limit, 0, 1)
    image = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    image[~np.isfinite(epe)] = _NOT_MATCHED
    image[~visible] = 0
    return image


def texture_colours(truth) -> np.ndarray:
    """``(H, W, 3)`` BGR: visible textureless pixels white, visible textured grey, the rest black."""
    image = np.zeros(truth.shape + (3,), np.uint8)
    image[truth.visible & ~truth.textureless] = (130, 130, 130)
    image[truth.visible & truth.textureless] = (255, 255, 255)
    return image


def region_colours(truth) -> np.ndarray:
    """``(H, W, 3)`` BGR of each visible pixel's region (:data:`REGION_BGR`); the rest (all, without regions) black."""
    image = np.zeros(truth.shape + (3,), np.uint8)
    if truth.region is not None:
        for index, name in enumerate(REGIONS):
            image[truth.region == index] = REGION_BGR[name]
    return image


def mask_colours(bad: np.ndarray, matched: np.ndarray, visible: np.ndarray, wrong_valid: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` BGR of the bad-1 mask (:data:`MASK_BGR`)."""
    colours = list(MASK_BGR.values())
    image = np.zeros(bad.shape + (3,), np.uint8)
    image[visible & matched & ~bad] = colours[0]
    image[visible & matched & bad] = colours[1]
    image[visible & ~matched] = colours[2]
    image[wrong_valid] = colours[3]
    return image


def _panel(image: np.ndarray, title: str, scale: float) -> np.ndarray:
    h, w = image.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    method = cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA
    image = cv2.resize(image, size, interpolation=method)
    head = np.full((18, image.shape[1], 3), 255, np.uint8)
    draw_text(head, title, (2, 13))
    return np.vstack([head, image])


def _hstack(panels, gap: int = 8) -> np.ndarray:
    h = max(p.shape[0] for p in panels)
    padded = []
    for n, p in enumerate(panels):
        p = np.vstack([p, np.full((h - p.shape[0], p.shape[1], 3), 255, np.uint8)])
        padded += [p] if n == 0 else [np.full((h, gap, 3), 255, np.uint8), p]
    return np.hstack(padded)


def _pad_width(rows, width: int):
    return [np.hstack([r, np.full((r.shape[0], width - r.shape[1], 3), 255, np.uint8)]) for r in rows]


def draw_pair_figure(image1_bgr: np.ndarray, truth, maps: dict, *, title: str, summary_lines=(), panel_width=480):
    """The figure (BGR uint8) of one pair: ``maps`` ``{matcher: (z_k, epe, bad, valid)}``, all ``(H1, W)``.

    ``truth``: :class:`stereo.truth.PairTruth`; ``image1_bgr`` camera 1's panorama as 8-bit BGR.
    Panels are resized to ``panel_width`` display pixels (nearest neighbour when enlarged).
    """
    h, w = truth.shape
    scale = panel_width / w
    visible = truth.visible
    depth = truth.z_k[visible & np.isfinite(truth.z_k)]
    lo, hi = (float(np.percentile(depth, 1)), float(np.percentile(depth, 99))) if len(depth) else (0.0, 1.0)
    rows = [
        _hstack(
            [
                _panel(image1_bgr, "camera 1", scale),
                _panel(depth_colours(np.where(visible, truth.z_k, np.nan), lo, hi), "true depth z_k (visible)", scale),
                _panel(texture_colours(truth), "textureless pixels (white; grey textured, black not visible)", scale),
                _panel(region_colours(truth), "regions of the visible pixels (key below)", scale),
            ]
        )
    ]
    if truth.region is not None:
        rows.append(swatches(rows[0].shape[1], [(REGION_BGR[n], n) for n in REGIONS]))
    occluded_or_outside = (truth.status != 0) & ~visible
    for n, (name, (z_k, epe, bad, valid)) in enumerate(maps.items()):
        panels = [
            _panel(depth_colours(np.where(valid, z_k, np.nan), lo, hi), f"{name}: estimated depth", scale),
            _panel(error_colours(epe, visible), f"{name}: end-point error (px)", scale),
            _panel(mask_colours(bad, valid, visible, valid & occluded_or_outside), f"{name}: bad-1 mask", scale),
        ]
        rows.append(_hstack(panels))
        if n == 0:
            ramp = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_TURBO)[:, 0]
            depth_bar = scale_bar(panels[0].shape[1], ramp, [(f, f"{lo + f * (hi - lo):.2f} m") for f in (0, 0.5, 1)])
            ramp = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_INFERNO)[:, 0]
            epe_bar = scale_bar(
                panels[1].shape[1], ramp, [(0, "0"), (0.5, f"{EPE_RANGE_PX / 2:g} px"), (1, f">= {EPE_RANGE_PX:g} px")]
            )
            keys = swatches(rows[-1].shape[1], [(bgr, label) for label, bgr in MASK_BGR.items()])
            rows.append(_hstack([depth_bar, epe_bar]))
            rows.append(keys)
    width = max(r.shape[1] for r in rows)
    head = np.full((24 + 16 * len(summary_lines), width, 3), 255, np.uint8)
    draw_text(head, title, (4, 17), 0.5)
    for n, line in enumerate(summary_lines):
        draw_text(head, line, (4, 35 + 16 * n), 0.38)
    body = _pad_width(rows, width)
    spaced = []
    for r in body:
        spaced += [r, np.full((4, width, 3), 255, np.uint8)]
    return np.vstack([head] + spaced)
