"""The body of every command line: one line per failure on stderr, an exit status, never a traceback.

Exit status (README, "Exit status"): 0 done, 1 an external tool missing or failing
(:class:`ToolError`: POV-Ray, its probe, the dense pass), 2 bad input (``ValueError``: a
scenario, a sidecar, an image, a parameter), 3 the file system or the environment
(``OSError``: a folder that cannot be written, a folder another process holds; out of
memory), 128 + the signal when interrupted (Ctrl-C, or SIGTERM inside
:func:`sigterm_interrupts`).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator

from .files import describe

#: Exit status of a file-system or environment error (README).
EXIT_ENVIRONMENT = 3


class ToolError(RuntimeError):
    """An external tool is missing or failed (exit status 1); :meth:`one_line` is its message on one line."""

    def one_line(self) -> str:
        return str(self)


class Interrupted(KeyboardInterrupt):
    """Work stopped by SIGINT or SIGTERM after stopping its child processes; the message says what is kept.

    ``signal_number`` is the signal (``SIGINT`` for Ctrl-C).
    """

    def __init__(self, message: str, signal_number: int = signal.SIGINT):
        super().__init__(message)
        self.signal_number = signal_number

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "interrupted"


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM (see :func:`sigterm_interrupts`)."""


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Inside: SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) like Ctrl-C, so work cleans up.

    Only in the main thread (elsewhere Python cannot set handlers); the old handler is restored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def signal_of(interrupt: BaseException) -> int:
    """The signal behind a KeyboardInterrupt: SIGTERM for :class:`Terminated`, else SIGINT."""
    if isinstance(interrupt, Interrupted):
        return interrupt.signal_number
    return signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT


def run_command(work: Callable[[], object], prefix: str, *, interrupted: str) -> int:
    """:func:`run_reporting` with SIGTERM turned into ``KeyboardInterrupt``: the body of every command line.

    Ctrl-C or SIGTERM prints one line (the :class:`Interrupted` message, or ``interrupted``)
    and returns 128 + the signal.
    """
    try:
        with sigterm_interrupts():
            return run_reporting(work, prefix)
    except KeyboardInterrupt as interrupt:
        print(str(interrupt) if isinstance(interrupt, Interrupted) else interrupted, file=sys.stderr)
        return 128 + int(signal_of(interrupt))


def run_reporting(work: Callable[[], object], prefix: str) -> int:
    """Run ``work()``; turn each failure into one line ``<prefix>: ...`` on stderr and its exit status.

    1: :class:`ToolError`; 2: ``ValueError``; 3: ``OSError`` (:func:`core.files.describe`) or
    ``MemoryError``. Returns 0 when ``work`` returns normally, else the status.
    """
    try:
        work()
    except ToolError as error:
        print(f"{prefix}: {error.one_line()}", file=sys.stderr)
        return 1
    except ValueError as error:  # ScenarioError, SidecarError, SinglePassUnsupported, a bad parameter
        print(f"{prefix}: {one_line(str(error))}", file=sys.stderr)
        return 2
    except OSError as error:  # a busy folder, NotADirectoryError, PermissionError, a full disk, ...
        print(f"{prefix}: {one_line(describe(error))}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except MemoryError:
        print(f"{prefix}: out of memory; make the scenario smaller (docs/scenes.md, Size limits)", file=sys.stderr)
        return EXIT_ENVIRONMENT
    return 0


def one_line(text: str) -> str:
    """``text`` with its lines joined by single spaces."""
    return " ".join(line.strip() for line in text.splitlines() if line.strip())
