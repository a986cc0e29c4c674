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
import itertools
import logging
import os
import re
import shutil
import signal
import subprocess
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.cli import ToolError

logger = logging.getLogger(__package__)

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


class PovrayMissingError(ToolError):
    """POV-Ray is not installed (or not on ``PATH``)."""


@dataclass(frozen=True)
class PovrayMessage:
    """One of POV-Ray's error messages: ``file``, ``line`` (None when it names none), text."""

    file: str | None
    line: int | None
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.message}" if self.file else self.message


class PovrayError(ToolError):
    """POV-Ray failed; ``messages`` holds its error lines, ``scene`` the run's scene file.

    One rule for where the scene is (#22): the message names the scene file as kept only while
    it is there when the message is read (the main render's run folder in the output folder);
    a run in a scratch folder (the hue probe, traces, the +Q5 and id renders) has its folder
    removed whatever happens, so by then the message says the scratch copy was removed. Either
    way it quotes the failing lines, read from the run's files when the error is made
    (``quoted``: ``"file:line: text"``), so nothing is lost with the folder. ``prefix``: a
    first line a subclass puts before the headline (a sandbox limit).
    """

    def __init__(self, scene: Path, returncode: int, messages: list[PovrayMessage], argv: list[str]):
        self.scene = Path(scene)
        self.returncode = returncode
        self.messages = messages
        self.argv = argv
        self.prefix: str | None = None
        self.quoted = quote_lines(self.scene.parent, messages)
        super().__init__(self.headline())

    def __reduce__(self):
        """Pickled as its class, ``args`` and attributes, not through ``__init__`` (#22).

        The default (``cls(*args)``) fails: ``args`` is the headline alone. Nor may it be made
        again: ``quoted`` was read from the run's files, which a scratch run has removed. So it
        crosses a process (a ``ProcessPoolExecutor``, ``spawn``) with every attribute as it was,
        a subclass's (``SandboxLimitError.limit``, ``SandboxFailure.tool``) too.
        """
        return _rebuilt, (type(self), self.args), self.__dict__.copy()

    def __str__(self) -> str:  # made when it is read: whether the scene is still there is decided then
        lines = "\n".join(f"  {m}" for m in self.messages) or "  (POV-Ray printed no error line)"
        quoted = "".join(f"\n    {q}" for q in self.quoted)
        if self.scene.is_file():
            where = f"The scene file is kept for inspection: {self.scene}"
            if quoted:
                where += f"\nThe failing line{'s' if len(self.quoted) > 1 else ''}:{quoted}"
        else:
            where = f"The scene file {self.scene} was a scratch copy and has been removed with its folder" + (
                f"; the failing line{'s' if len(self.quoted) > 1 else ''} read:{quoted}" if quoted else ""
            )
        first = f"{self.prefix}\n" if self.prefix else ""
        command = f"Command (run in {self.scene.parent}): {' '.join(self.argv)}"
        return f"{first}{self.headline()}:\n{lines}\n{where}\n{command}"

    def headline(self) -> str:
        status = self.returncode
        if status is not None and status < 0:
            how = f"was killed by {_signal_name(-status)}"
        elif status == 0:
            how = "exited with status 0 but wrote no image"
        else:
            how = f"failed (exit status {status})"
        return f"POV-Ray {how} rendering {self.scene}"

    def one_line(self) -> str:
        """The error on one line: what failed, POV-Ray's first messages, where the scene is (or its failing lines)."""
        said = "; ".join(str(m) for m in self.messages[:3]) or "POV-Ray printed no error line"
        if self.scene.is_file():
            kept = f"scene kept: {self.scene}"
        else:
            kept = "the scene was a scratch copy, removed" + (
                f"; failing line{'s' if len(self.quoted) > 1 else ''}: " + "; ".join(self.quoted[:3])
                if self.quoted
                else ""
            )
        first = self.prefix or self.headline()
        return f"{first}: {said} ({kept}; command run in {self.scene.parent}: {' '.join(self.argv)})"


def _rebuilt(cls: type, args: tuple) -> PovrayError:
    """An unpickled :class:`PovrayError` (or subclass) before its attributes are set (``__reduce__``)."""
    return cls.__new__(cls, *args)


#: How many characters of a failing line :func:`quote_lines` keeps, and at most how many lines.
QUOTE_CHARS, QUOTE_LINES = 160, 5


def quote_lines(folder: Path, messages: Sequence[PovrayMessage]) -> list[str]:
    """``"file:line: text"`` of each message's line, read from ``folder`` (the run's folder) now.

    Only the errors' lines where POV-Ray names an error (its warnings, e.g. "Should have at least
    2 objects in csg", are not quoted then), at most :data:`QUOTE_LINES`. A message naming no
    file or line, or a file that cannot be read (a library include POV-Ray found elsewhere),
    gives nothing; an absolute path is read where it is. Each line once.
    """
    quoted: list[str] = []
    errors = [m for m in messages if "error" in m.message.lower()]
    for message in errors or messages:
        if len(quoted) == QUOTE_LINES:
            break
        if not message.file or not message.line:
            continue
        path = Path(message.file) if os.path.isabs(message.file) else Path(folder) / message.file
        try:
            with open(path, errors="replace") as stream:
                text = next(itertools.islice(stream, message.line - 1, None), None)
        except OSError:
            continue
        if text is None:  # the file is shorter
            continue
        text = " ".join(text.split())
        text = text if len(text) <= QUOTE_CHARS else text[: QUOTE_CHARS - 3] + "..."
        entry = f"{message.file}:{message.line}: {text}"
        if entry not in quoted:
            quoted.append(entry)
    return quoted


def _signal_name(number: int) -> str:
    try:
        return f"{signal.Signals(number).name} (signal {number})"
    except ValueError:
        return f"signal {number}"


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
            process = subprocess.Popen(
                argv,
                cwd=cwd,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=_die_with_parent,
                stdin=subprocess.DEVNULL,
            )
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

    def abandon(self, pool: Executor, workdir: Path, prefix: str) -> None:
        """On an interrupt or failure: stop the runs now, drain ``pool``, remove our partial files.

        The partial files are ``<prefix>*.part-<pid>.*`` in ``workdir``: POV-Ray's output image
        and its ``.pov-state`` file; finished outputs are kept.
        """
        self.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        for partial in Path(workdir).glob(f"{prefix}*.part-{os.getpid()}.*"):
            partial.unlink(missing_ok=True)


def find_povray(executable: str | None = None) -> str:
    """The absolute path of the POV-Ray executable; raises :class:`PovrayMissingError`.

    ``executable`` (else the environment variable ``POVRAY``, else ``povray``): a name is
    looked up on ``PATH``; a path (with a ``/``) is used as it is and must be an executable file.
    """
    from_environment = executable is None and bool(os.environ.get("POVRAY"))
    name = executable or os.environ.get("POVRAY") or "povray"
    source = "POVRAY=" if from_environment else ""
    if os.sep in name:
        if os.path.isfile(name) and os.access(name, os.X_OK):
            return os.path.abspath(name)
        problem = "does not exist" if not os.path.exists(name) else "is not an executable file"
        raise PovrayMissingError(
            f"POV-Ray: {source}{name} {problem}; point "
            f"{'POVRAY' if from_environment else 'it'} at the povray executable, or install "
            f"POV-Ray with:  {INSTALL_HINT}"
        )
    path = shutil.which(name)
    if path is None:
        raise PovrayMissingError(
            f"POV-Ray ({source}{name!r}) was not found on PATH. Install it with:  {INSTALL_HINT}  "
            "(as root, or with sudo), or set POVRAY to the executable."
        )
    return path


@functools.cache
def povray_version(executable: str) -> str:
    """The version POV-Ray reports, e.g. ``"3.7.0.10.unofficial"``."""
    try:
        result = subprocess.run(
            [executable, "--version"], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
        )
    except (OSError, subprocess.TimeoutExpired) as error:
        raise PovrayMissingError(f"{executable} --version did not run ({error})") from None
    match = re.search(r"POV-Ray\s+(\d[\w.\-]*)", result.stdout + result.stderr)
    if match is None:
        raise PovrayMissingError(f"{executable} --version did not report a POV-Ray version")
    return match.group(1)


def failure_messages(stderr: str) -> list[PovrayMessage]:
    """The messages of a failed run: :func:`parse_messages`, or, when POV-Ray printed no error
    line, :func:`last_lines`."""
    return parse_messages(stderr) or last_lines(stderr)


def last_lines(stderr: str) -> list[PovrayMessage]:
    """POV-Ray's last 5 lines of output as one message (its banner and option lines skipped), or none.

    What a failed run without an error line says, so that a failure without a parse error
    still shows what POV-Ray printed.
    """
    lines = [line.strip() for line in stderr.splitlines() if line.strip() and not line.startswith((" ", "="))]
    if not lines:
        return []
    return [PovrayMessage(None, None, "POV-Ray printed no error line; its last lines: " + " | ".join(lines[-5:]))]


def parse_messages(stderr: str) -> list[PovrayMessage]:
    """POV-Ray's error lines from its stderr, continuation lines joined.

    POV-Ray wraps its messages at 80 columns; a line that starts a new message is one that
    names a file (``File '...' line N:``) or holds one of the error words.
    """
    messages: list[PovrayMessage] = []
    current: list | None = None
    pending = ""  # a ``File '...`` line whose long name POV-Ray broke at 80 columns (no space added)
    for raw in stderr.splitlines():
        line = raw.rstrip()
        if pending:
            line, pending = pending + line, ""
        match = _FILE_LINE.match(line)
        if match is None and line.startswith("File '") and len(line) < 4096:
            pending = line
            continue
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


def render_argv(
    executable: str,
    scene: str,
    output: str,
    width: int,
    height: int,
    options: tuple[str, ...] = (),
    file_gamma: str = "sRGB",
) -> list[str]:
    """The command line of one run; ``scene`` and ``output`` relative to the scratch folder."""
    return [
        executable,
        *BASE_OPTIONS,
        f"File_Gamma={file_gamma}",
        f"+W{int(width)}",
        f"+H{int(height)}",
        *options,
        f"+I{scene}",
        f"+O{output}",
    ]


#: A run killed by one of these signals crashed (it was not stopped): it is retried.
CRASH_SIGNALS = frozenset(
    {signal.SIGSEGV, signal.SIGBUS, signal.SIGABRT, signal.SIGILL, signal.SIGFPE, signal.SIGSYS, signal.SIGTRAP}
)
#: How many times a crashed run is run again before the render fails.
RETRIES = 2

#: What POV-Ray 3.7 prints (then exits 1, before its banner) when its main thread stops
#: waiting for its worker thread to start (``vfeSession::Initialize``: a deadline 2 to 3 s
#: ahead, and a check-then-wait that loses the worker's notification when the main thread is
#: descheduled between the two; docs/render.md, "did not start"). Nothing ran: the run is run again
#: like a crash.
STARTUP_TIMEOUT = "Timed out waiting for worker thread startup"


def startup_failed(returncode: int | None, stderr: str) -> bool:
    """Whether a run ended in POV-Ray's start-up race (:data:`STARTUP_TIMEOUT`, exit status 1)."""
    return returncode == 1 and any(line.strip() == STARTUP_TIMEOUT for line in stderr.splitlines())


class PovrayStartupError(PovrayError):
    """POV-Ray did not start (:func:`startup_failed`): retried like a crash, then raised."""

    def headline(self) -> str:
        return f'POV-Ray did not start ("{STARTUP_TIMEOUT}") rendering {self.scene}'


def startup_error(scene: Path, returncode: int, stderr: str, argv: list[str]) -> PovrayStartupError | None:
    """The error of a run that failed in POV-Ray's start-up race, said as what it is; None for any other run."""
    if not startup_failed(returncode, stderr):
        return None
    said = (
        f'POV-Ray did not start: "{STARTUP_TIMEOUT}" (POV-Ray 3.7\'s start-up race on a busy machine, '
        f"not the scene; each run is tried {RETRIES + 1} times)"
    )
    return PovrayStartupError(scene, returncode, [PovrayMessage(None, None, said)], argv)


class Runner:
    """How a POV-Ray process runs: plainly, in its work folder. :class:`render.sandbox.Sandbox` is the other kind.

    Every POV-Ray run of a render goes through one (:func:`execute` for a run of one image,
    :func:`render.slit_batches.render_batch` for an animation of slits):

    1. :meth:`session` gives the folder the process runs in and its full command line (the
       sandbox copies the run's inputs into a scratch folder and wraps the argv in
       ``prlimit`` and ``bwrap``; the plain runner uses the work folder and the argv as they are);
    2. the process starts through :class:`Children` and is stopped after :meth:`wall_seconds`
       (:meth:`timed_out` is the error then);
    3. a crash (:meth:`crash_signal`) is run again, up to :data:`RETRIES` times;
    4. :meth:`failure` is the error of a run that failed (the sandbox names a limit it hit).

    :meth:`for_frames` adapts the per-run limits to an animation of that many frames.
    """

    #: Whether runs are confined (recorded in the sidecar by render/sandbox.py).
    confine = False

    def for_frames(self, count: int) -> Runner:
        """This runner for a run that renders ``count`` frames (the plain runner has no limits to scale)."""
        return self

    def wall_seconds(self, timeout: float | None) -> float | None:
        """How long a run may take, seconds (None: no limit); ``timeout`` is the caller's."""
        return timeout

    @contextlib.contextmanager
    def session(self, argv: list[str], workdir: Path, scene: str) -> Iterator[tuple[Path, list[str]]]:
        """``(folder, command)`` of one run of ``argv`` (relative names, :func:`render_argv`) in ``workdir``."""
        yield Path(workdir), list(argv)

    def for_argv(self, argv: list[str]) -> Runner:
        """This runner for one run of ``argv`` (the sandbox scales its default wall-time limit by the image)."""
        return self

    def crash_signal(self, returncode: int | None) -> int | None:
        """The signal of :data:`CRASH_SIGNALS` that killed a run with ``returncode``, else None."""
        signum = -returncode if returncode is not None and returncode < 0 else None
        return signum if signum in CRASH_SIGNALS else None

    def timed_out(self, wall: float, scene: Path, returncode: int, stderr: str, argv: list[str]) -> BaseException:
        """The error of a run stopped after ``wall`` seconds."""
        return subprocess.TimeoutExpired(argv, wall, stderr=stderr)

    def failure(self, returncode: int, stderr: str, scene: Path, argv: list[str], wrote: bool) -> PovrayError | None:
        """The error of a finished run (None when it succeeded): POV-Ray's own error lines."""
        if returncode != 0 or not wrote:
            return startup_error(scene, returncode, stderr, argv) or PovrayError(
                scene, returncode, failure_messages(stderr), argv
            )
        return None


#: The plain runner: POV-Ray in the work folder, as the project's own scenes run.
PLAIN = Runner()


def run(
    executable: str,
    workdir: Path,
    scene: str,
    output: str,
    width: int,
    height: int,
    options: tuple[str, ...] = (),
    file_gamma: str = "sRGB",
    timeout: float | None = None,
    children: Children | None = None,
    sandbox: Runner | None = None,
) -> list[str]:
    """Render ``workdir/scene`` to ``workdir/output`` (both relative names); returns the argv.

    ``children``: the render's :class:`Children`, through which an interrupt stops this run.
    ``sandbox``: the :class:`Runner` of the run, a :class:`render.sandbox.Sandbox` for a scene
    the project did not write (limits, confinement, scratch folder: render/sandbox.py); None
    runs POV-Ray plainly. See :func:`execute` (crash retries, errors).
    """
    argv = render_argv(executable, scene, output, width, height, options, file_gamma)
    return execute(argv, workdir, scene, output, children, timeout, sandbox)


def execute(
    argv: list[str],
    workdir: Path,
    scene: str,
    output: str,
    children: Children | None = None,
    timeout: float | None = None,
    runner: Runner | None = None,
) -> list[str]:
    """Run POV-Ray's ``argv`` (:func:`render_argv`) through ``runner`` until ``workdir/output`` is written.

    A run that crashes (killed by a signal of :data:`CRASH_SIGNALS`, e.g. SIGSEGV) is run
    again up to :data:`RETRIES` times, each time with a warning naming the signal; so is a run
    that failed in POV-Ray's start-up race (:func:`startup_failed`). Raises
    :class:`PovrayError` with POV-Ray's own error lines when it fails or writes no image (the
    scene file stays where it is; the sandbox raises its limit errors, which are PovrayErrors);
    :class:`RunCancelled` when ``children`` was already terminated. Returns ``argv``.
    """
    runner = (runner or PLAIN).for_argv(argv)
    children = children or Children()
    workdir = Path(workdir)
    for attempt in range(RETRIES + 1):
        with runner.session(argv, workdir, scene) as (folder, command):
            # the messages give the command that ran (the sandbox's prlimit and bwrap, #22)
            returncode, stderr = _run_once(command, folder, children, runner, workdir / scene, command, timeout)
            signum = runner.crash_signal(returncode)
            if (signum is not None or startup_failed(returncode, stderr)) and attempt < RETRIES:
                (folder / output).unlink(missing_ok=True)  # whatever the crashed run wrote
                what = (
                    f"was killed by {_signal_name(signum)}"
                    if signum is not None
                    else f'did not start ("{STARTUP_TIMEOUT}")'
                )
                logger.warning(
                    f"POV-Ray {what} rendering {workdir / scene} -> {output}; running it again "
                    f"(retry {attempt + 1} of {RETRIES})"
                )
                continue
            error = runner.failure(returncode, stderr, workdir / scene, command, (folder / output).is_file())
            if error is not None:
                raise error
            if folder != workdir:
                os.replace(folder / output, workdir / output)
            return argv
    raise AssertionError("unreachable: the last attempt returns or raises")  # pragma: no cover


def _run_once(
    command: list[str],
    folder: Path,
    children: Children,
    runner: Runner,
    scene: Path,
    argv: list[str],
    timeout: float | None,
) -> tuple[int, str]:
    """One POV-Ray process: ``(returncode, stderr)``; :class:`RunCancelled` if it was stopped.

    The process runs ``command`` in ``folder``; after ``runner.wall_seconds(timeout)`` it is
    killed and ``runner.timed_out(...)`` raised (``scene`` and ``argv`` are for the messages).
    """
    wall = runner.wall_seconds(timeout)
    process = children.start(command, folder)
    try:
        try:
            _, stderr = process.communicate(timeout=wall)
        except subprocess.TimeoutExpired:
            process.kill()
            _, stderr = process.communicate()
            raise runner.timed_out(wall, scene, process.returncode, stderr or "", argv) from None
    except BaseException:
        process.kill()
        process.wait()
        raise
    finally:
        children.finished(process)
    if children.was_terminated(process):
        raise RunCancelled("the render was interrupted; this run was stopped")
    return process.returncode, stderr


def read_png16(path: Path) -> np.ndarray:
    """A POV-Ray output image as ``(rows, cols, 3) uint16`` (alpha dropped)."""
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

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


def vec(values: Sequence[float] | np.ndarray) -> str:
    """A 3-vector as POV-Ray SDL ``<x, y, z>``, exact to double precision (:func:`vecs` of one row)."""
    (line,) = vecs(np.asarray(values, dtype=np.float64).reshape(1, 3))
    return line


def vecs(values: np.ndarray) -> list[str]:
    """The rows of ``values`` ``(N, 3)`` as POV-Ray SDL ``<x, y, z>`` each, exact to double precision (``repr``).

    ``tolist`` hands over Python floats at once (converting a NumPy row element by element
    took 0.8 s for the 32 000 rows of fig4a's bands, against ~0.15 s here).
    """
    return [f"<{x!r}, {y!r}, {z!r}>" for x, y, z in np.asarray(values, dtype=np.float64).reshape(-1, 3).tolist()]
