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


#: Test files that share a session fixture made once per process: run on one pytest-xdist
#: worker (``make test``: ``--dist loadgroup``), so that it is made once per run and the other
#: workers do not wait for it. ``ci_run`` is shared across workers (``shared_folder``), but the
#: second worker to ask would wait on its lock for the whole ~3 min it takes; stereo's
#: ``ci_render`` (tests/stereo/conftest.py) is made per worker that asks for it.
GROUPS = {
    "ci-run": (
        "tests/validate/test_render.py",
        "tests/validate/test_dense.py",
        "tests/validate/test_table1.py",
        "tests/validate/test_absolute.py",
    ),
    "stereo-ci": (
        "tests/stereo/test_baselines.py",
        "tests/stereo/test_cli.py",
        "tests/stereo/test_evaluate.py",
        "tests/stereo/test_matcher_ci.py",
    ),
}
#: The longest work units first (measured with ``--durations``; docs/bench.md), the first ones on
#: different workers from the start; then every other test file in collection order.
FIRST = (
    "ci-run",
    "tests/dataset/test_generate.py",
    "tests/export/test_geotiff.py",
    "tests/benchmarks/test_bench.py",
    "stereo-ci",
)
_GROUP_OF = {path: name for name, paths in GROUPS.items() for path in paths}
#: The session fixture each group shares: a test of a group's file that does not use it (e.g.
#: test_dense.py's tiny renders at small sizes) is not held to the group's worker.
GROUP_FIXTURE = {"ci-run": "ci_run", "stereo-ci": "ci_render"}


#: Fixtures wider than a test that leave it free to run alone on any worker: cheap, or made once
#: a run by whichever worker asks first (``rendered_tiny`` through ``shared_folder``, and
#: ``stereo_kernels``) and soon ready.
#: A test that needs any other (a module's renders, ``ci_run``, stereo's per-worker
#: ``ci_render``) stays in its file's or group's unit, where that fixture is made once.
ANYWHERE = frozenset({"tmp_path_factory", "povray_executable", "tiny_scenario", "rendered_tiny", "stereo_kernels"})


def _alone(item) -> bool:
    """Whether every fixture ``item`` needs is function-scoped or in :data:`ANYWHERE`."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    for name in info.names_closure:
        definitions = info.name2fixturedefs.get(name)
        if definitions and definitions[-1].scope != "function" and name not in ANYWHERE:
            return False
    return True


def _work_unit(item) -> str:
    """The pytest-xdist group of a test.

    Its group in :data:`GROUPS` if it uses the group's fixture; else the test alone when
    :func:`_alone` (a file of such tests, e.g. test_external.py's renders of foreign scenes,
    ~4 min on one worker, is spread over all of them); else its file.
    """
    path = item.nodeid.split("::", 1)[0]
    group = _GROUP_OF.get(path)
    if group is not None and GROUP_FIXTURE[group] in getattr(item, "fixturenames", ()):
        return group
    if path not in FIRST and _alone(item):
        return item.nodeid
    return path


def _schedule(items) -> None:
    """Every test in an ``xdist_group`` (:func:`_work_unit`), the :data:`FIRST` units first, each unit's tests together.

    Under ``--dist loadgroup --no-loadscope-reorder`` a unit runs on one worker, the units in
    this order: the longest start at once on the workers.
    """
    units = [_work_unit(item) for item in items]
    first = {unit: rank for rank, unit in enumerate(FIRST)}
    seen = {}
    for unit in units:
        seen.setdefault(unit, len(first) + len(seen))
    order = sorted(range(len(items)), key=lambda n: (first.get(units[n], seen[units[n]]), n))
    items[:] = [items[n] for n in order]
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_work_unit(item)))


def pytest_collection_modifyitems(config, items):
    _schedule(items)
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
