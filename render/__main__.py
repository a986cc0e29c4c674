"""``python -m render SCENARIO.toml ... --out DIR [--mode slits|single-pass] [--force]``."""

from __future__ import annotations

import argparse
import sys

from . import pipeline, povray, single_pass
from .argtypes import whole_number


#: argparse type of ``--jobs`` and ``--band``.
count = whole_number(1)


def cli(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m render", description=(
        "Render scenarios as pushbroom panoramas with POV-Ray: out/<scenario>/cam{1,2}.png + .json "
        "(ground-truth sidecar). Skips cameras already rendered from the same scenario."))
    parser.add_argument("scenarios", nargs="+", help="scenario TOML files")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--mode", choices=pipeline.MODES, default=None,
                        help="render mode, default: the scenario's [render] mode")
    parser.add_argument("--force", action="store_true", help="re-render even when up to date")
    parser.add_argument("--jobs", type=count, default=None,
                        help="concurrent POV-Ray processes, default: 64 slit batches, 16 single-pass bands")
    parser.add_argument("--band", type=count, default=single_pass.DEFAULT_BAND,
                        help="columns per single-pass POV-Ray run, default: %(default)s")
    parser.add_argument("--unsafe-no-sandbox", action="store_true",
                        help="render scene files the project did not write without the sandbox "
                             "(they can then read and write any file you can; docs/render.md)")
    args = parser.parse_args(argv)
    try:
        with povray.sigterm_interrupts():
            return _render(args)
    except KeyboardInterrupt as interrupt:  # Ctrl-C or SIGTERM, between POV-Ray runs or inside one
        if isinstance(interrupt, povray.Interrupted):
            print(str(interrupt), file=sys.stderr)
        else:
            print("interrupted: finished cameras and slits are kept; run the same command again to resume",
                  file=sys.stderr)
        return 128 + int(povray.signal_of(interrupt))


def _render(args) -> int:
    try:
        pipeline.main(args.scenarios, args.out, mode=args.mode, force=args.force, jobs=args.jobs, band=args.band,
                      unsafe_no_sandbox=args.unsafe_no_sandbox)
    except (povray.PovrayMissingError, povray.PovrayError, single_pass.ProbeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except ValueError as error:  # ScenarioError, SinglePassUnsupported, a bad parameter
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(cli())
