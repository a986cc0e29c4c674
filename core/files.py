"""Atomic writes: a file is either the old one or the new one, never half written.

Every writer of the project goes through :func:`atomic`: the new file is written under a
temporary name in the destination folder that carries the writer's process id
(``.<name>.tmp-<pid>``, or ``.<stem>.tmp-<pid><suffix>`` where the suffix picks a format;
the names ``render.tempfiles`` recognises and removes when their writer is gone), then
renamed over the destination (``os.replace``); a failed write leaves no temporary behind.
:func:`write_bytes`, :func:`write_text` and :func:`write_json` are the common cases;
:func:`describe` says what a filesystem error means on one line.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path


def temporary_name(path: Path, keep_suffix: bool = True) -> Path:
    """The temporary path to write ``path`` through: ``.<stem>.tmp-<pid><suffix>`` beside it.

    ``keep_suffix=False`` gives ``.<name>.tmp-<pid>`` (for files whose writer does not care
    about the suffix); image writers keep the suffix so OpenImageIO picks the format.
    """
    path = Path(path)
    if keep_suffix:
        return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def atomic(path: Path, keep_suffix: bool = True) -> Iterator[Path]:
    """Inside: write the new ``path`` to the yielded temporary path; on leaving, it replaces ``path``.

    The folder is created if needed. The temporary is :func:`temporary_name`'s; when the body
    raises (or the rename fails) it is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_name(path, keep_suffix)
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_bytes(path: Path, data: bytes, keep_suffix: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic`, flushed to disk).

    A file already holding ``data`` is left as is (its time stamps too).
    """
    path = Path(path)
    if path.is_file() and path.read_bytes() == data:
        return path
    with atomic(path, keep_suffix) as temporary, open(temporary, "wb") as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())
    return path


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, data, indent: int = 1) -> Path:
    """Write ``data`` as strict JSON (no NaN or Infinity; sorted keys, ``indent``, a final newline) atomically."""
    return write_text(Path(path), json.dumps(data, indent=indent, sort_keys=True, allow_nan=False) + "\n")


class OutputError(OSError):
    """An output path that cannot be written: the message names the path and what to do."""


def describe(error: OSError) -> str:
    """One line for a filesystem error: the path, what is wrong, what to do."""
    if isinstance(error, OutputError) or error.filename is None:
        return str(error)
    path = error.filename
    reason = error.strerror or str(error)
    if isinstance(error, PermissionError):
        todo = "make it writable, or choose another --out"
    elif isinstance(error, (NotADirectoryError, FileExistsError)):
        todo = "a file stands where a folder is needed: remove it, or choose another --out"
    elif isinstance(error, IsADirectoryError):
        todo = "a folder stands where a file is written: remove it, or choose another --out"
    elif error.errno == 28:  # ENOSPC
        todo = "free some space, or choose another --out"
    else:
        todo = "check the path, or choose another --out"
    return f"{path}: {reason.lower() if reason[:1].isupper() else reason}; {todo}"


def writable_folder(folder: str | os.PathLike) -> Path:
    """Make ``folder`` and its parents, checked before a command's work: :class:`OutputError` naming the path.

    A file where a folder goes, a folder that cannot be made or written. (Symbolic links are
    followed: a render's scenario folders have their own stricter check,
    ``render.tempfiles.prepare_folder``.)
    """
    folder = Path(folder)
    for parent in [*reversed(folder.parents), folder]:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"{parent}: is a file, not a folder; remove it, or choose another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(describe(error)) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(
            f"{folder}: permission denied (the folder cannot be written); make it writable, or choose another --out"
        )
    return folder


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
