"""``python -m stereo match|evaluate INPUT ... --out DIR``: dense stereo of rendered pairs, and its evaluation.

``match`` runs one matcher (default the curve matcher) and saves its estimate beside each pair
(``<pair>/stereo/<matcher>.npz`` and ``.exr``); ``evaluate`` runs matchers (default every
built-in: curve, sgbm, dis, affine) and scores them against the dense ground truth, writing
``DIR/stereo.json``, ``DIR/stereo.md`` and ``DIR/figures/<pair>-stereo.png`` (docs/stereo.md).
An INPUT is a dataset folder, a pair folder or a scenario file (its pair in ``DIR/<name>/``).

Exit status: 0 done, 2 bad input (an input, a matcher, a pair without dense ground truth or
named twice, a scenario whose render is of another version, a matcher's answer of the wrong
shape: the message names the file or the matcher; and a pair without an estimate: ``match``
saves the others, ``evaluate`` exits 2 only when no matcher gave one on any pair), 3 the file
system, 1 POV-Ray missing or failing (placing a scenario's automatic features to tell whether its
render is current), 130 / 143 when interrupted. Every failure is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from core import logs
from core.cli import run_command
from render.argtypes import whole_number as _whole

from . import evaluate as evaluation
from .registry import MATCHERS

if TYPE_CHECKING:
    from collections.abc import Sequence


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of metres, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive finite number of metres, got {text!r}")
    return value


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m stereo", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    subs = {}
    for name, text in (
        ("match", "run a matcher and save its estimate beside each pair"),
        ("evaluate", "score matchers against the dense ground truth"),
    ):
        sub = subs[name] = commands.add_parser(name, help=text, description=text)
        sub.add_argument("inputs", nargs="+", metavar="INPUT", help="dataset folders, pair folders or scenario files")
        sub.add_argument(
            "--out",
            default="out",
            help="where the scenarios' pairs are"
            + (" (the estimates go beside each pair)" if name == "match" else ", and the reports go")
            + "; %(default)s",
        )
        sub.add_argument(
            "--matcher",
            action="append",
            dest="matchers",
            metavar="NAME|module:function",
            help=f"a built-in ({', '.join(MATCHERS)}) or a user's function"
            + ("; one; default: the curve matcher" if name == "match" else "; repeat for several; default: all"),
        )
        sub.add_argument(
            "--depth-range",
            nargs=2,
            type=_positive,
            metavar=("Z_MIN", "Z_MAX"),
            help="metres along camera 1's optical axis; default: from sparse matches of each pair",
        )
        sub.add_argument("--width", type=_whole(2), default=None, help="the scenarios' width override (columns)")
        sub.add_argument("--height", type=_whole(2), default=None, help="the scenarios' height override (cam1 rows)")
        if name == "evaluate":
            sub.add_argument("--no-figures", dest="figures", action="store_false", help="write no figures")
    args = parser.parse_args(argv)
    if args.command == "match" and args.matchers and len(args.matchers) > 1:
        subs["match"].error("one --matcher at a time")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (exit status: the module's doc)."""
    logs.setup()
    args = parse_args(argv)
    if args.command == "match":
        work = lambda: evaluation.match(  # noqa: E731
            args.inputs,
            args.out,
            matcher=(args.matchers or ["curve"])[0],
            depth_range=args.depth_range,
            width=args.width,
            height=args.height,
        )
    else:
        work = lambda: evaluation.evaluate(  # noqa: E731
            args.inputs,
            args.out,
            matchers=args.matchers,
            depth_range=args.depth_range,
            width=args.width,
            height=args.height,
            figures=args.figures,
        )
    return run_command(
        work,
        f"stereo {args.command}: error",
        interrupted=f"stereo {args.command}: interrupted; nothing was written",
        folders=(args.out,),
    )


if __name__ == "__main__":
    sys.exit(main())
