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
a parameter caught at the first step is reported as caught there). Writes
``DIR/dense-sensitivity.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import render
import scenes
from core import CAMERA_NAMES, files, logs
from core.colour import linear_from_srgb
from pushbroom.trajectory import POSE_FIELDS
from render.argtypes import whole_number

from .checks import perturbed_camera
from .dense import judged_pixels, load_dense, photometric_direction
from .pipeline import load_pair
from .sensitivity import ANGLE_RANGE, ANGLES, STEPS, TRANSLATION_RANGE, ladder
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from validate.checks import Pair
    from validate.dense import DenseData


logger = logging.getLogger(__package__)

FORMAT = "pushbroom-validate-dense-sensitivity"
VERSION = 1


def _fails(result: dict, limits: DenseThresholds) -> bool:
    worst = result["misalignment_px"]
    return (
        worst is None or worst > limits.misalignment_px or result["fraction_within"] < limits.photometric_min_fraction
    )


def pair_sensitivity(
    pair: Pair,
    data: DenseData,
    *,
    parameters: Sequence[str] = POSE_FIELDS,
    stride: int = 1,
    limits: DenseThresholds = DENSE,
    angle_range: tuple[float, float] = ANGLE_RANGE,
    translation_range: tuple[float, float] = TRANSLATION_RANGE,
) -> dict:
    """Per parameter the smallest ladder ``delta`` at which check 3 (1 -> 2) fails for both signs."""
    cam1, cam2 = pair.cameras
    judged = judged_pixels(data, 0, limits, stride)
    baseline = photometric_direction((cam1, cam2), data, 0, limits, judged=judged)
    record = {
        "name": pair.name,
        "stride": stride,
        "f_px": [float(cam1.f), float(cam2.f)],
        "baseline": {k: baseline[k] for k in ("count", "fraction_within", "misalignment_px")},
        "parameters": {},
    }
    for parameter in parameters:
        steps = ladder(*(angle_range if parameter in ANGLES else translation_range), STEPS)
        caught, tried = None, []
        for delta in steps:
            results = {}
            for sign, key in ((1, "plus"), (-1, "minus")):
                wrong = (cam1, perturbed_camera(cam2, parameter, sign * delta))
                result = photometric_direction(wrong, data, 0, limits, judged=judged)
                results[key] = {
                    "fails": _fails(result, limits),
                    "misalignment_px": result["misalignment_px"],
                    "fraction_within": result["fraction_within"],
                }
            tried.append({"delta": delta, **results})
            logger.info(
                f"validate.dense_sensitivity: {pair.name}: {parameter} = +-{delta:g}: misalignment "
                f"{results['plus']['misalignment_px']:.3f} / {results['minus']['misalignment_px']:.3f} px"
            )
            if results["plus"]["fails"] and results["minus"]["fails"]:
                caught = delta
                break
        record["parameters"][parameter] = {
            "unit": "rad" if parameter in ANGLES else "m",
            "caught_at": caught,
            "tried": tried,
        }
    return record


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
) -> dict:
    """Render what is missing, then the dense sensitivity of each scenario; writes ``dense-sensitivity.{json,md}``."""

    out = Path(out)
    records = []
    for path in scenarios:
        scenario = scenes.load_scenario(path, width=width, height=height)
        render.render_scenario(scenario, out)
        folder = render.scenario_folder(out, scenario)
        sidecars = [folder / f"{c}.json" for c in CAMERA_NAMES]
        pair, images = load_pair(sidecars, name=scenario.name)
        data = load_dense(pair.sidecars, [linear_from_srgb(e) for e in images], scenario.scene)
        record = pair_sensitivity(
            pair,
            data,
            parameters=parameters,
            stride=stride,
            angle_range=angle_range,
            translation_range=translation_range,
        )
        record["size"] = {"width": scenario.width, "heights": [c.height for c in scenario.cameras]}
        records.append(record)
    report = {
        "format": FORMAT,
        "version": VERSION,
        "thresholds": DENSE.as_dict(),
        "steps": list(STEPS),
        "scenarios": records,
    }
    files.write_bytes(out / "dense-sensitivity.json", (json.dumps(report, indent=1, sort_keys=True) + "\n").encode())
    lines = [
        "| parameter | "
        + " | ".join(f"{r['name']} {r['size']['width']} x {r['size']['heights'][0]}" for r in records)
        + " |",
        "|---|" + "---|" * len(records),
    ]
    for parameter in parameters:
        cells = []
        for r in records:
            caught = r["parameters"][parameter]["caught_at"]
            cells.append("-" if caught is None else f"{caught:g} {r['parameters'][parameter]['unit']}")
        lines.append(f"| `{parameter}` | " + " | ".join(cells) + " |")
    files.write_bytes(out / "dense-sensitivity.md", ("\n".join(lines) + "\n").encode())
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
    args = parser.parse_args(argv)
    report = measure(
        args.scenarios,
        args.out,
        width=args.width,
        height=args.height,
        stride=args.stride,
        parameters=tuple(args.parameters),
        angle_range=(args.angle_min, ANGLE_RANGE[1]),
        translation_range=(args.translation_min, TRANSLATION_RANGE[1]),
    )
    print((Path(args.out) / "dense-sensitivity.md").read_text(), end="")
    return 0 if report["scenarios"] else 1


if __name__ == "__main__":
    sys.exit(main())
