"""``python -m scenes.suggest SCENARIO.toml ... [--aspect A] [--height H]``: framing from a scene file's camera.

``f``, ``travel`` and ``width``: for each scenario with ``[scene] file``, what
:func:`scenes.external_trajectory.suggest_framing` reads from the scene's own camera, as lines
to put in the scenario (docs/scenes.md, "Framing from the scene camera"). ``--height``: the
rows of the cameras (default: the scenario's camera 1); ``--aspect``: the width / height the
scene's author rendered (default 4:3), for a camera whose ``right`` is
``x*image_width/image_height``. Exit status 2 when a scenario
cannot be loaded or is not a scene file's, 1 when the camera cannot be read.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence

from core import logs

from . import load_scenario
from .external import GENERATOR
from .external_trajectory import suggest_framing

logger = logging.getLogger(__package__)


def suggestion_lines(path: str, height: int | None = None, aspect: float = 4.0 / 3.0) -> tuple[list[str], bool]:
    """The lines printed for one scenario file, and whether the camera could be read."""
    scenario = load_scenario(path)
    if scenario.scene.generator != GENERATOR:
        raise ValueError(f"{path}: [scene] file: missing: only a scene file of yours has a camera to read")
    rows = int(height or scenario.cameras[0].height)
    found = suggest_framing(scenario.scene, rows, aspect)
    if found["problem"]:
        return [f"{path}: cannot suggest f and travel: {found['problem']}"], False
    line = scenario.scene.params["camera"]["line"]
    return [
        f"{path}: the scene camera (line {line}) sees {found['horizontal_deg']} x {found['vertical_deg']} degrees "
        f"at {aspect:.4g}:1, {found['distance_m']} m from its look_at; for cameras of {rows} rows:",
        f"  width = {found['width']}",
        f"  [cameras.camN] f = {found['f']}",
        f"  [cameras.camN.trajectory] travel = {found['travel']}",
    ], True


def main(argv: Sequence[str] | None = None) -> int:
    """The command line: the suggestion lines on stdout, problems through the ``scenes`` logger (stderr)."""
    logs.setup()
    parser = argparse.ArgumentParser(prog="python -m scenes.suggest", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="+", help="scenario TOML files with [scene] file")
    parser.add_argument("--height", type=int, default=None, help="camera rows (default: the scenario's camera 1)")
    parser.add_argument("--aspect", type=float, default=4.0 / 3.0, help="width / height the author rendered (4:3)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.aspect) and args.aspect > 0) or (args.height is not None and args.height < 1):
        parser.error("--aspect must be > 0 and --height >= 1")
    status = 0
    for path in args.scenarios:
        try:
            lines, ok = suggestion_lines(path, args.height, args.aspect)
        except (ValueError, OSError) as error:
            logger.error(f"python -m scenes.suggest: {error}")
            return 2
        print("\n".join(lines))
        status = status or (0 if ok else 1)
    return status


if __name__ == "__main__":
    sys.exit(main())
