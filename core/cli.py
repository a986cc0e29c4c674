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
import errno
import os
import shutil
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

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


#: Bytes: a failure while the output folder's device has less free space than this is reported
#: as a full disk (a write that ran out of space shows up as a truncated file, a failed image
#: write or POV-Ray halting, long after the ENOSPC itself; the failed file is removed by then).
LOW_SPACE_BYTES = 64 * 2**20


#: Errors that say what went wrong whatever the free space: never reported as a full disk.
NOT_SPACE = frozenset({errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR, errno.EEXIST, errno.EISDIR})


def full_disk(error: BaseException, folders: Iterable[str | os.PathLike] = ()) -> str | None:
    """``"no space left on the device ..."`` when ``error`` came from a full disk, else None.

    A full disk is an ``ENOSPC`` anywhere in the error's chain (its path named when it has
    one), or any failure while one of ``folders`` (a command's ``--out``) sits on a device
    with less than :data:`LOW_SPACE_BYTES` free, unless the chain holds an error that says
    what is wrong whatever the space (:data:`NOT_SPACE`: read-only, permission, a file where a
    folder goes).
    """
    folders = [Path(f) for f in folders]
    seen = error
    while seen is not None:
        if isinstance(seen, OSError) and seen.errno == errno.ENOSPC:
            where = f" writing {seen.filename}" if seen.filename else f" of {folders[0]}" if folders else ""
            return f"no space left on the device{where}; free some space, or choose another --out"
        seen = seen.__cause__ or seen.__context__
    seen = error
    while seen is not None:  # a read-only device reports little free space too: its own error is the truth
        if isinstance(seen, OSError) and seen.errno in NOT_SPACE:
            return None
        seen = seen.__cause__ or seen.__context__
    for folder in folders:
        probe = next((p for p in [folder, *folder.parents] if p.exists()), None)
        if probe is None:
            continue
        try:
            free = shutil.disk_usage(probe).free
        except OSError:
            continue
        if free < LOW_SPACE_BYTES:
            return (
                f"no space left on the device of {folder} ({free / 2**20:.1f} MiB free) while: "
                f"{one_line(str(error)) or type(error).__name__}; free some space, or choose another --out"
            )
    return None


def run_command(
    work: Callable[[], object], prefix: str, *, interrupted: str, folders: Iterable[str | os.PathLike] = ()
) -> int:
    """:func:`run_reporting` with SIGTERM turned into ``KeyboardInterrupt``: the body of every command line.

    Ctrl-C or SIGTERM prints one line (the :class:`Interrupted` message, or ``interrupted``)
    and returns 128 + the signal. ``folders``: where the command writes (for :func:`full_disk`).
    """
    try:
        with sigterm_interrupts():
            return run_reporting(work, prefix, folders=folders)
    except KeyboardInterrupt as interrupt:
        print(str(interrupt) if isinstance(interrupt, Interrupted) else interrupted, file=sys.stderr)
        return 128 + int(signal_of(interrupt))


def run_reporting(work: Callable[[], object], prefix: str, *, folders: Iterable[str | os.PathLike] = ()) -> int:
    """Run ``work()``; turn each failure into one line ``<prefix>: ...`` on stderr and its exit status.

    1: :class:`ToolError`; 2: ``ValueError``; 3: ``OSError`` (:func:`core.files.describe`) or
    ``MemoryError``, and any failure that a full disk caused (:func:`full_disk`, which looks at
    ``folders``), whatever stage it surfaced in. Returns 0 when ``work`` returns normally, else
    the status.
    """
    folders = tuple(folders)
    try:
        work()
    except (ToolError, ValueError, OSError) as error:
        disk = full_disk(error, folders)
        if disk is None:
            return _report(error, prefix)
        print(f"{prefix}: {disk}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except MemoryError:
        print(f"{prefix}: out of memory; make the scenario smaller (docs/scenes.md, Size limits)", file=sys.stderr)
        return EXIT_ENVIRONMENT
    return 0


def _report(error: ToolError | ValueError | OSError, prefix: str) -> int:
    """One line for a failure that is not a full disk, and its exit status."""
    if isinstance(error, ToolError):
        print(f"{prefix}: {error.one_line()}", file=sys.stderr)
        return 1
    if isinstance(error, ValueError):  # ScenarioError, SidecarError, SinglePassUnsupported, a bad parameter
        print(f"{prefix}: {one_line(str(error))}", file=sys.stderr)
        return 2
    # a busy folder, NotADirectoryError, PermissionError, ...
    print(f"{prefix}: {one_line(describe(error))}", file=sys.stderr)
    return EXIT_ENVIRONMENT


def one_line(text: str) -> str:
    """``text`` with its lines joined by single spaces."""
    return " ".join(line.strip() for line in text.splitlines() if line.strip())
