"""``python -m validate SCENARIO.toml ... --out DIR``: render what is missing, check, write figures and report.

The command line of :func:`validate.main` (``validate.pipeline.main``).

Exit status: 0 when every check passes, 1 when a check fails or POV-Ray is missing or fails,
2 when the inputs are bad (a scenario, a sidecar or an image that cannot be read, a stale
render with --no-render: the message names the file), 3 for the file system or the
environment (an out folder that cannot be written, a folder another process holds), 128 + the
signal when interrupted (130 for Ctrl-C, 143 for SIGTERM; finished renders are kept).
Every failure is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from core import logs
from core.cli import run_command
from core.modes import NAMES as MODES
from render.argtypes import whole_number as _whole

from . import ahead, pipeline

if TYPE_CHECKING:
    from collections.abc import Sequence


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m validate", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="+", help="scenario TOML files (scenes/scenarios/*.toml)")
    parser.add_argument("--out", default="out", help="output folder, default: %(default)s")
    parser.add_argument(
        "--mode",
        choices=MODES,
        default=None,
        help="render mode for what is missing, default: the scenario's",
    )
    parser.add_argument("--force", action="store_true", help="re-render even when up to date")
    parser.add_argument("--width", type=_whole(2), default=None, help="panorama width override (columns)")
    parser.add_argument("--height", type=_whole(2), default=None, help="detector height override (cam1; cam2 scales)")
    parser.add_argument(
        "--min-width",
        type=_whole(1),
        default=960,
        help="upscale figures of narrower panoramas to this width, default: %(default)s",
    )
    parser.add_argument(
        "--no-render", dest="render_missing", action="store_false", help="do not call render: validate what is on disk"
    )
    parser.add_argument(
        "--no-dense",
        dest="dense",
        action="store_false",
        help="neither trace nor check the dense ground truth (render/dense.py, validate/dense.py)",
    )
    parser.add_argument(
        "--render-ahead",
        type=_whole(0),
        default=ahead.default_workers(),
        metavar="N",
        help="worker processes that render, check and draw the scenarios, in order (0: all in this process), "
        "default: two per usable core, %(default)s here",
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (exit status: the module's doc)."""
    logs.setup()
    args = parse_args(argv)
    reports = []
    status = run_command(
        lambda: reports.append(
            pipeline.main(
                args.scenarios,
                args.out,
                mode=args.mode,
                force=args.force,
                width=args.width,
                height=args.height,
                min_width=args.min_width,
                render_missing=args.render_missing,
                dense=args.dense,
                ahead=args.render_ahead,
            )
        ),
        "validate: error",
        interrupted="validate: interrupted: finished renders are kept; run the same command again to resume",
        folders=(args.out,),
    )
    if status != 0:
        return status
    return 0 if reports[0]["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
