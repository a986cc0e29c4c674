"""``make bench``: every benchmark, side by side in one run; writes ``out/bench.json`` and ``out/bench.md``.

    python -m benchmarks [--quick [--test-size]] [--out DIR] [render] [stages] [project] [stereo]

``--quick`` runs everything at toy sizes, one run each (for CI: it checks that the bench
runs and writes well-formed output, not its timings). ``--test-size`` (the test suite's run,
tests/benchmarks) runs the parts that have one at a still smaller size: the stereo part.
docs/bench.md says what each number means.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

import core.logs
from core import files
from core.cli import run_command
from render import povray

from .timing import machine

logger = logging.getLogger(__package__)

#: The benchmark modules, in the order they run and appear in bench.md.
PARTS = ("render", "stages", "project", "stereo")
#: The parts whose ``run`` takes ``test_size`` (``--test-size``).
TEST_SIZED = ("stereo",)
#: Format of bench.json (docs/bench.md).
FORMAT, VERSION = "pushbroom-bench", 1


def run(parts: tuple[str, ...] = PARTS, quick: bool = False, out: Path = Path("out"), test_size: bool = False) -> dict:
    """Run ``parts``; write ``out/bench.json`` and ``out/bench.md`` atomically; returns the result.

    ``test_size`` (with ``quick``): the parts in :data:`TEST_SIZED` at their test suite's size.
    """

    executable = povray.find_povray()
    result = {
        "format": FORMAT,
        "version": VERSION,
        "quick": bool(quick),
        "test_size": bool(test_size),
        "machine": machine(executable),
        "parts": {},
        "seconds": {},
    }
    start = time.perf_counter()
    for name in parts:
        logger.info(f"== bench {name}{' (quick)' if quick else ''}")
        begun = time.perf_counter()
        sized = {"test_size": True} if test_size and name in TEST_SIZED else {}
        part = importlib.import_module(f"benchmarks.bench_{name}")
        result["parts"][name] = part.run(executable, quick=quick, **sized)
        result["seconds"][name] = round(time.perf_counter() - begun, 2)
    result["seconds"]["total"] = round(time.perf_counter() - start, 2)
    result["machine"]["load_average_end"] = [round(x, 2) for x in __import__("os").getloadavg()]
    out = Path(out)
    files.write_text(out / "bench.json", json.dumps(result, indent=1, sort_keys=True, default=_plain) + "\n")
    files.write_text(out / "bench.md", markdown(result))
    logger.info(f"wrote {out / 'bench.json'} and {out / 'bench.md'} in {result['seconds']['total']:.0f} s")
    return result


def _plain(value):

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


def markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        "# Benchmarks (`make bench`)",
        "",
        f"{m['date_utc']} UTC on {m['cores']} cores ({m['usable_cores']} usable; {m['cpu_model'] or 'cpu unknown'}), "
        f"POV-Ray {m['povray_version']}, Python {m['python']}, {m['platform']}. Load average at the start "
        f"{m['load_average']}, at the end {m.get('load_average_end')}: the machine is shared, so ratios "
        "of cases run side by side, alternated, are what to read; absolute times drift with the load. "
        + ("**Quick run (toy sizes, one run each): the numbers say nothing.** " if result["quick"] else "")
        + "What each number means: docs/bench.md.",
        "",
    ]
    for name, part in result["parts"].items():
        lines += importlib.import_module(f"benchmarks.bench_{name}").markdown(part) + [""]
    lines.append(
        f"Bench time: {result['seconds']['total']:.0f} s ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in result["seconds"].items() if k != "total")
        + ")."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    core.logs.setup()
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("parts", nargs="*", metavar="PART", help=f"which benchmarks ({', '.join(PARTS)}; default all)")
    parser.add_argument("--quick", action="store_true", help="toy sizes, one run each (CI)")
    parser.add_argument(
        "--test-size", action="store_true", help="with --quick: the stereo part at 216 x 81, not 320 x 120 (the tests')"
    )
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder of bench.json and bench.md (out)")
    args = parser.parse_args(argv)
    for part in args.parts:
        if part not in PARTS:
            parser.error(f"unknown benchmark {part!r}; expected some of {', '.join(PARTS)}")
    if args.test_size and not args.quick:
        parser.error("--test-size: only with --quick (the full run's sizes are the ones to measure)")

    def work():
        files.writable_folder(args.out)  # before the benchmarks' minutes, not after them
        run(args.parts or PARTS, quick=args.quick, out=args.out, test_size=args.test_size)

    return run_command(
        work, "benchmarks: error", interrupted="benchmarks: interrupted; nothing was written", folders=(args.out,)
    )


if __name__ == "__main__":
    sys.exit(main())
