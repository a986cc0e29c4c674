"""Helpers of the reliability tests: scenario variants, snapshots of a folder tree, CLI runs in-process."""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import threading
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "scenes" / "scenarios" / "tiny.toml"

#: Our temporary names (render/tempfiles.py, validate's mkstemp ``.<name>.<random>.tmp``) and run folders.
TEMPORARY = re.compile(r"(\.tmp-\d+|\.part-\d+\.|\.tmp$|^run-\d+$)")


def default_sigint() -> None:
    """``preexec_fn`` of a child a test will interrupt with SIGINT: SIGINT's default disposition.

    A shell starts a background command (``make test &``, ``nohup ... &``) with SIGINT ignored,
    its children inherit that, and Python then installs no KeyboardInterrupt handler: the
    child would run to the end and the interrupt tests fail (they did, 3 of them, in a full run
    started that way). A terminal's Ctrl-C finds the default; so does the child here.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def tiny_variant(
    folder: Path, file_name: str = "tiny.toml", *, name: str | None = None, replace: dict | None = None
) -> Path:
    """``tiny.toml`` copied to ``folder/file_name``, with ``name = ...`` first and text replacements."""
    text = TINY.read_text()
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new, 1)
    if name is not None:
        text = f"name = {name!r}\n".replace("'", '"') + text
    path = Path(folder) / file_name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def snapshot(folder: Path, exclude: Path | None = None) -> dict:
    """``{relative path: sha256 or "<dir>"}`` of everything under ``folder`` (``exclude`` skipped)."""
    folder = Path(folder)
    found = {}
    for base, dirs, files in os.walk(folder):
        base = Path(base)
        if exclude is not None and (base == exclude or exclude in base.parents):
            dirs[:] = []
            continue
        for name in dirs:
            if exclude is None or base / name != exclude:
                found[str((base / name).relative_to(folder))] = "<dir>"
        for name in files:
            path = base / name
            found[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def temporaries(folder: Path) -> list[Path]:
    """Temporary files or run folders of ours left anywhere under ``folder``."""
    return [p for p in Path(folder).rglob("*") if TEMPORARY.search(p.name)]


def error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if "error:" in line]


def cli_render(argv, dense: bool = False) -> int:
    """``python -m render ARGV`` in this process; ``--no-dense`` unless ``dense`` (see :func:`cli_validate`)."""
    from render.__main__ import main

    return main([str(a) for a in argv] + ([] if dense else ["--no-dense"]))


def cli_validate(argv, dense: bool = False) -> int:
    """``python -m validate ARGV`` in this process; ``--no-dense`` unless ``dense``.

    The synthetic renders these tests use carry no dense ground truth (tracing it needs POV-Ray
    and the scene's objects); the dense inputs and checks have their own tests
    (tests/render/test_dense.py, tests/validate/test_dense.py).
    """
    from validate.__main__ import main

    return main([str(a) for a in argv] + ([] if dense else ["--no-dense"]))


@contextlib.contextmanager
def lock_held_elsewhere(folder: Path, seconds: float = 60.0):
    """Another thread holds ``folder``'s render lock (``render/locks.py``) while the block runs.

    A thread waits like another process would; the lock is released, and the thread joined, when the
    block ends (the holder gives up after ``seconds`` at most).
    """
    from render import locks

    held, release = threading.Event(), threading.Event()

    def holder():
        with locks.folder_lock(folder):
            held.set()
            release.wait(seconds)

    thread = threading.Thread(target=holder)
    thread.start()
    try:
        assert held.wait(30), f"{folder}: the other holder never got the lock"
        yield
    finally:
        release.set()
        thread.join()


def _names_a_scene_file(data: bytes) -> bool:
    """The scenario's ``[scene]`` names a file (``scene.file``), or the bytes are not a scenario's TOML."""
    try:
        top = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):  # the load says what is wrong
        return True
    scene = top.get("scene")
    return not isinstance(scene, dict) or "file" in scene


@contextlib.contextmanager
def scenario_loads_shared():
    """While the block runs, a scenario file whose bytes have not changed loads once (``scenes.load_scenario``).

    For a test that runs validate and render again and again on one scenario file it never
    edits (the sidecar fuzz: ~220 commands, each loading tiny.toml and placing its features
    again, ~0.1 s of CPU): the same :class:`scenes.Scenario` (a frozen dataclass) each time.
    The key is the path as given (messages name it), the size override and the file's bytes;
    a scenario whose scene is a file of the user's (``scene.file``: the only key that names
    another file, whose bytes, includes and camera the load reads) is loaded every time, and
    so is one that is not TOML with a ``[scene]`` table (its error is raised every time).
    """
    import scenes
    from scenes import scenario as module

    load = module.load_scenario
    loaded = {}

    def shared(path, *, width=None, height=None):
        try:
            data = Path(path).read_bytes()
        except OSError:
            data = None
        if data is None or _names_a_scene_file(data):
            return load(path, width=width, height=height)
        key = (str(path), str(Path(path).resolve()), width, height, data)
        if key not in loaded:
            loaded[key] = load(path, width=width, height=height)
        return loaded[key]

    module.load_scenario, scenes.load_scenario = shared, shared
    try:
        yield
    finally:
        module.load_scenario, scenes.load_scenario = load, load
