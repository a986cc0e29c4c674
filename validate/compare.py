r"""Image and number comparison against golden copies (regression of Figure 4).

Images: three measures, each with a limit in ``validate.thresholds.RegressionTolerances``:

- the fraction of pixels where some channel differs by more than ``pixel_levels`` (8-bit):
  sub-visible noise stays below the level, a moved curve or panorama does not;
- the mean SSIM (Wang et al. 2004, Gaussian 7x7 window with sigma 1.5, on the grey image,
  ``C1 = (0.01 L)^2``, ``C2 = (0.03 L)^2``) over the figure;
- the worst tile's mean SSIM (tiles of :data:`TILE` px): a local change (one curve moved)
  barely moves the mean but collapses its tile.

When they fail, :func:`write_diff` writes a side-by-side image (golden | actual | amplified
difference, the differing region boxed) and the message says where the difference is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from core import CAMERA_NAMES

from .images import write_png
from .thresholds import REGRESSION, RegressionTolerances

TILE = 16


@dataclass(frozen=True)
class ImageComparison:
    """Result of comparing an image with its golden copy.

    Attributes
    ----------
    passed : bool
    same_shape : bool
    differing_fraction : float    fraction of pixels differing by more than the level
    ssim : float                  mean SSIM
    worst_tile_ssim : float       lowest tile SSIM
    worst_tile : (x, y) or None   top-left corner of that tile, pixels
    box : (x0, y0, x1, y1) or None  bounding box of the differing pixels (x1, y1 exclusive)
    max_difference : int          largest channel difference, 8-bit levels
    message : str                 one line saying what differs and where
    """

    passed: bool
    same_shape: bool
    differing_fraction: float
    ssim: float
    worst_tile_ssim: float
    worst_tile: tuple[int, int] | None
    box: tuple[int, int, int, int] | None
    max_difference: int
    message: str


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM of two grey images ``(H, W)`` in 8-bit levels (Wang et al. 2004)."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(x):
        return cv2.GaussianBlur(x, (7, 7), 1.5, borderType=cv2.BORDER_REFLECT)

    mu_a, mu_b = blur(a), blur(b)
    var_a = blur(a * a) - mu_a**2
    var_b = blur(b * b) - mu_b**2
    cov = blur(a * b) - mu_a * mu_b
    return ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2))


def compare_images(
    actual: np.ndarray, golden: np.ndarray, tol: RegressionTolerances = REGRESSION, *, name: str = "image"
) -> ImageComparison:
    """Compare two 8-bit BGR images ``(H, W, 3)``; see the module docstring for the measures."""
    if actual.shape != golden.shape:
        return ImageComparison(
            False,
            False,
            1.0,
            0.0,
            0.0,
            None,
            None,
            255,
            f"{name}: size differs: golden {golden.shape[1]}x{golden.shape[0]}, "
            f"actual {actual.shape[1]}x{actual.shape[0]}",
        )
    difference = np.abs(actual.astype(np.int16) - golden.astype(np.int16)).max(axis=2)
    differing = difference > tol.pixel_levels
    fraction = float(differing.mean())
    grey_a = cv2.cvtColor(actual, cv2.COLOR_BGR2GRAY)
    grey_g = cv2.cvtColor(golden, cv2.COLOR_BGR2GRAY)
    similarity = ssim_map(grey_a, grey_g)
    mean_ssim = float(similarity.mean())
    h, w = similarity.shape
    rows, cols = -(-h // TILE), -(-w // TILE)
    padded = np.full((rows * TILE, cols * TILE), np.nan)
    padded[:h, :w] = similarity
    tiles = np.nanmean(padded.reshape(rows, TILE, cols, TILE), axis=(1, 3))
    worst = np.unravel_index(int(np.argmin(tiles)), tiles.shape)
    worst_tile = (int(worst[1] * TILE), int(worst[0] * TILE))
    worst_ssim = float(tiles[worst])
    box = None
    if differing.any():
        ys, xs = np.nonzero(differing)
        box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    problems = []
    if fraction > tol.max_differing_fraction:
        problems.append(
            f"{100 * fraction:.3f}% of pixels differ by more than {tol.pixel_levels}/255 "
            f"(limit {100 * tol.max_differing_fraction:.3f}%)"
        )
    if mean_ssim < tol.min_ssim:
        problems.append(f"mean SSIM {mean_ssim:.4f} < {tol.min_ssim}")
    if worst_ssim < tol.min_tile_ssim:
        problems.append(
            f"SSIM {worst_ssim:.3f} < {tol.min_tile_ssim} in the {TILE}x{TILE} tile "
            f"at x={worst_tile[0]}, y={worst_tile[1]}"
        )
    where = f"; differing pixels within x {box[0]}..{box[2] - 1}, y {box[1]}..{box[3] - 1}" if box else ""
    passed = not problems
    message = f"{name}: " + ("matches the golden copy" if passed else "; ".join(problems)) + where
    return ImageComparison(
        passed, True, fraction, mean_ssim, worst_ssim, worst_tile, box, int(difference.max()), message
    )


def write_diff(path: str | Path, actual: np.ndarray, golden: np.ndarray, comparison: ImageComparison) -> Path:
    """Write golden | actual | difference (x4, boxed) side by side as a PNG; returns its path."""
    if actual.shape != golden.shape:
        h = max(actual.shape[0], golden.shape[0])
        pad = lambda im: cv2.copyMakeBorder(im, 0, h - im.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(255, 0, 255))
        return write_png(path, np.hstack([pad(golden), pad(actual)]))
    difference = np.abs(actual.astype(np.int16) - golden.astype(np.int16)).max(axis=2)
    amplified = np.clip(difference * 4, 0, 255).astype(np.uint8)
    panel = cv2.applyColorMap(amplified, cv2.COLORMAP_INFERNO)
    if comparison.box is not None:
        x0, y0, x1, y1 = comparison.box
        cv2.rectangle(panel, (x0, y0), (x1 - 1, y1 - 1), (0, 255, 0), 1)
    if comparison.worst_tile is not None:
        x, y = comparison.worst_tile
        cv2.rectangle(panel, (x, y), (x + TILE - 1, y + TILE - 1), (255, 255, 0), 1)
    gap = np.full((golden.shape[0], 6, 3), 255, np.uint8)
    return write_png(path, np.hstack([golden, gap, actual, gap, panel]))


def compare_numbers(actual: dict, golden: dict, tol: RegressionTolerances = REGRESSION) -> list[str]:
    """Differences between two reports' numbers beyond the tolerances; empty when they match.

    Compared per scenario and feature: pass/fail of every check and feature, the detected
    positions and epipolar distances (``pixel_abs``), structure errors relative to depth
    (``structure_relative``). Geometry-only numbers (truth distances, reprojection) are
    not compared by value: their pass/fail is.
    """
    problems = []
    scenarios_g = {s["name"]: s for s in golden.get("scenarios", [])}
    scenarios_a = {s["name"]: s for s in actual.get("scenarios", [])}
    if set(scenarios_g) != set(scenarios_a):
        problems.append(f"scenarios: golden {sorted(scenarios_g)}, actual {sorted(scenarios_a)}")
    for name in sorted(set(scenarios_g) & set(scenarios_a)):
        sg, sa = scenarios_g[name], scenarios_a[name]
        for check, cg in sg["checks"].items():
            ca = sa["checks"].get(check)
            if ca is None or ca["passed"] != cg["passed"]:
                problems.append(
                    f"{name}: check {check}: golden passed={cg['passed']}, actual "
                    f"{'missing' if ca is None else 'passed=' + str(ca['passed'])}"
                )
        features_g = {f["id"]: f for f in sg["features"]}
        features_a = {f["id"]: f for f in sa["features"]}
        if set(features_g) != set(features_a):
            problems.append(f"{name}: feature ids: golden {sorted(features_g)}, actual {sorted(features_a)}")
        for fid in sorted(set(features_g) & set(features_a)):
            problems += _compare_feature(f"{name}: feature {fid}", features_a[fid], features_g[fid], tol)
    return problems


def _close(a, b, limit) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= limit


def _compare_feature(where: str, fa: dict, fg: dict, tol: RegressionTolerances) -> list[str]:
    problems = []
    if fa["passed"] != fg["passed"]:
        problems.append(f"{where}: golden passed={fg['passed']}, actual passed={fa['passed']} {fa['failures']}")
    for key in CAMERA_NAMES:
        og, oa = fg[key]["observations"], fa[key]["observations"]
        if len(og) != len(oa):
            problems.append(f"{where}: {key}: golden {len(og)} observations, actual {len(oa)}")
            continue
        for n, (g, a) in enumerate(zip(og, oa, strict=True)):
            for axis in ("u", "v"):
                if not _close(a["truth"][axis], g["truth"][axis], tol.pixel_abs):
                    problems.append(
                        f"{where}: {key}[{n}] truth {axis}: golden {g['truth'][axis]:.4f}, "
                        f"actual {a['truth'][axis]:.4f}"
                    )
                da, dg = a["detected"], g["detected"]
                va, vg = (da or {}).get(axis), (dg or {}).get(axis)
                if not _close(va, vg, tol.pixel_abs):
                    problems.append(f"{where}: {key}[{n}] detected {axis}: golden {vg}, actual {va}")
    if ("epipolar" in fa) != ("epipolar" in fg):
        problems.append(f"{where}: seen by both cameras: golden {'epipolar' in fg}, actual {'epipolar' in fa}")
        return problems
    if "epipolar" in fg:
        for direction in ("1to2", "2to1"):
            g, a = fg["epipolar"][direction]["detected"], fa["epipolar"][direction]["detected"]
            for field in ("v_residual", "perpendicular"):
                vg, va = (g or {}).get(field), (a or {}).get(field)
                # The v residual scales with the curve's slope: compare it in proportion.
                limit = tol.pixel_abs * (1 + abs(vg or 0)) if field == "v_residual" else tol.pixel_abs
                if not _close(va, vg, limit):
                    problems.append(f"{where}: epipolar {direction} detected {field}: golden {vg}, actual {va}")
        g, a = fg["structure"]["detected"], fa["structure"]["detected"]
        vg, va = (g or {}).get("relative"), (a or {}).get("relative")
        if not _close(va, vg, tol.structure_relative):
            problems.append(f"{where}: structure relative error: golden {vg}, actual {va}")
    return problems


def compare_dense_numbers(actual: dict, golden: dict, tol: RegressionTolerances = REGRESSION) -> list[str]:
    """Differences between two ``dense.json`` (``validate.golden.dense_numbers``) beyond the tolerances.

    Per scenario and dense check: pass/fail; counts (``dense_count_relative``); check 3's
    fraction within tolerance (``dense_fraction_abs``) and misalignment
    (``dense_misalignment_px``) per direction; check 4's worst ratio
    (``dense_consistency_cells``); the marker ids exactly. Checks 1 and 2 sit at rounding
    level and are compared as pass/fail only.
    """
    problems = []
    scenarios_g, scenarios_a = golden.get("scenarios", {}), actual.get("scenarios", {})
    if set(scenarios_g) != set(scenarios_a):
        problems.append(f"scenarios: golden {sorted(scenarios_g)}, actual {sorted(scenarios_a)}")
    for name in sorted(set(scenarios_g) & set(scenarios_a)):
        for check, cg in scenarios_g[name].items():
            ca = scenarios_a[name].get(check)
            where = f"{name}: {check}"
            if ca is None or ca["passed"] != cg["passed"]:
                problems.append(
                    f"{where}: golden passed={cg['passed']}, actual "
                    f"{'missing' if ca is None else 'passed=' + str(ca['passed'])}"
                )
                continue
            if abs(ca["count"] - cg["count"]) > tol.dense_count_relative * max(cg["count"], 1):
                problems.append(f"{where}: count: golden {cg['count']}, actual {ca['count']}")
            if check == "dense_photometric":
                for dg, da in zip(cg["directions"], ca["directions"], strict=False):
                    if not _close(da["fraction_within"], dg["fraction_within"], tol.dense_fraction_abs):
                        problems.append(
                            f"{where} {dg['direction']}: fraction within: golden "
                            f"{dg['fraction_within']:.4f}, actual {da['fraction_within']:.4f}"
                        )
                    if not _close(da["misalignment_px"], dg["misalignment_px"], tol.dense_misalignment_px):
                        problems.append(
                            f"{where} {dg['direction']}: misalignment: golden "
                            f"{dg['misalignment_px']}, actual {da['misalignment_px']}"
                        )
            if check == "dense_consistency" and not _close(ca["worst"], cg["worst"], tol.dense_consistency_cells):
                problems.append(f"{where}: worst: golden {cg['worst']}, actual {ca['worst']}")
            if check == "dense_markers" and (ca["on_own_id"], ca["off"]) != (cg["on_own_id"], cg["off"]):
                problems.append(
                    f"{where}: golden {cg['on_own_id']} on their id, off {cg['off']}; "
                    f"actual {ca['on_own_id']}, off {ca['off']}"
                )
    return problems
