"""Temporary files of ours, and removing the ones a killed run left behind.

Every write in ``render/`` goes to a temporary name in the destination folder that carries
the writer's process id, then is renamed (``os.replace``), so a killed write leaves only a
temporary file. The names (and nothing else is ever removed):

- ``.<name>.tmp-<pid><suffix>``: images (``.cam1.tmp-123.png``), sidecars and text files
  (``.cam1.json.tmp-123``, ``.scene.pov.tmp-123``, ``.povray-probe.json.tmp-123``);
- ``col<k>.part-<pid>.png``, ``band<n>.part-<pid>.png``, ``band<n>-am1.part-<pid>.png``: POV-Ray
  output of a slit or band (adaptive: its AM1 run) that has not finished, and POV-Ray's
  render-state file beside it (``.pov-state``); ``batch<b>.part-<pid>-f<frame>.png``: a frame
  of a slit batch (one POV-Ray animation renders many slits) not yet renamed to ``col<k>.png``.

:func:`remove_stale` deletes such a file only when process ``<pid>`` is no longer running
(a live process, e.g. a second render writing into the same folder, keeps its files).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

#: Our temporary names; group ``pid`` is the writer's process id.
PATTERNS = (
    re.compile(r"^\.(?P<name>[^/]+?)\.tmp-(?P<pid>\d+)(?P<suffix>\.[A-Za-z0-9]+)?$"),
    re.compile(r"^(?:col\d+|band\d+(?:-am1)?)\.part-(?P<pid>\d+)\.(?:png|pov-state)$"),
    re.compile(r"^batch\d+\.part-(?P<pid>\d+)-f\d*\.(?:png|pov-state)$"),  # slit batches (render/slit_batches.py)
)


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


def writer_pid(name: str) -> int | None:
    """The process id in one of our temporary file names, or None if ``name`` is not ours."""
    for pattern in PATTERNS:
        match = pattern.match(name)
        if match:
            return int(match["pid"])
    return None


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (ours counts; one we may not signal counts too)."""
    if pid == os.getpid():
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: Path) -> list[tuple[Path, int]]:
    """Delete our temporary files in ``folder`` (not below it) whose writer is not running.

    Returns
    -------
    list of ``(path, pid)`` for each file removed, so that the caller can say so.
    """
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for entry in sorted(folder.iterdir()):
        pid = writer_pid(entry.name)
        if pid is None or not entry.is_file() or pid_alive(pid):
            continue
        try:
            entry.unlink()
        except FileNotFoundError:  # another process cleaned it up first
            continue
        removed.append((entry, pid))
    return removed
