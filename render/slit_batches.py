"""Many slits per POV-Ray process: one animation (``+KFI0 +KFF<m-1>``) renders a batch of columns.

A POV-Ray run waits about 0.64 s before and after its work (its front end polls), which
is what made one run per slit slow; frames of an animation wait about 0.22 s each
(measured, docs/render.md "Slit batches"). A batch's driver scene declares the camera
vectors of its own columns (:func:`render.slits.slit_camera_vectors`, the one formula) in
arrays indexed by ``frame_number``, so every frame is that column's ``perspective`` slit,
exactly the camera ``slits.pov`` gives it with ``Declare=K=<k>``.

Every frame is its own image file, ``batch<b>.part-<pid>-f<frame>.png``. A frame is finished
when the next frame's file exists or the run has ended successfully, and its PNG is whole
(it ends with the IEND chunk); it is then renamed to ``col<k>.png`` at once, so an
interrupted batch keeps every slit it finished, as one run per slit did.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from . import povray, tempfiles

#: How often a running batch looks for finished frames, seconds.
POLL = 0.1

_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def split_batches(columns: Iterable[int], count: int) -> list[list[int]]:
    """``columns`` in ``min(count, len)`` contiguous batches of near-equal size (none empty)."""
    columns = list(columns)
    count = max(1, min(int(count), len(columns)))
    return [chunk.tolist() for chunk in np.array_split(np.asarray(columns, dtype=int), count) if len(chunk)]


def batch_driver_text(vectors: dict, columns: Iterable[int]) -> str:
    """The driver scene of a batch: its columns' slit cameras, frame ``m`` = ``columns[m]``.

    ``vectors`` is :func:`render.slits.slit_camera_vectors` of every column ``(W, 3)`` arrays.
    """
    columns = [int(k) for k in columns]
    lines = [
        f"// Slits {columns[0]}..{columns[-1]} ({len(columns)} columns), frame m renders column Slit_column[m].",
        "#version 3.7;",
        '#include "scene.inc"',
        f"#declare Slit_column = array[{len(columns)}] {{{', '.join(map(str, columns))}}};",
    ]
    for name in ("location", "direction", "up", "right"):
        rows = ",\n  ".join(povray.vec(vectors[name][k]) for k in columns)
        lines.append(f"#declare Slit_{name} = array[{len(columns)}] {{\n  {rows}\n}};")
    lines.append("#declare M = frame_number;")
    lines.append(
        "camera { perspective location Slit_location[M] direction Slit_direction[M]\n"
        f"         up Slit_up[M] right Slit_right[M] {povray.SCENE_FRAME_SDL} }}"
    )
    return "\n".join(lines) + "\n"


def png_whole(path: Path) -> bool:
    """Whether ``path`` is a PNG that ends with its IEND chunk (written to the end)."""
    try:
        with open(path, "rb") as stream:
            head = stream.read(8)
            stream.seek(0, os.SEEK_END)
            if stream.tell() < 8 + len(_PNG_END):
                return False
            stream.seek(-len(_PNG_END), os.SEEK_END)
            return head == b"\x89PNG\r\n\x1a\n" and stream.read() == _PNG_END
    except OSError:
        return False


def render_batch(
    executable: str,
    workdir: Path,
    index: int,
    columns: Iterable[int],
    driver: str,
    width: int,
    height: int,
    options: tuple[str, ...],
    slit_name: Callable[[int], str],
    on_done: Callable[[int], None],
    children: povray.Children,
    runner: povray.Runner | None = None,
) -> list[int]:
    """Render ``columns`` as the frames of one POV-Ray animation in ``workdir``; returns them.

    ``driver`` is :func:`batch_driver_text` for these columns; each finished frame is renamed
    to ``slit_name(k)`` in ``workdir`` and reported with ``on_done(k)`` (from this thread) as
    soon as it is finished. ``runner``: how POV-Ray runs (:class:`render.povray.Runner`; a
    :class:`render.sandbox.Sandbox` for a scene the project did not write, whose frames are
    written in its scratch folder and whose time limits scale with the frames). On failure or
    interrupt the frames that finished stay, the unfinished ones are removed, and the error is
    raised (:class:`render.povray.PovrayError`, a sandbox's limit error, ``RunCancelled``).
    """
    workdir = Path(workdir)
    columns = [int(k) for k in columns]
    runner = (runner or povray.PLAIN).for_frames(len(columns))
    pid = os.getpid()
    scene = f".batch{index}.tmp-{pid}.pov"
    stem = f"batch{index}.part-{pid}-f"
    (workdir / scene).write_text(driver)
    if len(columns) > 1:  # POV-Ray appends the frame number to the name
        argv = povray.render_argv(
            executable, scene, f"{stem}.png", width, height, (*options, "+KFI0", f"+KFF{len(columns) - 1}")
        )
    else:  # one frame is not an animation (no number appended); frame_number is 0
        argv = povray.render_argv(executable, scene, f"{stem}0.png", width, height, options)
    done: list[int] = []
    digits = len(str(len(columns) - 1))  # POV-Ray pads the frame number to the last frame's digits
    try:
        with runner.session(argv, workdir, scene) as (folder, command):
            _run_frames(
                command,
                folder,
                workdir,
                columns,
                stem,
                digits,
                slit_name,
                on_done,
                children,
                runner,
                workdir / scene,
                argv,
                done,
            )
    except BaseException as error:
        for entry in os.scandir(workdir):  # this run's unfinished frames and their .pov-state files
            if entry.name.startswith(stem):
                Path(entry.path).unlink(missing_ok=True)
        if not isinstance(error, povray.PovrayError):  # a failed run keeps its driver for inspection
            (workdir / scene).unlink(missing_ok=True)
        raise
    (workdir / scene).unlink(missing_ok=True)
    return done


def _run_frames(
    command: list[str],
    folder: Path,
    workdir: Path,
    columns: list[int],
    stem: str,
    digits: int,
    slit_name,
    on_done,
    children: povray.Children,
    runner: povray.Runner,
    scene: Path,
    argv: list[str],
    done: list[int],
) -> None:
    """Run the animation ``command`` in ``folder``, moving each finished frame to ``workdir`` (appended to ``done``)."""
    result = {}

    def frame_path(frame: int) -> Path:
        return folder / f"{stem}{frame:0{digits}d}.png"

    def harvest(ended_ok: bool) -> None:  # frames finish in order: look only at the next ones
        while len(done) < len(columns):
            frame = len(done)
            path = frame_path(frame)
            finished = ended_ok or (frame + 1 < len(columns) and frame_path(frame + 1).exists())
            if not (finished and png_whole(path)):
                return
            k = columns[frame]
            target = workdir / slit_name(k)
            try:
                os.replace(path, target)
            except OSError as error:  # name the slit, not the frame's temporary name
                error.filename, error.filename2 = str(target), None
                raise tempfiles.OutputError(
                    f"{target}: is a folder (or not a regular file), where a slit is written; remove it, "
                    "or choose another --out"
                    if target.is_dir() or (target.exists() and not target.is_file())
                    else tempfiles.describe(error)
                ) from None
            done.append(k)
            on_done(k)

    wall = runner.wall_seconds(None)
    process = children.start(command, folder)
    deadline = None if wall is None else time.monotonic() + wall
    reader = threading.Thread(target=lambda: result.update(stderr=process.communicate()[1]), daemon=True)
    reader.start()
    try:
        while reader.is_alive():
            reader.join(POLL)
            harvest(False)
            if deadline is not None and time.monotonic() > deadline and reader.is_alive():
                process.kill()
                reader.join()
                raise runner.timed_out(wall, scene, process.returncode, result.get("stderr") or "", argv)
        if children.was_terminated(process):
            raise povray.RunCancelled("the render was interrupted; this run was stopped")
        harvest(process.returncode == 0)
        error = runner.failure(process.returncode, result.get("stderr") or "", scene, argv, len(done) == len(columns))
        if error is not None:
            raise error
    except BaseException:
        if process.poll() is None:
            process.kill()
        reader.join()
        for entry in os.scandir(folder):  # unfinished frames (a sandbox's scratch folder goes as a whole)
            if entry.name.startswith(stem):
                Path(entry.path).unlink(missing_ok=True)
        raise
    finally:
        children.finished(process)
