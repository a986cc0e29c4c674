r"""Slit mode, the literal way: column ``k`` is one POV-Ray render of a 1 x H image.

Each slit is a ``perspective`` camera at the column's pose (CONVENTIONS.md): for rows
``i, j, k`` of ``cam_from_world`` and centre ``t``,

.. math::  location = t, \quad direction = k + \frac{(H - 1)/2 - p_v}{f} j, \quad
           up = -\frac{H}{f} j, \quad right = \frac{1}{f} i,

so that POV-Ray's pixel ``r`` (screen ``y = 0.5 - (r + 0.5) / H``) looks along
``f k + (r - p_v) j``: Eq. 2 with any ``p_v`` (the ``direction`` term shifts the image plane).
The 1-pixel width spans ``[-0.5, 0.5] / f`` along ``i``, which antialiasing sweeps.

POV-Ray spends ~0.64 s of wall time per run almost without CPU, and ~0.22 s per frame of an
animation, so the slits render as the frames of a few concurrent POV-Ray animations
(``render/slit_batches.py``, ``jobs`` runs at once). Every finished slit stays on disk as
``col<k>.png`` (renamed from its frame file as soon as that frame is whole), so an
interrupted render resumes and re-renders only what is missing; a manifest guards against
reusing slits of another scene or camera.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import threading
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import cli, files, machine
from pushbroom import PushbroomCamera

from . import povray, slit_batches, tempfiles
from .images import png_problem
from .progress import Progress
from .single_pass import box_average

logger = logging.getLogger(__package__)

#: Slit batches per usable core: a batch's POV-Ray spends most of its wall time waiting with
#: almost no CPU (~0.22 s per frame), so a few per core keep the cores busy; more only add CPU
#: (docs/render.md, "Slit batches": 8 per core measured fastest on 2 cores, 64 in all slower).
JOBS_PER_CORE = 8


def default_jobs() -> int:
    """Concurrent POV-Ray processes (slit batches) in slit mode: :data:`JOBS_PER_CORE` per usable core."""
    return JOBS_PER_CORE * machine.usable_cores()


#: :func:`default_jobs` of this process (16 on the 2-core CI machine).
DEFAULT_JOBS = default_jobs()


def slit_camera_vectors(cam_from_world: np.ndarray, centre: np.ndarray, f: float, p_v: float, height: int) -> dict:
    """POV-Ray ``perspective`` camera vectors of a slit; the one formula for every ``p_v``.

    Parameters
    ----------
    cam_from_world : (..., 3, 3)  rows ``i, j, k`` in world coordinates (Eq. 17)
    centre : (..., 3)             camera centre ``t``, metres, world frame
    f, p_v : float                focal length and principal point, pixels (Eq. 2)
    height : int                  detector pixels ``H``

    Returns
    -------
    dict of (..., 3) arrays ``location``, ``direction``, ``up``, ``right`` (world frame).
    """
    cam_from_world = np.asarray(cam_from_world, dtype=np.float64)
    i, j, k = cam_from_world[..., 0, :], cam_from_world[..., 1, :], cam_from_world[..., 2, :]
    shift = ((height - 1) / 2 - p_v) / f  # image-plane shift for p_v off the detector centre
    return {
        "location": np.asarray(centre, dtype=np.float64),
        "direction": k + shift * j,
        "up": -j * (height / f),
        "right": i / f,
    }


def slit_camera_sdl(vectors: dict) -> str:
    """One slit's ``camera { perspective ... }`` from :func:`slit_camera_vectors` of one pose."""
    return (
        "camera { perspective "
        + " ".join(f"{name} {povray.vec(vectors[name])}" for name in ("location", "direction", "up", "right"))
        + " }\n"
    )


def slits_scene_text(camera: PushbroomCamera) -> str:
    """The per-camera driver: the camera vectors of every column, chosen by ``Declare=K=<k>``."""
    cam_from_world, centre = camera.frames(np.arange(camera.width, dtype=np.float64))
    vectors = slit_camera_vectors(cam_from_world, centre, camera.f, camera.p_v, camera.height)
    lines = [
        "// Slit cameras of one pushbroom camera; render column k with Declare=K=k.",
        "#version 3.7;",
        '#include "scene.inc"',
    ]
    for name in ("location", "direction", "up", "right"):
        rows = ",\n  ".join(povray.vec(v) for v in vectors[name])
        lines.append(f"#declare Slit_{name} = array[{camera.width}] {{\n  {rows}\n}};")
    lines.append(
        "camera { perspective location Slit_location[K] direction Slit_direction[K]\n"
        f"         up Slit_up[K] right Slit_right[K] {povray.SCENE_FRAME_SDL} }}"
    )
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class SlitRun:
    """What a slit render did: the panorama ``(H, W, 3) uint16``, what it re-rendered, its POV-Ray runs (batches)."""

    image: np.ndarray
    rendered: tuple[int, ...]
    reused: int
    argv_example: list[str]
    batches: int = 0


def _manifest(scene_text: str, driver: str, options: tuple[str, ...], version: str) -> dict:
    digest = hashlib.sha256("\0".join([scene_text, driver, *options, version]).encode()).hexdigest()
    return {"format": "pushbroom-slits/1", "sha256": digest}


#: Names of finished slits (:func:`slit_name`).
_FINISHED = re.compile(r"col\d+\.png")


def slit_name(k: int) -> str:
    """The file of finished slit ``k``: ``col<k, 5 digits>.png``."""
    return f"col{k:05d}.png"


def render_slits(
    scene_text: str,
    camera: PushbroomCamera,
    workdir: Path,
    options: tuple[str, ...],
    executable: str,
    jobs: int = DEFAULT_JOBS,
    label: str = "slits",
    columns: Iterable[int] | None = None,
    supersample: int = 1,
    sandbox: povray.Runner | None = None,
    rerender: bool = False,
) -> SlitRun:
    """Render (or resume) every column of ``camera`` as a 1 x H slit under ``workdir``.

    Parameters
    ----------
    scene_text : POV-Ray SDL without a camera (``scenes.scene_text``)
    camera : the pushbroom camera (its trajectory gives the column poses)
    workdir : folder kept between runs: ``scene.inc``, ``slits.pov``, ``col<k>.png``
    options : POV-Ray quality options (:data:`render.povray.QUALITY_OPTIONS`)
    jobs : concurrent POV-Ray processes (slit batches), a whole number >= 1
    columns : optional subset of columns to render (all by default)
    supersample : ``n``; each slit renders ``n`` wide and ``n H`` high (same camera vectors,
        so the sub-pixels tile the slit's pixels) and the panorama averages each ``n x n``
        block in linear light (``options`` should then hold ``-A``)
    sandbox : the :class:`render.povray.Runner` of every run, a :class:`render.sandbox.Sandbox`
        for a scene the project did not write (batches and crash retries as for any scene)
    rerender : render every wanted slit again (``--force``); each new slit replaces the old
        one when it is done (nothing is deleted first)

    A finished slit that does not read back (empty, truncated, corrupt, the wrong size) is
    rendered again, with a line on stderr naming it; one that is damaged again raises OSError.

    Returns
    -------
    SlitRun with the stacked panorama (column ``k`` is slit ``k``, left to right).
    """
    n = int(supersample)  # jobs and supersample are checked at the public edge (render.pipeline)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    version = povray.povray_version(executable)
    driver = slits_scene_text(camera)
    manifest = _manifest(scene_text, driver, (*options, f"supersample={n}"), version)
    manifest_path = workdir / "manifest.json"
    if manifest_path.is_file():
        try:
            previous = json.loads(manifest_path.read_text())
        except (OSError, ValueError):
            previous = None
        if previous != manifest:  # another scene, camera or quality: finished slits are stale
            for stale in workdir.glob("col*.png"):
                if _FINISHED.fullmatch(stale.name):  # not a live writer's col<k>.part-<pid>.png
                    stale.unlink()
    for stale, pid in tempfiles.remove_stale(workdir):  # left by a killed run
        logger.info(f"{label}: removed stale temporary file {stale} (process {pid} is not running)")
    files.write_text(workdir / "scene.inc", scene_text)
    files.write_text(workdir / "slits.pov", driver)
    files.write_text(manifest_path, json.dumps(manifest, indent=1) + "\n")

    wanted = range(camera.width) if columns is None else sorted(set(int(c) for c in columns))
    missing = list(wanted) if rerender else [k for k in wanted if not (workdir / slit_name(k)).is_file()]
    reused = len(wanted) - len(missing)

    def slit_options(k: int) -> tuple[str, ...]:  # one render thread: the runs go concurrently
        return (*options, f"Declare=K={k}", "+WT1")

    example = povray.render_argv(executable, "slits.pov", slit_name(0), n, n * camera.height, slit_options(0))

    children = povray.Children()
    runner = sandbox or povray.PLAIN
    cam_from_world, centre = camera.frames(np.arange(camera.width, dtype=np.float64))
    vectors = slit_camera_vectors(cam_from_world, centre, camera.f, camera.p_v, camera.height)
    lock = threading.Lock()

    def finished_slit(k: int) -> None:  # from a batch's thread, as soon as slit k is on disk
        with lock:
            rendered.append(k)
            progress.step()

    def one_batch(index: int, batch: list[int]) -> list[int]:  # many slits per POV-Ray run (render/slit_batches.py)
        """A crashed batch (:data:`povray.CRASH_SIGNALS`, or POV-Ray's start-up race) is run again for its
        unfinished slits, up to :data:`povray.RETRIES` times, as :func:`povray.run` retries a single run."""
        done: list[int] = []
        for attempt in range(povray.RETRIES + 1):
            left = [k for k in batch if k not in done]
            try:
                done += slit_batches.render_batch(
                    executable,
                    workdir,
                    index,
                    left,
                    slit_batches.batch_driver_text(vectors, left),
                    n,
                    n * camera.height,
                    (*options, "+WT1"),
                    slit_name,
                    finished_slit,
                    children,
                    runner,
                )
                return done
            except povray.PovrayError as error:
                crashed = runner.crash_signal(error.returncode) is not None or isinstance(
                    error, povray.PovrayStartupError
                )
                if not crashed or attempt == povray.RETRIES:
                    raise
                done += [k for k in left if (workdir / slit_name(k)).is_file() and k in rendered]
                logger.warning(
                    f"{error.headline()}; running its {len(batch) - len(done)} unfinished slits again "
                    f"(retry {attempt + 1} of {povray.RETRIES})"
                )
        return done

    rendered = []
    batches = 0
    progress = None  # the current render_columns' bar, stepped by finished_slit

    def render_columns(ks, what: str) -> None:
        nonlocal progress, batches
        progress = Progress(len(ks), what)
        pool = ThreadPoolExecutor(max_workers=jobs)
        try:
            with cli.sigterm_interrupts():
                split = slit_batches.split_batches(ks, jobs)
                batches += len(split)
                pending = {pool.submit(one_batch, b, batch) for b, batch in enumerate(split)}
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        future.result()
        except BaseException as error:
            # Interrupt or failure: stop the running POV-Ray jobs now rather than wait for
            # them; finished slits stay, the partial ones of this process are removed.
            children.abandon(pool, workdir, "col")
            if not isinstance(error, KeyboardInterrupt):
                raise
            finished = sum((workdir / slit_name(k)).is_file() for k in wanted)
            raise cli.Interrupted(
                f"{label}: interrupted: {finished} of {len(wanted)} slits are done in {workdir}; "
                "run the same command again to resume (only the missing slits are rendered)",
                cli.signal_of(error),
            ) from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            progress.close()

    if missing:
        render_columns(missing, label)
    image = None
    if columns is None:
        image, damaged = _stack(workdir, camera.width, camera.height, n)
        if damaged:
            for k, why in damaged.items():
                logger.warning(
                    f"{label}: the finished slit {workdir / slit_name(k)} is damaged ({why}); rendering it again"
                )
            render_columns(sorted(damaged), f"{label} (damaged slits)")
            image, damaged = _stack(workdir, camera.width, camera.height, n)
            if damaged:
                k, why = next(iter(damaged.items()))
                raise OSError(f"{workdir / slit_name(k)}: POV-Ray wrote a damaged slit again ({why})")
    return SlitRun(image, tuple(sorted(rendered)), reused, example, batches)


def _slit_problem(path: Path, n: int, height: int) -> tuple[np.ndarray | None, str]:
    """Slit ``path`` as ``(n H, n, 3) uint16`` and ``""``, or ``(None, why)`` when it is damaged."""
    try:
        problem = png_problem(path.read_bytes())
        if problem is None:
            slit = povray.read_png16(path)
            if slit.shape != (n * height, n, 3):
                problem = f"expected a {n} x {n * height} slit, got {slit.shape[1]} x {slit.shape[0]}"
    except OSError as error:
        problem = str(error)
    return (None, problem) if problem else (slit, "")


def _stack(workdir: Path, width: int, height: int, n: int) -> tuple[np.ndarray, dict]:
    """The panorama of the slits on disk and ``{k: why}`` of the damaged ones (their columns stay unset)."""
    image = np.zeros((height, width, 3), dtype=np.uint16)
    damaged = {}
    for k in range(width):
        slit, why = _slit_problem(Path(workdir) / slit_name(k), n, height)
        if slit is None:
            damaged[k] = why
            continue
        image[:, k] = slit[:, 0] if n == 1 else box_average(slit, n)[:, 0]
    return image, damaged
