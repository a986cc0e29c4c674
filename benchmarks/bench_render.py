"""Rendering against the ray tracer's own limits, measured side by side in one run.

    python -m benchmarks render [--quick]

Three parts (docs/bench.md says what every number means):

- ``fig4a``: cam1 of ``scenes/scenarios/fig4a.toml`` at 800 x 300 (``--quick``: 96 x 36), every
  render mode and its limit, each case run ``repeats`` times alternated, medians;
- ``width_sweep``: the same scene at ``W = 250 .. 4000`` columns, ``H = 100`` (one run each);
- ``expensive``: the scene with a glass ball and an area light, so that tracing dominates.

The limits are plain POV-Ray renders of the same scene (a ``perspective`` camera at cam1's
middle pose, the panorama's ``f`` and size): ``plain`` traces one ray per pixel, as
single pass without antialiasing does; ``plain_3x`` is 3W x 3H without antialiasing, the
rays of 3 x 3 supersampling; ``povray_aa`` is POV-Ray's own adaptive antialiasing of the
W x H image, ``+A0.1 +AM1 +R3`` (the threshold the issue measured with), and
``povray_aa_same_threshold`` the same at our adaptive threshold.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import scenes
from core.sidecar import observe
from render import pipeline, povray, single_pass
from render.adapters import Quality
from render.adaptive import DEFAULT_THRESHOLD, am1_options
from render.options import RenderOptions

from .timing import alternated, ratio

ROOT = Path(__file__).resolve().parents[1]
FIG4A = ROOT / "scenes/scenarios/fig4a.toml"

#: The issue's targets, on the ratio of CPU times (this process and POV-Ray's, medians; the
#: wall ratio is reported beside it: on a shared 2-core machine a run of many concurrent POV-Ray
#: processes takes a larger share of the cores than one plain run, so wall flatters the modes).
TARGETS = {
    "single_pass / plain": 1.1,
    "single_pass_adaptive / povray_aa": 1.2,
    "slits / single_pass": 3.0,
    "slits_3x3 / single_pass_3x3": 3.0,
}

#: A scene with nothing in it: what a slit costs POV-Ray when there is nothing to trace (its
#: per-frame work: the frame's parse of the driver, set-up, output), the floor of the slit mode.
EMPTY_SCENE = "// benchmark only: nothing to trace\nbackground { rgb <0, 0, 0> }\n"

#: Glass and an area light added to the room: rays that cost far more than parsing.
EXPENSIVE_EXTRA = """
// benchmark only: an area light (6 x 6 shadow rays) and a glass ball, so that tracing dominates
light_source { <0.5, -1.9, 4.0> rgb 0.45 area_light <2.0, 0, 0>, <0, 0, 2.0>, 6, 6 circular orient }
sphere { <-0.6, 0.5, 4.2>, 0.7 pigment { rgbf <0.98, 0.98, 0.98, 0.92> }
  finish { specular 0.6 roughness 0.01 reflection 0.08 } interior { ior 1.5 } }
"""


def plain_camera_sdl(camera, width: int, height: int) -> str:
    """A ``perspective`` camera at ``camera``'s middle pose with its ``f``, ``width x height`` pixels."""

    mid = np.array([(camera.width - 1) / 2.0])
    cam_from_world, centre = camera.frames(mid)
    i, j, k = cam_from_world[0]
    scale = width / camera.width  # the same f at a supersampled size
    f = camera.f * scale
    return (
        f"camera {{ perspective location {povray.vec(centre[0])} direction {povray.vec(k)} "
        f"up {povray.vec(-j * height / f)} right {povray.vec(i * width / f)} }}\n"
    )


class Cases:
    """The render cases of one scene and camera, in a scratch folder; each call renders from scratch."""

    def __init__(self, scene_text: str, camera, scratch: Path, executable: str, threshold: float):

        self.text, self.camera, self.executable, self.threshold = scene_text, camera, executable, threshold
        self.scratch = Path(scratch)
        self.scratch.mkdir(parents=True, exist_ok=True)
        (self.scratch / "scene.inc").write_text(scene_text)
        self.probe = self.scratch.parent / "probe.json"  # shared by the cases of one run
        single_pass.probe(executable, self.scratch / "probe", self.probe)  # cached, not timed
        self.count = 0

    def plain(self, scale: int = 1, options: tuple[str, ...] = ("-A",), empty: bool = False):

        w, h = self.camera.width * scale, self.camera.height * scale
        name = f"plain{scale}-{'-'.join(o.strip('+-') for o in options)}{'-empty' if empty else ''}"
        if empty and not (self.scratch / "empty.inc").exists():
            (self.scratch / "empty.inc").write_text(EMPTY_SCENE)
        (self.scratch / f"{name}.pov").write_text(
            f'#version 3.7;\n#include "{"empty" if empty else "scene"}.inc"\n' + plain_camera_sdl(self.camera, w, h)
        )
        return lambda: povray.run(self.executable, self.scratch, f"{name}.pov", f"{name}.png", w, h, options)

    def render(
        self, mode: str, antialias: bool, sampling: str = "uniform", text: str | None = None, band: int | None = None
    ):
        """A case of ``render_camera`` in ``mode`` (``band``: single-pass columns per run; None: the default)."""

        def go():
            self.count += 1
            result = pipeline.render_camera(
                self.text if text is None else text,
                self.camera,
                self.scratch / f"{mode}-{self.count}",
                mode=mode,
                quality=Quality(antialias, 3, sampling, self.threshold),
                executable=self.executable,
                options=None if band is None else RenderOptions(band=band),
                probe_cache=self.probe,
                label="bench",
            )
            return result.image, result.settings

        return go

    def all(self, names=None) -> dict:

        cases = {
            "plain": self.plain(1),
            "plain_3x": self.plain(3),
            "povray_aa": self.plain(1, ("+A0.1", "+AM1", "+R3")),
            "povray_aa_same_threshold": self.plain(1, am1_options(self.threshold, 3)),
            "single_pass": self.render("single-pass", False),
            "single_pass_3x3": self.render("single-pass", True),
            "single_pass_adaptive": self.render("single-pass", True, "adaptive"),
            "slits": self.render("slits", False),
            "slits_3x3": self.render("slits", True),
            "slits_empty": self.render("slits", False, text=EMPTY_SCENE),
            # one POV-Ray run of every column: the mesh camera's own work, not our bands'
            "single_pass_empty": self.render("single-pass", False, text=EMPTY_SCENE, band=self.camera.width),
            "plain_empty": self.plain(1, empty=True),
        }
        return {name: case for name, case in cases.items() if names is None or name in names}


def _quality(camera, features, reference, other) -> dict:
    """Pixels within 2/255 and the worst marker-centroid distance between two renders of one camera."""
    from tests.fixtures_render import marker_centroid  # the test helpers are not part of the installed packages

    difference = np.abs(reference.astype(np.float64) - other).max(-1) / 257.0
    worst, markers = 0.0, 0
    for observed in observe(camera, features):
        feature = observed.feature
        for obs in (o.as_dict() for o in observed.visible):
            a = marker_centroid(reference, feature.marker.rgb, obs["u"], obs["v"])
            b = marker_centroid(other, feature.marker.rgb, obs["u"], obs["v"])
            if a is None or b is None:
                continue
            markers += 1
            worst = max(worst, float(np.hypot(a[0] - b[0], a[1] - b[1])))
    return {
        "pixels_within_2_255": round(float(np.mean(difference <= 2.0)), 6),
        "worst_centroid_px": round(worst, 5),
        "markers": markers,
    }


def _summary(results: dict) -> dict:
    """Medians and the ratios to each case's limit."""
    cases = {
        name: {k: r[k] for k in ("wall", "cpu", "cpu_self", "cpu_children", "runs")} for name, r in results.items()
    }
    pairs = [
        ("single_pass", "plain"),
        ("single_pass_3x3", "plain_3x"),
        ("single_pass_3x3", "povray_aa"),
        ("single_pass_adaptive", "povray_aa"),
        ("single_pass_adaptive", "povray_aa_same_threshold"),
        ("single_pass_adaptive", "single_pass_3x3"),
        ("slits", "single_pass"),
        ("slits_3x3", "single_pass_3x3"),
        ("slits", "plain"),
        ("slits_3x3", "plain_3x"),
    ]
    ratios = {}
    for name, limit in pairs:
        if name in results and limit in results:
            ratios[f"{name} / {limit}"] = {
                "wall": ratio(results, name, limit),
                "cpu": ratio(results, name, limit, "cpu"),
            }
    floors = _floors(results)
    targets = {}
    for key, target in TARGETS.items():
        if key in ratios:
            measured = ratios[key]["cpu"]
            targets[key] = {
                "target": target,
                "measured": measured,
                "on": "cpu",
                "met": measured <= target,
                "over_by": round(max(0.0, measured / target - 1.0), 3),
            }
            if key in floors:
                targets[key]["floor"] = floors[key]["cpu"]
    return {"cases": cases, "ratios": ratios, "targets": targets, "floors": floors}


def _floors(results: dict) -> dict:
    """The lowest CPU ratio a target's mode can reach where POV-Ray itself sets a cost (docs/bench.md).

    - ``slits / single_pass``: a slit render cannot cost less than POV-Ray's per-frame work
      for its ``W`` frames (``slits_empty``: the same slits of a scene with nothing in it)
      plus tracing the panorama's rays once (``plain``: one ray per pixel, one parse).
    - ``single_pass / plain``: the single pass traces the same rays as ``plain`` at the same
      cost per ray; what it adds is fixed work, measured on a scene with nothing in it. Of
      that, POV-Ray's own is its mesh camera's (the UV-mapped mesh parsed and a ray made per
      pixel from it: ``single_pass_empty``, one POV-Ray run of every column, its POV-Ray CPU
      beyond ``plain_empty``'s, a plain camera's run of the same empty scene); the floor is
      ``plain`` plus that. ``with_python`` is ``plain``'s POV-Ray CPU, that, and the empty
      single pass's Python (mesh text, reading the band): what the mode would cost with our
      Python as it is and no more than one band.
    - ``single_pass_adaptive / povray_aa``: the quality bar needs our threshold (about 0.02,
      docs/render.md), and POV-Ray's own method 1 at that threshold
      (``povray_aa_same_threshold``) already costs this much more than at 0.1.
      ``with_centre_run`` adds what POV-Ray's method 1 forces on a box mean: it stores the
      centre ray twice in a supersampled pixel (render/adaptive.py), so the centre ray of
      every pixel is rendered apart (``plain``'s CPU), and both runs go through the mesh
      camera (its fixed work twice, as in ``single_pass / plain``): the lowest an exact
      adaptive box mean through POV-Ray's own method 1 can cost.
    """
    floors = {}
    cpu = {name: r["cpu"] for name, r in results.items()}
    if {"slits_empty", "plain", "single_pass"} <= cpu.keys():
        floors["slits / single_pass"] = {
            "cpu": round((cpu["slits_empty"] + cpu["plain"]) / cpu["single_pass"], 3),
            "from": "(slits_empty + plain) / single_pass",
        }
    mesh_camera = None  # the mesh camera's fixed POV-Ray CPU, where the empty cases ran
    if {"single_pass_empty", "plain_empty", "plain"} <= cpu.keys():
        children = {name: r["cpu_children"] for name, r in results.items()}
        mesh_camera = max(0.0, children["single_pass_empty"] - children["plain_empty"])
        python = results["single_pass_empty"]["cpu_self"]
        floors["single_pass / plain"] = {
            "cpu": round((cpu["plain"] + mesh_camera) / cpu["plain"], 3),
            "with_python": round((children["plain"] + mesh_camera + python) / cpu["plain"], 3),
            "from": "(plain + POV-Ray CPU of single_pass_empty (one band) - of plain_empty) / plain; with_python: "
            "plain's POV-Ray CPU instead of its CPU, + single_pass_empty's Python CPU",
        }
    if {"povray_aa_same_threshold", "povray_aa"} <= cpu.keys():
        floors["single_pass_adaptive / povray_aa"] = {
            "cpu": round(cpu["povray_aa_same_threshold"] / cpu["povray_aa"], 3),
            "from": "povray_aa_same_threshold / povray_aa",
        }
        if mesh_camera is not None:  # the centre run and two mesh-camera runs besides
            floors["single_pass_adaptive / povray_aa"]["with_centre_run"] = round(
                (cpu["povray_aa_same_threshold"] + cpu["plain"] + 2 * mesh_camera) / cpu["povray_aa"], 3
            )
            floors["single_pass_adaptive / povray_aa"]["from"] += (
                "; with_centre_run: (povray_aa_same_threshold + plain + 2 x the mesh camera's fixed work) / povray_aa"
            )
    return floors


def run_fig4a(executable: str, scratch: Path, quick: bool, threshold: float) -> dict:

    width, height, repeats = (96, 36, 1) if quick else (800, 300, 3)
    scenario = scenes.load_scenario(FIG4A, width=width, height=height)
    camera = scenario.cameras[0]
    cases = Cases(scenes.scene_text(scenario.scene), camera, scratch, executable, threshold)
    results = alternated(cases.all(), repeats)
    out = {"scene": "fig4a cam1", "width": width, "height": height, "repeats": repeats, **_summary(results)}
    uniform = results["single_pass_3x3"]["last"][0]
    adaptive, settings = results["single_pass_adaptive"]["last"]
    out["adaptive_quality"] = {
        **_quality(camera, scenario.scene.features, uniform, adaptive),
        "supersampled_fraction": settings["supersampled_fraction"],
        "threshold": threshold,
        "targets": {"pixels_within_2_255": 0.995, "worst_centroid_px": 0.02},
    }
    out["slits_vs_single_pass"] = {
        "no antialiasing": _quality(
            camera, scenario.scene.features, results["single_pass"]["last"][0], results["slits"]["last"][0]
        ),
        "3 x 3": _quality(camera, scenario.scene.features, uniform, results["slits_3x3"]["last"][0]),
    }
    return out


def run_sweep(executable: str, scratch: Path, quick: bool, threshold: float) -> dict:

    widths, height = ((48, 96), 24) if quick else ((250, 500, 1000, 2000, 4000), 100)
    rows = []
    for width in widths:
        scenario = scenes.load_scenario(FIG4A, width=width, height=height)
        cases = Cases(
            scenes.scene_text(scenario.scene), scenario.cameras[0], scratch / f"w{width}", executable, threshold
        )
        rows.append({"width": width, "height": height, **_summary(alternated(cases.all(), 1))})
    return {"scene": "fig4a cam1", "height": height, "repeats": 1, "rows": rows}


def run_expensive(executable: str, scratch: Path, quick: bool, threshold: float) -> dict:

    width, height, repeats = (32, 12, 1) if quick else (160, 60, 3)
    scenario = scenes.load_scenario(FIG4A, width=width, height=height)
    text = scenes.scene_text(scenario.scene) + EXPENSIVE_EXTRA
    cases = Cases(text, scenario.cameras[0], scratch, executable, threshold)
    names = (
        "plain",
        "plain_3x",
        "povray_aa",
        "single_pass",
        "single_pass_3x3",
        "single_pass_adaptive",
        "slits",
        "slits_3x3",
    )
    results = alternated(cases.all(names), repeats)
    return {
        "scene": "fig4a cam1 + glass ball + 6 x 6 area light",
        "width": width,
        "height": height,
        "repeats": repeats,
        **_summary(results),
    }


def run(executable: str, quick: bool = False) -> dict:

    with tempfile.TemporaryDirectory(prefix="bench-render-") as scratch:
        scratch = Path(scratch)
        return {
            "fig4a": run_fig4a(executable, scratch / "fig4a", quick, DEFAULT_THRESHOLD),
            "width_sweep": run_sweep(executable, scratch / "sweep", quick, DEFAULT_THRESHOLD),
            "expensive": run_expensive(executable, scratch / "expensive", quick, DEFAULT_THRESHOLD),
        }


# --- markdown ------------------------------------------------------------------------------


def _sweep_cell(row: dict, key: str) -> str:
    """``CPU x (wall x)``, the target's verdict and the floor, for one ratio of a sweep row."""
    value, target, floor = row["ratios"][key], row["targets"].get(key), row.get("floors", {}).get(key)
    cell = f"{value['cpu']:.2f}x ({value['wall']:.2f}x)"
    if target:
        cell += ", met" if target["met"] else f", missed by {target['over_by']:.0%}"
    if floor:
        cell += f", floor {floor['cpu']:.2f}x"
    return cell


LABELS = {
    "plain": "plain POV-Ray, W x H, 1 ray/pixel (limit)",
    "plain_3x": "plain POV-Ray, 3W x 3H (limit: the rays of 3 x 3)",
    "povray_aa": "plain POV-Ray, W x H, +A0.1 +AM1 +R3 (limit: its adaptive AA)",
    "povray_aa_same_threshold": "plain POV-Ray, W x H, +AM1 +R3 at our threshold",
    "single_pass": "single pass, no antialiasing",
    "single_pass_3x3": "single pass, 3 x 3 supersampling",
    "single_pass_adaptive": "single pass, adaptive 3 x 3",
    "slits": "slits, no antialiasing",
    "slits_3x3": "slits, 3 x 3 supersampling",
    "slits_empty": "slits of an empty scene, no antialiasing (POV-Ray's per-frame floor)",
    "single_pass_empty": "single pass of an empty scene in one band, no antialiasing (the mesh camera's fixed work)",
    "plain_empty": "plain POV-Ray, W x H, of an empty scene (a plain camera's fixed work)",
}


def _cases_table(section: dict) -> list[str]:
    lines = ["| case | wall (median) | CPU (median) | of which POV-Ray |", "|---|---|---|---|"]
    for name, case in section["cases"].items():
        lines.append(
            f"| {LABELS.get(name, name)} | {case['wall']:.2f} s | {case['cpu']:.2f} s | {case['cpu_children']:.2f} s |"
        )
    return lines


def _ratios_table(section: dict) -> list[str]:
    lines = ["| ratio | wall | CPU | target (on CPU) | POV-Ray's floor (CPU) |", "|---|---|---|---|---|"]
    for key, value in section["ratios"].items():
        target = section["targets"].get(key)
        verdict = floor = ""
        if target:
            verdict = f"<= {target['target']}: " + ("met" if target["met"] else f"missed by {target['over_by']:.0%}")
        if key in section.get("floors", {}):
            found = section["floors"][key]
            floor = f"{found['cpu']:.2f}x = {found['from']}"
            if "with_python" in found:
                floor += f" ({found['with_python']:.2f}x with our Python)"
            if "with_centre_run" in found:
                floor += f" ({found['with_centre_run']:.2f}x with the centre run method 1 forces)"
        lines.append(f"| {key} | {value['wall']:.2f}x | {value['cpu']:.2f}x | {verdict} | {floor} |")
    return lines


def markdown(result: dict) -> list[str]:
    fig = result["fig4a"]
    lines = [
        f"## Rendering: {fig['scene']} at {fig['width']} x {fig['height']} "
        f"(median of {fig['repeats']} alternated runs)",
        "",
    ]
    lines += _cases_table(fig) + [""] + _ratios_table(fig) + [""]
    q = fig["adaptive_quality"]
    lines += [
        f"Adaptive 3 x 3 (threshold {q['threshold']}) against uniform 3 x 3: "
        f"{q['pixels_within_2_255']:.4%} of pixels within 2/255 (target >= 99.5%), worst marker centroid "
        f"{q['worst_centroid_px']:.4f} px over {q['markers']} markers (target <= 0.02 px); "
        f"{q['supersampled_fraction']:.1%} of pixels supersampled.",
        "",
    ]
    for label, agreement in fig["slits_vs_single_pass"].items():
        lines.append(
            f"Slits against single pass, {label}: {agreement['pixels_within_2_255']:.4%} of pixels within "
            f"2/255, worst marker centroid {agreement['worst_centroid_px']:.4f} px."
        )
    sweep = result["width_sweep"]
    names = list(sweep["rows"][0]["cases"])
    lines += [
        "",
        f"## Rendering: cost against W at H = {sweep['height']} (one run each, wall seconds)",
        "",
        "| W | " + " | ".join(names) + " | slits / single pass | adaptive / povray_aa | single pass / plain |",
        "|---" * (len(names) + 4) + "|",
    ]
    for row in sweep["rows"]:
        cells = [f"{row['cases'][n]['wall']:.2f}" for n in names]
        lines.append(f"| {row['width']} | " + " | ".join(cells) + " | " + " | ".join(
            _sweep_cell(row, key) for key in ("slits / single_pass", "single_pass_adaptive / povray_aa",
                                              "single_pass / plain")) + " |")  # fmt: skip
    lines += [
        "",
        "The ratio cells: CPU (wall), the target's verdict on CPU, and POV-Ray's floor where it sets one.",
    ]
    exp = result["expensive"]
    lines += [
        "",
        f"## Rendering: expensive rays ({exp['scene']}) at {exp['width']} x {exp['height']} "
        f"(median of {exp['repeats']})",
        "",
    ]
    lines += _cases_table(exp) + [""] + _ratios_table(exp)
    return lines
