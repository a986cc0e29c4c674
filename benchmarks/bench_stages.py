"""Where a single-pass render's time goes, stage by stage, and what ``validate`` costs per pair.

    python -m benchmarks stages [--quick]

cam1 of fig4a at 800 x 300 (``--quick``: 96 x 36), 3 x 3 supersampling, the bands rendered
one after another so that POV-Ray's own parse and trace times (from its statistics) add
up; then a whole pair rendered and validated (``render.main`` and ``validate.main``).
The dense trace of cam1 (``render.dense_trace.trace_camera``) is a stage too.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

import render
import scenes
import validate
from core.sidecar import ImageRecord, PovrayRecord, RenderRecord, ScenarioRef, SceneRecord, Sidecar
from render import dense_trace, images, povray, single_pass

from .timing import measure, run_povray

ROOT = Path(__file__).resolve().parents[1]
FIG4A = ROOT / "scenes/scenarios/fig4a.toml"


def _stages(executable: str, scratch: Path, width: int, height: int, n: int = 3) -> dict:

    scenario = scenes.load_scenario(FIG4A, width=width, height=height)
    camera = scenario.cameras[0]
    stages = {}
    text, stages["scene text (scenes.scene_text)"] = measure(scenes.scene_text, scenario.scene)
    _, stages["probe (single_pass.probe, uncached)"] = measure(single_pass.probe, executable, scratch / "probe", None)
    behaviour = single_pass.probe(executable, scratch / "probe", scratch / "probe.json")
    (scratch / "scene.inc").write_text(text)
    bands = single_pass.band_ranges(camera.width)

    def mesh_texts():
        return [single_pass.mesh_camera_text(camera, columns, behaviour, n) for columns in bands]

    meshes, stages["camera mesh text (mesh_camera_text)"] = measure(mesh_texts)
    parse = trace = 0.0
    runs = {"wall": 0.0, "cpu": 0.0, "cpu_self": 0.0, "cpu_children": 0.0}
    outputs = []
    for index, (mesh, w, h, _) in enumerate(meshes):
        name = f"band{index:03d}"
        (scratch / f"{name}.pov").write_text('#version 3.7;\n#include "scene.inc"\n' + mesh)
        argv = povray.render_argv(executable, f"{name}.pov", f"{name}.png", w, h, povray.QUALITY_OPTIONS)
        stats, cost = measure(run_povray, argv, scratch)
        parse += stats.get("parse", 0.0)
        trace += stats.get("trace", 0.0)
        for key in runs:
            runs[key] += cost[key]
        outputs.append(scratch / f"{name}.png")
    stages["POV-Ray runs, one band after another (process wall, CPU)"] = runs
    stages["  of which POV-Ray parse (its statistics)"] = {"wall": parse}
    stages["  of which POV-Ray trace (its statistics)"] = {"wall": trace}
    stages["  of which start-up and shut-down (the rest of the wall)"] = {
        "wall": max(0.0, runs["wall"] - parse - trace)
    }

    def stack():
        image = np.empty((camera.height, camera.width, 3), dtype=np.uint16)
        for (_mesh, _w, _h, row0), columns, path in zip(meshes, bands, outputs, strict=True):
            pixels = povray.read_png16(path)[row0 : row0 + n * camera.height, 1 : 1 + n * len(columns)]
            image[:, columns.start : columns.stop] = single_pass.box_average(pixels, n)
        return image

    image, stages["reading the bands, stacking and 3 x 3 reduction"] = measure(stack)
    images.write_image(scratch / "warm-up.png", image[:2, :2], {}, bits=16)  # OpenImageIO's first-use cost
    _, stages["image writing (16-bit PNG with metadata)"] = measure(
        images.write_image, scratch / "cam1.png", image, {"camera": "cam1"}, bits=16
    )

    def sidecar():
        spec = scenario.camera_specs[0]
        sidecar = Sidecar.build(
            scenario=ScenarioRef(name=scenario.name, file=str(FIG4A), sha256="0" * 64, width=scenario.width),
            camera_name="cam1",
            camera=camera,
            camera_spec=spec,
            features=scenario.scene.features,
            image=ImageRecord(
                file="cam1.png", format="png", bits=16, encoding="sRGB", width=camera.width, height=camera.height
            ),
            render=RenderRecord(mode="single-pass", antialias=True),
            povray=PovrayRecord(version=povray.povray_version(executable)),
            scene=SceneRecord.of(text, "scene.pov"),
            not_seen=(),
        )
        sidecar.save(scratch / "cam1.json")

    _, stages["sidecar (ground truth: projections of every feature) and writing it"] = measure(sidecar)
    stages["dense trace of the camera (render.dense_trace.trace_camera)"] = _dense(scratch, scenario, executable)
    return {
        name: {k: (round(v, 4) if isinstance(v, float) else v) for k, v in cost.items()}
        for name, cost in stages.items()
    }


def _dense(scratch: Path, scenario, executable: str) -> dict:
    """``render.dense_trace.trace_camera`` of cam1 (every pixel centre traced by POV-Ray), wall and CPU."""

    _, cost = measure(
        dense_trace.trace_camera,
        scenes.scene_text(scenario.scene),
        scenes.scene_objects(scenario.scene),
        scenario.cameras[0],
        scratch / "dense",
        executable=executable,
        camera_name="cam1",
    )
    return cost


#: Issue 18 part 4: the whole pair (render, dense ground truth, validation) at most this many
#: times the render of its two cameras alone, on CPU.
PAIR_TARGET = 2.0


def _pair(scratch: Path, quick: bool) -> dict:
    """fig4a's pair (uniform 3 x 3, single pass): its two cameras rendered alone, then the whole pair.

    Side by side in one run: ``render alone`` is ``render.render_scenario(..., dense=False)``
    into its own folder; the whole pair is the render with its dense ground truth
    (``render.render_scenario``, the default) and ``validate.main`` of it. Wall and CPU
    (this process and POV-Ray) of each; ``whole_over_render_alone`` the CPU and wall
    quotients of (render with dense + validate) over the render alone, against
    :data:`PAIR_TARGET` on CPU.
    """

    width, height = (160, 60) if quick else (800, 300)
    out = scratch / "pair"

    args = {"width": width, "height": height} if quick else {}
    scenario = scenes.load_scenario(FIG4A, **args)
    _, alone = measure(render.render_scenario, scenario, scratch / "pair-alone", dense=False)
    shutil.rmtree(scratch / "pair-alone", ignore_errors=True)
    _, rendered = measure(render.render_scenario, scenario, out)
    report, validated = measure(validate.main, [FIG4A], out, render_missing=False, **args)
    shutil.rmtree(out, ignore_errors=True)
    whole = {key: rendered[key] + validated[key] for key in ("wall", "cpu")}
    cpu_ratio = round(whole["cpu"] / alone["cpu"], 3)
    # POV-Ray's floor: the whole pair's POV-Ray CPU (the cameras, the dense trace of every pixel,
    # the occlusion rays, validate's id images) with no Python beyond the render alone's own
    povray_cpu = rendered["cpu_children"] + validated["cpu_children"]
    floor = round((povray_cpu + alone["cpu_self"]) / alone["cpu"], 3)
    return {
        "size": [width, height],
        "render alone (dense=False)": alone,
        "render pair (render.main)": rendered,
        "validate pair (validate.main)": validated,
        "whole_over_render_alone": {"cpu": cpu_ratio, "wall": round(whole["wall"] / alone["wall"], 3)},
        "povray_floor": {
            "cpu": floor,
            "povray_cpu": round(povray_cpu, 4),
            "python_cpu": round(rendered["cpu_self"] + validated["cpu_self"] - alone["cpu_self"], 4),
        },
        "target": {"target": PAIR_TARGET, "on": "cpu", "measured": cpu_ratio, "met": cpu_ratio <= PAIR_TARGET},
        "passed": bool(report.get("passed")),
    }


def run(executable: str, quick: bool = False) -> dict:
    width, height = (96, 36) if quick else (800, 300)
    with tempfile.TemporaryDirectory(prefix="bench-stages-") as scratch:
        scratch = Path(scratch)
        stages = _stages(executable, scratch, width, height)
        pair = _pair(scratch, quick)
    return {
        "scene": "fig4a cam1, single pass, 3 x 3",
        "width": width,
        "height": height,
        "stages": stages,
        "pair": {k: _rounded(v) for k, v in pair.items()},
    }


def _rounded(value):
    """A cost's floats to 4 decimals (other values as they are)."""
    if isinstance(value, dict):
        return {key: round(v, 4) if isinstance(v, float) else v for key, v in value.items()}
    return value


def markdown(result: dict) -> list[str]:
    lines = [
        f"## Stages: {result['scene']} at {result['width']} x {result['height']}",
        "",
        "| stage | wall | CPU |",
        "|---|---|---|",
    ]
    for name, cost in result["stages"].items():
        wall = "n/a" if cost.get("wall") is None else f"{cost['wall']:.3f} s"
        cpu = f"{cost['cpu']:.3f} s" if "cpu" in cost else ""
        note = f" ({cost['note']})" if "note" in cost else ""
        lines.append(f"| {name}{note} | {wall} | {cpu} |")
    pair = result["pair"]
    lines += [
        "",
        f"Per pair at {pair['size'][0]} x {pair['size'][1]}: rendering both cameras "
        f"{pair['render pair (render.main)']['wall']:.2f} s wall "
        f"({pair['render pair (render.main)']['cpu']:.2f} s CPU), validating them "
        f"{pair['validate pair (validate.main)']['wall']:.2f} s wall "
        f"({pair['validate pair (validate.main)']['cpu']:.2f} s CPU); report passed: {pair['passed']}.",
        "",
        f"The whole pair (render with dense ground truth, then validate) against its two cameras rendered "
        f"alone ({pair['render alone (dense=False)']['wall']:.2f} s wall, "
        f"{pair['render alone (dense=False)']['cpu']:.2f} s CPU): "
        f"{pair['whole_over_render_alone']['cpu']:.2f}x CPU ({pair['whole_over_render_alone']['wall']:.2f}x wall); "
        f"target at most {pair['target']['target']}x on CPU: {'met' if pair['target']['met'] else 'NOT met'}. "
        f"POV-Ray's floor: the whole pair's POV-Ray CPU ({pair['povray_floor']['povray_cpu']:.2f} s: the cameras, "
        f"the dense trace, the occlusion rays, the id images) with no Python beyond the render alone's is "
        f"{pair['povray_floor']['cpu']:.2f}x; the Python that the dense ground truth and validation add is "
        f"{pair['povray_floor']['python_cpu']:.2f} s.",
    ]
    return lines
