"""Atomic writes: a file is either the old one or the new one, never half written.

A write goes to a temporary name in the destination folder that carries the writer's
process id (``.<name>.tmp-<pid>``, the names ``render.tempfiles`` recognises and removes
when their writer is gone), is flushed to disk, then renamed over the destination
(``os.replace``). ``render.tempfiles`` re-exports these for render's writers.
"""

from __future__ import annotations

import os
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


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; a file already holding ``text`` is left as is.

    The text goes to :func:`temporary_name` (``.<name>.tmp-<pid>``) in the same folder, is
    flushed to disk, then renamed over ``path`` (``os.replace``): a killed write leaves the
    old file or the new one. The folder is created if needed.
    """
    path = Path(path)
    if path.is_file() and path.read_bytes() == text.encode("utf-8"):
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_name(path, keep_suffix=False)
    try:
        with open(temporary, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path
