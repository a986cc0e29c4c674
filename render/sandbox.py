r"""The sandbox: every POV-Ray run of a scene the project did not write runs confined.

A POV-Ray scene is a program: ``#fopen``/``#write`` write files, ``#read`` reads any file the
process may read (and can encode it into the image), ``#while`` loops forever. Debian's
POV-Ray 3.7.0.10 does not enforce the I/O restrictions of its own ``povray.conf``
(measured, and kept as a test: a scene reads a file outside the permitted paths and writes
``../x``), so a run of a foreign scene goes through two existing tools:

- ``prlimit`` (util-linux) sets the run's CPU-time limit (``RLIMIT_CPU``, SIGXCPU when hit)
  and memory limit (``RLIMIT_AS``, POV-Ray then fails to allocate) before it starts;
- ``bwrap`` (Debian's ``bubblewrap``) runs POV-Ray in new user, mount, PID, network, IPC,
  UTS and cgroup namespaces (no network, its own PID 1, killed with its parent) on a
  read-only root that holds only POV-Ray's executable and libraries, ``/etc/povray``,
  POV-Ray's include folders (and the fonts they link to), the scene's folder and its include
  paths (all read-only), and the run's **scratch** folder, the only place it may write.

The scratch folder is a fresh ``.sandbox-<pid>-<random>/`` inside the render's work folder.
The run's own input files (the driver ``.pov`` and the ``.inc`` files it includes from the
work folder) are copied into it, POV-Ray runs there with the caller's relative names, and on
success the output image is moved to the work folder; the scratch folder is removed in every
case (a folder left by a killed process is removed by the next run). The wall-time limit is
the smaller of the caller's timeout and ``wall_seconds``; hitting any limit raises
:class:`SandboxLimitError`, which names it.

A :class:`Sandbox` is a :class:`render.povray.Runner`: every way POV-Ray runs (one image,
the bands of single pass, the animations of slit batches) takes it in place of the plain
runner, so foreign scenes get slit batches and crash retries like the project's own. A batch
of ``m`` slits is one run of ``m`` frames: its wall-time and CPU-time limits are ``m`` times
the per-image limits (:attr:`Sandbox.frames`).

When the sandbox cannot be built (no ``bwrap``, no user namespaces), :func:`check_available`
says why; foreign scenes are then refused (:class:`SandboxUnavailable`) unless the user asks
for ``--unsafe-no-sandbox`` (:class:`Sandbox` with ``confine=False``: same scratch folder and
limits, no namespaces).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from scenes import SceneSpec, external

from . import povray, tempfiles

logger = logging.getLogger(__package__)

#: How to get the sandbox's tools on Debian / Ubuntu, quoted in the "unavailable" error.
INSTALL_HINT = "apt-get install -y bubblewrap (make setup does it as root)"
#: The command-line switch that renders a foreign scene without the sandbox.
UNSAFE_FLAG = "--unsafe-no-sandbox"

#: System folders bound read-only (those that exist): the dynamic loader and libraries.
SYSTEM_FOLDERS = ("/usr/lib", "/usr/lib64", "/usr/lib32")
#: System files bound read-only (those that exist).
SYSTEM_FILES = ("/etc/ld.so.cache",)
#: POV-Ray's configuration (``povray.ini`` names the include folders, read below).
CONFIG_FOLDER = "/etc/povray"
#: Include folders of Debian's POV-Ray, used when ``povray.ini`` names none.
DEFAULT_INCLUDE_FOLDERS = ("/usr/share/povray-3.7/include",)

#: The environment every sandboxed run gets (besides ``HOME`` and ``PATH``). One glibc malloc
#: arena: by default each POV-Ray thread that allocates gets its own, which reserves 64 MiB of
#: address space (128 MiB while it is made), so ``RLIMIT_AS`` measured POV-Ray's threads more
#: than the scene: a trivial scene failed to parse under 256 MiB, 10 runs of 10 ("Attempt to
#: free NULL pointer", "Uncategorized error"), and rendered under 96 MiB with one arena
#: (docs/render.md, "The sandbox").
RUN_ENVIRONMENT = {"MALLOC_ARENA_MAX": "1"}

#: POV-Ray's words for a failed allocation (``std::bad_alloc``, "out of memory").
_OUT_OF_MEMORY = re.compile(r"bad_alloc|out of memory|cannot allocate", re.IGNORECASE)
#: ``#include "name"`` of a driver file, anywhere in a line (a guarded ``#ifndef (X) #include "a.inc" #end``
#: too; one in a comment or an untaken branch is copied as well, which costs nothing).
_INCLUDE = re.compile(r'#\s*include\s+"([^"/\\]+)"')
#: Our scratch folders: ``.sandbox-<pid>-<random>``.
_SCRATCH = re.compile(r"^\.sandbox-(?P<pid>\d+)-\w+$")


class SandboxUnavailable(ValueError):
    """The sandbox cannot be built here; the message says why and how to proceed."""


#: The default wall-time limit of a run of one ``W x H`` image (#22): POV-Ray's parse, then
#: 10 ms per pixel (a slow scene on one core), at most :data:`AUTO_WALL_MAX_S`.
AUTO_WALL_BASE_S = 60.0
AUTO_WALL_PER_PIXEL_S = 0.01
AUTO_WALL_MAX_S = 1800.0


def auto_wall_seconds(pixels: int) -> float:
    """The default wall-time limit of one image of ``pixels`` pixels: ``min(60 + 0.01 * pixels, 1800)`` s."""
    return min(AUTO_WALL_BASE_S + AUTO_WALL_PER_PIXEL_S * max(int(pixels), 1), AUTO_WALL_MAX_S)


@dataclass(frozen=True)
class Limits:
    """Per-run limits of a sandboxed POV-Ray run.

    Attributes
    ----------
    wall_seconds : float   wall-clock time, seconds (the run is killed after it)
    cpu_seconds : float    CPU time of POV-Ray summed over its threads, seconds (RLIMIT_CPU)
    memory_mib : int       address space, MiB (RLIMIT_AS; a trivial scene renders from 96 MiB
                           with the one malloc arena of :data:`RUN_ENVIRONMENT`)
    """

    wall_seconds: float | None  # None: scaled to the run's image, :func:`auto_wall_seconds`
    cpu_seconds: float
    memory_mib: int

    #: Where each limit is set in a scenario file, for the messages.
    FIELDS = {
        "wall_seconds": "scene.sandbox.wall_seconds",
        "cpu_seconds": "scene.sandbox.cpu_seconds",
        "memory_mib": "scene.sandbox.memory_mib",
    }


class SandboxFailure(povray.PovrayError):
    """The sandbox's own tools failed before POV-Ray started (``bwrap``, ``prlimit``): not the scene (#22).

    ``tool`` is ``"bwrap"`` or ``"prlimit"``, ``said`` its own error line (``bwrap: Creating new
    namespace failed: Operation not permitted``). Told apart from a failure of the scene by that
    line together with POV-Ray's banner missing (:func:`tool_failure`). Not run again: the same
    command fails the same way.
    """

    def __init__(self, tool: str, said: str, scene: Path, returncode: int, argv):
        self.tool, self.said = tool, said
        hint = (  # the bind's line first: it ends in the errno's words, which _NAMESPACES matches too
            "a folder it binds was removed while the run started"
            if tool == "bwrap" and "Can't find source path" in said
            else "this kernel may not allow unprivileged user namespaces (sysctl user.max_user_namespaces, "
            "kernel.unprivileged_userns_clone, kernel.apparmor_restrict_unprivileged_userns)"
            if tool == "bwrap" and _NAMESPACES.search(said)
            else "see the tool's message"
        )
        message = (
            f"the sandbox itself failed, not the scene: {tool} stopped before POV-Ray started ({hint}); "
            f"fix the sandbox (docs/render.md, 'The sandbox'), or render without it explicitly with {UNSAFE_FLAG}"
        )
        super().__init__(scene, returncode, [povray.PovrayMessage(None, None, f"{tool}: {said}")], argv)
        self.prefix = message

    def headline(self) -> str:
        return f"The sandbox ({self.tool}) failed before POV-Ray started, rendering {self.scene}"


#: bwrap's words when the kernel refuses it a namespace (bubblewrap's ``die_with_error`` texts).
_NAMESPACES = re.compile(r"namespace|uid map|gid map|setgroups|Operation not permitted|Permission denied", re.I)
#: A line the sandbox's tools print about themselves: ``bwrap: ...``, ``prlimit: ...``.
_TOOL_LINE = re.compile(r"^(bwrap|prlimit): (.+)$", re.MULTILINE)
#: What POV-Ray prints first once it runs (its banner, on stderr).
POVRAY_BANNER = "Persistence of Vision"


def tool_failure(returncode: int, stderr: str) -> tuple[str, str] | None:
    """``(tool, its words)`` when a failed run is the sandbox's tools' own failure, else None.

    A line ``bwrap: ...`` or ``prlimit: ...`` and no POV-Ray banner: the tool stopped before it
    started POV-Ray (a scene cannot print before POV-Ray's banner, so it cannot pass for one).
    """
    if returncode == 0 or POVRAY_BANNER in stderr:
        return None
    line = _TOOL_LINE.search(stderr)
    return (line[1], line[2].strip()) if line else None


class SandboxLimitError(povray.PovrayError):
    """A sandboxed run hit a limit; ``limit`` is ``"wall_seconds"``, ``"cpu_seconds"`` or ``"memory_mib"``."""

    def __init__(self, limit: str, problem: str, scene: Path, returncode: int, messages, argv):
        super().__init__(scene, returncode, messages, argv)
        self.limit = limit
        self.prefix = f"{problem} (raise it with {Limits.FIELDS[limit]} in the scenario)"


@functools.cache
def include_folders(executable: str) -> tuple[str, ...]:
    """POV-Ray's own library folders: ``Library_Path`` of ``/etc/povray/*/povray.ini``, else the default."""
    found = []
    for ini in sorted(Path(CONFIG_FOLDER).glob("*/povray.ini")):
        try:
            text = ini.read_text(errors="replace")
        except OSError:
            continue
        for match in re.finditer(r'^\s*Library_Path\s*=\s*"?([^";\n]+?)"?\s*(?:;.*)?$', text, re.MULTILINE):
            if Path(match[1]).is_dir():
                found.append(match[1])
    return tuple(dict.fromkeys(found)) or tuple(f for f in DEFAULT_INCLUDE_FOLDERS if Path(f).is_dir())


def _link_targets(folder: Path) -> set[Path]:
    """Folders that symbolic links directly inside ``folder`` point into (fonts of the include folder)."""
    targets = set()
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.is_symlink():
                target = Path(os.path.realpath(entry.path))
                targets.add(target if target.is_dir() else target.parent)
    return targets


@functools.cache
def povray_folders(executable: str) -> tuple[Path, ...]:
    """POV-Ray's own read-only folders in the sandbox: its include folders and where their links point.

    Debian's include folder links its fonts into ``/usr/share/fonts``; those targets are
    bound so the links resolve. Only POV-Ray's folders are followed so: the links of a
    scene's own folders are checked by :func:`outside_links`, never bound.
    """
    folders = [Path(f) for f in include_folders(executable) if Path(f).is_dir()]
    return tuple(dict.fromkeys(folders + sorted({t for f in folders for t in _link_targets(f)})))


def _inside(path: Path, folders: tuple[Path, ...]) -> bool:
    return any(path == folder or folder in path.parents for folder in folders)


def outside_links(read: tuple[Path, ...], executable: str) -> list[tuple[Path, Path]]:
    """Symbolic links under the scene's folders that point outside every folder the sandbox binds.

    ``read``: the scene's folder and its include paths. Every link under them (at any depth,
    links to files and to folders, broken ones too) is resolved; one whose target is not
    inside ``read`` or POV-Ray's own folders (:func:`povray_folders`) is returned as
    ``(link, target)``, in path order. Inside the sandbox such a link would point at
    nothing, or at a system file; outside it, at anything the user can read.
    """
    allowed = tuple(Path(os.path.realpath(f)) for f in read) + povray_folders(executable)
    found = []
    for folder in read:
        for top, folders, files in os.walk(folder):
            folders.sort()
            for name in sorted(folders + files):
                path = Path(top) / name
                if path.is_symlink():
                    target = Path(os.path.realpath(path))
                    if not _inside(target, allowed):
                        found.append((path, target))
    return sorted(set(found))


class SandboxRefused(ValueError):
    """A scene's folders hold a symbolic link out of what the sandbox may show; the message names it."""


def check_links(read: tuple[Path, ...], executable: str, source: str) -> None:
    """Refuse (:class:`SandboxRefused`, naming ``source``, the link and its target) a link out of the sandbox."""
    links = outside_links(read, executable)
    if links:
        named = "; ".join(f"{link} -> {target}" for link, target in links[:5])
        more = f" (and {len(links) - 5} more)" if len(links) > 5 else ""
        raise SandboxRefused(
            f"{source}: scene: a symbolic link in the scene's folders points outside them: {named}{more}. "
            "The sandbox shows the scene only its own folder and scene.include_paths: copy what the link "
            "points to into the scene's folder, or add the folder it points into to scene.include_paths."
        )


def bwrap_argv(bwrap: str, executable: str, read: tuple[Path, ...], scratch: Path) -> list[str]:
    """The ``bwrap`` command line that confines one run (POV-Ray's argv follows it)."""
    argv = [bwrap, "--unshare-all", "--die-with-parent", "--new-session", "--cap-drop", "ALL"]
    for folder in SYSTEM_FOLDERS:
        if Path(folder).is_dir():
            argv += ["--ro-bind", folder, folder]
    for link in ("/lib", "/lib64", "/lib32"):  # merged /usr: /lib -> usr/lib
        if Path(link).is_symlink():
            argv += ["--symlink", os.readlink(link), link]
        elif Path(link).is_dir():
            argv += ["--ro-bind", link, link]
    for name in SYSTEM_FILES:
        if Path(name).is_file():
            argv += ["--ro-bind", name, name]
    argv += ["--ro-bind", executable, executable]
    if Path(CONFIG_FOLDER).is_dir():
        argv += ["--ro-bind", CONFIG_FOLDER, CONFIG_FOLDER]
    # POV-Ray's include folders (with their fonts' link targets), then the scene's folders
    # exactly as given: a link inside those is never followed to bind its target.
    for folder in dict.fromkeys([*povray_folders(executable), *(Path(f) for f in read)]):
        if folder.is_dir():
            argv += ["--ro-bind", str(folder), str(folder)]
    argv += [
        "--bind",
        str(scratch),
        str(scratch),
        "--proc",
        "/proc",
        "--dev",
        "/dev",
        "--remount-ro",
        "/",
        "--chdir",
        str(scratch),
        "--clearenv",
        "--setenv",
        "HOME",
        str(scratch),
        "--setenv",
        "PATH",
        str(Path(executable).parent),
        *(a for name, value in RUN_ENVIRONMENT.items() for a in ("--setenv", name, value)),
        "--",
    ]
    return argv


def prlimit_argv(prlimit: str, limits: Limits) -> list[str]:
    """``prlimit`` with the CPU limit (soft; the hard one 5 s later) and the address-space limit."""
    cpu = max(1, int(round(limits.cpu_seconds)))
    memory = int(limits.memory_mib) * 1024 * 1024
    return [prlimit, f"--cpu={cpu}:{cpu + 5}", f"--as={memory}:{memory}", "--"]


@functools.cache
def check_available(executable: str) -> str | None:
    """Why the sandbox cannot be built on this machine (``None`` when it can).

    Runs ``bwrap`` with the full set of namespaces and the binds of a run, once per process.
    """
    bwrap, prlimit = shutil.which("bwrap"), shutil.which("prlimit")
    if bwrap is None:
        return f"bubblewrap (bwrap) is not installed ({INSTALL_HINT})"
    if prlimit is None:
        return "prlimit (util-linux) is not installed"
    with tempfile.TemporaryDirectory(prefix="pushbroom-sandbox-check-") as scratch:
        argv = bwrap_argv(bwrap, executable, (), Path(scratch)) + [executable, "--version"]
        try:
            result = subprocess.run(argv, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as error:
            return f"bwrap could not start POV-Ray ({error})"
    if result.returncode != 0 or "POV-Ray" not in result.stdout + result.stderr:
        reason = (result.stderr.strip().splitlines() or ["no message"])[-1]
        return (
            f"bwrap could not build the sandbox ({reason}); this kernel may not allow user "
            "namespaces (sysctl user.max_user_namespaces, kernel.unprivileged_userns_clone)"
        )
    return None


def refusal(scene: str, reason: str) -> SandboxUnavailable:
    """The error that refuses a foreign scene because the sandbox cannot be built."""
    return SandboxUnavailable(
        f"{scene}: refusing to render a POV-Ray scene the project did not write without the sandbox: "
        f"{reason}. A scene can read and write any file you can and run forever (docs/render.md, "
        f"'The sandbox'). Fix the sandbox, or render without it explicitly with {UNSAFE_FLAG}."
    )


#: Work folders already swept by :func:`remove_stale` in this process (slit mode runs thousands of times in one).
_SWEPT: set[Path] = set()
_SWEPT_LOCK = threading.Lock()


def remove_stale(workdir: Path) -> None:
    """Remove scratch folders in ``workdir`` whose process is no longer running (once per folder and process)."""
    with _SWEPT_LOCK:
        if workdir in _SWEPT or not Path(workdir).is_dir():
            return
        _SWEPT.add(workdir)
    for entry in Path(workdir).iterdir():
        match = _SCRATCH.match(entry.name)
        if match and entry.is_dir() and not tempfiles.pid_alive(int(match["pid"])):
            shutil.rmtree(entry, ignore_errors=True)


@dataclass(frozen=True)
class Sandbox(povray.Runner):
    """How to run POV-Ray on a foreign scene: the :class:`render.povray.Runner` that confines it.

    Attributes
    ----------
    read : tuple of Path    folders the scene may read: its own folder and include paths
                            (also POV-Ray's library path, ``+L``, in this order)
    limits : Limits         per run of one image
    confine : bool          False only for ``--unsafe-no-sandbox``: limits and scratch
                            folder as usual, but no namespaces and no read/write confinement
    frames : int            images the run renders (a batch of slits is an animation): the
                            wall-time and CPU-time limits of a run are ``frames`` times the
                            per-image ones (POV-Ray parses the scene again for each frame);
                            the memory limit is the same
    """

    read: tuple[Path, ...]
    limits: Limits
    confine: bool = True
    frames: int = 1
    size: tuple[int, int] = (1, 1)  # the run's image, W x H (the default wall-time limit scales with it)

    def for_argv(self, argv: list[str]) -> Sandbox:
        """This sandbox for the run of ``argv``: its image size read from ``+W`` / ``+H``."""
        size = dict.fromkeys("WH", 1)
        for option in argv:
            if len(option) > 2 and option[:2] in ("+W", "+H") and option[2:].isdigit():
                size[option[1]] = int(option[2:])
        return replace(self, size=(size["W"], size["H"]))

    def for_frames(self, count: int) -> Sandbox:
        """This sandbox for a run of ``count`` frames (its time limits scaled, see ``frames``)."""
        return replace(self, frames=max(1, int(count)))

    def run_limits(self) -> Limits:
        """The limits of one run of :attr:`frames` images."""
        wall = self.limits.wall_seconds
        wall = auto_wall_seconds(self.size[0] * self.size[1]) if wall is None else wall
        return Limits(wall * self.frames, self.limits.cpu_seconds * self.frames, self.limits.memory_mib)

    def _said(self, limit: str) -> str:
        """A time limit of the run as the messages say it: ``"2 s"``, or ``"20 s (2 s per frame x 10 frames)"``."""
        per = getattr(self.limits, limit)
        how = ""
        if per is None:  # the default wall-time limit
            per = auto_wall_seconds(self.size[0] * self.size[1])
            how = (
                f", the default for a {self.size[0]} x {self.size[1]} image: {AUTO_WALL_BASE_S:g} s + "
                f"{1000 * AUTO_WALL_PER_PIXEL_S:g} ms per pixel, at most {AUTO_WALL_MAX_S:g} s; "
                f"[scene.sandbox] wall_seconds sets it"
            )
        if self.frames == 1:
            return f"{per:g} s{how}"
        return f"{per * self.frames:g} s ({per:g} s per frame x {self.frames} frames{how})"

    def command(self, argv: list[str], scratch: Path) -> list[str]:
        """The full command of one run: prlimit, bwrap (when confining), POV-Ray with ``+L``."""
        executable, options = argv[0], argv[1:]
        library = [f"+L{folder}" for folder in self.read]
        command = prlimit_argv(shutil.which("prlimit") or "prlimit", self.run_limits())
        if self.confine:
            command += bwrap_argv(shutil.which("bwrap") or "bwrap", executable, self.read, scratch)
        else:  # the caller's environment, with the sandbox's additions
            command += [shutil.which("env") or "env", *(f"{name}={value}" for name, value in RUN_ENVIRONMENT.items())]
        return command + [executable, *library, *options]

    def run(
        self,
        argv: list[str],
        workdir: Path,
        scene: str,
        output: str,
        children: povray.Children,
        timeout: float | None = None,
    ) -> list[str]:
        """Run POV-Ray's ``argv`` (from :func:`render.povray.render_argv`) confined; returns ``argv``.

        ``scene`` and ``output`` are the names relative to ``workdir`` that ``argv`` uses. The
        wall-time limit is the smaller of ``timeout`` and the run's ``wall_seconds``. Crashes
        are run again, as every run is (:func:`render.povray.execute`).
        """
        return povray.execute(argv, workdir, scene, output, children, timeout, runner=self)

    # --- the Runner interface (render/povray.py) ---------------------------------------

    def wall_seconds(self, timeout: float | None) -> float:
        wall = self.run_limits().wall_seconds
        return wall if timeout is None else min(timeout, wall)

    @contextlib.contextmanager
    def session(self, argv: list[str], workdir: Path, scene: str) -> Iterator[tuple[Path, list[str]]]:
        """A fresh scratch folder in ``workdir`` with the run's inputs; removed afterwards, whatever happens."""
        workdir = Path(workdir).resolve()  # bwrap resolves relative binds against its own cwd, the scratch folder
        remove_stale(workdir)
        scratch = Path(tempfile.mkdtemp(prefix=f".sandbox-{os.getpid()}-", dir=workdir))
        try:
            for name in _inputs(workdir, scene):
                shutil.copyfile(workdir / name, scratch / name)
            yield scratch, self.command(argv, scratch)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)

    def crash_signal(self, returncode: int | None) -> int | None:
        signum = _signal(returncode)
        return signum if signum in povray.CRASH_SIGNALS else None

    def timed_out(self, wall: float, scene: Path, returncode: int, stderr: str, argv: list[str]) -> BaseException:
        said = f"{wall:g} s" if wall < self.run_limits().wall_seconds else self._said("wall_seconds")
        return SandboxLimitError(
            "wall_seconds",
            f"POV-Ray was stopped: the wall-time limit of {said} was hit",
            scene,
            returncode,
            povray.parse_messages(stderr),
            argv,
        )

    def failure(
        self, returncode: int, stderr: str, scene: Path, argv: list[str], wrote: bool
    ) -> povray.PovrayError | None:
        """The error of a failed run: a limit by name, else :class:`render.povray.PovrayError`."""
        own = tool_failure(returncode, stderr)
        if own is not None:
            return SandboxFailure(*own, scene, returncode, argv)
        messages = povray.parse_messages(stderr)
        signum = _signal(returncode)
        if signum == signal.SIGXCPU:
            return SandboxLimitError(
                "cpu_seconds",
                f"POV-Ray was stopped: the CPU-time limit of {self._said('cpu_seconds')} was hit",
                scene,
                returncode,
                messages,
                argv,
            )
        if signum == signal.SIGKILL:
            return SandboxLimitError(
                "cpu_seconds",
                f"POV-Ray was killed (SIGKILL): the CPU-time hard limit of "
                f"{self._said('cpu_seconds')} + 5 s was hit, or the system ran out of memory",
                scene,
                returncode,
                messages,
                argv,
            )
        if _OUT_OF_MEMORY.search(stderr):
            return SandboxLimitError(
                "memory_mib",
                f"POV-Ray failed: the memory limit of {self.limits.memory_mib} MiB was hit",
                scene,
                returncode,
                messages,
                argv,
            )
        if returncode != 0 or not wrote:
            started = povray.startup_error(scene, returncode, stderr, argv)
            if started is not None:
                return started
            opened = any(_CANNOT_OPEN.search(m.message) for m in messages)  # POV-Ray's error lines only
            messages = messages or povray.last_lines(stderr)
            if self.confine and opened:
                messages = [*messages, povray.PovrayMessage(None, None, self.refusal())]
            return povray.PovrayError(scene, returncode, messages, argv)
        return None

    def refusal(self) -> str:
        """What a run that could not open a file is told: the sandbox, the folders, ``include_paths``."""
        return (
            "the sandbox (render/sandbox.py) lets a scene read only its own folder and "
            f"[scene] include_paths ({', '.join(str(p) for p in self.read)}) and POV-Ray's own include "
            "folder, and write only its scratch folder: put the file the scene opens there, or add "
            'its folder to [scene] include_paths (docs/render.md, "What a scene may read")'
        )


#: POV-Ray 3.7's error lines for a file of the scene's it cannot open, which the sandbox's
#: confinement causes when the file is outside the folders it shows: ``Cannot open include
#: file x.inc.``, ``Cannot find file 'x.png', even after trying to append file type
#: extension.``, ``Cannot find image file.``, ``Cannot open user file x (read).`` (``#fopen``),
#: ``Cannot open font file.``, ``Fatal error in parser: Cannot open file.`` (measured). Matched
#: against the parsed error lines only: POV-Ray's warning on every run, ``povray: cannot open
#: the user configuration file ...`` (there is no ``povray.conf`` in the sandbox's ``HOME``),
#: is not one of them.
_CANNOT_OPEN = re.compile(r"\bCannot (?:open|find) (?:(?:include|user|image|font) )?file\b")


def _signal(returncode: int | None) -> int:
    """The signal that ended a sandboxed run: ``-returncode``, or ``returncode - 128`` as bwrap reports it; else 0."""
    if returncode is None:
        return 0
    return -returncode if returncode < 0 else returncode - 128 if returncode > 128 else 0


def _inputs(workdir: Path, scene: str) -> list[str]:
    """The run's input files in ``workdir``: ``scene`` and the plain names it ``#include``\\ s from there.

    Only the project's own files are in ``workdir`` (the driver ``scene.inc``, the ``.pov`` of a
    band or slit batch); a scene file of the user's is included by its absolute path and read,
    with what it includes, in place through the read-only binds of its folders, so no guard or
    computed name of the user's needs to be followed here. A literal name anywhere in a line
    is found, a guarded one too (:data:`_INCLUDE`).
    """
    names, pending = [], [scene]
    while pending:
        name = pending.pop()
        if name in names or not (workdir / name).is_file():
            continue
        names.append(name)
        pending += _INCLUDE.findall((workdir / name).read_text(errors="replace"))
    return names


#: Scenarios already warned of in this process that they render unconfined.
_WARNED_UNSAFE: set[str] = set()


def for_scene(scene: SceneSpec, source: str, executable: str, unsafe: bool = False) -> Sandbox | None:
    """The sandbox of ``scene`` (a ``scenes.SceneSpec``): None for a generated scene.

    A scene read from a file (``[scene] file``) gets a confining :class:`Sandbox`, or with
    ``unsafe`` one that does not confine. Raises :class:`SandboxUnavailable` (naming
    ``source``) when the machine cannot build the sandbox and ``unsafe`` is not set.
    """
    if scene.generator != external.GENERATOR:
        return None
    limits = Limits(**scene.params["sandbox"])
    read = external.read_folders(scene)
    if unsafe:
        if source not in _WARNED_UNSAFE:  # once per scenario and process, not per camera
            _WARNED_UNSAFE.add(source)
            logger.warning(
                "%s: rendering a POV-Ray scene the project did not write WITHOUT the sandbox (%s): "
                "it can read and write every file you can",
                source,
                UNSAFE_FLAG,
            )
        return Sandbox(read, limits, confine=False)
    reason = check_available(executable)
    if reason is not None:
        raise refusal(source, reason)
    check_links(read, executable, source)
    return Sandbox(read, limits)


def record(box: Sandbox | None) -> dict:
    """What the sidecar's ``render`` block records of the sandbox: ``{"sandbox": ...}``, or nothing."""
    if box is None:
        return {}
    return {
        "sandbox": {
            "confined": box.confine,
            "read": [str(p) for p in box.read],
            "wall_seconds": box.limits.wall_seconds,
            "cpu_seconds": box.limits.cpu_seconds,
            "memory_mib": box.limits.memory_mib,
        }
    }
