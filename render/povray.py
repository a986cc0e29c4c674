"""The POV-Ray adapter: find the executable, run it in a scratch folder, report its errors.

POV-Ray is always run with its working directory in the render's scratch folder and with
relative paths for everything it reads and writes, because Debian's ``povray.conf`` may
restrict file I/O to permitted paths (``/tmp``, the working directory, reading under
``$HOME``). Every run writes its image under a temporary name that the caller renames once
the run has succeeded, so a killed run never leaves a file that looks finished.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import re
import shutil
import signal
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: How to install POV-Ray on Debian / Ubuntu, quoted in the "missing" error.
INSTALL_HINT = "apt-get install -y povray povray-includes"

#: Output options shared by every run: no display window, 16-bit PNG, no jitter (renders
#: are reproducible), no pause. The file gamma is added per run (sRGB for the panoramas:
#: the scenes render with ``assumed_gamma 1.0``, see scenes/markers.py; 1.0 for probes).
BASE_OPTIONS = ("-D", "+FN16", "-J", "-P")

#: Quality options of every panorama run: POV-Ray's own antialiasing off. Antialiasing is our
#: n x n supersampling, the same rays in both modes (docs/render.md, "Antialiasing"): +AM2 in
#: mesh_camera type 3 shares the samples on a column boundary between two poses.
QUALITY_OPTIONS = ("-A",)

#: Put inside the project's camera (or its mesh): maps the camera from the world frame into the
#: frame of a scene the project did not write, when that scene's driver declares the transform
#: (scenes/external.py); does nothing for the generated scenes, which are in the world frame.
SCENE_FRAME_SDL = "#ifdef (Pushbroom_scene_from_world) transform { Pushbroom_scene_from_world } #end"

#: POV-Ray's own error lines: ``File 'scene.pov' line 12: Parse Error: Expected ...``.
_FILE_LINE = re.compile(r"^File '(?P<file>[^']*)' line (?P<line>\d+):\s*(?P<message>.*)$")
_ERROR_WORDS = ("Parse Error", "Fatal error", "Render failed", "Error:", "Possible Parse Error")


class PovrayMissingError(RuntimeError):
    """POV-Ray is not installed (or not on ``PATH``)."""


@dataclass(frozen=True)
class PovrayMessage:
    """One of POV-Ray's error messages: ``file``, ``line`` (None when it names none), text."""

    file: str | None
    line: int | None
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.message}" if self.file else self.message


class PovrayError(RuntimeError):
    """POV-Ray failed; ``messages`` holds its error lines, ``scene`` the kept scene file."""

    def __init__(self, scene: Path, returncode: int, messages: list[PovrayMessage], argv: list[str]):
        self.scene = Path(scene)
        self.returncode = returncode
        self.messages = messages
        self.argv = argv
        lines = "\n".join(f"  {m}" for m in messages) or "  (POV-Ray printed no error line)"
        super().__init__(
            f"POV-Ray failed (exit status {returncode}) rendering {self.scene}:\n{lines}\n"
            f"The scene file is kept for inspection: {self.scene}\n"
            f"Command (run in {self.scene.parent}): {' '.join(argv)}"
        )


class Interrupted(KeyboardInterrupt):
    """A render stopped by SIGINT or SIGTERM after stopping its POV-Ray runs; the message says what is kept.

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
def sigterm_interrupts():
    """Inside: SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) like Ctrl-C, so renders clean up.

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


class RunCancelled(RuntimeError):
    """A run was asked for after :meth:`Children.terminate`; it does not start."""


class Children:
    """The POV-Ray processes of one render; :meth:`terminate` stops them all and any new ones.

    Worker threads start runs through :func:`run` with ``children=``; the main thread, on an
    interrupt, calls :meth:`terminate` instead of waiting for every running job to finish.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._running: set[subprocess.Popen] = set()
        self._terminated: set[subprocess.Popen] = set()
        self.stopped = False

    def start(self, argv: list[str], cwd: Path) -> subprocess.Popen:
        with self._lock:  # so that terminate() cannot miss a process being started
            if self.stopped:
                raise RunCancelled("the render was interrupted; this run was not started")
            process = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       preexec_fn=_die_with_parent, stdin=subprocess.DEVNULL)
            self._running.add(process)
        return process

    def finished(self, process: subprocess.Popen) -> None:
        with self._lock:
            self._running.discard(process)

    def was_terminated(self, process: subprocess.Popen) -> bool:
        """Whether :meth:`terminate` stopped ``process`` (its output, if any, is not to be used)."""
        with self._lock:
            return process in self._terminated

    def terminate(self, grace: float = 2.0) -> int:
        """SIGTERM every running process, SIGKILL what is left after ``grace`` s; returns how many."""
        with self._lock:
            self.stopped = True
            processes = list(self._running)
            self._terminated.update(processes)
        for process in processes:
            with contextlib.suppress(ProcessLookupError):
                process.terminate()
        for process in processes:
            try:
                process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        return len(processes)

    def abandon(self, pool, workdir: Path, prefix: str) -> None:
        """On an interrupt or failure: stop the runs now, drain ``pool``, remove our partial files.

        The partial files are ``<prefix>*.part-<pid>.*`` in ``workdir``: POV-Ray's output image
        and its ``.pov-state`` file; finished outputs are kept.
        """
        self.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        for partial in Path(workdir).glob(f"{prefix}*.part-{os.getpid()}.*"):
            partial.unlink(missing_ok=True)


def find_povray(executable: str | None = None) -> str:
    """The absolute path of the POV-Ray executable; raises :class:`PovrayMissingError`."""
    name = executable or os.environ.get("POVRAY", "povray")
    path = shutil.which(name)
    if path is None:
        raise PovrayMissingError(
            f"POV-Ray ({name!r}) was not found on PATH. Install it with:  {INSTALL_HINT}  "
            "(as root, or with sudo), or set POVRAY to the executable."
        )
    return path


@functools.lru_cache(maxsize=None)
def povray_version(executable: str) -> str:
    """The version POV-Ray reports, e.g. ``"3.7.0.10.unofficial"``."""
    result = subprocess.run([executable, "--version"], capture_output=True, text=True, timeout=60)
    match = re.search(r"POV-Ray\s+(\d[\w.\-]*)", result.stdout + result.stderr)
    if match is None:
        raise PovrayMissingError(f"{executable} --version did not report a POV-Ray version")
    return match.group(1)


def parse_messages(stderr: str) -> list[PovrayMessage]:
    """POV-Ray's error lines from its stderr, continuation lines joined.

    POV-Ray wraps its messages at 80 columns; a line that starts a new message is one that
    names a file (``File '...' line N:``) or holds one of the error words.
    """
    messages: list[PovrayMessage] = []
    current: list | None = None
    for raw in stderr.splitlines():
        line = raw.rstrip()
        match = _FILE_LINE.match(line)
        if match:
            current = [match["file"], int(match["line"]), match["message"]]
            messages.append(current)
        elif any(word in line for word in _ERROR_WORDS):
            current = [None, None, line.strip()]
            messages.append(current)
        elif current is not None and line.startswith(" ") and line.strip():
            current[2] = f"{current[2]} {line.strip()}"
        else:
            current = None
    return [PovrayMessage(*m) for m in messages if "Possible Parse Error" not in m[2] or m[0]]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Child set-up: receive SIGKILL when the Python process dies (Linux prctl)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def render_argv(executable: str, scene: str, output: str, width: int, height: int,
                options: tuple[str, ...] = (), file_gamma: str = "sRGB") -> list[str]:
    """The command line of one run; ``scene`` and ``output`` relative to the scratch folder."""
    return [executable, *BASE_OPTIONS, f"File_Gamma={file_gamma}", f"+W{int(width)}",
            f"+H{int(height)}", *options, f"+I{scene}", f"+O{output}"]


def run(executable: str, workdir: Path, scene: str, output: str, width: int, height: int,
        options: tuple[str, ...] = (), file_gamma: str = "sRGB",
        timeout: float | None = None, children: Children | None = None, sandbox=None) -> list[str]:
    """Render ``workdir/scene`` to ``workdir/output`` (both relative names); returns the argv.

    ``children``: the render's :class:`Children`, through which an interrupt stops this run.
    ``sandbox``: a :class:`render.sandbox.Sandbox` for a scene the project did not write; the
    run then goes through it (limits, confinement, scratch folder: render/sandbox.py).
    Raises :class:`PovrayError` with POV-Ray's own error lines when it fails or writes no
    image; the scene file stays where it is. :class:`RunCancelled` when ``children`` was
    already terminated.
    """
    argv = render_argv(executable, scene, output, width, height, options, file_gamma)
    children = children or Children()
    if sandbox is not None:
        return sandbox.run(argv, workdir, scene, output, children, timeout)
    process = children.start(argv, workdir)
    try:
        _, stderr = process.communicate(timeout=timeout)
    except BaseException:
        process.kill()
        process.wait()
        raise
    finally:
        children.finished(process)
    if children.was_terminated(process):
        raise RunCancelled("the render was interrupted; this run was stopped")
    if process.returncode != 0 or not (Path(workdir) / output).is_file():
        messages = parse_messages(stderr)
        raise PovrayError(Path(workdir) / scene, process.returncode, messages, argv)
    return argv


def read_png16(path: Path) -> np.ndarray:
    """A POV-Ray output image as ``(rows, cols, 3) uint16`` (alpha dropped)."""
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise OSError(f"{path}: cannot read the image: {oiio.geterror()}")
    try:
        pixels = image.read_image(format=oiio.UINT16)
    finally:
        image.close()
    if pixels is None or pixels.ndim != 3 or pixels.shape[2] < 3:
        raise OSError(f"{path}: expected an RGB image, got {None if pixels is None else pixels.shape}")
    return np.ascontiguousarray(pixels[:, :, :3])


def fmt(value: float) -> str:
    """A float as POV-Ray SDL text, exact to double precision."""
    return repr(float(value))


def vec(values) -> str:
    """A 3-vector as POV-Ray SDL ``<x, y, z>``, exact to double precision."""
    x, y, z = (float(v) for v in values)
    return f"<{x!r}, {y!r}, {z!r}>"
