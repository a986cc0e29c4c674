"""``python -m render SCENARIO.toml ... --out DIR [--mode M] [--force] [--width W --height H] [--preview]``.

Exit status (README, "Exit status"): 0 rendered or up to date, 1 POV-Ray missing or failed,
2 bad input (a scenario, a parameter), 3 the file system or environment (an out folder that
cannot be written, a folder another process holds), 128 + the signal when interrupted.
Every failure is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from core import logs
from core.cli import run_command

from . import modes, pipeline, single_pass, slits
from .argtypes import whole_number
from .options import DEFAULT_BAND, RenderOptions

#: argparse type of ``--jobs`` and ``--band``; of ``--width`` and ``--height``.
count, size = whole_number(1), whole_number(2)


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
    parser.add_argument("--width", type=size, default=None, help="panorama width override (columns)")
    parser.add_argument("--height", type=size, default=None, help="detector height override (cam1; cam2 scales)")
    parser.add_argument(
        "--jobs",
        type=count,
        default=None,
        help=f"concurrent POV-Ray processes, default: {slits.JOBS_PER_CORE} slit batches per usable core "
        f"({slits.DEFAULT_JOBS} here), {single_pass.DEFAULT_JOBS} single-pass bands",
    )
    parser.add_argument(
        "--band",
        type=count,
        default=None,  # None: not given (DEFAULT_BAND), so that --preview can say a given --band is ignored
        help=f"columns per single-pass POV-Ray run, default: {DEFAULT_BAND}",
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
    parser.add_argument(
        "--preview",
        action="store_true",
        help="render nothing: print where each feature lands in both cameras and whether it is seen "
        "(traced: glass occludes), and write DIR/<scenario>/preview.png (DIR/<scenario>@WxH/ with a size; "
        "render/preview.py); "
        "--jobs sets the trace's processes, --mode, --force, --band and --no-dense are ignored (said so)",
    )
    args = parser.parse_args(argv)
    if args.preview:
        from . import preview

        given = {
            "mode": args.mode is not None,
            "force": args.force,
            "band": args.band is not None,
            "no_dense": not args.dense,
        }
        ignored = [name for name in preview.IGNORED_OPTIONS if given[name]]
        return run_command(
            lambda: preview.main(
                args.scenarios,
                args.out,
                width=args.width,
                height=args.height,
                unsafe=args.unsafe_no_sandbox,
                jobs=args.jobs,
                ignored=ignored,
            ),
            "error",
            interrupted="interrupted: nothing was rendered",
            folders=(args.out,),
        )
    return run_command(
        lambda: pipeline.main(
            args.scenarios,
            args.out,
            RenderOptions(
                mode=args.mode,
                force=args.force,
                jobs=args.jobs,
                band=DEFAULT_BAND if args.band is None else args.band,
                unsafe_no_sandbox=args.unsafe_no_sandbox,
                dense=args.dense,
            ),
            width=args.width,
            height=args.height,
        ),
        "error",
        interrupted="interrupted: finished cameras and slits are kept; run the same command again to resume",
        folders=(args.out,),
    )


if __name__ == "__main__":
    sys.exit(main())
