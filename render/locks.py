"""Locks on scenario folders: one process at a time renders (or validates) ``out/<name>/``.

A lock is an exclusive ``flock`` on ``out/<name>/.lock`` (the file holds the holder's process
id, for the message). The kernel releases it when the holder's process ends in any way
(``kill -9`` included), so a crashed run never leaves the folder locked; the lock file itself
stays (removing it would race with a process about to lock it). A second process waits for
the first (saying so once), then finds the first's cameras up to date. With
``PUSHBROOM_LOCK_TIMEOUT`` = seconds it waits at most that long and then refuses with
:class:`FolderBusy` (``0``: refuse at once). The lock is re-entrant within one thread
(validate holds it while render renders); another thread of the same process waits like
another process.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import math
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path

logger = logging.getLogger(__package__)

LOCK_NAME = ".lock"
ENV_TIMEOUT = "PUSHBROOM_LOCK_TIMEOUT"

_held: dict[tuple[int, str], int] = {}
_guard = threading.Lock()


class FolderBusy(OSError):
    """Another process holds the folder's lock and the wait (``PUSHBROOM_LOCK_TIMEOUT``) ran out."""


def lock_timeout() -> float | None:
    """Seconds to wait for a busy folder: ``PUSHBROOM_LOCK_TIMEOUT``, None (no limit) when unset."""
    text = os.environ.get(ENV_TIMEOUT, "")
    if text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"environment variable {ENV_TIMEOUT}: expected seconds >= 0, got {text!r}")
    return value


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return f"process {text}" if text.isdigit() else "another process"


@contextlib.contextmanager
def folder_lock(folder: str | Path, timeout: float | None = ...) -> Iterator[None]:
    """Hold the lock of ``folder`` (created if missing) inside the ``with``; waits while another holds it.

    The "waiting for it" message goes to the ``render`` logger.

    ``timeout``: seconds to wait, None for no limit; by default :func:`lock_timeout`.
    Raises :class:`FolderBusy` when the wait runs out.
    """
    folder = Path(folder)
    timeout = lock_timeout() if timeout is ... else timeout
    key = (threading.get_ident(), os.path.realpath(folder))
    with _guard:
        if key in _held:
            _held[key] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield
        finally:
            with _guard:
                _held[key] -= 1
        return
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o666)  # never a file elsewhere
    try:
        _acquire(fd, folder, path, timeout)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        with _guard:
            _held[key] = 1
        try:
            yield
        finally:
            with _guard:
                del _held[key]
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _acquire(fd: int, folder: Path, path: Path, timeout: float | None) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return
    except BlockingIOError:
        pass
    holder = _holder(fd)
    if timeout is not None and timeout <= 0:
        raise FolderBusy(
            f"{folder}: {holder} is rendering or validating this folder (lock {path}); "
            f"run again when it has finished, or unset {ENV_TIMEOUT} to wait for it"
        )
    logger.info(
        f"{folder}: {holder} is rendering or validating this folder (lock {path}); waiting for it"
        + (f" (at most {timeout:g} s)" if timeout is not None else "")
    )
    if timeout is None:
        fcntl.flock(fd, fcntl.LOCK_EX)  # Ctrl-C / SIGTERM interrupt the wait
        return
    deadline = time.monotonic() + timeout
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() >= deadline:
                raise FolderBusy(
                    f"{folder}: {_holder(fd)} still holds the lock {path} after {timeout:g} s "
                    f"({ENV_TIMEOUT}); run again when it has finished"
                ) from None
            time.sleep(0.1)
