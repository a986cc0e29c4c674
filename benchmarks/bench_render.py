"""Slits vs single pass: wall time of the same panorama, measured side by side in one run.

    python -m benchmarks render

Renders cam1 of ``scenes/scenarios/tiny.toml`` (160 x 96, no antialiasing) both ways into a
temporary folder, checks that they agree, and prints the times and their ratio.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(width: int = 160, height: int = 96) -> dict:
    import scenes
    from render import pipeline, povray, single_pass

    executable = povray.find_povray()
    scenario = scenes.load_scenario(ROOT / "scenes/scenarios/tiny.toml", width=width, height=height)
    text = scenes.scene_text(scenario.scene)
    camera = scenario.cameras[0]
    times, images = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench-render-") as scratch:
        single_pass.probe(executable, Path(scratch) / "probe", Path(scratch) / "probe.json")  # not timed
        for mode in ("single-pass", "slits"):
            start = time.perf_counter()
            images[mode], _ = pipeline.render_camera(text, camera, Path(scratch) / mode, mode=mode,
                                                     antialias=False, executable=executable,
                                                     probe_cache=Path(scratch) / "probe.json")
            times[mode] = time.perf_counter() - start
    difference = np.abs(images["slits"].astype(float) - images["single-pass"]).max(-1) / 257.0
    agree = float(np.mean(difference <= 2.0))
    ratio = times["slits"] / times["single-pass"]
    print(f"render {width} x {height}: single-pass {times['single-pass']:.2f} s, "
          f"slits ({width} runs, 32 concurrent) {times['slits']:.2f} s; "
          f"slits / single-pass = {ratio:.1f}x; pixels within 2/255: {agree:.4%}")
    return {"seconds": times, "ratio": ratio, "agree": agree}


if __name__ == "__main__":
    main()
