r"""How small a wrong camera the rendered images catch: the sensitivity table of ``docs/validate.md``.

``python -m validate.sensitivity SCENARIO.toml ... --out DIR [--width W --height H]`` mirrors
:func:`measure`. Per scenario it uses the renders on disk (``DIR/NAME/``, or
``DIR/NAME@WxH/`` at an overridden size: ``render.scenario_folder``; what is missing is
rendered first through ``render.render_scenario``, which skips what is up to date), detects
the markers once, and then, without re-rendering, re-runs the checks
(:func:`validate.checks.check_pair`) with camera 2 replaced by
:func:`validate.checks.perturbed_camera`: one pose parameter offset by ``+delta`` and by
``-delta`` at all times, ``delta`` climbing a geometric ladder (``STEPS`` x 10^k, from
``angle_range`` in radians for ``theta, phi, psi``, ``translation_range`` in metres for
``tx, ty, tz``). Only the *image-based* checks (:data:`IMAGE_CHECKS`: those that judge the
detected marker positions) are reported: the others compare the camera with the sidecar's
own observations and fail at any offset. The Table 1 checks are not run (``table1=None``):
a perturbed camera belongs to no row.

Per parameter and image-based check it reports the smallest ``delta`` of the ladder at which
the check fails for both signs, and the smallest of those over the checks (``caught_at``)
with the checks that fail there for both signs (``caught_by``). Writes
``DIR/sensitivity.json`` and ``DIR/sensitivity.md`` (fields: ``docs/validate.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import render
import scenes
from core import CAMERA_NAMES, files, logs
from core.cli import run_command
from core.modes import NAMES as MODES
from pushbroom.trajectory import POSE_FIELDS
from render.argtypes import whole_number as _whole

from . import checks as _checks
from .checks import perturbed_camera
from .pipeline import load_pair
from .thresholds import THRESHOLDS, Thresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from validate.checks import Pair


#: The checks that judge detected marker positions (the rest compare the camera with the
#: sidecar, which any offset fails): the columns of the sensitivity table.
IMAGE_CHECKS = ("epipolar_detected_rms", "epipolar_detected", "structure_detected")
#: Mantissas of the geometric ladder of magnitudes: ``STEPS x 10^k``.
STEPS = (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)
#: Smallest and largest offset of an angle (rad) and of a translation (m).
ANGLE_RANGE = (1e-5, 7e-2)
TRANSLATION_RANGE = (1e-4, 7e-1)
ANGLES = ("theta", "phi", "psi")
FORMAT = "pushbroom-validate-sensitivity"
VERSION = 1


logger = logging.getLogger(__package__)


def ladder(smallest: float, largest: float, steps: Sequence[float] = STEPS) -> tuple[float, ...]:
    """The magnitudes ``m x 10^k`` (``m`` in ``steps``) within ``[smallest, largest]``, ascending.

    Parameters
    ----------
    smallest, largest : float
        Positive bounds (rad or m); a relative slack of 1e-9 keeps the ends on the ladder.
    steps : sequence of float
        Mantissas in ``[1, 10)``.
    """
    if not (np.isfinite(smallest) and np.isfinite(largest) and 0 < smallest <= largest):
        raise ValueError(f"range: expected 0 < smallest <= largest, got ({smallest!r}, {largest!r})")
    steps = tuple(float(s) for s in steps)
    if not steps or any(not (1.0 <= s < 10.0) for s in steps):
        raise ValueError(f"steps: expected mantissas in [1, 10), got {steps!r}")
    values = []
    for exponent in range(math.floor(math.log10(smallest)) - 1, math.ceil(math.log10(largest)) + 1):
        for step in steps:
            value = float(f"{step * 10.0**exponent:.12g}")
            if smallest * (1 - 1e-9) <= value <= largest * (1 + 1e-9):
                values.append(value)
    return tuple(sorted(set(values)))


def image_failures(pair: Pair, parameter: str, delta: float, limits: Thresholds = THRESHOLDS) -> dict:
    """The image-based checks of ``pair`` with camera 2's ``parameter`` offset by ``delta``.

    Returns ``{check: passed}`` for :data:`IMAGE_CHECKS` and ``"worst"`` / ``"threshold"``
    of each (``{check: {"passed", "worst", "threshold"}}``); ``delta = 0`` checks the pair's
    own cameras.
    """
    cam1, cam2 = pair.cameras
    wrong = dataclasses.replace(pair, cameras=(cam1, perturbed_camera(cam2, parameter, delta)))
    checks = _checks.check(wrong, limits, table1=None).checks
    return {
        key: {
            "passed": bool(checks[key].passed),
            "worst": _finite(checks[key].worst),
            "threshold": _finite(checks[key].threshold),
        }
        for key in IMAGE_CHECKS
    }


def parameter_sensitivity(
    pair: Pair, parameter: str, magnitudes: Sequence[float], limits: Thresholds = THRESHOLDS, *, label: str = ""
) -> dict:
    """Climb ``magnitudes`` for one pose parameter of camera 2 until every image check is caught.

    Returns
    -------
    dict
        ``{"unit", "caught_at", "caught_by", "checks": {check: delta or None},
        "tried": [{"delta", "plus": [failing checks], "minus": [...]}]}``; a check's ``delta``
        is the smallest magnitude at which it fails for both ``+delta`` and ``-delta``
        (None: not up to the largest magnitude).
    """
    if parameter not in POSE_FIELDS:
        raise ValueError(f"parameters: expected names from {POSE_FIELDS}, got {parameter!r}")
    found: dict = {}
    tried = []
    for delta in magnitudes:
        fails = {}
        for sign, key in ((1, "plus"), (-1, "minus")):
            result = image_failures(pair, parameter, sign * delta, limits)
            fails[key] = [k for k in IMAGE_CHECKS if not result[k]["passed"]]
        tried.append({"delta": delta, **fails})
        for check in IMAGE_CHECKS:
            if check not in found and check in fails["plus"] and check in fails["minus"]:
                found[check] = delta
        logger.info(
            f"validate.sensitivity: {label}{parameter} = +-{delta:g}: fails "
            f"+ {','.join(fails['plus']) or '-'} / - {','.join(fails['minus']) or '-'}"
        )
        if len(found) == len(IMAGE_CHECKS):
            break
    caught_at = min(found.values()) if found else None
    return {
        "unit": "rad" if parameter in ANGLES else "m",
        "caught_at": caught_at,
        "caught_by": [k for k in IMAGE_CHECKS if found.get(k) == caught_at] if found else [],
        "checks": {k: found.get(k) for k in IMAGE_CHECKS},
        "tried": tried,
    }


def scenario_sensitivity(
    pair: Pair,
    parameters: Sequence[str] = POSE_FIELDS,
    *,
    limits: Thresholds = THRESHOLDS,
    angle_range: tuple[float, float] = ANGLE_RANGE,
    translation_range: tuple[float, float] = TRANSLATION_RANGE,
    steps: Sequence[float] = STEPS,
) -> dict:
    """The sensitivity of one pair: its own cameras' image checks and per parameter a record
    of :func:`parameter_sensitivity`."""
    parameters = _parameters(parameters)
    angles, translations = ladder(*angle_range, steps), ladder(*translation_range, steps)
    baseline = image_failures(pair, POSE_FIELDS[0], 0.0, limits)
    if not all(c["passed"] for c in baseline.values()):
        logger.warning(
            f"validate.sensitivity: {pair.name}: WARNING: the image checks already fail with the "
            f"right cameras ({', '.join(k for k, c in baseline.items() if not c['passed'])}): "
            f"every threshold below is the first ladder step"
        )
    return {
        "name": pair.name,
        "f_px": [float(c.f) for c in pair.cameras],
        "baseline": baseline,
        "parameters": {
            p: parameter_sensitivity(pair, p, angles if p in ANGLES else translations, limits, label=f"{pair.name}: ")
            for p in parameters
        },
    }


def measure(
    scenarios: Sequence[str | Path],
    out: str | Path,
    *,
    width: int | None = None,
    height: int | None = None,
    parameters: Sequence[str] = POSE_FIELDS,
    mode: str | None = None,
    render_missing: bool = True,
    limits: Thresholds = THRESHOLDS,
    angle_range: tuple[float, float] = ANGLE_RANGE,
    translation_range: tuple[float, float] = TRANSLATION_RANGE,
    steps: Sequence[float] = STEPS,
) -> dict:
    """Measure per scenario and pose parameter how small a wrong camera 2 the images catch.

    Parameters
    ----------
    scenarios : sequence of path
        Scenario TOML files.
    out : path
        Folder of the renders (``out/NAME/`` or ``out/NAME@WxH/``); the results go to
        ``out/sensitivity.json`` and ``out/sensitivity.md``.
    width, height : int, optional
        Size override (``scenes.load_scenario``), e.g. ``validate.golden.CI_WIDTH``, ``CI_HEIGHT``.
    parameters : sequence of str
        Pose parameters of camera 2 to perturb, from ``POSE_FIELDS``.
    mode : str, optional
        Render mode for what is missing (default: the scenario's).
    render_missing : bool
        Call ``render.render_scenario`` first (it skips what is up to date).
    limits : Thresholds
    angle_range, translation_range : (float, float)
        Smallest and largest offset (rad; m) of the ladder :func:`ladder`.
    steps : sequence of float
        The ladder's mantissas.

    Returns
    -------
    dict
        The content of ``sensitivity.json`` (``docs/validate.md``).

    Raises
    ------
    ValueError
        An unknown parameter name, a bad range (before anything is rendered), or a bad
        scenario, sidecar or image.
    """

    parameters = _parameters(parameters)
    ladder(*angle_range, steps), ladder(*translation_range, steps)  # bad ranges fail before rendering
    out = Path(out)
    records = []
    for path in scenarios:
        scenario = scenes.load_scenario(path, width=width, height=height)
        if render_missing:
            render.render_scenario(scenario, out, mode=mode)
        folder = render.scenario_folder(out, scenario)
        logger.info(f"validate.sensitivity: {scenario.name}: detecting markers in {folder}")
        pair, _ = load_pair([folder / f"{camera}.json" for camera in CAMERA_NAMES], name=scenario.name)
        record = scenario_sensitivity(
            pair, parameters, limits=limits, angle_range=angle_range, translation_range=translation_range, steps=steps
        )
        record["scenario_file"] = str(path)
        record["folder"] = folder.name
        record["size"] = {"width": scenario.width, "heights": [c.height for c in scenario.cameras]}
        records.append(record)
    result = {
        "format": FORMAT,
        "version": VERSION,
        "image_checks": list(IMAGE_CHECKS),
        "steps": [float(s) for s in steps],
        "angle_range_rad": [float(x) for x in angle_range],
        "translation_range_m": [float(x) for x in translation_range],
        "thresholds": dataclasses.asdict(limits),
        "scenarios": records,
    }
    json_path, md_path = write_sensitivity(result, out)
    logger.info(table_markdown(result))
    logger.info(f"validate.sensitivity: wrote {json_path} and {md_path}")
    return result


def write_sensitivity(result: dict, out: str | Path) -> tuple[Path, Path]:
    """Write ``out/sensitivity.json`` (sorted keys) and ``out/sensitivity.md`` atomically."""
    out = Path(out)
    json_path = files.write_bytes(
        out / "sensitivity.json", (json.dumps(result, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()
    )
    md_path = files.write_bytes(out / "sensitivity.md", markdown(result).encode())
    return json_path, md_path


def _fmt(value) -> str:
    return "-" if value is None else f"{value:g}"


def table_markdown(result: dict) -> str:
    """The table of docs/validate.md: per parameter and scenario, the smallest ``delta`` per check."""
    names = [s["name"] for s in result["scenarios"]]
    parameters = list(dict.fromkeys(p for s in result["scenarios"] for p in s["parameters"]))
    header = ["parameter"] + [f"`{c}`, {' / '.join(names)}" for c in result["image_checks"]]
    header.append(f"caught at (by), {' / '.join(names)}")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for p in parameters:
        cells = [f"`{p}`"]
        entries = [s["parameters"].get(p) for s in result["scenarios"]]
        for check in result["image_checks"]:
            cells.append(" / ".join("" if e is None else _fmt(e["checks"][check]) for e in entries))
        cells.append(
            " / ".join(
                ""
                if e is None
                else (f"{_fmt(e['caught_at'])} ({', '.join(e['caught_by'])})" if e["caught_by"] else "-")
                for e in entries
            )
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(result: dict) -> str:
    """``sensitivity.md``: what was measured, the table, and each pair's own image checks."""
    sizes = ", ".join(
        f"{s['name']} {s['size']['width']} x {s['size']['heights'][0]} (f = {s['f_px'][1]:g} px)"
        for s in result["scenarios"]
    )
    lines = [
        "# Sensitivity: how small a wrong camera 2 the images catch",
        "",
        f"Camera 2 with one pose parameter offset by `+-delta` at all times; the smallest `delta` of "
        f"{', '.join(f'{s:g}' for s in result['steps'])} x 10^k (angles {result['angle_range_rad'][0]:g}-"
        f"{result['angle_range_rad'][1]:g} rad, translations {result['translation_range_m'][0]:g}-"
        f"{result['translation_range_m'][1]:g} m) for which the check fails for both signs; "
        f'"-" = not caught in that range. Scenarios: {sizes}.',
        "",
        table_markdown(result),
        "",
        "Right cameras (`delta = 0`):",
        "",
    ]
    for s in result["scenarios"]:
        lines.append(
            f"- {s['name']}: "
            + "; ".join(
                f"`{k}` {'pass' if c['passed'] else 'FAIL'} ({_fmt(c['worst'])} <= {_fmt(c['threshold'])})"
                for k, c in s["baseline"].items()
            )
        )
    return "\n".join(lines) + "\n"


def _finite(value):
    value = float(value)
    return value if np.isfinite(value) else None


def _parameters(parameters) -> tuple[str, ...]:
    if isinstance(parameters, str):
        parameters = (parameters,)
    parameters = tuple(parameters)
    unknown = [p for p in parameters if p not in POSE_FIELDS]
    if unknown or not parameters:
        raise ValueError(f"parameters: expected names from {POSE_FIELDS}, got {unknown or list(parameters)!r}")
    return parameters


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m validate.sensitivity", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="+", help="scenario TOML files (scenes/scenarios/*.toml)")
    parser.add_argument("--out", default="out", help="folder of the renders and the results, default: %(default)s")
    parser.add_argument("--width", type=_whole(2), default=None, help="panorama width override (columns)")
    parser.add_argument("--height", type=_whole(2), default=None, help="detector height override (cam1; cam2 scales)")
    parser.add_argument(
        "--parameters",
        nargs="+",
        default=list(POSE_FIELDS),
        choices=POSE_FIELDS,
        metavar="NAME",
        help="pose parameters of camera 2 to perturb, default: %(default)s",
    )
    parser.add_argument(
        "--mode",
        choices=MODES,
        default=None,
        help="render mode for what is missing, default: the scenario's",
    )
    parser.add_argument(
        "--no-render", dest="render_missing", action="store_false", help="do not call render: use what is on disk"
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; exit status 0, 1 POV-Ray, 2 bad input, 3 file system (README), 128 + signal if interrupted."""
    logs.setup()
    args = parse_args(argv)
    return run_command(
        lambda: measure(
            args.scenarios,
            args.out,
            width=args.width,
            height=args.height,
            parameters=args.parameters,
            mode=args.mode,
            render_missing=args.render_missing,
        ),
        "validate.sensitivity: error",
        interrupted="validate.sensitivity: interrupted: finished renders are kept",
    )


if __name__ == "__main__":
    sys.exit(main())
