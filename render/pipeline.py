"""``render.main``: render scenarios into ``out/<scenario>/`` (panoramas + sidecars).

For each scenario and each camera (``cam1``, ``cam2``): render the panorama (single pass or
slits), write it with OpenImageIO (intrinsics and trajectory in the metadata), then write
the ground-truth sidecar; the sidecar comes last, so its presence marks a finished camera.
A camera is up to date, and skipped, when its sidecar reads with the strict reader
``validate`` uses (:meth:`core.sidecar.Sidecar.load`), has the content of the sidecar a
render would write now (:func:`planned_sidecars`, :meth:`core.sidecar.Sidecar.content`:
scenario file hash, scene hash, ground truth, intrinsics with the size, trajectory, quality)
and its image is whole and is that camera's (:func:`render.images.image_problem`). With ``mode=None``
a render in either mode is up to date; an explicit mode that differs from the one on disk
re-renders (``force`` always re-renders).
Before rendering, temporary files that killed runs left in the output folders are removed.
One process at a time works in ``out/<name>/`` (:mod:`render.locks`); a second one waits.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

import scenes
from core import files
from core.sidecar import PovrayRecord, RenderRecord, Sidecar
from pushbroom import PushbroomCamera
from pushbroom.checks import whole

from . import dense_stage, images, locks, modes, placement, povray, sandbox, tempfiles
from .adapters import CameraRender, Quality
from .folders import RenderedScenario, image_suffix, outputs, scenario_folder
from .options import DEFAULT_BAND, RenderOptions
from .uptodate import MODES, camera_verdicts, planned_sidecars, quality_of, rendered_mode, stale_cameras  # noqa: F401  (render.pipeline.rendered_mode)

logger = logging.getLogger(__package__)


def remove_stale_temporaries(folders: Iterable[Path]) -> int:
    """Remove our temporary files left by dead processes in ``folders``; say so (the ``render`` logger)."""
    count = 0
    for folder in folders:
        for path, pid in tempfiles.remove_stale(folder):
            logger.info(f"removed stale temporary file {path} (written by process {pid}, which is not running)")
            count += 1
    return count


@contextlib.contextmanager
def session(
    scenario: scenes.Scenario,
    out: str | Path,
    options: RenderOptions | None = None,
    *,
    render: bool = True,
) -> Iterator[RenderedScenario]:
    """Render what is missing of ``scenario`` (``render=True``), or only look at what is on disk; hold it meanwhile.

    Yields the :class:`RenderedScenario` while holding its folder's lock (:mod:`render.locks`),
    so no other process replaces a camera while the caller reads the files; a folder of
    renders that cannot be written (``render=False`` on a read-only copy) is read without it.
    ``render=False``: nothing is rendered; ``stale`` says which cameras whose files are all
    on disk are not up to date (what :func:`render_scenario` would render again), and a
    missing file is left for the reader to name. ``options``: as :func:`render_scenario`.
    """
    folder = scenario_folder(out, scenario)
    if render:
        tempfiles.prepare_folder(folder)
    writable = folder.is_dir() and os.access(folder, os.W_OK)
    with locks.folder_lock(folder) if writable else contextlib.nullcontext():
        if render:
            yield render_scenario(scenario, out, options)
            return
        found = outputs(out, scenario)
        if all(camera.sidecar.exists() for camera in found.cameras):
            found = replace(found, stale=stale_cameras(out, scenario))
        yield found


# --- the public edge: argument checks, once ---------------------------------------------


def render_camera(
    scene_text: str,
    camera: PushbroomCamera,
    workdir: Path,
    *,
    mode: str,
    quality: Quality,
    executable: str,
    options: RenderOptions | None = None,
    probe_cache: Path | None = None,
    label: str = "",
    box: povray.Runner | None = None,
) -> CameraRender:
    """Render one camera's panorama ``(H, W, 3) uint16`` (sRGB) with the adapter of ``mode``; says how.

    ``workdir`` holds the slits (kept, for resuming) or the single-pass bands (this run's
    own scratch folder). ``quality``: how it is sampled (:class:`render.adapters.Quality`;
    ``sampling="adaptive"``, antialiasing only: single pass traces the ``n x n`` sub-pixels
    only where POV-Ray's method-1 test finds contrast (:mod:`render.adaptive`); slits trace
    every sub-pixel, a slit being one column with no neighbours to decide from).
    ``options``: ``jobs`` and ``band``, and ``force`` renders every slit again, replacing
    the finished ones as each new one is done. ``box``: the :class:`render.sandbox.Sandbox`
    of a scene the project did not write (:func:`sandbox.for_scene`).

    Returns the :class:`render.adapters.CameraRender` (image, sidecar settings, example argv, counts).
    """
    options = options or RenderOptions()
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    if quality.sampling not in modes.SAMPLINGS:
        raise ValueError(f"sampling: expected one of {modes.SAMPLINGS}, got {quality.sampling!r}")
    quality = replace(
        quality,
        antialias=bool(quality.antialias),
        supersample=whole(quality.supersample, "supersample", 1),
        threads=whole(quality.threads, "threads", 1, optional=True),
    )
    adapter = modes.adapter_class(mode)(
        executable, jobs=options.jobs, band=options.band, probe_cache=probe_cache, runner=box
    )
    return adapter.render(scene_text, camera, Path(workdir), quality, label=label, rerender=options.force)


def settings_of(sidecar: Sidecar, options: RenderOptions | None = None) -> tuple[str, int | None, RenderOptions]:
    """How the camera of ``sidecar`` was rendered: ``(mode, band, options)`` to render it so again.

    ``band``: the single-pass band's columns (the sidecar's ``band_columns``), None in slits
    mode; ``options``: the caller's (or the defaults) with that band and ``force`` set.
    """
    mode = sidecar.render.mode
    band = sidecar.render.details.get("band_columns") if mode == "single-pass" else None
    band = int(band) if band else None
    return mode, band, RenderOptions.of(options or RenderOptions(), band=band or DEFAULT_BAND, force=True)


@contextlib.contextmanager
def rendered_again(
    sidecar: Sidecar,
    scene_text: str,
    scratch: str,
    *,
    quality: Quality,
    executable: str,
    options: RenderOptions,
    probe_cache: Path | None = None,
    label: str = "",
    box: povray.Runner | None = None,
) -> Iterator[tuple[CameraRender, Path]]:
    """Render the camera of ``sidecar`` again (``scene_text``, its mode; ``options`` of :func:`settings_of`).

    The render runs in a scratch run folder ``<sidecar's folder>/<scratch>/<camera>/run-<pid>/``
    (:func:`render.tempfiles.scratch_run_folder`: below a temporary folder when the folder is
    read-only), which is removed when the ``with`` block ends; yields ``(CameraRender, that
    folder)``, so that the caller can write there what it needs meanwhile. ``probe_cache``
    beside a read-only folder is not written (the run probes again).
    """
    if probe_cache is not None and not os.access(Path(probe_cache).parent, os.W_OK):
        probe_cache = None
    folder = Path(sidecar.path).parent
    with tempfiles.scratch_run_folder(folder, scratch, sidecar.camera_name) as workdir:
        result = render_camera(
            scene_text,
            sidecar.camera,
            workdir,
            mode=sidecar.render.mode,
            quality=quality,
            executable=executable,
            options=options,
            probe_cache=probe_cache,
            label=label,
            box=box,
        )
        yield result, workdir


def render_scenario(
    scenario: scenes.Scenario | str | Path, /, out: str | Path, options: RenderOptions | None = None, **overrides
) -> RenderedScenario:
    """Render one scenario into :func:`scenario_folder`; returns the :class:`RenderedScenario` (its paths).

    ``scenario``: a loaded ``scenes.Scenario`` (its ``path`` is the file hashed into the
    sidecars), or the path of a scenario file to load. ``out/<name>/`` at the file's own size,
    ``out/<name>@<W>x<H>/`` for a scenario loaded with a size override.

    ``options``: :class:`render.options.RenderOptions`; ``overrides`` set its fields by name
    (``mode="slits"``, ``dense=False``, ...). ``mode=None``: a finished render of the same
    content in either mode is kept, and missing cameras render in the mode of one that is
    kept (else the scenario's ``[render] mode``); an explicit ``mode`` keeps only renders in
    that mode. A scene the project did not write (``[scene] file``) renders in the sandbox
    (render/sandbox.py), or is refused when this machine cannot build it, unless
    ``unsafe_no_sandbox`` (``--unsafe-no-sandbox``). ``dense``: then trace the dense ground
    truth and correspondences (``render.dense_stage.update``, skipped when up to date).

    Messages go to the ``render`` logger (stderr from the command line).
    """
    options = RenderOptions.of(options, **overrides)
    loaded = scenario if isinstance(scenario, scenes.Scenario) else scenes.load_scenario(Path(scenario))
    return _render_one(loaded, out, options)


def _render_one(scenario: scenes.Scenario, out, options: RenderOptions) -> RenderedScenario:
    """:func:`render_scenario` with its options made; a scene file's automatic features are placed first.

    The folder's lock is taken before the placement and the hue choice, which write
    ``hues.json`` there (#22: it was written before, beside another process's render).
    """
    out_dir = scenario_folder(out, scenario)
    suffix = image_suffix(scenario)
    tempfiles.prepare_folder(
        out_dir, ["scene.pov", *(f"{cam}.{ext}" for cam in scenario.CAMERA_NAMES for ext in (suffix, "json"))]
    )
    with locks.folder_lock(out_dir):  # one process at a time in out/<name>/ (render/locks.py)
        scenario = placement.place(scenario, out, unsafe=options.unsafe_no_sandbox, jobs=options.jobs)
        return _render_locked(scenario, out, out_dir, options)


def _render_locked(scenario: scenes.Scenario, out, out_dir: Path, options: RenderOptions) -> RenderedScenario:
    """:func:`render_scenario` once the folder is locked."""
    path = Path(scenario.path)
    settings = scenario.render
    remove_stale_temporaries(
        [Path(out), out_dir] + [out_dir / kind / name for kind in ("slits", "bands") for name in scenario.CAMERA_NAMES]
    )
    for name in scenario.CAMERA_NAMES:
        for folder, pid in tempfiles.remove_stale_runs(out_dir / "bands" / name):
            logger.info(f"removed the scratch folder {folder} of process {pid}, which is not running")
    scene_text = scenes.scene_text(scenario.scene)
    mode, force = options.mode, options.force
    quality = quality_of(scenario, options.threads)
    planned = planned_sidecars(scenario, scene_text, settings.mode, quality)
    on_disk, stale = {}, {}
    verdicts = {} if force else camera_verdicts(out_dir, planned)
    for cam_name, (found, why) in verdicts.items():
        if found is not None and (mode is None or found == mode):
            on_disk[cam_name] = found
        elif found is not None:
            stale[cam_name] = f"it was rendered in {found} mode, {mode} was asked"
        elif (out_dir / f"{cam_name}.json").exists():
            stale[cam_name] = why
    # Missing cameras render in the requested mode, else in the mode of a camera on disk.
    render_mode = mode or next(iter(on_disk.values()), None) or settings.mode
    rendered = []
    executable, box, adapter = None, None, None
    for cam_name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        image_path = out_dir / planned[cam_name].image_record.file
        sidecar_path = out_dir / f"{cam_name}.json"
        if cam_name in on_disk:
            logger.info(
                f"{out_dir.name}/{cam_name}: up to date ({on_disk[cam_name]}), skipped ({image_path}, {sidecar_path})"
            )
            continue
        if cam_name in stale:
            logger.info(f"{out_dir.name}/{cam_name}: rendering again: {stale[cam_name]}")
        if adapter is None:
            executable = povray.find_povray()
            box = sandbox.for_scene(scenario.scene, str(path), executable, unsafe=options.unsafe_no_sandbox)
            warn_if_paths_cross_the_scene(scenario, scene_text, executable, box)
            adapter = modes.adapter_class(render_mode)(
                executable,
                jobs=options.jobs,
                band=options.band,
                probe_cache=Path(out) / "povray-probe.json",
                runner=box,
            )
        files.write_text(out_dir / "scene.pov", scene_text)
        workdir = adapter.workdir(out_dir, cam_name)
        start = time.monotonic()
        result = adapter.render(
            scene_text, camera, workdir, quality, label=f"{out_dir.name}/{cam_name}", rerender=force
        )
        seconds = time.monotonic() - start
        sidecar = replace(
            planned[cam_name],
            render=RenderRecord.of({**result.settings, "seconds": round(seconds, 3), **sandbox.record(box)}),
            povray=PovrayRecord(
                version=povray.povray_version(executable),
                executable=executable,
                command_line=result.argv,
                working_directory=str(workdir),
            ),
        )
        images.write_image(image_path, result.image, images.metadata(sidecar), bits=16 if settings.antialias else 8)
        sidecar.save(sidecar_path)  # last: a sidecar on disk means its image is finished
        adapter.finish(workdir)
        logger.info(
            f"{out_dir.name}/{cam_name}: rendered {camera.width} x {camera.height} ({render_mode}) in "
            f"{seconds:.1f} s -> {image_path}, {sidecar_path}"
        )
        rendered.append(cam_name)
    if options.dense:
        dense_stage.update(out_dir, scenario, scene_text, options, executable=executable)
        from . import view_mask  # it renders through this module

        if view_mask.applies(scenario.scene):  # a scene file's: beside its dense truth (render/view_mask.py)
            for cam_name in scenario.CAMERA_NAMES:
                view_mask.view_mask(
                    Sidecar.load(out_dir / f"{cam_name}.json"),
                    scenario.scene,
                    executable=executable,
                    probe_cache=Path(out) / "povray-probe.json",
                    options=options,
                )
    return outputs(out, scenario, rendered=rendered)


#: Points along each camera's path at which its centre is taken (the path between them: straight).
PATH_SAMPLES = 65


def path_centres(scenario: scenes.Scenario) -> tuple[np.ndarray, list[tuple[str, np.ndarray]], np.ndarray | None]:
    """``(centres, where, own)`` that :func:`path_insides` and ``render.external_paths`` test.

    ``centres``: ``(C * PATH_SAMPLES, 3)`` world metres, each camera's centre at the columns
    ``u`` of ``where`` (``[(camera name, u (PATH_SAMPLES,))]``, in the cameras' order); ``own``:
    ``(3,)`` world metres, the scene file's own camera (its literal ``location``), or None.
    """
    centres, where = [], []
    for name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        u = np.linspace(-0.5, camera.width - 0.5, PATH_SAMPLES)
        centres.append(camera.frames(u)[1])
        where.append((name, u))
    location = scenario.scene.params["camera"].get("location")
    own = None
    if location is not None:
        own = scenes.external.SceneFrame.of(scenario.scene.params).to_world(np.asarray(location, dtype=np.float64))
    return np.concatenate(centres), where, own


def path_spans(flags: np.ndarray, where, parts):
    """``(camera name, part, "a to b, ...", whole)`` for each camera and part with a flagged centre.

    ``flags``: ``(C * PATH_SAMPLES, M)`` bool, rows as :func:`path_centres`' centres, column ``m``
    part ``parts[m]``; the spans are the columns of runs of flagged centres, ``whole`` when all are.
    """
    for c, (name, u) in enumerate(where):
        rows = flags[c * PATH_SAMPLES : (c + 1) * PATH_SAMPLES]
        for m, part in enumerate(parts):
            at = np.flatnonzero(rows[:, m])
            if at.size == 0:
                continue
            runs = np.split(at, np.flatnonzero(np.diff(at) > 1) + 1)
            yield name, part, ", ".join(f"{u[r[0]]:.1f} to {u[r[-1]]:.1f}" for r in runs), at.size == PATH_SAMPLES


def path_crossings(scenario: scenes.Scenario, scene_text: str, executable: str, box=None) -> list[str]:
    """Where each camera's centre passes through a surface of a scene file's objects, as lines (#22).

    The centres ``t(u)`` at :data:`PATH_SAMPLES` times over the panorama's columns, joined by
    straight steps, each step traced on ``Pushbroom_scene`` (``render.dense_trace.trace_rays``,
    in the scene's sandbox): a hit within the step is a crossing. Empty for a generated scene or
    a scene file without dense truth (nothing to trace).
    """
    from .dense import has_object_table
    from .dense_trace import trace_rays

    if scenario.scene.generator != scenes.external.GENERATOR or not has_object_table(scene_text):
        return []
    starts, steps, where = [], [], []
    for name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        u = np.linspace(-0.5, camera.width - 0.5, PATH_SAMPLES)
        _, centre = camera.frames(u)
        starts.append(centre[:-1])
        steps.append(np.diff(centre, axis=0))
        where += [(name, float(a), float(b)) for a, b in zip(u[:-1], u[1:], strict=True)]
    starts, steps = np.concatenate(starts), np.concatenate(steps)
    hits = trace_rays(scene_text, starts, steps, executable=executable, box=box)
    lines = []
    for (name, a, b), start, step, hit in zip(where, starts, steps, hits, strict=True):
        if hit[0] == 1 and np.linalg.norm(hit[1:4] - start) <= np.linalg.norm(step):  # a surface at its end counts
            point = ", ".join(f"{c:.3f}" for c in hit[1:4])
            lines.append(f"{name}: between columns {a:.1f} and {b:.1f} its centre passes a surface at ({point}) m")
    return lines


def path_insides(scenario: scenes.Scenario, scene_text: str, executable: str, box=None, counts=None) -> list[str]:
    """Where each camera's centre is inside one of a scene file's objects, as lines (#22).

    The centres of :func:`path_crossings` (:data:`PATH_SAMPLES` per camera), each tested against
    every part of the scene (``render.dense_trace.SurfaceCounts.inside``: the part's surfaces
    counted along six rays, leaving minus entering, positive along all six): a path wholly inside a
    closed object crosses no surface, which :func:`path_crossings` cannot see. An open surface (a
    floor plane, a disc) encloses nothing. A part that holds the scene's own camera too (its
    literal ``location``: a sky sphere, a room the author looks from inside) is left out: the
    scene is meant to be seen from inside it.
    Each line names the part and the columns whose centres are inside it. Empty for a generated
    scene or a scene file without dense truth. ``counts``: ``render.external_paths.path_counts``'
    (the one parse this and ``paths_behind`` read; run here when not given).
    """
    from .external_paths import path_counts

    counts = path_counts(scenario, scene_text, executable, box) if counts is None else counts
    if counts is None:
        return []
    table = counts.table
    inside = counts.counts.inside
    if counts.own is not None:
        inside = inside[:-1] & ~inside[-1]  # not the parts the scene's own camera is in
    lines = []
    for name, part, spans, all_of_it in path_spans(inside, counts.where, counts.parts):
        what = f"{table[part].identifier} ({table[part].description})"
        lines.append(f"{name}: its centre is inside {what} at columns {spans}{' (the whole path)' * all_of_it}")
    return lines


def warn_if_paths_cross_the_scene(scenario: scenes.Scenario, scene_text: str, executable: str, box=None) -> None:
    """Log a warning naming each place where a camera's path passes through the scene (:func:`path_crossings`),
    runs inside an object (:func:`path_insides`) or behind an unbounded open surface, below a floor plane
    (``render.external_paths.paths_behind``).

    Only a warning: when its trace fails (a scene whose trace parse POV-Ray or the sandbox stops),
    that is said and the render goes on (its own run, or the dense trace's, reports the scene).
    """
    from core.cli import one_line

    from .dense import DenseError
    from .external_paths import path_counts, paths_behind

    try:
        crossings = path_crossings(scenario, scene_text, executable, box)
        counts = path_counts(scenario, scene_text, executable, box)  # one parse for the next two
        insides = path_insides(scenario, scene_text, executable, box, counts)
        behind = paths_behind(scenario, scene_text, executable, box, counts)
    except (povray.PovrayError, DenseError) as error:
        logger.warning(f"{scenario.name}: the paths through the scene could not be traced: {one_line(str(error))}")
        return
    if crossings:
        logger.warning(
            f"{scenario.name}: the trajectory passes through the scene's geometry (the camera is inside an object "
            f"for part of the sweep: what it sees there is the object's inside): "
            + "; ".join(crossings[:6])
            + (f"; and {len(crossings) - 6} more" if len(crossings) > 6 else "")
        )
    if insides:
        logger.warning(
            f"{scenario.name}: the trajectory runs inside the scene's geometry (what the camera sees there is "
            "the object's inside): "
            + "; ".join(insides[:6])
            + (f"; and {len(insides) - 6} more" if len(insides) > 6 else "")
        )
    for line in behind:  # each names the scenario file and the camera's field (render/external_paths.py)
        logger.warning(line)


def main(
    scenarios: Sequence[str | Path],
    out: str | Path,
    options: RenderOptions | None = None,
    *,
    width: int | None = None,
    height: int | None = None,
    **overrides,
) -> dict[str, RenderedScenario]:
    """Render every scenario file into ``out``; returns ``{scenario path: RenderedScenario}``.

    ``options``, ``overrides``: as :func:`render_scenario`. ``width``, ``height``: the
    scenarios' size override (columns; camera 1's rows, camera 2 scaled alike), as
    :func:`scenes.load_scenario` takes it.
    """
    options = RenderOptions.of(options, **overrides)
    if isinstance(scenarios, (str, Path)):
        raise ValueError(f"scenarios: expected a list of scenario files, got the single path {str(scenarios)!r}")
    # every file checked (names distinct) before any work
    loaded = scenes.load_scenarios(scenarios, width=width, height=height, out=out)
    return {str(path): _render_one(scenario, out, options) for path, scenario in zip(scenarios, loaded, strict=True)}
