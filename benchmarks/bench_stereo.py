"""The curve matcher against OpenCV's StereoSGBM on the same pair with the same number of labels.

    python -m benchmarks stereo [--quick]

fig4a rendered at 800 x 300 (``--quick``: 320 x 120, with ``--test-size`` 216 x 81, the test
suite's; no dense ground truth, it is not scored here) into a scratch folder; its depth range from its sparse matches
(``stereo.labels.depth_range``, once). Then, side by side and alternated (3 rounds; 1 with
``--quick``): ``stereo.matcher.match`` on one thread (``jobs=1``: both directions one after
the other, all its passes and the left-right check) and one ``cv2.StereoSGBM`` ``compute``
on the same panoramas (8-bit luminance, camera 2 at camera 1's rows) with ``numDisparities``
the curve matcher's label count from camera 1
(at every pixel, 1 px apart), rounded up to 16, in OpenCV's two modes: ``MODE_HH``, the 8-path
aggregation the curve matcher does (the target is judged on it), and the default
``MODE_SGBM`` (5 paths, a single sweep over the image). The ratio of the medians is the number
to read, wall and CPU; the target is judged on CPU. Memory: the curve matcher's peak of traced
Python/NumPy allocations (``tracemalloc``) against the size of its ``(H, W, D)`` cost volume
in ``uint16`` and in float32.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import tracemalloc
from pathlib import Path

import render
import scenes
from stereo import baselines, labels, load_pair, matcher
from stereo.tolerances import MATCHER

from .timing import alternated, ratio

#: The curve matcher without its last step (docs/stereo-matcher.md, "Slanted windows").
PASSES_ONLY = MATCHER.with_(pm_iterations=0)

ROOT = Path(__file__).resolve().parents[1]
FIG4A = ROOT / "scenes/scenarios/fig4a.toml"
#: The issue's target: the curve matcher at most this many times StereoSGBM's time.
TARGET_RATIO = 10.0
#: ``--quick --test-size`` (tests/benchmarks): a size below the quick run's 320 x 120 at which
#: ``depth_range`` finds its 12 sparse matches with a margin: 19 (320 x 120: 14; 200 x 75: just 12;
#: 208 x 78, 232 x 87 and 240 x 90: 8-11, too few; 160 x 60: 7).
TEST_SIZE = (216, 81)


def _label_count(pair, depth_range) -> int:
    """How many labels the curve matcher searches from camera 1 (``stereo.labels``, as the matcher computes them)."""
    lo, hi = labels.camera_column_range(*pair.cameras, depth_range, MATCHER.range_step)
    return len(labels.labels(lo, hi, MATCHER.label_step, labels.base_columns(lo, hi)))


def _peak(fn):
    tracemalloc.start()
    try:
        result = fn()
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def run(executable: str | None = None, quick: bool = False, test_size: bool = False) -> dict:
    width, height = TEST_SIZE if test_size else (320, 120) if quick else (800, 300)
    repeats = 1 if quick else 3
    scratch = Path(tempfile.mkdtemp(prefix="bench-stereo-"))
    try:
        scenario = scenes.load_scenario(FIG4A, width=width, height=height)
        folder = render.render_scenario(scenario, scratch, dense=False).folder
        pair = load_pair(folder)
        depth_range = labels.depth_range(pair)
        count = _label_count(pair, depth_range)
        first, second, _ = baselines.same_rows(pair)
        low, _ = baselines.sgbm_labels(pair, depth_range)
        sgbm_labels = 16 * math.ceil(count / 16)
        cases = {
            "curve": lambda: matcher.match(pair, depth_range=depth_range, jobs=1),
            "curve_passes": lambda: matcher.match(pair, depth_range=depth_range, options=PASSES_ONLY, jobs=1),
            "sgbm": lambda: baselines.run_sgbm(first, second, low, sgbm_labels, paths=5),
            "sgbm_hh": lambda: baselines.run_sgbm(first, second, low, sgbm_labels, paths=8),
        }
        results = alternated(cases, repeats)
        estimate, peak = _peak(lambda: matcher.match(pair, depth_range=depth_range, jobs=1))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    h, w = pair.shape
    for case in results.values():
        case.pop("last", None)
    measured = ratio(results, "curve", "sgbm_hh", "cpu")  # judged on CPU, as the render targets (docs/bench.md)
    return {
        "scene": "fig4a",
        "width": w,
        "height": h,
        "depth_range_m": [round(z, 4) for z in depth_range],
        "labels": count,
        "sgbm_num_disparities": sgbm_labels,
        "sgbm_min_disparity": low,
        "cases": results,
        "ratio": {
            "curve / sgbm_hh": {"wall": ratio(results, "curve", "sgbm_hh"), "cpu": measured},
            "curve / sgbm": {"wall": ratio(results, "curve", "sgbm"), "cpu": ratio(results, "curve", "sgbm", "cpu")},
            "curve_passes / sgbm_hh": {
                "wall": ratio(results, "curve_passes", "sgbm_hh"),
                "cpu": ratio(results, "curve_passes", "sgbm_hh", "cpu"),
            },
        },
        "target": {"target": TARGET_RATIO, "measured": measured, "on": "cpu", "met": measured <= TARGET_RATIO},
        "valid_fraction": round(float(estimate.valid.mean()), 4),
        "curve_peak_traced_bytes": peak,
        "volume_uint16_bytes": h * w * count * 2,
        "volume_float32_bytes": h * w * count * 4,
    }


def markdown(result: dict) -> list[str]:
    c = result["cases"]
    mib = 2**20
    return [
        f"## Stereo: the curve matcher against StereoSGBM ({result['scene']}, {result['width']} x {result['height']})",
        "",
        f"Same pair, same number of labels ({result['labels']} from camera 1; SGBM "
        f"numDisparities {result['sgbm_num_disparities']} from {result['sgbm_min_disparity']}), depth range "
        f"{result['depth_range_m'][0]:.2f} .. {result['depth_range_m'][1]:.2f} m from sparse matches; medians of "
        f"{len(c['curve']['runs'])} alternated runs.",
        "",
        "| case | wall | CPU |",
        "|---|---|---|",
        f"| curve matcher (`stereo.matcher.match`: both directions, left-right check) | {c['curve']['wall']:.2f} s | "
        f"{c['curve']['cpu']:.2f} s |",
        f"| the same without its last step, the slanted windows (`pm_iterations` 0) | "
        f"{c['curve_passes']['wall']:.2f} s | {c['curve_passes']['cpu']:.2f} s |",
        f"| OpenCV StereoSGBM `MODE_HH` (8 paths, one `compute`, 8-bit) | {c['sgbm_hh']['wall']:.3f} s | "
        f"{c['sgbm_hh']['cpu']:.3f} s |",
        f"| OpenCV StereoSGBM `MODE_SGBM` (5 paths, one `compute`, 8-bit) | {c['sgbm']['wall']:.3f} s | "
        f"{c['sgbm']['cpu']:.3f} s |",
        "",
        f"Ratio curve / SGBM-HH (8 paths, as the curve matcher): {result['ratio']['curve / sgbm_hh']['wall']:.1f}x "
        f"wall ({result['ratio']['curve / sgbm_hh']['cpu']:.1f}x CPU); curve / SGBM (5 paths): "
        f"{result['ratio']['curve / sgbm']['wall']:.1f}x wall ({result['ratio']['curve / sgbm']['cpu']:.1f}x CPU); "
        f"target at most {result['target']['target']:g}x CPU against the 8-path mode: "
        f"{'met' if result['target']['met'] else 'NOT met'}; without the slanted windows "
        f"{result['ratio']['curve_passes / sgbm_hh']['cpu']:.1f}x CPU. Memory: the curve matcher's traced peak "
        f"{result['curve_peak_traced_bytes'] / mib:.0f} MiB; one (H, W, D) volume is "
        f"{result['volume_uint16_bytes'] / mib:.0f} MiB in uint16, {result['volume_float32_bytes'] / mib:.0f} MiB "
        f"in float32. {100 * result['valid_fraction']:.1f} % of camera 1's pixels valid.",
    ]
