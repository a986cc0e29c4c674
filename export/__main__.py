"""``python -m export geotiff PAIR_DIR ... --out DIR``: rendered pairs as GeoTIFFs with RPCs, a DSM, fit errors.

One pair: its files go into ``DIR``; several: into ``DIR/<scenario>/`` (docs/export.md).

Exit status: 0 done, 2 bad input (a pair without dense ground truth, a camera no RPC can
hold: the message names the file and why), 3 the file system, 130 / 143 when interrupted.
Every failure is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from core import logs
from core.cli import run_command

from .geotiff import DEFAULT_ORIGIN, ExportError, export_geotiff

if TYPE_CHECKING:
    from collections.abc import Sequence


def _origin(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected LON,LAT,HEIGHT (degrees, degrees, metres), got {text!r}")
    return values


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m export", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub = commands.add_parser("geotiff", help="GeoTIFFs with RPCs, the DSM, fit errors", description=__doc__)
    sub.add_argument("pairs", nargs="+", metavar="PAIR_DIR", help="rendered pair folders (out/<scenario>/)")
    sub.add_argument("--out", required=True, help="where the GeoTIFFs go")
    sub.add_argument(
        "--origin",
        type=_origin,
        default=None,
        metavar="LON,LAT,HEIGHT",
        help="WGS84 point of the world origin (the tangent plane); default: the one the sidecar states"
        f" (the terrain's origin), else {','.join(map(str, DEFAULT_ORIGIN))}",
    )
    sub.add_argument("--no-figures", dest="figures", action="store_false", help="write no figure")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (exit status: the module's doc)."""
    logs.setup()
    args = parse_args(argv)

    def work():
        folders, names = set(), set()
        for pair in args.pairs:  # each pair once, and each into a folder of its own
            folder, name = Path(pair).resolve(), Path(pair).name
            if folder in folders or (len(args.pairs) > 1 and name in names):
                raise ExportError(
                    f"{pair}: PAIR_DIR: named twice, or two pairs of one folder name (both would be written to "
                    f"{Path(args.out) / name}); export each once, or apart"
                )
            folders.add(folder)
            names.add(name)
        for pair in args.pairs:
            out = Path(args.out) if len(args.pairs) == 1 else Path(args.out) / Path(pair).name
            export_geotiff(pair, out, origin=args.origin, figures=args.figures)

    return run_command(
        work, "export geotiff: error", interrupted="export geotiff: interrupted; files written so far are complete"
    )


if __name__ == "__main__":
    sys.exit(main())
