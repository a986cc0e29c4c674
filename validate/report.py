"""``report.json`` (versioned, documented in docs/validate.md) and ``report.md`` (tables).

The JSON is deterministic (sorted keys, no time stamps), so two runs on the same renders
give the same bytes and its numbers can be kept as golden copies. Non-finite numbers (a
measurement that failed, e.g. no real curve near a point) are written as ``null``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from core import CAMERA_NAMES, files

from .thresholds import DENSE, THRESHOLDS, Thresholds

FORMAT = "pushbroom-validate-report"
VERSION = 1

#: Display names of the checks, in report order.
CHECK_TITLES = {
    "detection": "detected marker vs. ground-truth projection",
    "missing_detections": "visible observations without a detected marker",
    "unexpected_detections": "marker blobs where no feature projects (edge blobs listed only)",
    "reprojection": "camera under test vs. sidecar projection",
    "epipolar_truth": "epipolar distance, ground-truth points (both ways)",
    "epipolar_detected": "epipolar distance, detected points (both ways)",
    "epipolar_detected_rms": "RMS epipolar distance, detected points (both ways)",
    "structure_truth": "structure from ground-truth points (Eq. 11)",
    "structure_detected": "structure from detected points vs. first-order bound",
    "features": "features detected in both images",
    "table1_truth": "Table 1 row vs. general solver, ground-truth points",
    "table1_detected": "Table 1 row vs. general solver, detected points",
    "table1_detected_bound": "Table 1 row at detected points vs. truth, of detection bound",
    "dense_reprojection": "dense 1: every ground-truth point back to its own pixel (both cameras)",
    "dense_epipolar": "dense 2: every visible correspondence on its epipolar curve (both ways)",
    "dense_photometric": "dense 3: images agree with the correspondence: worst tile misalignment",
    "dense_consistency": "dense 4: both cameras' points agree at the correspondence (of a cell)",
    "dense_markers": "dense 4: detected marker centroids off their object id (fraction)",
    "dense_absolute": "dense 5: each camera's own rays vs. the traced object ids: boundary displacement per axis",
    "dense_pose": "dense 6: each camera's pose offset fitted to check 5's boundaries: boundary motion RMS",
}


def table1_line(scenario: dict) -> str:
    """One line on the scenario's Table 1 check: the row and its parameters, or why skipped."""
    table1 = scenario.get("table1") or {}
    if not table1.get("row"):
        return f"Table 1: skipped ({table1.get('skipped') or 'no record'})"
    parameters = ", ".join(f"{k} = {_parameter(v)}" for k, v in sorted((table1.get("parameters") or {}).items()))
    return f"Table 1: {table1['title']}" + (f"; {parameters}" if parameters else "")


def _parameter(value) -> str:
    if isinstance(value, str):  # the crossed-slits row's shared_slit
        return value
    if isinstance(value, list):
        return "(" + ", ".join(f"{x:g}" for x in value) + ")"
    return f"{value:g}"


def _clean(value):
    """JSON-safe copy: non-finite floats become ``None``, tuples lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return _clean(value.item())
    return value


def build_report(scenarios: list[dict], limits: Thresholds = THRESHOLDS) -> dict:
    """The whole report from the scenario records of ``validate.checks.check_pair``."""
    return _clean(
        {
            "format": FORMAT,
            "version": VERSION,
            "passed": all(s["passed"] for s in scenarios) and bool(scenarios),
            "thresholds": limits.as_dict(),
            "dense_thresholds": DENSE.as_dict(),
            "scenarios": scenarios,
        }
    )


def write_report(report: dict, out: str | Path) -> tuple[Path, Path]:
    """Write ``out/report.json`` and ``out/report.md`` atomically; returns both paths."""
    out = Path(out)
    json_path = files.write_bytes(out / "report.json", (json.dumps(report, indent=2, sort_keys=True) + "\n").encode())
    md_path = files.write_bytes(out / "report.md", markdown(report).encode())
    return json_path, md_path


def load_report(path: str | Path) -> dict:
    """Read a report.json, checking its format and version; ValueError names the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: report not found") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not JSON: {error}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path}: format: expected {FORMAT!r}, got {found!r}")
    if data.get("version") != VERSION:
        raise ValueError(f"{path}: version: expected {VERSION}, got {data.get('version')!r}")
    return data


def _cut_bound(detected: dict) -> str:
    """What report.md adds to a structure point's bound when a detection it was made from is cut off."""
    if not detected.get("cut_off"):
        return ""
    return f" (cut off: {_number(detected.get('cut_bound_m'), 4)} m of it from the footprint)"


def _number(value, digits=3) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int) or value == 0:  # a count, or an exact 0 (not a rounded one)
        return str(int(value)) if value == int(value) else str(value)
    if value != 0 and (abs(value) < 10**-digits or abs(value) >= 1e5):
        return f"{value:.1e}"
    return f"{value:.{digits}f}"


def _mark(passed: bool) -> str:
    return "pass" if passed else "**FAIL**"


def _detection_error(observation: dict | None) -> str:
    """A detection's error for report.md's table; a blob cut by the image edge says what the cut allows."""
    if not observation:
        return "not seen"
    text = _number(observation["error_px"])
    if observation.get("cut_allowance_px") is not None:
        text += f" (cut off: {_number(observation['cut_allowance_px'], 2)} allowed)"
    return text


def _observation(record: dict, key: str):
    observations = record[key]["observations"]
    return observations[0] if observations else None


def markdown(report: dict) -> str:
    """``report.md``: per scenario a table of the checks and a table of the features."""
    lines = [f"# Validation report ({'all checks pass' if report['passed'] else 'SOME CHECKS FAIL'})", ""]
    lines.append("Thresholds: `validate/thresholds.py`; every number and field: `docs/validate.md`.")
    for scenario in report["scenarios"]:
        lines += ["", f"## {scenario['name']}: {_mark(scenario['passed'])}", ""]
        if scenario.get("figure"):
            lines += [f"Figure: `{scenario['figure']}`", ""]
        lines += [table1_line(scenario), ""]
        lines += ["| check | worst | threshold | unit | n | result |", "|---|---:|---:|---|---:|---|"]
        notes = ["n: the number of values judged (observations, distances, features, blobs)."]
        for name, check in scenario["checks"].items():
            lines.append(
                f"| {CHECK_TITLES.get(name, name)} | {_number(check['worst'])} | {_number(check['threshold'])} "
                f"| {check['unit']} | {check['count']} | {_mark(check['passed'])} |"
            )
        rms = scenario["checks"].get("epipolar_detected_rms")
        if rms and "expected_px" in rms:
            notes.append(
                f"RMS check: detection noise {_number(rms.get('detection_sigma_px'))} px per coordinate "
                f"predicts {_number(rms['expected_px'])} px RMS for right cameras; the limit is "
                f"{_number(rms['threshold'] / rms['expected_px'] if rms['expected_px'] else None, 1)} x that."
            )
        photometric = scenario["checks"].get("dense_photometric") or {}
        for d in photometric.get("directions", []):
            if d.get("threshold_reason", "fixed") != "fixed":
                notes.append(f"Check 3 (dense_photometric) {d['direction']}: {d['threshold_reason']}.")
        if photometric.get("pose_correction"):
            notes.append(
                "Check 3, pose correction fitted to the images (reported, not judged: docs/validate.md; check 6 judges "
                "the pose): "
                + "; ".join(
                    f"{p['camera']} "
                    + ", ".join(f"{k} {v:+.1e}" for k, v in p["delta"].items())
                    + f" (largest |delta| / se {_number(p['z'], 2)}; moves the samples {_number(p['rms_px'])} px RMS)"
                    for p in photometric["pose_correction"]
                )
                + "."
            )
        absolute = scenario["checks"].get("dense_absolute")
        if absolute and absolute.get("skipped"):
            notes.append(f"Check 5 (dense_absolute): {absolute['skipped']}.")
        elif absolute:
            notes.append(
                "Check 5 (dense_absolute), per camera: "
                + "; ".join(
                    f"{c['camera']} ({c['mode']}) {c['disagreeing']} of {c['pixels']} pixels disagree, "
                    f"boundaries displaced {_number(c['displacement_u_px'])} / {_number(c['displacement_v_px'])} px "
                    f"(u / v; signed {_number(c['shift_u_px'])} / {_number(c['shift_v_px'])}) {_mark(c['passed'])}"
                    for c in absolute["cameras"]
                )
                + "."
            )
        pose = scenario["checks"].get("dense_pose")
        if pose and pose.get("cameras"):
            notes.append(
                "Check 6 (dense_pose), per camera: "
                + "; ".join(f"{c['camera']} {c['reason']} {_mark(c['passed'])}" for c in pose["cameras"])
                + "."
            )
        notes += _dense_notes(scenario["checks"])
        lines += [""] + notes
        lines += [
            "",
            "| id | name | det. err 1 (px) | det. err 2 (px) | epi 1→2 truth (px) | epi 1→2 det. (px) "
            "| epi 2→1 det. (px) | depth (m) | 3D err (m) | rel. | bound (m) | result |",
            "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
        ]
        for record in scenario["features"]:
            o1, o2 = (_observation(record, camera) for camera in CAMERA_NAMES)
            epi = record.get("epipolar")
            st = record.get("structure")
            det = (st or {}).get("detected") or {}
            lines.append(
                "| "
                + " | ".join(
                    [
                        str(record["id"]),
                        record["name"],
                        _detection_error(o1),
                        _detection_error(o2),
                        _number(epi["1to2"]["truth"]["perpendicular"], 2) if epi else "-",
                        _number((epi["1to2"]["detected"] or {}).get("perpendicular")) if epi else "-",
                        _number((epi["2to1"]["detected"] or {}).get("perpendicular")) if epi else "-",
                        _number(st["depth_m"], 2) if st else "-",
                        _number(det.get("error_m"), 4),
                        _number(det.get("relative"), 4),
                        _number(det.get("bound_m"), 4) + _cut_bound(det),
                        "pass" if record["passed"] else "**FAIL** " + ", ".join(record["failures"]),
                    ]
                )
                + " |"
            )
        if (scenario.get("table1") or {}).get("row"):
            lines += [
                "",
                "| id | z_w row (m) | z_w general (m) | rel. | v2 row (px) | v2 general (px) | rel. "
                "| det.: z err / bound (m) | det.: v2 err / bound (px) |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            ]
            for record in scenario["features"]:
                if "table1" not in record:
                    continue
                truth, det = record["table1"]["truth"], record["table1"]["detected"] or {}
                lines.append(
                    "| "
                    + " | ".join(
                        [
                            str(record["id"]),
                            _number(truth["z_row_m"], 4),
                            _number(truth["z_general_m"], 4),
                            _number(truth["z_relative"]),
                            _number(truth["v2_row_px"], 3),
                            _number(truth["v2_general_px"], 3),
                            _number(truth["v2_relative"]),
                            f"{_number(det.get('z_error_m'), 4)} / {_number(det.get('z_bound_m'), 4)}",
                            f"{_number(det.get('v2_error_px'))} / {_number(det.get('v2_bound_px'))}",
                        ]
                    )
                    + " |"
                )
        if scenario.get("dense_skipped"):
            lines += ["", f"Dense checks: not run ({scenario['dense_skipped']})."]
        if scenario.get("unexpected_detections"):
            lines += [
                "",
                f"Unexpected marker blobs: {len(scenario['unexpected_detections'])} "
                "(see report.json, `unexpected_detections`; in a scene file, features that name no `hue` "
                'get hues its colours lack, chosen by render: `[scene] hues = "auto"`, the default then, '
                "docs/scenes.md).",
            ]
            lines += [
                f"- {b['camera']}, feature {b['id']}'s colour at ({b['u']:.1f}, {b['v']:.1f})"
                + (
                    f": the scene's colour there is sRGB {tuple(b['colour_srgb8'])} (hue {b['colour_hue_deg']:g} "
                    f"degrees, saturation {b['colour_saturation']:g}); a hue that would not: {b['suggested_hue']:g}"
                    if b.get("colour_srgb8") and b.get("suggested_hue") is not None
                    else ""
                )
                + (
                    f" (beside feature {b['beside_marker']}'s marker: its antialiased rim, mixed with the scene, "
                    "has this hue; hues farther apart avoid it)"
                    if b.get("beside_marker") is not None
                    else ""
                )
                for b in scenario["unexpected_detections"][:20]
            ]
    return "\n".join(lines) + "\n"


def summary(report: dict) -> str:
    """A few lines for the terminal: per scenario, pass/fail and the key worst numbers."""
    lines = []
    for scenario in report["scenarios"]:
        checks = scenario["checks"]
        failed = [name for name, c in checks.items() if not c["passed"]]

        def worst(name, digits=3, checks=checks):
            return _number(checks[name]["worst"], digits)

        lines.append(
            f"{scenario['name']}: {'PASS' if scenario['passed'] else 'FAIL'}  "
            f"detection {worst('detection')} px, epipolar truth {worst('epipolar_truth')} px, "
            f"detected {worst('epipolar_detected')} px, structure {worst('structure_detected', 2)} of bound, "
            f"{checks['features']['count']} features; "
            + (
                f"Table 1 {scenario['table1']['row']}: {worst('table1_truth')} / {worst('table1_detected')} rel., "
                f"{worst('table1_detected_bound', 2)} of bound"
                if "table1_truth" in checks
                else "Table 1: skipped"
            )
            + (f"  failed: {', '.join(failed)}" if failed else "")
        )
    lines.append("all checks pass" if report["passed"] else "SOME CHECKS FAIL")
    return "\n".join(lines)


def merged_with_previous(report: dict, out: str | Path) -> dict:
    """``report`` with the records of ``out/report.json`` it does not have: every scenario's latest result (#22).

    Scenarios validated now replace their earlier records (in the earlier order); the others
    are kept as they were, new ones follow. ``passed`` is recomputed over all of them. A
    missing, unreadable or other-version ``report.json`` is replaced by ``report``.
    """
    try:
        previous = load_report(Path(out) / "report.json")
    except ValueError:
        return report
    now = {s["name"]: s for s in report["scenarios"]}
    scenarios = [now.pop(s["name"], s) for s in previous.get("scenarios", []) if isinstance(s, dict) and "name" in s]
    scenarios += [s for s in report["scenarios"] if s["name"] in now]
    return {**report, "scenarios": scenarios, "passed": all(s["passed"] for s in scenarios) and bool(scenarios)}


def _dense_notes(checks: dict) -> list[str]:
    """report.md's notes on check 3's view-dependent surfaces and check 4's worst cell (#22)."""
    notes = []
    photometric = checks.get("dense_photometric") or {}
    for entry in photometric.get("view_dependent") or ():
        notes.append(f"Check 3 leaves out {entry['description']} (id {entry['id']}): {entry['reason']}.")
    if photometric.get("view_dependent"):
        notes.append(
            f"Check 3: {photometric.get('excluded_view_dependent', 0)} pixels of view-dependent surfaces left out."
        )
    if photometric.get("view_mask") is not None:
        changed = ", ".join(f"{m['camera']} {m['pixels']} of {m['of']}" for m in photometric["view_mask"])
        notes.append(f"Check 3: {photometric.get('view_mask_reason')} ({changed} pixels).")
    for entry in photometric.get("view_dependent_found") or ():
        notes.append(f"Check 3 judges {entry['description']} (id {entry['id']}), whose SDL has {entry['materials']}.")
    if photometric.get("view_dependent_hint"):
        notes.append(f"({photometric['view_dependent_hint']}.)")
    for direction in (checks.get("dense_consistency") or {}).get("directions") or ():
        at = direction.get("worst_at")
        if at:
            notes.append(
                f"Check 4 {direction['direction']}: worst {_number(direction['worst_cells'])} cells at column "
                f"{at['column']}, row {at['row']} (object id {at['object_id']})."
            )
    return notes
