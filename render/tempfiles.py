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

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from core.files import OutputError, describe, temporary_name, writable_folder  # noqa: F401  (describe, temporary_name: used through this module)

#: Our temporary names; group ``pid`` is the writer's process id.
PATTERNS = (
    re.compile(r"^\.(?P<name>[^/]+?)\.tmp-(?P<pid>\d+)(?P<suffix>\.[A-Za-z0-9]+)?$"),
    re.compile(r"^(?:col\d+|band\d+(?:-am1)?)\.part-(?P<pid>\d+)\.(?:png|pov-state)$"),
    re.compile(r"^batch\d+\.part-(?P<pid>\d+)-f\d*\.(?:png|pov-state)$"),  # slit batches (render/slit_batches.py)
)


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


# --- per-run scratch folders ---------------------------------------------------------

#: A run's own scratch folder, ``run-<pid>`` (single-pass bands): nobody else writes in it.
RUN_FOLDER = re.compile(r"^run-(?P<pid>\d+)$")
#: The files a run writes in its scratch folder (and its ``probe/`` sub-folder), and nothing else.
RUN_FILES = re.compile(
    r"^(?:scene\.inc|band\d+\.pov|band\d+\.part-\d+\.(?:png|pov-state)|probe\.pov|probe\.png"
    r"|probe\.pov-state)$"
)


#: A sandboxed run's scratch folder inside the run folder (render/sandbox.py's ``mkdtemp`` prefix).
SANDBOX_SCRATCH = re.compile(r"^\.sandbox-(?P<pid>\d+)-")


def run_folder(parent: Path) -> Path:
    """This process's scratch folder under ``parent``: ``parent/run-<pid>/`` (not created here)."""
    return Path(parent) / f"run-{os.getpid()}"


def remove_run_folder(folder: Path) -> list[Path]:
    """Remove a scratch folder of :func:`run_folder`: only the files a run writes there, then the folders.

    A sandbox's scratch folder ``.sandbox-<pid>-*`` (render/sandbox.py) of a process that is
    not running is removed too. Anything else found in it (not ours) is left, and so is the
    folder then. Returns what was removed.
    """

    folder = Path(folder)
    removed = []
    if folder.is_dir() and not folder.is_symlink():
        for entry in sorted(folder.iterdir()):
            match = SANDBOX_SCRATCH.match(entry.name)
            if match and entry.is_dir() and not entry.is_symlink() and not pid_alive(int(match["pid"])):
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    for sub in (folder / "probe", folder):
        if not sub.is_dir() or sub.is_symlink():
            continue
        for entry in sorted(sub.iterdir()):
            if RUN_FILES.match(entry.name) and entry.is_file() and not entry.is_symlink():
                entry.unlink(missing_ok=True)
                removed.append(entry)
        try:
            sub.rmdir()
        except OSError:  # not empty: something that is not ours is in it
            continue
        removed.append(sub)
    return removed


@contextlib.contextmanager
def scratch_run_folder(folder: Path, name: str, camera: str) -> Iterator[Path]:
    """A scratch run folder for rendering ``camera`` of the renders in ``folder`` again, removed after.

    ``folder/<name>/<camera>/run-<pid>/`` (:func:`run_folder`, not created here), its two
    parents removed after it when they are left empty; when ``folder`` is read-only (e.g.
    ``validate --no-render`` on another user's renders) the same names below a new temporary
    folder, which is removed whole after.
    """
    writable = os.access(folder, os.W_OK)
    root = Path(folder) if writable else Path(tempfile.mkdtemp(prefix=f"pushbroom-{name}-"))
    workdir = run_folder(root / name / camera)
    try:
        yield workdir
    finally:
        remove_run_folder(workdir)
        for parent in (workdir.parent, workdir.parent.parent):
            with contextlib.suppress(OSError):
                parent.rmdir()  # only when empty
        if not writable:
            shutil.rmtree(root, ignore_errors=True)  # ours alone: made above


def remove_stale_runs(parent: Path) -> list[tuple[Path, int]]:
    """Remove the scratch folders under ``parent`` of runs whose process is not running (killed runs)."""
    parent = Path(parent)
    removed = []
    if not parent.is_dir():
        return removed
    for entry in sorted(parent.iterdir()):
        match = RUN_FOLDER.match(entry.name)
        if match and entry.is_dir() and not entry.is_symlink() and not pid_alive(int(match["pid"])):
            remove_run_folder(entry)
            if not entry.exists():
                removed.append((entry, int(match["pid"])))
    return removed


def prepare_folder(folder: Path, files=()) -> Path:
    """Create ``folder`` (and its parents) and check that ``files`` in it can be replaced.

    Raises :class:`OutputError` naming the path when ``folder`` is a symbolic link (render
    would write, and remove its stale temporaries, in the link's target), a file stands
    where a folder must be, the folder cannot be created or written, or one of ``files`` is
    a folder.
    """
    folder = Path(folder)
    if folder.is_symlink():  # its files (and the stale ones render removes) would be the target's
        raise OutputError(
            f"{folder}: is a symbolic link (to {os.path.realpath(folder)}), where the scenario's own folder is "
            "written; remove the link, or choose another --out"
        )
    writable_folder(folder)  # a file where a folder goes, a folder that cannot be made or written
    for name in files:
        path = folder / name
        if path.exists() and not path.is_file():
            raise OutputError(
                f"{path}: is a folder (or not a regular file), where a file is written; remove it, "
                "or choose another --out"
            )
    return folder
