"""Dataset throughput: pairs per hour on a local cluster of 1 and of 2 workers, in one run.

    python -m benchmarks.bench_dataset

(not one of ``make bench``'s parts: it renders for minutes, and its numbers are in
docs/dataset.md.)

Generates the same ``COUNT`` pairs (seed 0, the default size, classes and dense ground
truth) twice into
temporary folders, first on a one-worker ``LocalCluster``, then on a two-worker one, and
prints the wall time, pairs per hour, the 2-to-1 scaling ratio, the per-pair cost that
the pairs' records measure (draw, render, validate: seconds of one worker) and the load
average before and after, since other processes on the machine share its cores.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import core.logs
import core.machine
import dataset

logger = logging.getLogger(__package__)

COUNT = 6


def _run(workers: int, count: int, folder: Path) -> dict:

    start = time.monotonic()
    result = dataset.generate(count, folder, seed=0, config=dataset.Config(), workers=workers)
    wall = time.monotonic() - start
    if result["errors"]:
        raise RuntimeError(f"{workers} worker(s): pairs could not be made: {result['errors']}")
    seconds = np.array([[r["seconds"][k] for k in ("draw", "render", "validate")] for r in result["records"]])
    return {
        "workers": workers,
        "wall_s": wall,
        "pairs_per_hour": count / wall * 3600,
        "per_pair_s": seconds.sum(axis=1).mean(),
        "draw_s": seconds[:, 0].mean(),
        "render_s": seconds[:, 1].mean(),
        "validate_s": seconds[:, 2].mean(),
        "passed": sum(r["status"] == "passed" for r in result["records"]),
    }


def measure(count: int = COUNT) -> dict:
    """Both runs, side by side; returns ``{"rows": [1 worker, 2 workers], "ratio": 2-to-1 pairs/h}``."""

    config = dataset.Config()
    logger.info(
        f"{count} pairs at {config.width} x {config.height} (supersample {config.supersample}), "
        f"{core.machine.usable_cores()} cores; load average before: {os.getloadavg()[0]:.2f}"
    )
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-dataset-") as scratch:
        for workers in (1, 2):
            row = _run(workers, count, Path(scratch) / f"w{workers}")
            rows.append(row)
            logger.info(
                f"  {workers} worker(s): {row['wall_s']:.1f} s, {row['pairs_per_hour']:.0f} pairs/h; per pair "
                f"{row['per_pair_s']:.2f} s (draw {row['draw_s']:.2f}, render {row['render_s']:.2f}, validate "
                f"{row['validate_s']:.2f}); {row['passed']}/{count} passed"
            )
    ratio = rows[1]["pairs_per_hour"] / rows[0]["pairs_per_hour"]
    logger.info(f"  scaling 2 workers / 1 worker: {ratio:.2f}x; load average after: {os.getloadavg()[0]:.2f}")
    per_day = 100_000 * rows[0]["per_pair_s"] / 86400
    logger.info(
        f"  100,000 pairs in a day need {per_day:.1f} worker-days of this per-pair cost: "
        f"about {int(np.ceil(per_day))} single-threaded workers of this machine's speed"
    )
    return {"rows": rows, "ratio": ratio}


def main(argv: list[str] | None = None) -> int:
    core.logs.setup()
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_dataset", description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=COUNT, help="pairs per run (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.count < 1:
        parser.error(f"--count: expected a whole number >= 1, got {args.count}")
    measure(args.count)
    return 0


if __name__ == "__main__":
    sys.exit(main())
