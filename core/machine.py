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


def describe() -> dict:
    """Cores (all, and usable by this process), CPU model, load average, Python, platform, UTC time."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    return {
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "cpu_model": cpu_model(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "python": platform.python_version(),
        "platform": platform.platform(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }
