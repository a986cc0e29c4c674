"""One pair of the dataset: draw, render, validate, record (:func:`make_pair`, a Dask task).

:func:`make_pair` is a pure function of ``(seed, index, config)`` and the dataset folder:
it works in a scratch folder of its own (``DIR/.staging/<pair>.<host>.<pid>.<random>/``),
renders through ``render.render_scenario`` and validates through ``validate.load_pair`` /
``validate.validate_pair``, writes the record ``pair.json`` last and then moves the whole
folder into place with one ``rename``: ``DIR/pairs/<pair>/`` when every check passes,
``DIR/failed/<pair>/`` when one fails. A pair folder is therefore complete or absent;
a killed task leaves only its scratch folder, which the next run removes. Running the
same task twice (Dask retries it after a worker was lost) gives the same folder: the first
rename wins and the second run returns the record already in place.

:func:`verify_pair` checks a finished folder against its record (sizes and SHA-256 of every
file), which is how a rerun knows what it can skip.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import time
import uuid
from pathlib import Path

import numpy as np

import core.logs
import render
import scenes
import validate
from core import CAMERA_NAMES, files
from render import dense, locks
from validate.dense import validate_dense
from validate.report import build_report, write_report

from .distribution import Config, draw_scenario, pair_name

FORMAT = "pushbroom-dataset-pair"
VERSION = 1
#: Sub-folders of the dataset folder: finished pairs by outcome, and scratch.
PASSED, FAILED, STAGING = "pairs", "failed", ".staging"
#: The record's name inside a pair folder (written last).
RECORD = "pair.json"
#: The files every pair folder holds; the record lists (and checksums) every file of the
#: folder but itself, so files that render adds (dense ground truth, issue #10) are covered too.
FILES = (
    "scenario.toml",
    "scene.pov",
    "cam1.png",
    "cam1.json",
    "cam2.png",
    "cam2.json",
    "report.json",
    "report.md",
    "figure.png",
)
#: ... and with dense ground truth (docs/render.md, "Dense ground truth"; docs/validate.md).
DENSE_FILES = (
    "cam1.dense.npz",
    "cam1.dense.exr",
    "cam2.dense.npz",
    "cam2.dense.exr",
    "cam1_to_cam2.npz",
    "cam2_to_cam1.npz",
    "dense-figure.png",
)

#: Figure 4 of a pair is drawn at least this wide (validate's own default), so that its
#: legend and labels are legible at small panorama sizes.
FIGURE_MIN_WIDTH = 960

#: A worker process keeps the mesh_camera probe it measured (render's cache file), so that
#: each pair does not probe POV-Ray again.
_PROBE: dict = {}


sha256_file = files.sha256_file  # the pair's checksums (the manifest's and the pair record's)


def pair_folders(out: Path, index: int) -> tuple[Path, Path]:
    """``(DIR/pairs/<pair>, DIR/failed/<pair>)``: where pair ``index`` is when finished."""
    name = pair_name(index)
    return Path(out) / PASSED / name, Path(out) / FAILED / name


def verify_pair(
    folder: Path, seed: int | None = None, index: int | None = None, config: Config | None = None
) -> tuple[dict | None, str]:
    """``(record, "")`` when ``folder`` is a finished pair matching its record, else ``(None, why)``.

    The record must read, be of this format and (when given) of this ``seed``, ``index`` and
    ``config``; every file it lists must exist with the size and SHA-256 it records.
    """
    folder = Path(folder)
    path = folder / RECORD
    if not path.is_file():
        return None, f"{path} is missing"
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
        files = record["files"]
        if record.get("format") != FORMAT or record.get("version") != VERSION:
            return None, f"{path}: format: expected {FORMAT} version {VERSION}"
        if seed is not None and (record["seed"], record["index"]) != (seed, index):
            return None, f"{path}: seed, index: expected {seed}, {index}, got {record['seed']}, {record['index']}"
        if config is not None and record["config"] != config.to_json():
            return None, f"{path}: config: drawn with {record['config']}, this run asks {config.to_json()}"
        for name, entry in files.items():
            file = folder / name
            if not file.is_file():
                return None, f"{file} is missing"
            if file.stat().st_size != entry["bytes"]:
                return None, f"{file}: size {file.stat().st_size} bytes, the record says {entry['bytes']}"
            if sha256_file(file) != entry["sha256"]:
                return None, f"{file}: sha256 differs from the record"
    except (OSError, ValueError, KeyError, TypeError) as error:
        return None, f"{path} cannot be read ({type(error).__name__}: {error})"
    return record, ""


def _finished(out: Path, seed: int, index: int, config: Config) -> dict | None:
    for folder in pair_folders(out, index):
        if folder.exists():
            record, _ = verify_pair(folder, seed, index, config)
            if record is not None:
                return record
    return None


#: Fixed histogram bins, so that the card adds the pairs' counts: depth 0 .. 20 m in 0.25 m
#: bins; correspondence offsets over [-W, W] and [-H, H] in 64 bins each.
DEPTH_RANGE_M, DEPTH_BINS, OFFSET_BINS = (0.0, 20.0), 80, 64


def histogram(values, lo: float, hi: float, bins: int, source: str) -> dict:
    """Counts of ``values`` in ``bins`` equal bins over ``[lo, hi)``; ``below`` / ``above`` outside."""
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    counts, _ = np.histogram(values, bins=bins, range=(lo, hi))
    return {
        "lo": float(lo),
        "hi": float(hi),
        "bins": int(bins),
        "counts": counts.tolist(),
        "below": int(np.sum(values < lo)),
        "above": int(np.sum(values >= hi)),
        "source": source,
    }


def _histograms(depths, du, dv, width: int, height: int, source: str) -> dict:
    return {
        "depth_m": histogram(depths, *DEPTH_RANGE_M, DEPTH_BINS, source),
        "du_px": histogram(du, -width, width, OFFSET_BINS, source),
        "dv_px": histogram(dv, -height, height, OFFSET_BINS, source),
    }


def _statistics(pair, cameras) -> dict:
    """Depth range, correspondence offsets and baselines of a validated pair (plain data)."""
    rows = []
    for feature in pair.features:
        one, two = (pair.truth[n].get(feature.id, ()) for n in range(2))
        if len(one) == 1 and len(two) == 1:
            a, b = one[0], two[0]
            rows.append([feature.id, a.u, a.v, a.depth, b.u, b.v, b.depth])
    data = np.array(rows, dtype=np.float64).reshape(-1, 7)
    depths = np.concatenate([data[:, 3], data[:, 6]])
    cam1, cam2 = cameras
    u = np.arange(cam1.width, dtype=np.float64)
    _, t1 = cam1.frames(u)
    _, t2 = cam2.frames(u)
    same_time = np.linalg.norm(t2 - t1, axis=-1)
    at_features = []
    for row in data:
        _, c1 = cam1.frames(np.array([row[1]]))
        _, c2 = cam2.frames(np.array([row[4]]))
        at_features.append(float(np.linalg.norm(c2[0] - c1[0])))

    def summary(values) -> dict | None:
        values = np.asarray(values, dtype=np.float64)
        if not values.size:
            return None
        return {"min": float(values.min()), "median": float(np.median(values)), "max": float(values.max())}

    return {
        "histograms": _histograms(
            depths, data[:, 4] - data[:, 1], data[:, 5] - data[:, 2], cam1.width, cam1.height, "features"
        ),
        "correspondences": [
            {
                "id": int(r[0]),
                "u1": r[1],
                "v1": r[2],
                "depth1_m": r[3],
                "u2": r[4],
                "v2": r[5],
                "depth2_m": r[6],
                "du_px": r[4] - r[1],
                "dv_px": r[5] - r[2],
            }
            for r in data.tolist()
        ],
        "depth_m": summary(depths),
        "baseline_m": {"same_time": summary(same_time), "at_features": summary(at_features)},
    }


def _dense_statistics(folder: Path, width: int, height: int) -> dict:
    """From the dense ground truth: histograms of every hit pixel's depth (both cameras) and of
    every visible cam1 -> cam2 correspondence's offset, depth range and coverage."""

    truths = [dense.load(folder / f"{name}.dense.npz") for name in CAMERA_NAMES]
    z = np.concatenate([truth.z_k[truth.hit] for truth in truths])
    corr = dense.load_correspondence(folder / "cam1_to_cam2.npz")
    visible = corr.status == 1
    rows, cols = np.nonzero(visible)
    summary = {"min": float(z.min()), "median": float(np.median(z)), "max": float(z.max())} if z.size else None
    return {
        "histograms": _histograms(z, corr.u[visible] - cols, corr.v[visible] - rows, width, height, "dense"),
        "dense": {
            "depth_m": summary,
            "hit_fraction": [float(np.mean(truth.hit)) for truth in truths],
            "visible_fraction_1_to_2": float(np.mean(visible)),
        },
    }


def _check_summary(scenario_record: dict) -> dict:
    checks = scenario_record.get("checks", {})
    failing = sorted(name for name, check in checks.items() if not check.get("passed", False))
    features = [f["id"] for f in scenario_record.get("features", []) if not f.get("passed", True)]
    table1 = scenario_record.get("table1") or {}
    return {
        "passed": bool(scenario_record.get("passed")),
        "failed_checks": failing,
        "failed_features": features,
        "checks": {
            name: {
                "passed": bool(c.get("passed")),
                "worst": c.get("worst"),
                "threshold": c.get("threshold"),
                "unit": c.get("unit"),
                "count": c.get("count"),
            }
            for name, c in sorted(checks.items())
        },
        "table1_row": table1.get("row"),
        "motion": scenario_record.get("motion"),
    }


def _probe_in(folder: Path) -> None:
    if "text" in _PROBE:
        (folder / "povray-probe.json").write_text(_PROBE["text"])


def _probe_out(folder: Path) -> None:
    path = folder / "povray-probe.json"
    if "text" not in _PROBE and path.is_file():
        _PROBE["text"] = path.read_text()


def _move_into_place(work: Path, target: Path, seed: int, index: int, config: Config) -> dict | None:
    """Rename ``work`` to ``target``; None if done, else the record of a finished twin in place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(3):
        try:
            os.rename(work, target)
            return None
        except OSError:
            if not target.exists():
                raise
        twin = _finished(target.parent.parent, seed, index, config)
        if twin is not None:
            return twin
        # A broken folder is in the way (damaged after it was written): set it aside, retry.
        trash = target.parent.parent / STAGING / f"broken.{target.name}.{uuid.uuid4().hex[:8]}"
        os.rename(target, trash)
        shutil.rmtree(trash, ignore_errors=True)
    raise RuntimeError(f"{target}: could not move the finished pair into place")


def make_pair(seed: int, index: int, config: Config, out, limits=None) -> dict:
    """Draw, render and validate pair ``index`` of ``seed`` into ``out``; returns its record.

    ``limits``: ``validate.Thresholds`` to judge by (default: ``validate.THRESHOLDS``).

    Idempotent: a finished, verified pair is returned as it is. Raises (and leaves nothing
    but its scratch folder) when the pair cannot be drawn or rendered, e.g.
    ``render.PovrayMissingError``; a pair that renders but fails a check is a result
    (``status = "failed"``, in ``DIR/failed/``), not an error.
    """

    out = Path(out)
    done = _finished(out, seed, index, config)
    if done is not None:
        return done
    name = pair_name(index)
    host = socket.gethostname()
    scratch = out / STAGING / f"{name}.{host}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
    work = scratch / name
    work.mkdir(parents=True)
    log = io.StringIO()
    try:
        start = time.monotonic()
        drawn = draw_scenario(seed, index, config)
        scenario_path = work / "scenario.toml"
        scenario_path.write_text(drawn.text, encoding="utf-8")
        scenario = scenes.load_scenario(scenario_path)  # validated on load, like every scenario
        drawn_s = time.monotonic() - start
        _probe_in(scratch)
        # render's messages (core.logs) and progress bars (stderr) are kept with the pair, for its errors.
        with core.logs.capture(log), contextlib.redirect_stderr(log):
            rendered = render.render_scenario(scenario, scratch, jobs=1, threads=1, dense=config.dense)
        _probe_out(scratch)
        rendered_s = time.monotonic() - start - drawn_s
        folder = rendered.folder
        if folder != work:
            raise RuntimeError(f"render wrote {folder}, expected {work}")
        sidecars = list(rendered.sidecars)  # the paths render wrote (hloc-style hand-over)
        pair, images = validate.load_pair(sidecars, name=name)
        limits = limits or validate.THRESHOLDS
        record = validate.validate_pair(pair, images, work / "figure.png", limits=limits, min_width=FIGURE_MIN_WIDTH)
        if config.dense:
            record = validate_dense(pair, scenario.scene, images, work / "dense-figure.png").add_to(record)
            record["dense_figure"] = "dense-figure.png"
        record.update(
            figure="figure.png",
            scenario_file="scenario.toml",
            sidecars=[p.name for p in sidecars],
            size={"width": scenario.width, "heights": [c.height for c in scenario.cameras]},
        )
        report = build_report([record], limits)
        write_report(report, work)
        validated_s = time.monotonic() - start - drawn_s - rendered_s
        checks = _check_summary(report["scenarios"][0])
        status = "passed" if checks["passed"] else "failed"
        result = {
            "format": FORMAT,
            "version": VERSION,
            "name": name,
            "index": int(index),
            "seed": int(seed),
            "config": config.to_json(),
            "motion_class": drawn.motion_class,
            "draw_attempt": drawn.attempt,
            "status": status,
            "folder": f"{PASSED if status == 'passed' else FAILED}/{name}",
            "size": {"width": scenario.width, "heights": [int(c.height) for c in scenario.cameras]},
            "intrinsics": [{"f": float(c.f), "p_v": float(c.p_v), "height": int(c.height)} for c in scenario.cameras],
            "trajectories": [spec["trajectory"]["class"] for spec in scenario.camera_specs],
            "room_seed": int(scenario.scene.seed),
            "features": len(scenario.scene.features),
            "validation": checks,
            **_statistics(pair, scenario.cameras),
            **(_dense_statistics(work, scenario.width, scenario.cameras[0].height) if config.dense else {}),
            "seconds": {"draw": round(drawn_s, 3), "render": round(rendered_s, 3), "validate": round(validated_s, 3)},
            "worker": {"host": host, "pid": os.getpid()},
        }
        # render's folder lock (render/locks.py) stays behind by design; this scratch folder is
        # ours alone and finished, so it goes before the folder moves into place.
        (work / locks.LOCK_NAME).unlink(missing_ok=True)
        missing = [file for file in FILES + (DENSE_FILES if config.dense else ()) if not (work / file).is_file()]
        if missing:
            raise RuntimeError(f"{work}: render or validate did not write {', '.join(missing)}")
        names = sorted(
            p.name for p in work.iterdir() if p.is_file() and p.name != RECORD and not p.name.startswith(".")
        )
        result["files"] = {
            file: {"sha256": sha256_file(work / file), "bytes": (work / file).stat().st_size} for file in names
        }
        files.write_json(work / RECORD, result)
        twin = _move_into_place(work, out / (PASSED if status == "passed" else FAILED) / name, seed, index, config)
        return twin if twin is not None else result
    except Exception as error:
        tail = "\n".join(log.getvalue().strip().splitlines()[-5:])
        raise RuntimeError(f"{name}: {type(error).__name__}: {error}" + (f"\n{tail}" if tail else "")) from error
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
