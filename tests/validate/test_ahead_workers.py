"""How many workers ``python -m validate`` starts (``validate.ahead.default_workers``, ``Ahead``); no POV-Ray needed."""

from __future__ import annotations

import os

import validate.__main__ as cli
from validate.ahead import Ahead, default_workers


def test_the_default_workers_are_two_per_usable_core(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    assert default_workers() == 6
    monkeypatch.undo()
    assert cli.parse_args(["a.toml", "--out", "o"]).render_ahead == default_workers() >= 2


def test_no_more_processes_than_calls():
    with Ahead(divmod, [(7, 2), (9, 4)], workers=8) as workers:  # two calls: two processes, not eight
        assert workers._pool._processes == 2
        assert [workers.result(0), workers.result(1)] == [(3, 1), (2, 1)]
