"""Slits vs single pass: wall time and agreement of the same panorama, side by side in one run.

    python -m benchmarks render

Renders cam1 of ``scenes/scenarios/tiny.toml`` (160 x 96) both ways into a temporary
folder, without antialiasing and with it (3 x 3 supersampling, the fig4a setting), and
prints the times, their ratio, the fraction of pixels within 2/255 between the modes and
the worst marker centroid difference between the modes and against the ground truth.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(width: int = 160, height: int = 96) -> dict:
    import scenes
    from render import groundtruth, pipeline, povray, single_pass
    from tests.fixtures_render import marker_centroid

    executable = povray.find_povray()
    scenario = scenes.load_scenario(ROOT / "scenes/scenarios/tiny.toml", width=width, height=height)
    text = scenes.scene_text(scenario.scene)
    camera = scenario.cameras[0]
    features = scenario.scene.features
    observed = groundtruth.observations_of(camera, np.array([f.position for f in features]))
    seen = [(f, o) for f, obs in zip(features, observed) for o in obs if o["visible"]]
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench-render-") as scratch:
        probe_cache = Path(scratch) / "probe.json"
        single_pass.probe(executable, Path(scratch) / "probe", probe_cache)  # not timed
        for antialias in (False, True):
            times, images = {}, {}
            for mode in ("single-pass", "slits"):
                start = time.perf_counter()
                images[mode], _ = pipeline.render_camera(
                    text, camera, Path(scratch) / f"{mode}-{antialias}", mode=mode, antialias=antialias,
                    supersample=3, executable=executable, probe_cache=probe_cache)
                times[mode] = time.perf_counter() - start
            difference = np.abs(images["slits"].astype(float) - images["single-pass"]).max(-1) / 257.0
            between, truth = 0.0, 0.0
            for feature, obs in seen:
                found = [marker_centroid(images[m], feature.marker.rgb, obs["u"], obs["v"]) for m in images]
                if None in found:
                    continue
                between = max(between, float(np.hypot(*np.subtract(found[0], found[1]))))
                truth = max(truth, *(float(np.hypot(c[0] - obs["u"], c[1] - obs["v"])) for c in found))
            agree = float(np.mean(difference <= 2.0))
            ratio = times["slits"] / times["single-pass"]
            label = "antialiased (3 x 3)" if antialias else "no antialiasing"
            print(f"render {width} x {height}, {label}: single-pass {times['single-pass']:.2f} s, "
                  f"slits ({width} runs, 32 concurrent) {times['slits']:.2f} s; slits / single-pass = {ratio:.1f}x; "
                  f"pixels within 2/255: {agree:.4%}; markers: modes differ by <= {between:.3f} px, "
                  f"<= {truth:.3f} px from the truth")
            results[label] = {"seconds": times, "ratio": ratio, "agree": agree,
                              "centroid_between": between, "centroid_truth": truth}
    return results


if __name__ == "__main__":
    main()
