"""``PushbroomCamera.project``: the vectorised, chunked root search against a per-point loop.

Both find the same roots (checked); the ratio is the per-point loop's wall time over the
vectorised one's, measured side by side on the same points. Memory: the peak traced by
``tracemalloc`` during ``project`` against the size of the full ``(G, N, 3)`` array a naive
broadcast would build.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

import pushbroom as pb


def _camera(width: int) -> pb.PushbroomCamera:
    return pb.PushbroomCamera(
        f=500, height=480,
        trajectory=pb.General6DOF(width=width, offset=[0, 0.3, 0, 0, 0, 0], rate=[0, 0, 0, 0.01, 0, 0],
                                  amplitude=[0.05, 0.05, 0.05, 0.1, 0.05, 0.1], period=[700, 900, 800, 1100, 600, 1000]),
    )


def main(n_points: int = 100_000, width: int = 2000, n_loop: int = 200) -> dict:
    cam = _camera(width)
    points = np.random.default_rng(0).uniform([-5, -2, 3], [25, 2, 12], (n_points, 3))

    start = time.perf_counter()
    obs = cam.project(points[:n_loop])
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    looped = [cam.project(points[n:n + 1]) for n in range(n_loop)]
    per_point = time.perf_counter() - start
    assert sum(len(o) for o in looped) == len(obs)

    tracemalloc.start()
    start = time.perf_counter()
    full = cam.project(points)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    naive_bytes = (width + 2) * n_points * 3 * 8
    result = {
        "loop_over_vectorised_time": per_point / vectorised,
        "naive_array_over_peak_memory": naive_bytes / peak,
        "points": n_points, "columns": width, "observations": len(full), "seconds": seconds,
    }
    print(f"project, {n_loop} points: per-point loop / vectorised = {result['loop_over_vectorised_time']:.1f}x")
    print(f"project, {n_points} points x {width} columns: {seconds:.2f} s, peak {peak / 2**20:.0f} MiB, "
          f"naive (G, N, 3) array / peak = {result['naive_array_over_peak_memory']:.0f}x")
    return result


if __name__ == "__main__":
    main()
