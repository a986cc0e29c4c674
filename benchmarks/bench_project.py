"""``PushbroomCamera.project`` and ``epipolar_curve``: vectorised against a per-point loop.

    python -m benchmarks project [--quick]

``project``: the vectorised, chunked root search on ``n_loop`` points at once against a loop
calling it one point at a time (both find the same roots, checked); then ``n_points`` points
x ``width`` columns with the peak memory traced by ``tracemalloc``, against the size of the
full ``(G, N, 3)`` array a naive broadcast would build. ``epipolar_curve``: ``N`` image-1
points x ``M`` image-2 columns in one call against one call per point (same curves, checked),
and its peak memory against the ``(N, M)`` float64 output it must hold.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

import pushbroom as pb
import render
import scenes
from pushbroom import camera as camera_module
from render import dense_trace, povray
from render.dense import SAMPLES_PER_COLUMN

from .timing import measure


def _camera(width: int, offset_x: float = 0.0) -> pb.PushbroomCamera:
    return pb.PushbroomCamera(
        f=500,
        height=480,
        trajectory=pb.General6DOF(
            width=width,
            offset=[0, 0.3, 0, offset_x, 0, 0],
            rate=[0, 0, 0, 0.01, 0, 0],
            amplitude=[0.05, 0.05, 0.05, 0.1, 0.05, 0.1],
            period=[700, 900, 800, 1100, 600, 1000],
        ),
    )


def _peak(fn, *args):
    tracemalloc.start()
    start = time.perf_counter()
    result = fn(*args)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return result, seconds, peak


def _project(n_points: int, width: int, n_loop: int) -> dict:
    cam = _camera(width)
    points = np.random.default_rng(0).uniform([-5, -2, 3], [25, 2, 12], (n_points, 3))
    start = time.perf_counter()
    obs = cam.project(points[:n_loop])
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    looped = [cam.project(points[n : n + 1]) for n in range(n_loop)]
    per_point = time.perf_counter() - start
    assert sum(len(o) for o in looped) == len(obs)
    full, seconds, peak = _peak(cam.project, points)
    naive_bytes = (width + 2) * n_points * 3 * 8
    return {
        "loop_points": n_loop,
        "vectorised_s": round(vectorised, 5),
        "per_point_loop_s": round(per_point, 5),
        "loop_over_vectorised_time": round(per_point / vectorised, 2),
        "points": n_points,
        "columns": width,
        "observations": len(full),
        "seconds": round(seconds, 4),
        "points_per_second": round(n_points / seconds),
        "peak_bytes": peak,
        "naive_bytes": naive_bytes,
        "naive_array_over_peak_memory": round(naive_bytes / peak, 1),
    }


def _epipolar(n_points: int, n_columns: int, n_loop: int) -> dict:
    cam1, cam2 = _camera(n_columns), _camera(n_columns, offset_x=0.5)
    rng = np.random.default_rng(1)
    u1, v1 = rng.uniform(0, n_columns - 1, n_points), rng.uniform(0, 479, n_points)
    u2 = np.arange(n_columns, dtype=np.float64)
    start = time.perf_counter()
    together = pb.epipolar_curve(cam1, cam2, u1[:n_loop], v1[:n_loop], u2)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    looped = [pb.epipolar_curve(cam1, cam2, u1[n : n + 1], v1[n : n + 1], u2) for n in range(n_loop)]
    per_point = time.perf_counter() - start
    np.testing.assert_allclose(np.concatenate([c.v2 for c in looped]), together.v2, rtol=1e-12, atol=1e-9)
    curve, seconds, peak = _peak(pb.epipolar_curve, cam1, cam2, u1, v1, u2)
    output = curve.v2.nbytes
    return {
        "loop_points": n_loop,
        "vectorised_s": round(vectorised, 5),
        "per_point_loop_s": round(per_point, 5),
        "loop_over_vectorised_time": round(per_point / vectorised, 2),
        "points": n_points,
        "columns": n_columns,
        "seconds": round(seconds, 4),
        "curve_points_per_second": round(n_points * n_columns / seconds),
        "peak_bytes": peak,
        "output_bytes": output,
        "peak_over_output_memory": round(peak / output, 1),
    }


def _dense_scan(width: int, height: int, repeats: int = 3) -> dict:
    """``project`` as the dense correspondence calls it: full sign scan against the coarse-to-fine one.

    Camera 1 of fig4a sees a point on every pixel's ray (depths 1.5-12 m, seeded), as the
    dense trace gives; camera 2 projects them all at ``render.dense.SAMPLES_PER_COLUMN``
    samples per column, once with ``project``'s scan and once with the full reference scan
    of every sample, alternated ``repeats`` times; CPU time of this process, the minimum of each.
    """
    fig4a = Path(__file__).resolve().parents[1] / "scenes/scenarios/fig4a.toml"
    cam1, cam2 = scenes.load_scenario(fig4a, width=width, height=height).cameras
    u, v = (a.ravel().astype(float) for a in np.meshgrid(np.arange(cam1.width), np.arange(cam1.height)))
    origins, directions = cam1.ray(u, v)
    depth = np.random.default_rng(0).uniform(1.5, 12.0, len(u))
    points = origins + depth[:, None] * directions
    times = {"coarse_to_fine": [], "full": []}
    found = {}
    fast = camera_module._scan_coarse_to_fine
    try:
        for _ in range(repeats):
            for name, scan in (("coarse_to_fine", fast), ("full", camera_module._scan_full)):
                camera_module._scan_coarse_to_fine = scan
                start = time.process_time()
                found[name] = cam2.project(points, samples_per_column=SAMPLES_PER_COLUMN)
                times[name].append(time.process_time() - start)
    finally:
        camera_module._scan_coarse_to_fine = fast
    same = bool(
        np.array_equal(found["full"].point, found["coarse_to_fine"].point)
        and np.allclose(found["full"].u, found["coarse_to_fine"].u, rtol=0, atol=2e-9)
    )
    full, coarse = min(times["full"]), min(times["coarse_to_fine"])
    return {
        "points": len(points),
        "columns": cam2.width,
        "samples_per_column": SAMPLES_PER_COLUMN,
        "roots": len(found["full"].u),
        "same_roots": same,
        "full_cpu": round(full, 3),
        "coarse_to_fine_cpu": round(coarse, 3),
        "full_over_coarse_to_fine_cpu": round(full / coarse, 2),
    }


def _correspondence_vs_render(executable: str, width: int, height: int, repeats: int) -> dict:
    """fig4a at ``width`` x ``height``: the dense correspondence per direction against the render per camera.

    Side by side, ``repeats`` times, alternated: the pair rendered without dense ground truth
    (``render.render_scenario``, the scenario's own settings: single pass, 3 x 3), half its
    cost per camera; then each camera's dense trace (``trace_camera``) and the correspondence
    of each direction (``correspond``: ``project`` of every hit pixel and the occlusion
    trace) on 2 jobs. Wall and CPU (this process and POV-Ray), the medians.
    """
    fig4a = Path(__file__).resolve().parents[1] / "scenes/scenarios/fig4a.toml"
    scenario = scenes.load_scenario(fig4a, width=width, height=height)
    text = scenes.scene_text(scenario.scene)
    objects = scenes.scene_objects(scenario.scene)
    cam1, cam2 = scenario.cameras
    runs = {"render per camera": [], "dense trace per camera": [], "correspondence per direction": []}
    counts = {}
    scratch = Path(tempfile.mkdtemp(prefix="bench-correspondence-"))
    try:
        for r in range(repeats):
            out = scratch / f"render{r}"
            _, cost = measure(render.render_scenario, scenario, out, dense=False, force=True)
            runs["render per camera"].append({k: v / 2 for k, v in cost.items()})
            truths = []
            for n, camera in enumerate((cam1, cam2)):
                truth, cost = measure(
                    dense_trace.trace_camera,
                    text,
                    objects,
                    camera,
                    scratch / f"trace{r}{n}",
                    executable=executable,
                    camera_name=f"cam{n + 1}",
                )
                truths.append(truth)
                runs["dense trace per camera"].append(cost)
            runner = dense_trace.Runner(text, scratch / f"occlusion{r}", executable, 2)
            for truth, target, name in ((truths[0], cam2, "cam2"), (truths[1], cam1, "cam1")):
                corr, cost = measure(dense_trace.correspond, truth, target, runner, name)
                runs["correspondence per direction"].append(cost)
                counts[f"{truth.camera} -> {name}"] = {
                    "points": int(truth.hit.sum()),
                    "observations": int(np.isfinite(corr.all_u).sum()),
                }
            shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    result = {
        name: {key: round(statistics.median(c[key] for c in costs), 3) for key in costs[0]}
        for name, costs in runs.items()
    }
    render_cost, corr = result["render per camera"], result["correspondence per direction"]
    return {
        "scene": "fig4a",
        "width": width,
        "height": height,
        "repeats": repeats,
        "costs": result,
        "directions": counts,
        "correspondence_over_render_cpu": round(corr["cpu"] / render_cost["cpu"], 2),
        "correspondence_over_render_wall": round(corr["wall"] / render_cost["wall"], 2),
    }


def run(executable: str | None = None, quick: bool = False) -> dict:
    executable = executable or povray.find_povray()
    if quick:
        return {
            "project": _project(2000, 200, 20),
            "epipolar_curve": _epipolar(200, 200, 20),
            "dense_scan": _dense_scan(160, 60, repeats=1),
            "correspondence_vs_render": [_correspondence_vs_render(executable, 96, 36, 1)],
        }
    return {
        "project": _project(100_000, 2000, 200),
        "epipolar_curve": _epipolar(2000, 2000, 200),
        "dense_scan": _dense_scan(800, 300),
        "correspondence_vs_render": [
            _correspondence_vs_render(executable, 800, 300, 3),
            _correspondence_vs_render(executable, 4000, 300, 1),
        ],
    }


def markdown(result: dict) -> list[str]:
    p, e = result["project"], result["epipolar_curve"]
    lines = [
        "## Geometry: vectorised against a per-point loop",
        "",
        "| call | per-point loop / vectorised (time) | throughput | peak memory |",
        "|---|---|---|---|",
        f"| `project`, {p['loop_points']} points | {p['loop_over_vectorised_time']:.1f}x | "
        f"{p['points']} points x {p['columns']} columns in {p['seconds']:.2f} s "
        f"({p['points_per_second']:.0f} points/s) | "
        f"{p['peak_bytes'] / 2**20:.0f} MiB; a naive (G, N, 3) array: {p['naive_array_over_peak_memory']:.0f}x more |",
        f"| `epipolar_curve`, {e['loop_points']} points | {e['loop_over_vectorised_time']:.1f}x | "
        f"{e['points']} curves x {e['columns']} columns in {e['seconds']:.2f} s "
        f"({e['curve_points_per_second']:.3g} curve points/s) | {e['peak_bytes'] / 2**20:.0f} MiB, "
        f"{e['peak_over_output_memory']:.1f}x the (N, M) output |",
    ]
    return (
        lines
        + _dense_scan_lines(result.get("dense_scan"))
        + _correspondence_lines(result.get("correspondence_vs_render"))
    )


def _dense_scan_lines(d: dict | None) -> list[str]:
    if not d:
        return []
    return [
        "",
        f"`project` as the dense correspondence calls it ({d['points']} points of fig4a cam1's pixels into cam2, "
        f"{d['columns']} columns x {d['samples_per_column']} samples, {d['roots']} roots, "
        f"same roots: {'yes' if d['same_roots'] else 'NO'}): full sign scan {d['full_cpu']:.2f} s CPU, "
        f"coarse-to-fine {d['coarse_to_fine_cpu']:.2f} s CPU, **{d['full_over_coarse_to_fine_cpu']:.1f}x**.",
    ]


def _correspondence_lines(rows: list | None) -> list[str]:
    if not rows:
        return []
    lines = [
        "",
        "Dense correspondence (median of both directions: `project` + occlusion trace) against the render, "
        "side by side (fig4a, single pass, 3 x 3; CPU = this process + POV-Ray):",
        "",
        "| size | render per camera (wall, CPU) | dense trace per camera | correspondence per direction "
        "| correspondence / render (CPU, wall) |",
        "|---|---|---|---|---|",
    ]
    cell = lambda x: f"{x['wall']:.2f} s, {x['cpu']:.2f} s"
    for d in rows:
        c = d["costs"]
        lines.append(
            f"| {d['width']} x {d['height']} | {cell(c['render per camera'])} | {cell(c['dense trace per camera'])} "
            f"| {cell(c['correspondence per direction'])} | **{d['correspondence_over_render_cpu']:.2f}x**, "
            f"{d['correspondence_over_render_wall']:.2f}x |"
        )
    return lines
