r"""How small a wrong camera the dense photometric check (check 3) catches: its column of the sensitivity table.

``python -m validate.dense_sensitivity SCENARIO.toml ... --out DIR [--width W --height H]
[--stride N]`` uses the renders and dense files on disk (``DIR/NAME/`` or ``DIR/NAME@WxH/``;
what is missing is rendered first by ``render.render_scenario``, which also traces the dense
ground truth), and climbs the ladder of ``validate.sensitivity`` (``STEPS`` x 10^k from
``ANGLE_RANGE`` rad / ``TRANSLATION_RANGE`` m) for each pose parameter of camera 2
(``validate.checks.perturbed_camera``, ``+delta`` and ``-delta``) until
``validate.dense.photometric_direction`` in direction 1 -> 2 (the direction that tests camera
2: camera 1's ground-truth points are the renderer's) fails for both signs: the misalignment
above ``misalignment_px`` or too few agreeing pixels. ``stride`` judges every ``N``-th pixel
in both directions (default 1: all, as the check; a subsample is noisier), ``--angle-min``
and ``--translation-min`` start the ladder higher (a step fails for both signs or not, so
a parameter caught at the first step is reported as caught there, and the table marks it
``<=``). Where the scene has an id image, each step also renders camera 2's id image with the
wrong camera 2 and runs check 5 and check 6 on camera 2 (:data:`POSE_CHECKS`: camera 2
rendered at the wrong pose; ``--no-pose-checks`` leaves them out). Writes
``DIR/dense-sensitivity.json`` (version 2: per parameter ``first_failing`` per column) and ``.md``.
For a scene file (``[scene] file`` with dense truth) check 3 compares each camera's +Q5
mirror-free render (``validate.dense.with_mirror_free_images``), and so does this study, in
both tables; each record says which (``compared``: ``mirror_free`` or ``panoramas``).

``--render-bugs`` measures instead how small a render bug common to both cameras
(:mod:`validate.render_bugs`: ``column``, ``row``, ``focal``, ``jitter``) the checks catch:
per kind it climbs :data:`BUG_STEPS` and, at each ``delta``, renders both panoramas again
with the bug (the scenario's mode and quality, in memory), detects the markers in them and
runs the marker checks, check 3 (both directions) and check 5 (the id images, also rendered
with the bug) against the right sidecars and dense ground truth, until every one of them has
failed. ``--id-modes slits`` adds check 5 in slit mode (id images only). Writes
``DIR/render-bug-sensitivity.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import render
import scenes
from core import CAMERA_NAMES, files, logs
from core.colour import linear_from_srgb
from pushbroom.trajectory import POSE_FIELDS
from render import sandbox, view_mask
from render.argtypes import whole_number
from render.id_render import render_ids
from render.pipeline import render_camera
from render.uptodate import quality_of

from .absolute import check_absolute
from .checks import check_pair, perturbed_camera
from .dense import check_photometric, judged_pixels, load_dense, photometric_direction, with_mirror_free_images
from .detect import detect_markers
from .pipeline import load_pair
from .pose_fit import check_pose
from .render_bugs import KINDS, render_bug
from .sensitivity import ANGLE_RANGE, ANGLES, STEPS, TRANSLATION_RANGE, ladder
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from validate.checks import Pair
    from validate.dense import DenseData


logger = logging.getLogger(__package__)

FORMAT = "pushbroom-validate-dense-sensitivity"
VERSION = 2


def pair_sensitivity(
    pair: Pair,
    data: DenseData,
    *,
    parameters: Sequence[str] = POSE_FIELDS,
    stride: int = 1,
    limits: DenseThresholds = DENSE,
    angle_range: tuple[float, float] = ANGLE_RANGE,
    translation_range: tuple[float, float] = TRANSLATION_RANGE,
    scene=None,
    probe_cache: Path | None = None,
) -> dict:
    """Per parameter the smallest ladder ``delta`` at which check 3 (1 -> 2) fails for both signs.

    With ``scene`` (the scenario's, for its id text) also :data:`POSE_CHECKS`: at each step camera
    2's id image is rendered with the wrong camera 2 (its sidecar's adapter, one sample per pixel)
    and judged against its traced ``object_id`` by check 5 and check 6 (camera 2 alone): a
    camera 2 rendered at the wrong pose. The ladder climbs until every column has failed.
    """
    cam1, cam2 = pair.cameras
    columns = ("dense_photometric", *(POSE_CHECKS if scene is not None else ()))
    judged = judged_pixels(data, 0, limits, stride)
    baseline = photometric_direction((cam1, cam2), data, 0, limits, judged=judged)
    record = {
        "name": pair.name,
        "stride": stride,
        "f_px": [float(cam1.f), float(cam2.f)],
        "baseline": {k: baseline[k] for k in ("count", "fraction_within", "misalignment_px")},
        "columns": list(columns),
        "parameters": {},
    }
    if scene is not None:
        record["baseline"].update(_pose_checks(pair, data, cam2, scene, probe_cache, limits))
    for parameter in parameters:
        steps = ladder(*(angle_range if parameter in ANGLES else translation_range), STEPS)
        first: dict = {}
        tried = []
        for delta in steps:
            results = {}
            for sign, key in ((1, "plus"), (-1, "minus")):
                wrong_cam2 = perturbed_camera(cam2, parameter, sign * delta)
                result = photometric_direction((cam1, wrong_cam2), data, 0, limits, judged=judged)
                results[key] = {
                    "fails": not result["passed"],  # check 3's verdict in this direction
                    "misalignment_px": result["misalignment_px"],
                    "fraction_within": result["fraction_within"],
                }
                if scene is not None and len(first) < len(columns):
                    results[key].update(_pose_checks(pair, data, wrong_cam2, scene, probe_cache, limits))
            tried.append({"delta": delta, **results})
            for name in columns:
                key = "fails" if name == "dense_photometric" else f"{name}_fails"
                if results["plus"].get(key) and results["minus"].get(key):
                    first.setdefault(name, delta)
            logger.info(
                f"validate.dense_sensitivity: {pair.name}: {parameter} = +-{delta:g}: misalignment "
                f"{results['plus']['misalignment_px']:.3f} / {results['minus']['misalignment_px']:.3f} px; "
                f"failing for both signs: {', '.join(first) or 'none'}"
            )
            if len(first) == len(columns):
                break
        record["parameters"][parameter] = {
            "unit": "rad" if parameter in ANGLES else "m",
            "caught_at": first.get("dense_photometric"),
            "first_failing": {name: first.get(name) for name in columns},
            "tried": tried,
        }
    return record


#: The columns of the pose table beyond check 3: check 5 and check 6 of camera 2 rendered wrong.
POSE_CHECKS = ("dense_absolute", "dense_pose")


def _pose_checks(pair: Pair, data: DenseData, camera2, scene, probe_cache, limits: DenseThresholds) -> dict:
    """Check 5 and check 6 of camera 2 alone, its id image rendered with ``camera2`` (its sidecar's adapter)."""
    sidecar = pair.sidecars[1]
    sidecar = dataclasses.replace(sidecar, camera_record=dataclasses.replace(sidecar.camera_record, camera=camera2))
    ids = render_ids(sidecar, scene, probe_cache=probe_cache)
    absolute = check_absolute([ids], data.truths[1:], limits)[0]
    pose = check_pose([ids], data.truths[1:], [camera2], limits)
    camera = pose.extra["cameras"][0]
    return {
        "dense_absolute_fails": not absolute.passed,
        "dense_absolute_px": absolute.worst,
        "dense_pose_fails": not pose.passed,
        "dense_pose_px": pose.worst,
        "dense_pose_z": camera["z"],
        "dense_pose_delta": camera["delta"],
    }


def measure(
    scenarios: Sequence[str | Path],
    out: str | Path,
    *,
    width: int | None = None,
    height: int | None = None,
    stride: int = 1,
    parameters: Sequence[str] = POSE_FIELDS,
    angle_range: tuple[float, float] = ANGLE_RANGE,
    translation_range: tuple[float, float] = TRANSLATION_RANGE,
    pose_checks: bool = True,
) -> dict:
    """Render what is missing, then the dense sensitivity of each scenario; writes ``dense-sensitivity.{json,md}``.

    ``pose_checks``: also the columns of check 5 and check 6 (:data:`POSE_CHECKS`), where the
    scene has an id image.
    """

    out = Path(out)
    records = []
    for path in scenarios:
        scenario = scenes.load_scenario(path, width=width, height=height)
        render.render_scenario(scenario, out)
        folder = render.scenario_folder(out, scenario)
        sidecars = [folder / f"{c}.json" for c in CAMERA_NAMES]
        pair, images = load_pair(sidecars, name=scenario.name)
        data = load_dense(pair.sidecars, [linear_from_srgb(e) for e in images], scenario.scene)
        data, masks = with_mirror_free_images(data, pair, scenario.scene)  # what check 3 compares (#22)
        record = pair_sensitivity(
            pair,
            data,
            parameters=parameters,
            stride=stride,
            angle_range=angle_range,
            translation_range=translation_range,
            scene=scenario.scene if pose_checks and scenes.id_scene_text(scenario.scene) is not None else None,
            probe_cache=out / "povray-probe.json",
        )
        record["size"] = {"width": scenario.width, "heights": [c.height for c in scenario.cameras]}
        record.update(_compared(masks))
        records.append(record)
    report = {
        "format": FORMAT,
        "version": VERSION,
        "thresholds": DENSE.as_dict(),
        "steps": list(STEPS),
        "scenarios": records,
    }
    files.write_bytes(out / "dense-sensitivity.json", (json.dumps(report, indent=1, sort_keys=True) + "\n").encode())
    files.write_bytes(out / "dense-sensitivity.md", table(records, parameters).encode())
    return report


#: What check 3 compares, as a record says it (``compared``): a scene file's +Q5 renders, else the panoramas.
COMPARED = {
    "panoramas": "the panoramas",
    "mirror_free": "each camera's +Q{quality} render (render/view_mask.py), as check 3 does for a scene file",
}


def _compared(masks: list | None) -> dict:
    """The record's ``compared`` (a key of :data:`COMPARED`) and, for a scene file, its ``view_mask`` list."""
    if masks is None:
        return {"compared": "panoramas"}
    return {"compared": "mirror_free", "view_mask": masks}


def table(records: Sequence[dict], parameters: Sequence[str] = POSE_FIELDS) -> str:
    """The markdown table of :func:`measure`'s records: per parameter and pair the first failing delta per column.

    A column that failed at the ladder's first step is marked ``<=`` (it may fail below).
    """
    lines = [
        "| parameter | "
        + " | ".join(f"{r['name']} {r['size']['width']} x {r['size']['heights'][0]}" for r in records)
        + " |",
        "|---|" + "---|" * len(records),
    ]
    for parameter in parameters:
        cells = []
        for r in records:
            entry = r["parameters"][parameter]
            first = entry.get("first_failing") or {"dense_photometric": entry["caught_at"]}
            start = entry["tried"][0]["delta"] if entry["tried"] else None
            cells.append(
                " / ".join(
                    "-" if first[c] is None else ("<=" if first[c] == start else "") + f"{first[c]:g}"
                    for c in r.get("columns", first)
                )
                + f" {entry['unit']}"
            )
        lines.append(f"| `{parameter}` | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per cell the first delta failing for both signs: check 3 (1 -> 2)"
        + (
            " / check 5 / check 6 (camera 2's id image rendered with the wrong camera 2)"
            if any(len(r.get("columns", ())) > 1 for r in records)
            else ""
        )
        + "; - = not caught on the ladder, <= = caught at its first step.",
    ]
    mirror_free = [r for r in records if r.get("compared") == "mirror_free"]
    if mirror_free:
        quality = mirror_free[0]["view_mask"][0]["quality"] if mirror_free[0]["view_mask"] else "?"
        lines.append(
            "Check 3 of "
            + ", ".join(r["name"] for r in mirror_free)
            + f" compares {COMPARED['mirror_free'].format(quality=quality)}, not the panoramas."
        )
    return "\n".join(lines) + "\n"


#: Ladder of the render bugs' ``delta`` (columns or px, :data:`validate.render_bugs.KINDS`).
BUG_STEPS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
#: The checks of the render-bug table: the marker checks that judge the images, check 3, check 5.
BUG_CHECKS = ("detection", "epipolar_detected", "epipolar_detected_rms", "dense_photometric", "dense_absolute")


def render_bug_sensitivity(
    scenario,
    out: str | Path,
    *,
    kinds: Sequence[str] | None = None,
    steps: Sequence[float] = BUG_STEPS,
    id_modes: Sequence[str] = (),
    limits: DenseThresholds = DENSE,
) -> dict:
    """Per render bug the smallest ``delta`` of ``steps`` at which each of :data:`BUG_CHECKS` fails (rendered first)."""
    out = Path(out)
    render.render_scenario(scenario, out)
    folder = render.scenario_folder(out, scenario)
    pair, images = load_pair([folder / f"{c}.json" for c in CAMERA_NAMES], name=scenario.name)
    data = load_dense(pair.sidecars, [linear_from_srgb(e) for e in images], scenario.scene)
    cache, quality = out / "povray-probe.json", quality_of(scenario)
    scene_text = scenes.scene_text(scenario.scene)
    markers = [(f.id, f.rgb) for f in pair.features]
    executable = render.find_povray()
    box = sandbox.for_scene(scenario.scene, str(scenario.path), executable)  # a scene file's, as render's
    # check 3 of a scene file compares +Q5 renders (validate.dense.with_mirror_free_images): those are
    # rendered with the bug as well; the markers are found in the panoramas, as validate does (#22)
    levels = {"panorama": quality}
    if view_mask.applies(scenario.scene):
        levels["mirror_free"] = dataclasses.replace(quality, povray_quality=view_mask.QUALITY)

    def verdicts() -> dict:
        """Every check of BUG_CHECKS (and check 5 in each of id_modes) on the pair rendered now."""
        linear: dict[str, list] = {level: [] for level in levels}
        with tempfile.TemporaryDirectory(dir=folder) as scratch:
            for sidecar in pair.sidecars:
                band = sidecar.render.details.get("band_columns") or render.RenderOptions().band
                for level, at in levels.items():
                    result = render_camera(
                        scene_text,
                        sidecar.camera,
                        Path(scratch) / level / sidecar.camera_name,
                        mode=sidecar.render.mode,
                        quality=at,
                        executable=executable,
                        options=render.RenderOptions(band=band, force=True),
                        probe_cache=cache,
                        box=box,
                    )
                    linear[level].append(linear_from_srgb(_as_stored(result.image, sidecar.image_record.bits)))
        detections = tuple(detect_markers(image, markers) for image in linear["panorama"])
        record = check_pair(dataclasses.replace(pair, detections=detections))
        wrong = dataclasses.replace(data, linear=tuple(linear.get("mirror_free", linear["panorama"])))
        found = {name: record["checks"][name] for name in BUG_CHECKS[:3]}
        found["dense_photometric"] = check_photometric(pair.cameras, wrong, limits).check.as_dict()
        for mode in (None, *id_modes):
            sidecars = [
                s if mode is None else dataclasses.replace(s, render=dataclasses.replace(s.render, mode=mode))
                for s in pair.sidecars
            ]
            ids = [render_ids(s, scenario.scene, probe_cache=cache) for s in sidecars]
            key = "dense_absolute" if mode is None else f"dense_absolute_{mode}"
            found[key] = check_absolute(ids, data.truths, limits)[0].as_dict()
        return {k: {"passed": v["passed"], "worst": v["worst"], "threshold": v["threshold"]} for k, v in found.items()}

    checks = (*BUG_CHECKS, *(f"dense_absolute_{m}" for m in id_modes))
    record = {
        "name": scenario.name,
        "size": {"width": scenario.width, "heights": [c.height for c in scenario.cameras]},
        "mode": pair.sidecars[0].render.mode,
        "compared": "mirror_free" if "mirror_free" in levels else "panoramas",
        "baseline": verdicts(),
        "kinds": {},
    }
    for kind in kinds or tuple(KINDS):
        first, tried = {}, []
        for delta in steps:
            with render_bug(kind, delta):
                found = verdicts()
            tried.append({"delta": delta, "checks": found})
            for name in checks:
                if not found[name]["passed"]:
                    first.setdefault(name, delta)
            logger.info(
                f"validate.dense_sensitivity: {scenario.name}: {kind} = {delta:g}: failing "
                + (", ".join(n for n in checks if not found[n]["passed"]) or "none")
            )
            if len(first) == len(checks):
                break
        record["kinds"][kind] = {
            "unit": KINDS[kind],
            "checks": {name: first.get(name) for name in checks},
            "tried": tried,
        }
    return record


def _as_stored(pixels16, bits: int | None):
    """sRGB in [0, 1] of a 16-bit render as its panorama file keeps it (``render.images.write_image``'s rounding)."""
    if bits == 8:
        return np.round(pixels16 / 257.0) / 255.0
    return pixels16 / 65535.0


def measure_render_bugs(
    scenarios: Sequence[str | Path],
    out: str | Path,
    *,
    width: int | None = None,
    height: int | None = None,
    kinds: Sequence[str] | None = None,
    id_modes: Sequence[str] = (),
    steps: Sequence[float] = BUG_STEPS,
) -> dict:
    """:func:`render_bug_sensitivity` of each scenario; writes ``render-bug-sensitivity.{json,md}`` in ``out``."""
    out = Path(out)
    records = [
        render_bug_sensitivity(
            scenes.load_scenario(path, width=width, height=height), out, kinds=kinds, id_modes=id_modes, steps=steps
        )
        for path in scenarios
    ]
    report = {
        "format": "pushbroom-validate-render-bug-sensitivity",
        "version": 1,
        "steps": list(steps),
        "thresholds": DENSE.as_dict(),
        "scenarios": records,
    }
    files.write_bytes(
        out / "render-bug-sensitivity.json", (json.dumps(report, indent=1, sort_keys=True) + "\n").encode()
    )
    lines = []
    for r in records:
        checks = list(next(iter(r["kinds"].values()))["checks"]) if r["kinds"] else list(BUG_CHECKS)
        lines += [
            f"{r['name']} {r['size']['width']} x {r['size']['heights'][0]} ({r['mode']}); right render: "
            + ", ".join(f"{c} {'pass' if r['baseline'][c]['passed'] else 'FAIL'}" for c in checks),
            "",
            "| bug | " + " | ".join(f"`{c}`" for c in checks) + " |",
            "|---|" + "---|" * len(checks),
        ]
        for kind, k in r["kinds"].items():
            cells = ["-" if k["checks"][c] is None else f"{k['checks'][c]:g}" for c in checks]
            lines.append(f"| `{kind}` ({k['unit']}) | " + " | ".join(cells) + " |")
        if r.get("compared") == "mirror_free":
            what = COMPARED["mirror_free"].format(quality=view_mask.QUALITY)
            lines += ["", f"Check 3 compares {what}, rendered with the bug too; markers are found in the panoramas."]
        lines.append("")
    files.write_bytes(out / "render-bug-sensitivity.md", ("\n".join(lines)).encode())
    return report


def main(argv: Sequence[str] | None = None) -> int:
    """The command line: prints the table (dense-sensitivity.md) on stdout; exit 1 when no scenario was measured."""
    logs.setup()
    parser = argparse.ArgumentParser(prog="python -m validate.dense_sensitivity", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--width", type=whole_number(2), default=None)
    parser.add_argument("--height", type=whole_number(2), default=None)
    parser.add_argument("--stride", type=whole_number(1), default=1)
    parser.add_argument("--angle-min", type=float, default=ANGLE_RANGE[0], help="rad, first ladder step")
    parser.add_argument("--translation-min", type=float, default=TRANSLATION_RANGE[0], help="m, first ladder step")
    parser.add_argument("--parameters", nargs="+", choices=POSE_FIELDS, default=list(POSE_FIELDS))
    parser.add_argument("--no-pose-checks", action="store_true", help="check 3 only (no id renders for checks 5 and 6)")
    parser.add_argument(
        "--render-bugs", nargs="*", default=None, metavar="KIND", help="render bugs instead (all when none is named)"
    )
    parser.add_argument("--id-modes", nargs="*", default=[], choices=["single-pass", "slits"])
    parser.add_argument("--bug-steps", nargs="+", type=float, default=list(BUG_STEPS), help="the render bugs' ladder")
    args = parser.parse_args(argv)
    if args.render_bugs is not None:
        report = measure_render_bugs(
            args.scenarios,
            args.out,
            width=args.width,
            height=args.height,
            kinds=tuple(args.render_bugs) or None,
            id_modes=tuple(args.id_modes),
            steps=tuple(args.bug_steps),
        )
        print((Path(args.out) / "render-bug-sensitivity.md").read_text(), end="")
        return 0 if report["scenarios"] else 1
    report = measure(
        args.scenarios,
        args.out,
        width=args.width,
        height=args.height,
        stride=args.stride,
        parameters=tuple(args.parameters),
        angle_range=(args.angle_min, ANGLE_RANGE[1]),
        translation_range=(args.translation_min, TRANSLATION_RANGE[1]),
        pose_checks=not args.no_pose_checks,
    )
    print((Path(args.out) / "dense-sensitivity.md").read_text(), end="")
    return 0 if report["scenarios"] else 1


if __name__ == "__main__":
    sys.exit(main())
