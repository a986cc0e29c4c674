"""``render.main``: render scenarios into ``out/<scenario>/`` (panoramas + sidecars).

For each scenario and each camera (``cam1``, ``cam2``): render the panorama (single pass or
slits), write it with OpenImageIO (intrinsics and trajectory in the metadata), then write
the ground-truth sidecar; the sidecar comes last, so its presence marks a finished camera.
A camera is up to date, and skipped, when its sidecar and image exist and the sidecar
records the same scenario file hash, scene hash and mode (``force`` re-renders).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from . import groundtruth, images, povray, single_pass, slits

MODES = ("single-pass", "slits")


def _scenario_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _up_to_date(sidecar: Path, image: Path, scenario_sha: str, scene_sha: str, mode: str) -> bool:
    if not (sidecar.is_file() and image.is_file()):
        return False
    try:
        data = json.loads(sidecar.read_text())
        return (data.get("version") == groundtruth.VERSION and data["scenario"]["sha256"] == scenario_sha
                and data["scene"]["sha256"] == scene_sha and data["render"]["mode"] == mode)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def render_camera(scene_text: str, camera, workdir: Path, *, mode: str, antialias: bool,
                  antialias_threshold: float = 0.3, antialias_depth: int = 3, executable: str,
                  jobs: int | None = None, band: int = single_pass.DEFAULT_BAND,
                  probe_cache: Path | None = None, label: str = "") -> tuple[np.ndarray, dict]:
    """Render one camera's panorama ``(H, W, 3) uint16`` (sRGB) and describe how.

    ``workdir`` holds the slits (kept, for resuming) or the single-pass bands.
    """
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    options = povray.quality_options(antialias, antialias_threshold, antialias_depth)
    settings = {"mode": mode, "antialias": bool(antialias), "povray_options": list(options)}
    if antialias:
        settings.update(antialias_threshold=float(antialias_threshold), antialias_depth=int(antialias_depth),
                        antialias_method=2)
    if mode == "slits":
        run = slits.render_slits(scene_text, camera, workdir, options, executable,
                                 jobs=jobs or slits.DEFAULT_JOBS, label=f"{label} slits")
        settings.update(jobs=jobs or slits.DEFAULT_JOBS, slits_rendered=len(run.rendered), slits_reused=run.reused,
                        slit_folder=str(workdir))
        return run.image, {"settings": settings, "argv": run.argv_example}
    behaviour = single_pass.probe(executable, Path(workdir) / "probe", probe_cache)
    run = single_pass.render_single_pass(scene_text, camera, workdir, options, executable, behaviour,
                                         band=band, jobs=jobs or 2, label=f"{label} single-pass")
    settings.update(distribution_type=3, band_columns=int(band), bands=run.bands,
                    mesh_camera_behaviour={k: v for k, v in vars(behaviour).items()})
    return run.image, {"settings": settings, "argv": run.argv_example}


def render_scenario(path, out, mode: str | None = None, force: bool = False, jobs: int | None = None,
                    band: int = single_pass.DEFAULT_BAND, scenario=None, stream=None) -> dict:
    """Render one scenario file into ``out/<name>/``; returns ``{camera name: sidecar path}``."""
    import scenes

    stream = stream or sys.stdout
    path = Path(path)
    scenario = scenario or scenes.load_scenario(path)
    mode = mode or scenario.render.mode
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    settings = scenario.render
    out_dir = Path(out) / scenario.name
    out_dir.mkdir(parents=True, exist_ok=True)
    scene_text = scenes.scene_text(scenario.scene)
    scene_sha = groundtruth.sha256_text(scene_text)
    scenario_sha = _scenario_sha256(path)
    suffix = "exr" if settings.image_format == "exr" else "png"
    bits = 16 if settings.antialias else 8
    written = {}
    executable = None
    for cam_name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs):
        image_path = out_dir / f"{cam_name}.{suffix}"
        sidecar_path = out_dir / f"{cam_name}.json"
        if not force and _up_to_date(sidecar_path, image_path, scenario_sha, scene_sha, mode):
            print(f"{scenario.name}/{cam_name}: up to date, skipped ({image_path}, {sidecar_path})", file=stream)
            written[cam_name] = sidecar_path
            continue
        executable = executable or povray.find_povray()
        _write_scene(out_dir / "scene.pov", scene_text)
        workdir = out_dir / ("slits" if mode == "slits" else "bands") / cam_name
        if force and mode == "slits" and workdir.exists():
            shutil.rmtree(workdir)
        start = time.monotonic()
        pixels, how = render_camera(
            scene_text, camera, workdir, mode=mode, antialias=settings.antialias,
            antialias_threshold=settings.antialias_threshold, antialias_depth=settings.antialias_depth,
            executable=executable, jobs=jobs, band=band, probe_cache=Path(out) / "povray-probe.json",
            label=f"{scenario.name}/{cam_name}")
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
            render={**how["settings"], "seconds": round(seconds, 3)},
            povray={"version": povray.povray_version(executable), "executable": executable,
                    "command_line": how["argv"], "working_directory": str(workdir)},
            scene_text=scene_text, scene_file="scene.pov", not_seen=scenario.not_seen.get(cam_name, ()))
        groundtruth.write_json(sidecar_path, sidecar)
        if mode == "single-pass":
            shutil.rmtree(workdir, ignore_errors=True)
            if workdir.parent.is_dir() and not any(workdir.parent.iterdir()):
                workdir.parent.rmdir()
        print(f"{scenario.name}/{cam_name}: rendered {camera.width} x {camera.height} ({mode}) in "
              f"{seconds:.1f} s -> {image_path}, {sidecar_path}", file=stream)
        written[cam_name] = sidecar_path
    return written


def main(scenarios, out, mode: str | None = None, force: bool = False, jobs: int | None = None,
         band: int = single_pass.DEFAULT_BAND) -> dict:
    """Render every scenario file into ``out``; returns ``{scenario path: {camera: sidecar}}``."""
    result = {}
    for path in scenarios:
        result[str(path)] = render_scenario(path, out, mode=mode, force=force, jobs=jobs, band=band)
    return result


def _write_scene(path: Path, text: str) -> None:
    if path.is_file() and path.read_text() == text:
        return
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    temporary.replace(path)
