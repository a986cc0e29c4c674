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

import hashlib
import json
import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import scenes
from core.sidecar import Sidecar
from pushbroom import PushbroomCamera
from pushbroom._checks import whole
from scenes.scenario import name_problem

from . import dense as dense_truth
from . import groundtruth, images, locks, modes, povray, sandbox, single_pass, tempfiles
from .adapters import CameraRender, Quality

logger = logging.getLogger(__package__)

#: The render modes (:data:`render.modes.NAMES`, the one registry).
MODES = modes.NAMES


def _scenario_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _canonical(value):
    """``value`` as it reads back from JSON (tuples become lists, numpy scalars plain)."""
    return json.loads(json.dumps(value, sort_keys=True, default=float))


def supersample_factor(antialias: bool, supersample: int) -> int:
    """Sub-pixels per pixel side: ``supersample`` when antialiasing, else 1 (docs/render.md, :attr:`Quality.n`)."""
    return Quality(antialias, supersample).n


def _quality(antialias: bool, supersample, sampling: str = "uniform", threshold=None) -> dict:
    """The quality part of :func:`_content`; adaptive sampling adds its method and threshold."""
    quality = {"antialias": bool(antialias), "supersample": supersample}
    if antialias and sampling == "adaptive":
        quality.update(sampling="adaptive", adaptive_threshold=float(threshold))
    return quality


def _content(
    scenario_sha: str,
    scene_sha: str,
    camera,
    spec,
    antialias: bool,
    supersample: int,
    features=(),
    not_seen=(),
    sampling: str = "uniform",
    threshold: float | None = None,
) -> dict:
    """What makes a camera's render what it is, as its sidecar records it (mode aside).

    The ground truth (``features`` with their observations, ``not_seen``) is part of it, so a
    sidecar whose truth was changed after rendering is not up to date.
    """
    return _canonical(
        {
            "scenario": scenario_sha,
            "scene": scene_sha,
            "features": groundtruth.features_block(camera, features),
            "not_seen": [int(i) for i in not_seen],
            "intrinsics": {
                "f": float(camera.f),
                "p_v": float(camera.p_v),
                "height": int(camera.height),
                "width": int(camera.width),
            },
            "camera": spec,
            "quality": _quality(antialias, int(supersample), sampling, threshold),
        }
    )


def recorded_content(truth: groundtruth.GroundTruth) -> tuple[str, dict]:
    """``(mode, content)`` a loaded sidecar records, comparable with :func:`_content`."""
    data = truth.data
    settings = data["render"]
    antialias = bool(settings["antialias"])
    # Sidecars from before supersampling (POV-Ray's own +AM2 antialiasing) have no
    # "supersample" field: stale when antialiased, equivalent when not.
    supersample = settings.get("supersample", None if antialias else 1)
    return settings["mode"], _canonical(
        {
            "scenario": data["scenario"]["sha256"],
            "scene": data["scene"]["sha256"],
            "features": data["features"],
            "not_seen": data.get("not_seen", []),
            "intrinsics": data["camera"]["intrinsics"],
            "camera": data["camera"]["spec"],
            "quality": _quality(
                antialias, supersample, settings.get("sampling", "uniform"), settings.get("adaptive_threshold")
            ),
        }
    )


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


def stale_cameras(path: str | Path, out: str | Path, scenario: scenes.Scenario) -> dict[str, str]:
    """``{camera: why}`` for each camera of ``scenario`` whose render in :func:`scenario_folder` is not up to date.

    Up to date is what :func:`render_scenario` skips (in either mode): used by
    ``validate --no-render`` to refuse a render made from another version of the scenario.
    ``path`` is the scenario file (``scenario.path``).
    """
    verdicts = _verdicts(
        path, scenario_folder(out, scenario), scenario, scenes.scene_text(scenario.scene), _suffix(scenario)
    )
    return {cam_name: why for cam_name, (found, why) in verdicts.items() if found is None}


def _suffix(scenario) -> str:
    """The panoramas' file suffix: ``exr`` or ``png`` (``[render] image_format``)."""
    return "exr" if scenario.render.image_format == "exr" else "png"


def _verdicts(path, out_dir: Path, scenario, scene_text: str, suffix: str) -> dict:
    """``{camera: rendered_mode(...)}``: each camera's render on disk against the content it should have."""
    settings = scenario.render
    scene_sha = groundtruth.sha256_text(scene_text)
    scenario_sha = _scenario_sha256(path)
    n = supersample_factor(settings.antialias, settings.supersample)
    verdicts = {}
    for cam_name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True):
        content = _content(
            scenario_sha,
            scene_sha,
            camera,
            spec,
            settings.antialias,
            n,
            scenario.scene.features,
            scenario.not_seen.get(cam_name, ()),
            settings.sampling,
            settings.adaptive_threshold,
        )
        verdicts[cam_name] = rendered_mode(out_dir / f"{cam_name}.json", out_dir / f"{cam_name}.{suffix}", content)
    return verdicts


def remove_stale_temporaries(folders: Iterable[Path]) -> int:
    """Remove our temporary files left by dead processes in ``folders``; say so (the ``render`` logger)."""
    count = 0
    for folder in folders:
        for path, pid in tempfiles.remove_stale(folder):
            logger.info(f"removed stale temporary file {path} (written by process {pid}, which is not running)")
            count += 1
    return count


def scenario_folder(out: str | Path, scenario: scenes.Scenario) -> Path:
    """Where ``scenario``'s renders go: ``out/<name>/`` at the file's own size, else ``out/<name>@<W>x<H>/``.

    ``W`` is the panorama width and ``H`` cam1's detector height of ``scenario`` (as
    ``scenes.load_scenario(path, width=W, height=H)`` made it; cam2 scales with cam1). A size
    override (validate's CI size, a quick look) therefore never replaces the full-size render.
    The file's own size is ``scenario.own_size``, which the loader records.
    """
    problem = name_problem(str(scenario.name))
    if problem:  # the loader refuses such names; a Scenario built in code is checked here
        raise ValueError(f"scenario name: {problem}")
    size = int(scenario.width), int(scenario.cameras[0].height)
    own = scenario.own_size or size
    name = scenario.name if tuple(own) == size else f"{scenario.name}@{size[0]}x{size[1]}"
    return Path(out) / name


# --- what a render hands on -------------------------------------------------------------


@dataclass(frozen=True)
class RenderedCamera:
    """One camera's files in its scenario folder.

    Attributes
    ----------
    name : str        ``cam1`` or ``cam2``
    image : Path      the panorama (``<name>.png`` or ``.exr``)
    sidecar : Path    the ground-truth sidecar ``<name>.json`` (:func:`render.load_sidecar`)
    rendered : bool   whether this call rendered it (False: it was up to date, or :func:`outputs`)
    """

    name: str
    image: Path
    sidecar: Path
    rendered: bool = False

    def exists(self) -> bool:
        """Whether both files are on disk (finished; :func:`stale_cameras` says whether up to date)."""
        return self.image.is_file() and self.sidecar.is_file()


@dataclass(frozen=True)
class RenderedScenario:
    """What :func:`render_scenario` produced, or :func:`outputs` finds on disk: the paths the next stage reads.

    Attributes
    ----------
    name : str                           the scenario's name
    folder : Path                        :func:`scenario_folder` (``out/<name>`` or ``out/<name>@WxH``)
    cameras : tuple of RenderedCamera    ``cam1``, ``cam2``, in order
    dense : tuple of Path                the dense ground-truth files on disk (``render.dense``:
                                         ``<cam>.dense.npz``, ``.dense.exr``, ``<cam>_to_<other>.npz``)
    """

    name: str
    folder: Path
    cameras: tuple[RenderedCamera, ...]
    dense: tuple[Path, ...] = ()

    def camera(self, name: str) -> RenderedCamera:
        """The camera called ``name``; KeyError naming the cameras when there is none."""
        for camera in self.cameras:
            if camera.name == name:
                return camera
        raise KeyError(f"{self.folder}: no camera {name!r}; the cameras are {[c.name for c in self.cameras]}")

    @property
    def sidecars(self) -> tuple[Path, ...]:
        """The sidecars of :attr:`cameras`, in order (what ``validate.load_pair`` reads)."""
        return tuple(camera.sidecar for camera in self.cameras)


def outputs(out: str | Path, scenario: scenes.Scenario, *, rendered: Iterable[str] = ()) -> RenderedScenario:
    """The :class:`RenderedScenario` of ``scenario`` in ``out`` as it is on disk, without rendering.

    Every camera is listed with the paths it has (:meth:`RenderedCamera.exists` says whether
    they are there); ``dense`` holds the dense files that exist. ``rendered``: names of the
    cameras to mark as rendered by this call (:func:`render_scenario` uses it).
    """
    folder = scenario_folder(out, scenario)
    suffix = _suffix(scenario)
    names = tuple(scenario.CAMERA_NAMES)
    cameras = tuple(
        RenderedCamera(name, folder / f"{name}.{suffix}", folder / f"{name}.json", name in rendered) for name in names
    )
    others = {names[0]: names[1], names[1]: names[0]}
    found = [folder / file for name in names for file in dense_truth.file_names(name, others[name]).values()]
    return RenderedScenario(str(scenario.name), folder, cameras, tuple(p for p in found if p.is_file()))


# --- the public edge: argument checks, once ---------------------------------------------


def check_arguments(
    mode: str | None = None,
    jobs: int | None = None,
    band: int = single_pass.DEFAULT_BAND,
    threads: int | None = None,
    *,
    mode_optional: bool = True,
) -> tuple:
    """``(mode, jobs, band, threads)`` checked (ValueError naming the parameter); the one place render checks them."""
    if not (mode is None and mode_optional) and mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}{' or None' if mode_optional else ''}, got {mode!r}")
    return (
        mode,
        whole(jobs, "jobs", 1, optional=True),
        whole(band, "band", 1),
        whole(threads, "threads", 1, optional=True),
    )


def render_camera(
    scene_text: str,
    camera: PushbroomCamera,
    workdir: Path,
    *,
    mode: str,
    antialias: bool,
    supersample: int = 3,
    executable: str,
    jobs: int | None = None,
    band: int = single_pass.DEFAULT_BAND,
    probe_cache: Path | None = None,
    label: str = "",
    box: povray.Runner | None = None,
    rerender: bool = False,
    sampling: str = "uniform",
    adaptive_threshold: float = 0.02,
    threads: int | None = None,
) -> CameraRender:
    """Render one camera's panorama ``(H, W, 3) uint16`` (sRGB) with the adapter of ``mode``; says how.

    ``workdir`` holds the slits (kept, for resuming) or the single-pass bands (this run's
    own scratch folder). ``box``: the :class:`render.sandbox.Sandbox` of a scene the project
    did not write (:func:`sandbox.for_scene`). ``rerender``: render every slit again
    (``--force``), replacing the finished ones as each new one is done.
    ``sampling="adaptive"`` (antialiasing only): single pass traces the ``n x n`` sub-pixels
    only where POV-Ray's method-1 test finds contrast (:mod:`render.adaptive`); slits trace
    every sub-pixel (a slit is one column: no neighbours in the panorama to decide from).
    ``threads``: render threads of each POV-Ray run (``+WT<n>``; None: POV-Ray's default, every core).

    Returns the :class:`render.adapters.CameraRender` (image, sidecar settings, example argv, counts).
    """
    mode, jobs, band, threads = check_arguments(mode, jobs, band, threads, mode_optional=False)
    if sampling not in modes.SAMPLINGS:
        raise ValueError(f"sampling: expected one of {modes.SAMPLINGS}, got {sampling!r}")
    quality = Quality(bool(antialias), whole(supersample, "supersample", 1), sampling, adaptive_threshold, threads)
    adapter = modes.adapter_class(mode)(executable, jobs=jobs, band=band, probe_cache=probe_cache, runner=box)
    return adapter.render(scene_text, camera, Path(workdir), quality, label=label, rerender=rerender)


def render_scenario(
    scenario: scenes.Scenario | str | Path,
    /,
    out: str | Path,
    mode: str | None = None,
    force: bool = False,
    jobs: int | None = None,
    band: int = single_pass.DEFAULT_BAND,
    *,
    unsafe_no_sandbox: bool = False,
    dense: bool = True,
    threads: int | None = None,
) -> RenderedScenario:
    """Render one scenario into :func:`scenario_folder`; returns the :class:`RenderedScenario` (its paths).

    ``scenario``: a loaded ``scenes.Scenario`` (its ``path`` is the file hashed into the
    sidecars), or the path of a scenario file to load. ``out/<name>/`` at the file's own size,
    ``out/<name>@<W>x<H>/`` for a scenario loaded with a size override.

    ``mode=None``: a finished render of the same content in either mode is kept, and missing
    cameras render in the mode of one that is kept (else the scenario's ``[render] mode``).
    An explicit ``mode`` keeps only renders in that mode. ``threads``: see :func:`render_camera`.

    A scene the project did not write (``[scene] file``) renders in the sandbox
    (render/sandbox.py), or is refused when this machine cannot build it, unless
    ``unsafe_no_sandbox`` (``--unsafe-no-sandbox``).

    ``dense``: then trace the dense ground truth and correspondences (``render.dense.update``,
    skipped when up to date).

    Messages go to the ``render`` logger (stderr from the command line).
    """
    mode, jobs, band, threads = check_arguments(mode, jobs, band, threads)
    loaded = scenario if isinstance(scenario, scenes.Scenario) else scenes.load_scenario(Path(scenario))
    return _render_one(loaded, out, mode, force, jobs, band, unsafe_no_sandbox, dense, threads)


def _render_one(
    scenario: scenes.Scenario, out, mode, force: bool, jobs, band, unsafe_no_sandbox: bool, dense: bool, threads
) -> RenderedScenario:
    """:func:`render_scenario` with its arguments checked."""
    out_dir = scenario_folder(out, scenario)
    suffix = _suffix(scenario)
    tempfiles.prepare_folder(
        out_dir, ["scene.pov", *(f"{cam}.{ext}" for cam in scenario.CAMERA_NAMES for ext in (suffix, "json"))]
    )
    with locks.folder_lock(out_dir):  # one process at a time in out/<name>/ (render/locks.py)
        return _render_locked(
            scenario, out, out_dir, suffix, mode, force, jobs, band, unsafe_no_sandbox, dense, threads
        )


def _render_locked(
    scenario: scenes.Scenario,
    out,
    out_dir: Path,
    suffix: str,
    mode,
    force: bool,
    jobs,
    band,
    unsafe_no_sandbox: bool,
    dense: bool,
    threads: int | None = None,
) -> RenderedScenario:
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
    quality = Quality(settings.antialias, settings.supersample, settings.sampling, settings.adaptive_threshold, threads)
    rendered = []
    executable, box, adapter = None, None, None
    for cam_name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True):
        image_path = out_dir / f"{cam_name}.{suffix}"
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
            box = sandbox.for_scene(scenario.scene, str(path), executable, unsafe=unsafe_no_sandbox)
            adapter = modes.adapter_class(render_mode)(
                executable, jobs=jobs, band=band, probe_cache=Path(out) / "povray-probe.json", runner=box
            )
        tempfiles.write_text(out_dir / "scene.pov", scene_text)
        workdir = adapter.workdir(out_dir, cam_name)
        start = time.monotonic()
        result = adapter.render(
            scene_text, camera, workdir, quality, label=f"{out_dir.name}/{cam_name}", rerender=force
        )
        seconds = time.monotonic() - start
        sidecar = Sidecar.build(
            scenario={"name": scenario.name, "file": str(path), "sha256": scenario_sha, "width": scenario.width},
            camera_name=cam_name,
            camera=camera,
            camera_spec=spec,
            features=scenario.scene.features,
            image={
                "file": image_path.name,
                "format": suffix,
                "bits": 16 if suffix == "exr" else bits,
                "encoding": "linear half float" if suffix == "exr" else "sRGB",
                "width": camera.width,
                "height": camera.height,
            },
            render={**result.settings, "seconds": round(seconds, 3), **sandbox.record(box)},
            povray={
                "version": povray.povray_version(executable),
                "executable": executable,
                "command_line": result.argv,
                "working_directory": str(workdir),
            },
            scene_text=scene_text,
            scene_file="scene.pov",
            not_seen=scenario.not_seen.get(cam_name, ()),
        )
        block = sidecar.camera_record.block  # the image's metadata repeats the sidecar's camera record
        metadata = {
            "camera": cam_name,
            "scenario": scenario.name,
            "intrinsics": block["intrinsics"],
            "trajectory_spec": spec.get("trajectory") if spec else None,
            "column_poses": block["trajectory"]["column_poses"],
            "pose_fields": block["trajectory"]["pose_fields"],
        }
        images.write_image(image_path, result.image, metadata, bits=bits)
        sidecar.save(sidecar_path)  # last: a sidecar on disk means its image is finished
        adapter.finish(workdir)
        logger.info(
            f"{out_dir.name}/{cam_name}: rendered {camera.width} x {camera.height} ({render_mode}) in "
            f"{seconds:.1f} s -> {image_path}, {sidecar_path}"
        )
        rendered.append(cam_name)
    if dense:
        dense_truth.update(
            out_dir,
            scenario,
            scene_text,
            executable=executable,
            jobs=jobs,
            force=force,
            unsafe_no_sandbox=unsafe_no_sandbox,
        )
    return outputs(out, scenario, rendered=rendered)


def main(
    scenarios: Sequence[str | Path],
    out: str | Path,
    mode: str | None = None,
    force: bool = False,
    jobs: int | None = None,
    band: int = single_pass.DEFAULT_BAND,
    unsafe_no_sandbox: bool = False,
    dense: bool = True,
    threads: int | None = None,
) -> dict[str, RenderedScenario]:
    """Render every scenario file into ``out``; returns ``{scenario path: RenderedScenario}``."""
    mode, jobs, band, threads = check_arguments(mode, jobs, band, threads)
    if isinstance(scenarios, (str, Path)):
        raise ValueError(f"scenarios: expected a list of scenario files, got the single path {str(scenarios)!r}")
    loaded = scenes.load_scenarios(scenarios, out=out)  # every file checked (names distinct) before any work
    return {
        str(path): _render_one(scenario, out, mode, force, jobs, band, unsafe_no_sandbox, dense, threads)
        for path, scenario in zip(scenarios, loaded, strict=True)
    }
