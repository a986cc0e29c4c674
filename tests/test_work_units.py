"""The pytest-xdist work units of the collected tests (tests/conftest.py: ``_work_unit``).

Checked on this session's own collection: a fixture made once per module or per worker is made
once because every test that needs it is in one unit; a test that needs none is a unit alone,
so that a long file of such tests (test_external.py) spreads over the workers.
"""

from __future__ import annotations

import pytest

from tests.conftest import ANYWHERE, FIRST, GROUP_FIXTURE, GROUPS


def _unit(item) -> str:
    (marker,) = [m for m in item.iter_markers("xdist_group")]
    return marker.args[0] if marker.args else marker.kwargs["name"]


def _wide_fixtures(item) -> set[str]:
    """The fixtures ``item`` needs that are made for more than one test and are not in ANYWHERE.

    Read here from the fixtures' scopes, not through tests/conftest.py's ``_alone``, so that the
    spread check below does not rest on the rule it checks.
    """
    info = item._fixtureinfo
    return {
        name
        for name in info.names_closure
        if info.name2fixturedefs.get(name)
        and info.name2fixturedefs[name][-1].scope != "function"
        and name not in ANYWHERE
    }


def test_anywhere_holds_no_fixture_made_per_module_or_per_worker_at_a_cost(request):
    # stereo's renders are made per worker, ci_run takes ~3 min behind its lock
    assert ANYWHERE.isdisjoint({"ci_run", "ci_render", "ci_pair", "ci_evaluation"})
    for item in request.session.items:
        info = item._fixtureinfo
        for name in ANYWHERE & set(info.names_closure):
            assert info.name2fixturedefs[name][-1].scope == "session", (name, item.nodeid)


def test_tests_that_share_a_fixture_share_a_unit_and_the_others_are_alone(request):
    items, option = request.session.items, request.config.option
    if option.keyword or option.markexpr or getattr(option, "deselect", None) or len(items) < 100:
        pytest.skip("needs the whole suite's collection, unfiltered (run with the other tests)")
    group_of = {path: name for name, paths in GROUPS.items() for path in paths}
    units_of_fixture: dict[tuple[str, str], set[str]] = {}
    alone = 0
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        unit, wide = _unit(item), _wide_fixtures(item)
        group = group_of.get(path)
        if group is not None and GROUP_FIXTURE[group] in item.fixturenames:
            assert unit == group, item.nodeid
        elif wide or path in FIRST:
            assert unit == path, (item.nodeid, sorted(wide))
        else:
            assert unit == item.nodeid, item.nodeid
            alone += 1
        for name in wide:
            scope = item._fixtureinfo.name2fixturedefs[name][-1].scope
            key = (name, path if scope == "module" else "session")
            units_of_fixture.setdefault(key, set()).add(unit)
    spread = {key: units for key, units in units_of_fixture.items() if len(units) > 1}
    # every module, per-worker or locked fixture is needed by one unit only: ci_run's group holds
    # every file that needs it (a test elsewhere would wait ~3 min on its lock, tests/fixtures_render.py)
    assert not spread, spread
    external = [item for item in items if item.nodeid.startswith("tests/render/test_external.py::")]
    assert external and all(_unit(item) == item.nodeid for item in external)
    assert alone > len(items) // 2
