"""Timing helpers of the benchmarks: wall and CPU time (ours and POV-Ray's), alternated runs, medians."""

from __future__ import annotations

import re
import resource
import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import core.machine
from render import povray


def _cpu() -> tuple[float, float]:
    """CPU seconds so far: ``(this process, its waited-for children)``, user + system."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def measure(fn: Callable, *args, **kwargs) -> tuple[object, dict]:
    """Run ``fn``; returns ``(result, {"wall", "cpu", "cpu_self", "cpu_children"})`` in seconds.

    ``cpu_children`` is POV-Ray's CPU time (``RUSAGE_CHILDREN``: children that were waited for).
    """
    own0, children0 = _cpu()
    start = time.perf_counter()
    result = fn(*args, **kwargs)
    wall = time.perf_counter() - start
    own1, children1 = _cpu()
    cost = {"wall": wall, "cpu_self": own1 - own0, "cpu_children": children1 - children0}
    cost["cpu"] = cost["cpu_self"] + cost["cpu_children"]
    return result, cost


def alternated(cases: dict, repeats: int) -> dict:
    """Run every case of ``cases`` (name -> callable) ``repeats`` times, alternating, rotating the order.

    Returns ``{name: {"runs": [cost, ...], "wall": median, "cpu": median, "last": result}}``.
    Side by side and alternated, a load that other users put on the machine falls on every
    case alike, and the medians drop the odd outlier.
    """
    names = list(cases)
    out = {name: {"runs": []} for name in names}
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        for name in order:
            result, cost = measure(cases[name])
            out[name]["runs"].append({k: round(v, 4) for k, v in cost.items()})
            out[name]["last"] = result
    for name in names:
        runs = out[name]["runs"]
        for key in ("wall", "cpu", "cpu_self", "cpu_children"):
            out[name][key] = round(statistics.median(run[key] for run in runs), 4)
    return out


def ratio(results: dict, name: str, limit: str, key: str = "wall") -> float:
    """Median ``key`` of case ``name`` over that of case ``limit``."""
    return round(results[name][key] / results[limit][key], 3)


def povray_stats(stderr: str) -> dict:
    """POV-Ray's own ``Parse Time`` and ``Trace Time`` (seconds, wall inside POV-Ray) from its stderr."""

    stats = {}
    for label, key in (("Parse Time", "parse"), ("Trace Time", "trace"), ("Bounding Time", "bounding")):
        match = re.search(rf"{label}:.*\(([\d.]+) seconds\)", stderr)
        if match:
            stats[key] = float(match.group(1))
    return stats


def run_povray(argv: list[str], cwd: Path) -> dict:
    """Run one POV-Ray command in ``cwd``; returns its own parse / trace times. Raises on failure."""
    result = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if result.returncode != 0:
        raise RuntimeError(f"POV-Ray failed in {cwd}: {' '.join(argv)}\n{result.stderr[-2000:]}")
    return povray_stats(result.stderr)


def machine(executable: str) -> dict:
    """Where the benchmark ran: :func:`core.machine.describe` and the POV-Ray it timed."""
    return {
        **core.machine.describe(),
        "povray_version": povray.povray_version(executable),
        "povray_executable": executable,
    }
