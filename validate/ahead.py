"""Validating ahead: a ``python -m validate`` run's scenarios rendered and checked in worker processes.

``validate.main`` takes the scenarios one after another; each needs its render and dense
ground truth (``render.render_scenario``: POV-Ray, and Python on one core for the
correspondence), then its checks and figures (Python, one core). :class:`Ahead` runs
``validate.pipeline``'s one-scenario step (render what is missing, check, draw the figures;
the scenario's record) for every scenario, in order, in ``workers`` spawned processes
(:mod:`multiprocessing`, the ``spawn`` start method) from the start of the run, so that the
work of several scenarios shares the machine's cores. The validating process takes the
records in order and writes the report as before. A worker that fails (a POV-Ray error, a
bad scene, a check that raises) reports nothing: the validating process runs that scenario
itself, meets the same failure and reports it as one line, as without workers; the
records, figures and files are the same either way (each step is the same function on the
same inputs, holding the scenario folder's lock as before).

How many workers: :func:`default_workers`, two per usable core. A worker's POV-Ray runs leave
its core idle for ~0.7 s each at start and stop, and its Python stages use one core, so more
workers than cores fill the gaps: the seven shipped scenarios from an empty ``out/`` on this
project's 2-core machine took 127-130 s with 2 workers, 112-121 s with 3, 104-109 s with 4
and 102 s with 7, at the same CPU (docs/bench.md, "`make validate`, fifth round"; measured on
2 cores only). Each worker holds one scenario's images and dense arrays (~0.6 GB at 800 x 300)
and runs its own POV-Ray processes, so on many cores or large panoramas a smaller
``--render-ahead`` may suit the machine better.

Workers ignore Ctrl-C (their POV-Ray runs get it from the terminal and end; the validating
process stops them); on any exit of the validating process before the end they are
terminated: SIGTERM, which a render in progress takes as an interrupt (its POV-Ray runs
stopped, its scratch files removed, as ``python -m render`` does), after which the worker
ends without a word.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from typing import TYPE_CHECKING

from core import machine

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence


#: Workers per usable core (:func:`default_workers`; the measurement is in the module's doc).
WORKERS_PER_CORE = 2


def default_workers() -> int:
    """``python -m validate``'s ``--render-ahead``: :data:`WORKERS_PER_CORE` per usable core (4 on 2 cores)."""
    return WORKERS_PER_CORE * machine.usable_cores()


def _start_worker() -> None:
    """A worker's set-up: messages on stderr as the command line's (``core.logs``); Ctrl-C left to the parent."""
    from core import logs

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logs.setup()


def _run(call: Callable, args: tuple):
    """``call(*args)`` in a worker: its result, or None when it failed (the parent runs it again)."""
    from core import cli

    try:
        with cli.sigterm_interrupts():  # terminated by the parent: a render stops its POV-Ray runs, cleans up
            return call(*args)
    except Exception:  # the validating process meets it again and reports it
        return None
    except BaseException:  # stopped: end quietly, the parent reports the interrupt
        os._exit(1)


class Ahead:
    """Run ``call(*arguments[n])`` for every ``n``, in order, in ``workers`` processes; :meth:`result` of one.

    ``call`` must be a module-level function (it is pickled by name) whose result pickles. No
    more processes are started than there are calls. Use as a context manager: leaving it
    normally waits for the workers' end; leaving it by an exception (an interrupt, a failure)
    terminates them.
    """

    def __init__(self, call: Callable, arguments: Sequence[tuple], workers: int):
        processes = max(1, min(int(workers), len(arguments)))
        self._pool = multiprocessing.get_context("spawn").Pool(processes, initializer=_start_worker)
        self._results = [self._pool.apply_async(_run, (call, tuple(args))) for args in arguments]

    def result(self, index: int):
        """Wait for call ``index``; its result, or None when it failed in the worker."""
        return self._results[index].get()

    def __enter__(self) -> Ahead:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        if kind is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()
