"""A render without POV-Ray: sidecars and panoramas exactly as ``render`` writes them, with drawn pixels.

``write_synthetic_render(path, out)`` loads the scenario file, projects its features with
``pushbroom`` and paints them with :func:`validate.synthetic.draw_panorama` (antialiased discs
of the markers' colours, their apparent size, on a textured background), then writes
``out/<name>/cam{1,2}.png`` with render's metadata, the sidecars with
:func:`render.pipeline.planned_sidecars` and ``scene.pov``, so that ``render`` finds them up
to date and ``validate --no-render`` checks them. Reliability tests use it so that most cases
run in well under a second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_synthetic_render(path, out, scenario=None) -> Path:
    """Write a complete synthetic render of scenario file ``path`` under ``out``; returns its folder."""
    from dataclasses import replace

    import render
    import scenes
    from core.sidecar import PovrayRecord, RenderRecord
    from render import images, pipeline
    from validate.synthetic import draw_panorama

    path = Path(path)
    scenario = scenario or scenes.load_scenario(path)
    folder = render.scenario_folder(out, scenario)
    folder.mkdir(parents=True, exist_ok=True)
    scene_text = scenes.scene_text(scenario.scene)
    (folder / "scene.pov").write_text(scene_text)
    settings = scenario.render
    quality = pipeline.quality_of(scenario)
    n = quality.n
    bits = 16 if settings.antialias else 8
    planned = pipeline.planned_sidecars(scenario, scene_text)
    for name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        hidden = set(scenario.not_seen.get(name, ()))
        discs = [
            (o.u, o.v, max(1.5, observed.marker.radius * camera.f / o.depth), observed.marker.rgb)
            for observed in planned[name].features
            if observed.id not in hidden
            for o in observed.visible
        ]
        encoded = draw_panorama(camera.height, camera.width, discs, seed=1)
        pixels = np.round(encoded * 65535).astype(np.uint16)
        sidecar = replace(
            planned[name],
            image_record=replace(
                planned[name].image_record, file=f"{name}.png", format="png", bits=bits, encoding="sRGB"
            ),
            render=RenderRecord.of(
                {
                    "mode": settings.mode,
                    "antialias": settings.antialias,
                    "supersample": n,
                    "samples_per_pixel": n * n,
                    "povray_options": [],
                    "seconds": 0.0,
                }
            ),
            povray=PovrayRecord(
                version="none (synthetic: validate.synthetic.draw_panorama)",
                executable="",
                command_line=[],
                working_directory="",
            ),
        )
        images.write_image(folder / f"{name}.png", pixels, images.metadata(sidecar), bits=bits)
        sidecar.save(folder / f"{name}.json")
    return folder
