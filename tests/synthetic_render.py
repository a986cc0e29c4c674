"""A render without POV-Ray: sidecars and panoramas exactly as ``render`` writes them, with drawn pixels.

``write_synthetic_render(path, out)`` loads the scenario file, projects its features with
``pushbroom`` and paints them with :func:`validate.synthetic.draw_panorama` (antialiased discs
of the markers' colours, their apparent size, on a textured background), then writes
``out/<name>/cam{1,2}.png`` with render's metadata, the sidecars with
:func:`render.groundtruth.build_sidecar` and ``scene.pov``, so that ``render`` finds them up
to date and ``validate --no-render`` checks them. Reliability tests use it so that most cases
run in well under a second.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np


def write_synthetic_render(path, out, scenario=None) -> Path:
    """Write a complete synthetic render of scenario file ``path`` under ``out``; returns its folder."""
    import render
    import scenes
    from render import groundtruth, images, pipeline
    from validate.synthetic import draw_panorama

    path = Path(path)
    scenario = scenario or scenes.load_scenario(path)
    folder = render.scenario_folder(out, scenario)
    folder.mkdir(parents=True, exist_ok=True)
    scene_text = scenes.scene_text(scenario.scene)
    (folder / "scene.pov").write_text(scene_text)
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    settings = scenario.render
    n = pipeline.supersample_factor(settings.antialias, settings.supersample)
    bits = 16 if settings.antialias else 8
    features = scenario.scene.features
    for name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True):
        hidden = set(scenario.not_seen.get(name, ()))
        positions = np.array([f.position for f in features], dtype=np.float64)
        per_point = groundtruth.observations_of(camera, positions)
        discs = [
            (o["u"], o["v"], max(1.5, feature.marker.radius * camera.f / o["depth"]), feature.marker.rgb)
            for feature, observations in zip(features, per_point, strict=True)
            if feature.id not in hidden
            for o in observations
            if o["visible"]
        ]
        encoded = draw_panorama(camera.height, camera.width, discs, seed=1)
        pixels = np.round(encoded * 65535).astype(np.uint16)
        block = groundtruth.camera_block(camera, spec)
        image_path = folder / f"{name}.png"
        images.write_image(
            image_path,
            pixels,
            {
                "camera": name,
                "scenario": scenario.name,
                "intrinsics": block["intrinsics"],
                "trajectory_spec": spec.get("trajectory"),
                "column_poses": block["trajectory"]["column_poses"],
                "pose_fields": block["trajectory"]["pose_fields"],
            },
            bits=bits,
        )
        sidecar = groundtruth.build_sidecar(
            scenario={"name": scenario.name, "file": str(path), "sha256": sha, "width": scenario.width},
            camera_name=name,
            camera=camera,
            camera_spec=spec,
            features=features,
            image={
                "file": image_path.name,
                "format": "png",
                "bits": bits,
                "encoding": "sRGB",
                "width": camera.width,
                "height": camera.height,
            },
            render={
                "mode": settings.mode,
                "antialias": settings.antialias,
                "supersample": n,
                "samples_per_pixel": n * n,
                "povray_options": [],
                "seconds": 0.0,
            },
            povray={
                "version": "none (synthetic: validate.synthetic.draw_panorama)",
                "executable": "",
                "command_line": [],
                "working_directory": "",
            },
            scene_text=scene_text,
            scene_file="scene.pov",
            not_seen=sorted(hidden),
        )
        groundtruth.write_json(folder / f"{name}.json", sidecar)
    return folder
