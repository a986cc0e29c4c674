"""Shared test set-up: the POV-Ray marker and the session's render fixtures.

Tests marked ``povray`` render with the real POV-Ray. Where ``povray`` is missing they are
skipped on a developer's machine, and fail under CI (``CI=true``), where `make test` has
installed it: a green CI run must have rendered.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

pytest_plugins = ["tests.fixtures_render"] if (Path(__file__).parent / "fixtures_render.py").exists() else []


def pytest_collection_modifyitems(config, items):
    if shutil.which("povray"):
        return
    if os.environ.get("CI") == "true":
        raise pytest.UsageError("povray is not installed, but CI must render: run `make setup` first")
    skip = pytest.mark.skip(reason="povray is not installed (apt-get install -y povray povray-includes)")
    for item in items:
        if "povray" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _project_logging():
    """Each test starts and ends without the handlers a CLI's ``core.logs.setup()`` installs."""
    import core.logs

    core.logs.reset()
    yield
    core.logs.reset()
