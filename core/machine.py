"""Where a run happened: the machine fields that benchmarks and evaluations record beside their numbers.

Timings on a shared machine mean little without the load beside them, so every report that
prints seconds (``make bench``, ``python -m stereo evaluate``) records :func:`describe` once.

>>> sorted(describe())  # doctest: +NORMALIZE_WHITESPACE
['cores', 'cpu_model', 'date_utc', 'load_average', 'platform', 'python', 'usable_cores']
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The first ``model name`` of ``/proc/cpuinfo``; ``""`` where there is none (not Linux)."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; all of them where there is none, not Linux); at least 1.

    The one count that the defaults per core use (render's slit batches, validate's workers, the
    matcher's threads).
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def describe() -> dict:
    """Cores (all, and usable by this process), CPU model, load average, Python, platform, UTC time."""
    return {
        "cores": os.cpu_count(),
        "usable_cores": usable_cores(),
        "cpu_model": cpu_model(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "python": platform.python_version(),
        "platform": platform.platform(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }
