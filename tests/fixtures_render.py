"""Session-scoped render fixtures (loaded as a pytest plugin by tests/conftest.py).

``rendered_tiny`` renders ``scenes/scenarios/tiny.toml`` once per test session, with the
real POV-Ray, through ``render.main`` (the scenario's own settings: single pass, no
antialiasing), into a temporary folder; other parts' tests (``validate/``) reuse it.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

TINY = Path(__file__).resolve().parents[1] / "scenes" / "scenarios" / "tiny.toml"


@dataclass(frozen=True)
class RenderedScenario:
    """A rendered scenario: ``out`` folder, ``folder = out/<name>``, sidecar paths, Scenario."""

    out: Path
    folder: Path
    sidecars: dict
    scenario: object

    def sidecar(self, camera: str = "cam1") -> Path:
        return self.sidecars[camera]


@pytest.fixture(scope="session")
def povray_executable() -> str:
    """The POV-Ray executable (tests using it are marked ``povray``)."""
    path = shutil.which("povray")
    if path is None:
        pytest.skip("povray is not installed (apt-get install -y povray povray-includes)")
    return path


@pytest.fixture(scope="session")
def tiny_scenario():
    """``scenes/scenarios/tiny.toml``, loaded."""
    import scenes

    return scenes.load_scenario(TINY)


@pytest.fixture(scope="session")
def rendered_tiny(tmp_path_factory, povray_executable, tiny_scenario) -> RenderedScenario:
    """The tiny scenario rendered once (single pass, its own settings) into a temp folder."""
    import render

    out = tmp_path_factory.mktemp("render-out")
    sidecars = render.main([TINY], out)[str(TINY)]
    return RenderedScenario(out=out, folder=out / tiny_scenario.name, sidecars=sidecars, scenario=tiny_scenario)
