"""Rendering ahead: a ``python -m validate`` run's scenarios rendered in worker processes while others are checked.

``validate.main`` checks the scenarios one after another; each first needs its render and
dense ground truth (``render.render_scenario``), most of it POV-Ray, while the checks and
figures are Python on one core. :class:`RenderAhead` renders the scenarios in order in
``workers`` spawned processes (:mod:`multiprocessing`, the ``spawn`` start method) from the
start of the run, so that the checks of one scenario and the renders of the next ones share
the machine's cores. It is only a head start: the validating process still enters
``render.session`` for every scenario, which holds the folder's lock, finds what the worker
rendered up to date (the same strict readers as on any second run) and renders whatever is
missing or stale itself. A worker that fails (a POV-Ray error, a bad scene) reports nothing:
the validating process meets the same failure when it renders that scenario and reports it
as one line, as without workers. Workers ignore Ctrl-C (their POV-Ray runs get it from the
terminal and end; the validating process stops them); on any exit of the validating process
before the end they are terminated: SIGTERM, which a render in progress takes as an
interrupt (its POV-Ray runs stopped, its scratch files removed, as ``python -m render``
does), after which the worker ends without a word.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Sequence

    from render import RenderOptions

logger = logging.getLogger(__package__)


def _start_worker() -> None:
    """A worker's set-up: messages on stderr as the command line's (``core.logs``); Ctrl-C left to the parent."""
    from core import logs

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logs.setup()


def _render(path: str, width: int | None, height: int | None, out: str, options: RenderOptions) -> bool:
    """Render one scenario (in a worker); True when it finished, False when it failed (the parent renders it again)."""
    import render
    import scenes
    from core import cli

    try:
        with cli.sigterm_interrupts():  # terminated by the parent: the render stops its POV-Ray runs, cleans up
            (scenario,) = scenes.load_scenarios([path], width=width, height=height, out=out)
            render.render_scenario(scenario, out, options)
    except Exception:  # the validating process meets it again, renders and reports it
        return False
    except BaseException:  # stopped: end quietly, the parent reports the interrupt
        os._exit(1)
    return True


class RenderAhead:
    """Render ``paths`` (scenario files, in order) in ``workers`` processes; :meth:`wait` for one of them.

    Use as a context manager: leaving it normally waits for the workers' end; leaving it by
    an exception (an interrupt, a failed check) terminates them.
    """

    def __init__(
        self,
        paths: Sequence[str | Path],
        out: str | Path,
        options: RenderOptions,
        *,
        width: int | None = None,
        height: int | None = None,
        workers: int = 2,
    ):
        self._pool = multiprocessing.get_context("spawn").Pool(max(1, int(workers)), initializer=_start_worker)
        self._results = [
            self._pool.apply_async(_render, (str(path), width, height, str(out), options)) for path in paths
        ]

    def wait(self, index: int) -> bool:
        """Wait until the worker's render of scenario ``index`` ended; whether it finished (False: it failed)."""
        return bool(self._results[index].get())

    def __enter__(self) -> RenderAhead:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        if kind is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()
