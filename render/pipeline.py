"""``render.main``: render scenarios into ``out/<scenario>/`` (panoramas + sidecars).

For each scenario and each camera (``cam1``, ``cam2``): render the panorama (single pass or
slits), write it with OpenImageIO (intrinsics and trajectory in the metadata), then write
the ground-truth sidecar; the sidecar comes last, so its presence marks a finished camera.
A camera is up to date, and skipped, when its sidecar reads with the strict reader
``validate`` uses (:func:`render.load_sidecar`), records the same content (scenario file
hash, scene hash, ground truth, intrinsics with the size, trajectory, quality) and its image
is whole and is that camera's (:func:`render.groundtruth.image_problem`). With ``mode=None``
a render in either mode is up to date; an explicit mode that differs from the one on disk
re-renders (``force`` always re-renders).
Before rendering, temporary files that killed runs left in the output folders are removed.
One process at a time works in ``out/<name>/`` (:mod:`render.locks`); a second one waits.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import groundtruth, images, locks, povray, sandbox, single_pass, slits, tempfiles
from ._checks import check_count

MODES = ("single-pass", "slits")


def _scenario_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _canonical(value):
    """``value`` as it reads back from JSON (tuples become lists, numpy scalars plain)."""
    return json.loads(json.dumps(value, sort_keys=True, default=float))


def supersample_factor(antialias: bool, supersample: int) -> int:
    """Sub-pixels per pixel side: ``supersample`` when antialiasing, else 1 (docs/render.md)."""
    return int(supersample) if antialias else 1


def _quality(antialias: bool, supersample, sampling: str = "uniform", threshold=None) -> dict:
    """The quality part of :func:`_content`; adaptive sampling adds its method and threshold."""
    quality = {"antialias": bool(antialias), "supersample": supersample}
    if antialias and sampling == "adaptive":
        quality.update(sampling="adaptive", adaptive_threshold=float(threshold))
    return quality


def _content(scenario_sha: str, scene_sha: str, camera, spec, antialias: bool, supersample: int,
             features=(), not_seen=(), sampling: str = "uniform", threshold: float | None = None) -> dict:
    """What makes a camera's render what it is, as its sidecar records it (mode aside).

    The ground truth (``features`` with their observations, ``not_seen``) is part of it, so a
    sidecar whose truth was changed after rendering is not up to date.
    """
    return _canonical({
        "scenario": scenario_sha, "scene": scene_sha,
        "features": groundtruth.features_block(camera, features), "not_seen": [int(i) for i in not_seen],
        "intrinsics": {"f": float(camera.f), "p_v": float(camera.p_v), "height": int(camera.height),
                       "width": int(camera.width)},
        "camera": spec, "quality": _quality(antialias, int(supersample), sampling, threshold),
    })


def recorded_content(truth: groundtruth.GroundTruth) -> tuple[str, dict]:
    """``(mode, content)`` a loaded sidecar records, comparable with :func:`_content`."""
    data = truth.data
    settings = data["render"]
    antialias = bool(settings["antialias"])
    # Sidecars from before supersampling (POV-Ray's own +AM2 antialiasing) have no
    # "supersample" field: stale when antialiased, equivalent when not.
    supersample = settings.get("supersample", None if antialias else 1)
    return settings["mode"], _canonical({
        "scenario": data["scenario"]["sha256"], "scene": data["scene"]["sha256"],
        "features": data["features"], "not_seen": data.get("not_seen", []),
        "intrinsics": data["camera"]["intrinsics"], "camera": data["camera"]["spec"],
        "quality": _quality(antialias, supersample, settings.get("sampling", "uniform"),
                            settings.get("adaptive_threshold")),
    })


def rendered_mode(sidecar: Path, image: Path, content: dict) -> tuple[str | None, str]:
    """``(mode, "")`` of the finished render on disk when it has this ``content``, else ``(None, why)``.

    Finished means what ``validate`` accepts, decided by the same reader: the sidecar reads
    with :func:`render.load_sidecar` (strict), records this content in a known mode, and its
    image passes :func:`render.groundtruth.image_problem` (whole, undamaged, the recorded
    size, the same camera in its metadata).
    """
    if not sidecar.exists():
        return None, "not rendered yet"
    try:
        truth = groundtruth.load_sidecar(sidecar)
    except groundtruth.SidecarError as error:
        return None, f"the sidecar cannot be used ({error})"
    mode, on_disk = recorded_content(truth)
    if mode not in MODES:
        return None, f"the sidecar {sidecar} is of another mode ({mode!r})"
    if on_disk != content:
        changed = [name for name in content if on_disk.get(name) != content[name]]
        return None, f"the {', '.join(changed)} changed since {sidecar} was written"
    if Path(truth.image) != Path(image):
        return None, f"the sidecar {sidecar} names the image {truth.image.name}, not {Path(image).name}"
    problem = groundtruth.image_problem(truth)
    if problem is not None:
        return None, str(problem)
    return mode, ""


def stale_cameras(path, out, scenario) -> dict:
    """``{camera: why}`` for each camera of ``scenario`` whose render in :func:`scenario_folder` is not up to date.

    Up to date is what :func:`render_scenario` skips (in either mode): used by
    ``validate --no-render`` to refuse a render made from another version of the scenario.
    """
    import scenes

    suffix = "exr" if scenario.render.image_format == "exr" else "png"
    verdicts = _verdicts(path, scenario_folder(out, scenario), scenario, scenes.scene_text(scenario.scene), suffix)
    return {cam_name: why for cam_name, (found, why) in verdicts.items() if found is None}


def _verdicts(path, out_dir: Path, scenario, scene_text: str, suffix: str) -> dict:
    """``{camera: rendered_mode(...)}``: each camera's render on disk against the content it should have."""
    settings = scenario.render
    scene_sha = groundtruth.sha256_text(scene_text)
    scenario_sha = _scenario_sha256(path)
    n = supersample_factor(settings.antialias, settings.supersample)
    verdicts = {}
    for cam_name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs):
        content = _content(scenario_sha, scene_sha, camera, spec, settings.antialias, n,
                           scenario.scene.features, scenario.not_seen.get(cam_name, ()),
                           settings.sampling, settings.adaptive_threshold)
        verdicts[cam_name] = rendered_mode(out_dir / f"{cam_name}.json", out_dir / f"{cam_name}.{suffix}", content)
    return verdicts


def remove_stale_temporaries(folders, stream) -> int:
    """Remove our temporary files left by dead processes in ``folders``; say so on ``stream``."""
    count = 0
    for folder in folders:
        for path, pid in tempfiles.remove_stale(folder):
            print(f"removed stale temporary file {path} (written by process {pid}, which is not running)",
                  file=stream)
            count += 1
    return count


def scenario_folder(out, scenario) -> Path:
    """Where ``scenario``'s renders go: ``out/<name>/`` at the file's own size, else ``out/<name>@<W>x<H>/``.

    ``W`` is the panorama width and ``H`` cam1's detector height of ``scenario`` (as
    ``scenes.load_scenario(path, width=W, height=H)`` made it; cam2 scales with cam1). A size
    override (validate's CI size, a quick look) therefore never replaces the full-size render.
    The file's own size is ``scenario.own_size``, which the loader records.
    """
    from scenes.scenario import name_problem

    problem = name_problem(str(scenario.name))
    if problem:  # the loader refuses such names; a Scenario built in code is checked here
        raise ValueError(f"scenario name: {problem}")
    size = int(scenario.width), int(scenario.cameras[0].height)
    own = scenario.own_size or size
    name = scenario.name if tuple(own) == size else f"{scenario.name}@{size[0]}x{size[1]}"
    return Path(out) / name


def render_camera(scene_text: str, camera, workdir: Path, *, mode: str, antialias: bool,
                  supersample: int = 3, executable: str,
                  jobs: int | None = None, band: int = single_pass.DEFAULT_BAND,
                  probe_cache: Path | None = None, label: str = "", box=None,
                  rerender: bool = False, sampling: str = "uniform",
                  adaptive_threshold: float = 0.02, threads: int | None = None) -> tuple[np.ndarray, dict]:
    """Render one camera's panorama ``(H, W, 3) uint16`` (sRGB) and describe how.

    ``workdir`` holds the slits (kept, for resuming) or the single-pass bands (this run's
    own scratch folder). ``box``: the :class:`render.sandbox.Sandbox` of a scene the project
    did not write (:func:`sandbox.for_scene`). ``rerender``: render every slit again
    (``--force``), replacing the finished ones as each new one is done.
    ``sampling="adaptive"`` (antialiasing only): single pass traces the ``n x n`` sub-pixels
    only where POV-Ray's method-1 test finds contrast (:mod:`render.adaptive`); slits trace
    every sub-pixel (a slit is one column: no neighbours in the panorama to decide from).
    ``threads``: render threads of each POV-Ray run (``+WT<n>``; None: POV-Ray's default, every core).
    """
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    jobs = check_count(jobs, "jobs", optional=True)
    band = check_count(band, "band")
    # Antialiasing: n x n sub-pixels of the slit's pixel, averaged in linear light, the same
    # rays in both modes. POV-Ray's own +AM2 is not used: in mesh_camera type 3 the samples
    # on a column boundary are shared by two columns' pixels and come from one of the two
    # poses (the first face in UV), which biased single-pass markers by up to 0.4 px.
    n = supersample_factor(antialias, supersample)
    options = povray.QUALITY_OPTIONS + ((f"+WT{check_count(threads, 'threads')}",) if threads is not None else ())
    settings = {"mode": mode, "antialias": bool(antialias), "supersample": n, "samples_per_pixel": n * n,
                "povray_options": list(options)}
    if sampling not in ("uniform", "adaptive"):
        raise ValueError(f"sampling: expected 'uniform' or 'adaptive', got {sampling!r}")
    adaptive = antialias and sampling == "adaptive" and n > 1
    if antialias:
        settings.update(antialias_method="supersample", sampling=sampling)
    if adaptive:
        settings.update(adaptive_threshold=float(adaptive_threshold))
    if mode == "slits":
        run = slits.render_slits(scene_text, camera, workdir, options, executable,
                                 jobs=jobs or slits.DEFAULT_JOBS, label=f"{label} slits", supersample=n,
                                 sandbox=box, rerender=rerender)
        settings.update(jobs=jobs or slits.DEFAULT_JOBS, slits_rendered=len(run.rendered), slits_reused=run.reused,
                        slit_folder=str(workdir))
        return run.image, {"settings": settings, "argv": run.argv_example}
    behaviour = single_pass.probe(executable, Path(workdir) / "probe", probe_cache)
    run = single_pass.render_single_pass(scene_text, camera, workdir, options, executable, behaviour,
                                         band=band, jobs=jobs or single_pass.DEFAULT_JOBS, label=f"{label} single-pass",
                                         supersample=n, sandbox=box,
                                         adaptive_threshold=adaptive_threshold if adaptive else None)
    settings.update(distribution_type=3, band_columns=int(band), bands=run.bands,
                    mesh_camera_behaviour={k: v for k, v in vars(behaviour).items()})
    if adaptive:
        from .adaptive import am1_options

        settings.update(antialias_method="adaptive", supersampled_fraction=round(run.supersampled, 5),
                        am1_povray_options=list(am1_options(adaptive_threshold, n)))
    return run.image, {"settings": settings, "argv": run.argv_example}


def render_scenario(path, out, mode: str | None = None, force: bool = False, jobs: int | None = None,
                    band: int = single_pass.DEFAULT_BAND, scenario=None, stream=None,
                    unsafe_no_sandbox: bool = False, dense: bool = True, threads: int | None = None) -> dict:
    """Render one scenario file into :func:`scenario_folder`; returns ``{camera name: sidecar path}``.

    ``out/<name>/`` at the file's own size, ``out/<name>@<W>x<H>/`` for a ``scenario``
    loaded with a size override.

    ``mode=None``: a finished render of the same content in either mode is kept, and missing
    cameras render in the mode of one that is kept (else the scenario's ``[render] mode``).
    An explicit ``mode`` keeps only renders in that mode. ``threads``: see :func:`render_camera`.

    A scene the project did not write (``[scene] file``) renders in the sandbox
    (render/sandbox.py), or is refused when this machine cannot build it, unless
    ``unsafe_no_sandbox`` (``--unsafe-no-sandbox``).

    ``dense``: then trace the dense ground truth and correspondences (``render.dense.update``,
    skipped when up to date).
    """
    import scenes

    stream = stream or sys.stdout
    path = Path(path)
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES} or None, got {mode!r}")
    jobs = check_count(jobs, "jobs", optional=True)
    band = check_count(band, "band")
    scenario = scenario or scenes.load_scenario(path)
    out_dir = scenario_folder(out, scenario)
    suffix = "exr" if scenario.render.image_format == "exr" else "png"
    tempfiles.prepare_folder(out_dir, ["scene.pov", *(f"{cam}.{ext}" for cam in scenario.CAMERA_NAMES
                                                      for ext in (suffix, "json"))])
    with locks.folder_lock(out_dir, stream):  # one process at a time in out/<name>/ (render/locks.py)
        return _render_locked(path, out, out_dir, scenario, suffix, mode, force, jobs, band, stream,
                              unsafe_no_sandbox, dense, threads)


def _render_locked(path: Path, out, out_dir: Path, scenario, suffix: str, mode, force: bool, jobs, band,
                   stream, unsafe_no_sandbox: bool, dense: bool, threads: int | None = None) -> dict:
    """:func:`render_scenario` once the folder is locked."""
    import scenes

    settings = scenario.render
    remove_stale_temporaries([Path(out), out_dir] + [out_dir / kind / name for kind in ("slits", "bands")
                                                     for name in scenario.CAMERA_NAMES], stream)
    for name in scenario.CAMERA_NAMES:
        for folder, pid in tempfiles.remove_stale_runs(out_dir / "bands" / name):
            print(f"removed the scratch folder {folder} of process {pid}, which is not running", file=stream)
    scene_text = scenes.scene_text(scenario.scene)
    scenario_sha = _scenario_sha256(path)
    bits = 16 if settings.antialias else 8
    on_disk, stale = {}, {}
    verdicts = {} if force else _verdicts(path, out_dir, scenario, scene_text, suffix)
    for cam_name, (found, why) in verdicts.items():
        if found is not None and (mode is None or found == mode):
            on_disk[cam_name] = found
        elif found is not None:
            stale[cam_name] = f"it was rendered in {found} mode, {mode} was asked"
        elif (out_dir / f"{cam_name}.json").exists():
            stale[cam_name] = why
    # Missing cameras render in the requested mode, else in the mode of a camera on disk.
    render_mode = mode or next(iter(on_disk.values()), None) or settings.mode
    written = {}
    executable, box = None, None
    for cam_name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs):
        image_path = out_dir / f"{cam_name}.{suffix}"
        sidecar_path = out_dir / f"{cam_name}.json"
        if cam_name in on_disk:
            print(f"{out_dir.name}/{cam_name}: up to date ({on_disk[cam_name]}), skipped "
                  f"({image_path}, {sidecar_path})", file=stream)
            written[cam_name] = sidecar_path
            continue
        if cam_name in stale:
            print(f"{out_dir.name}/{cam_name}: rendering again: {stale[cam_name]}", file=stream)
        executable = executable or povray.find_povray()
        box = box or sandbox.for_scene(scenario.scene, str(path), executable, unsafe=unsafe_no_sandbox)
        tempfiles.write_text(out_dir / "scene.pov", scene_text)
        if render_mode == "slits":
            workdir = out_dir / "slits" / cam_name  # kept between runs, for resuming
        else:
            workdir = tempfiles.run_folder(out_dir / "bands" / cam_name)  # this run's own scratch
        start = time.monotonic()
        pixels, how = render_camera(
            scene_text, camera, workdir, mode=render_mode, antialias=settings.antialias,
            supersample=settings.supersample, sampling=settings.sampling,
            adaptive_threshold=settings.adaptive_threshold,
            executable=executable, jobs=jobs, band=band, probe_cache=Path(out) / "povray-probe.json",
            label=f"{out_dir.name}/{cam_name}", box=box, rerender=force, threads=threads)
        seconds = time.monotonic() - start
        block = groundtruth.camera_block(camera, spec)
        metadata = {"camera": cam_name, "scenario": scenario.name, "intrinsics": block["intrinsics"],
                    "trajectory_spec": spec.get("trajectory") if spec else None,
                    "column_poses": block["trajectory"]["column_poses"],
                    "pose_fields": block["trajectory"]["pose_fields"]}
        images.write_image(image_path, pixels, metadata, bits=bits)
        sidecar = groundtruth.build_sidecar(
            scenario={"name": scenario.name, "file": str(path), "sha256": scenario_sha, "width": scenario.width},
            camera_name=cam_name, camera=camera, camera_spec=spec, features=scenario.scene.features,
            image={"file": image_path.name, "format": suffix, "bits": 16 if suffix == "exr" else bits,
                   "encoding": "linear half float" if suffix == "exr" else "sRGB",
                   "width": camera.width, "height": camera.height},
            render={**how["settings"], "seconds": round(seconds, 3), **sandbox.record(box)},
            povray={"version": povray.povray_version(executable), "executable": executable,
                    "command_line": how["argv"], "working_directory": str(workdir)},
            scene_text=scene_text, scene_file="scene.pov", not_seen=scenario.not_seen.get(cam_name, ()))
        groundtruth.write_json(sidecar_path, sidecar)
        if render_mode == "single-pass":  # only this run's own scratch files, then empty folders
            tempfiles.remove_run_folder(workdir)
            for folder in (workdir.parent, workdir.parent.parent):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only when empty
        print(f"{out_dir.name}/{cam_name}: rendered {camera.width} x {camera.height} ({render_mode}) in "
              f"{seconds:.1f} s -> {image_path}, {sidecar_path}", file=stream)
        written[cam_name] = sidecar_path
    if dense:
        from . import dense as dense_truth

        dense_truth.update(out_dir, scenario, scene_text, executable=executable, jobs=jobs, force=force,
                           stream=stream, unsafe_no_sandbox=unsafe_no_sandbox)
    return written


def main(scenarios, out, mode: str | None = None, force: bool = False, jobs: int | None = None,
         band: int = single_pass.DEFAULT_BAND, unsafe_no_sandbox: bool = False, dense: bool = True) -> dict:
    """Render every scenario file into ``out``; returns ``{scenario path: {camera: sidecar}}``."""
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES} or None, got {mode!r}")
    check_count(jobs, "jobs", optional=True)
    check_count(band, "band")
    if isinstance(scenarios, (str, Path)):
        raise ValueError(f"scenarios: expected a list of scenario files, got the single path {str(scenarios)!r}")
    import scenes

    loaded = scenes.load_scenarios(scenarios)  # every file checked (names distinct) before any work
    result = {}
    for path, scenario in zip(scenarios, loaded):
        result[str(path)] = render_scenario(path, out, mode=mode, force=force, jobs=jobs, band=band, scenario=scenario,
                                            unsafe_no_sandbox=unsafe_no_sandbox, dense=dense)
    return result
