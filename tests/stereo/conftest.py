"""Shared fixtures of the stereo tests: a CI-size pair rendered once per session with the real POV-Ray.

``ci_pair`` is fig4a (the paper's 6 DOF pair) at :data:`CI_SIZE`, rendered through
``render.render_scenario`` with its dense ground truth into a session folder, loaded as a
:class:`stereo.StereoPair`. Read it; do not write into its folder (tests that write take a copy).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIG4A = ROOT / "scenes" / "scenarios" / "fig4a.toml"
#: Columns x rows of the CI pair (camera 1; camera 2 scales with it).
CI_SIZE = (320, 120)


@pytest.fixture(autouse=True)
def _kernels_compiled_once(stereo_kernels):
    """Every stereo test runs after the matcher's numba kernels are compiled (once a run: tests/fixtures_render.py)."""


@pytest.fixture(scope="session")
def ci_render(tmp_path_factory, povray_executable):
    """``(out, scenario, folder)``: fig4a rendered at :data:`CI_SIZE` (dense ground truth included)."""
    import render
    import scenes

    out = tmp_path_factory.mktemp("stereo-ci")
    scenario = scenes.load_scenario(FIG4A, width=CI_SIZE[0], height=CI_SIZE[1])
    rendered = render.render_scenario(scenario, out)
    return out, scenario, rendered.folder


@pytest.fixture(scope="session")
def ci_pair(ci_render):
    """The CI-size fig4a pair as a :class:`stereo.StereoPair`."""
    import stereo

    return stereo.load_pair(ci_render[2])


@pytest.fixture(scope="session")
def ci_evaluation(ci_render):
    """``(status, out, stereo.json content)`` of ``python -m stereo evaluate`` on the CI pair, every built-in.

    Run once per session through the command line's ``main`` (its scenario, its size), into
    the render's ``out`` (the pair's folder is not written to).
    """
    import json

    from stereo.__main__ import main

    out, _, _ = ci_render
    status = main(["evaluate", str(FIG4A), "--out", str(out), "--width", str(CI_SIZE[0]), "--height", str(CI_SIZE[1])])
    result = json.loads((out / "stereo.json").read_text()) if (out / "stereo.json").is_file() else None
    return status, out, result
