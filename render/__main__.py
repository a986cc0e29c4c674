"""``python -m render SCENARIO.toml ... --out DIR [--mode slits|single-pass] [--force]``.

Exit status (README, "Exit status"): 0 rendered or up to date, 1 POV-Ray missing or failed,
2 bad input (a scenario, a parameter), 3 the file system or environment (an out folder that
cannot be written, a folder another process holds), 128 + the signal when interrupted.
Every failure is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from core import logs

from . import dense, locks, modes, pipeline, povray, single_pass, tempfiles
from .argtypes import whole_number

#: Exit status of a file-system or environment error (docs/render.md, README).
EXIT_ENVIRONMENT = 3


#: argparse type of ``--jobs`` and ``--band``.
count = whole_number(1)


def main(argv: list[str] | None = None) -> int:
    """``python -m render``: parse ``argv`` (default: the command line), render, return the exit status."""
    logs.setup()
    parser = argparse.ArgumentParser(
        prog="python -m render",
        description=(
            "Render scenarios as pushbroom panoramas with POV-Ray: out/<scenario>/cam{1,2}.png + .json "
            "(ground-truth sidecar). Skips cameras already rendered from the same scenario."
        ),
    )
    parser.add_argument("scenarios", nargs="+", help="scenario TOML files")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument(
        "--mode", choices=modes.NAMES, default=None, help="render mode, default: the scenario's [render] mode"
    )
    parser.add_argument("--force", action="store_true", help="re-render even when up to date")
    parser.add_argument(
        "--jobs",
        type=count,
        default=None,
        help="concurrent POV-Ray processes, default: 64 slit batches, 16 single-pass bands",
    )
    parser.add_argument(
        "--band",
        type=count,
        default=single_pass.DEFAULT_BAND,
        help="columns per single-pass POV-Ray run, default: %(default)s",
    )
    parser.add_argument(
        "--unsafe-no-sandbox",
        action="store_true",
        help="render scene files the project did not write without the sandbox "
        "(they can then read and write any file you can; docs/render.md)",
    )
    parser.add_argument(
        "--no-dense",
        dest="dense",
        action="store_false",
        help="skip the dense ground truth and correspondences (render/dense.py)",
    )
    args = parser.parse_args(argv)
    return run_command(
        lambda: pipeline.main(
            args.scenarios,
            args.out,
            mode=args.mode,
            force=args.force,
            jobs=args.jobs,
            band=args.band,
            unsafe_no_sandbox=args.unsafe_no_sandbox,
            dense=args.dense,
        ),
        "error",
        interrupted="interrupted: finished cameras and slits are kept; run the same command again to resume",
    )


def run_command(work: Callable[[], object], prefix: str, *, interrupted: str) -> int:
    """:func:`run_reporting` with SIGTERM turned into ``KeyboardInterrupt``: the body of every command line.

    Ctrl-C or SIGTERM, between POV-Ray runs or inside one, prints one line (the
    :class:`render.povray.Interrupted` message, or ``interrupted``) and returns 128 + the signal.
    """
    try:
        with povray.sigterm_interrupts():
            return run_reporting(work, prefix)
    except KeyboardInterrupt as interrupt:
        print(str(interrupt) if isinstance(interrupt, povray.Interrupted) else interrupted, file=sys.stderr)
        return 128 + int(povray.signal_of(interrupt))


def run_reporting(work: Callable[[], object], prefix: str) -> int:
    """Run ``work()``; turn each failure into one line ``<prefix>: ...`` on stderr and its exit status.

    1: POV-Ray missing or failing (or the probe); 2: bad input (``ValueError``: a scenario,
    a sidecar, an image, a parameter); 3: the file system or the environment (``OSError``,
    a busy folder). Returns 0 when ``work`` returns normally, else the status.
    """
    try:
        work()
    except povray.PovrayError as error:
        print(f"{prefix}: {error.one_line()}", file=sys.stderr)
        return 1
    except (povray.PovrayMissingError, single_pass.ProbeError, dense.DenseError) as error:
        print(f"{prefix}: {error}", file=sys.stderr)
        return 1
    except ValueError as error:  # ScenarioError, SidecarError, SinglePassUnsupported, a bad parameter
        print(f"{prefix}: {_one_line(str(error))}", file=sys.stderr)
        return 2
    except locks.FolderBusy as error:
        print(f"{prefix}: {error}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except OSError as error:  # NotADirectoryError, PermissionError, IsADirectoryError, a full disk, ...
        print(f"{prefix}: {_one_line(tempfiles.describe(error))}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except MemoryError:
        print(f"{prefix}: out of memory; make the scenario smaller (docs/scenes.md, Size limits)", file=sys.stderr)
        return EXIT_ENVIRONMENT
    return 0


def _one_line(text: str) -> str:
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


if __name__ == "__main__":
    sys.exit(main())
