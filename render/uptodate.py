"""Whether a camera's render on disk is up to date: its sidecar against the one a render would write now.

:func:`planned_sidecars` builds, before rendering, the sidecar each camera's render writes
(the ground truth and every record but how the render went); a camera is up to date when its
sidecar on disk reads with the strict reader, has the planned sidecar's
:meth:`core.sidecar.Sidecar.content` in a known mode and names a whole image that is that
camera's (:func:`rendered_mode`, :func:`render.images.image_problem`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import scenes
from core.sidecar import ImageRecord, RenderRecord, ScenarioRef, SceneRecord, Sidecar, SidecarError

from . import images, modes, placement
from .adapters import Quality
from .folders import image_suffix, scenario_folder

#: The render modes (:data:`core.modes.NAMES`).
MODES = modes.NAMES


def _scenario_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def quality_of(scenario: scenes.Scenario, threads: int | None = None) -> Quality:
    """The :class:`Quality` of ``scenario``'s ``[render]`` table (``threads``: ``+WT<n>``, None: every core)."""
    settings = scenario.render
    return Quality(settings.antialias, settings.supersample, settings.sampling, settings.adaptive_threshold, threads)


def planned_sidecars(
    scenario: scenes.Scenario,
    scene_text: str | None = None,
    mode: str | None = None,
    quality: Quality | None = None,
    out: str | Path | None = None,
) -> dict[str, Sidecar]:
    """``{camera: Sidecar}``: the sidecar a render of each camera of ``scenario`` writes, before rendering.

    Everything but how the render went (``render`` holds ``quality.settings(mode)``, ``povray``
    is None): the ground truth (observations computed here), the scenario's and the scene's
    hashes, the camera record, the image record. Its :meth:`Sidecar.content` is what a render
    on disk is compared with; the render fills in the rest. By default the scene text, mode
    and quality are the scenario's own.
    """
    scenario = placement.place(scenario, out)  # ``out``: where a hue choice is kept (render.hue_choice)
    scene_text = scenes.scene_text(scenario.scene) if scene_text is None else scene_text
    quality = quality_of(scenario) if quality is None else quality
    path = Path(scenario.path)
    reference = ScenarioRef(name=scenario.name, file=str(path), sha256=_scenario_sha256(path), width=scenario.width)
    scene = SceneRecord.of(scene_text, "scene.pov")
    suffix = image_suffix(scenario)
    bits = 16 if suffix == "exr" or scenario.render.antialias else 8
    settings = RenderRecord.of(quality.settings(mode or scenario.render.mode))
    return {
        name: Sidecar.build(
            scenario=reference,
            camera_name=name,
            camera=camera,
            camera_spec=spec,
            features=scenario.scene.features,
            image=ImageRecord(
                file=f"{name}.{suffix}",
                format=suffix,
                width=camera.width,
                height=camera.height,
                bits=bits,
                encoding="linear half float" if suffix == "exr" else "sRGB",
            ),
            render=settings,
            povray=None,
            scene=scene,
            not_seen=scenario.not_seen.get(name, ()),
        )
        for name, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True)
    }


def rendered_mode(planned: Sidecar, path: Path) -> tuple[str | None, str]:
    """``(mode, "")`` of the finished render whose sidecar is ``path`` when it is ``planned``'s, else ``(None, why)``.

    Finished means what ``validate`` accepts, decided by the same reader: the sidecar reads
    with :meth:`core.sidecar.Sidecar.load` (strict), has ``planned``'s :meth:`Sidecar.content`
    in a known mode, names ``planned``'s image, and that image passes
    :func:`render.images.image_problem` (whole, undamaged, the recorded size, the same
    camera in its metadata).
    """
    path = Path(path)
    if not path.exists():
        return None, "not rendered yet"
    try:
        found = Sidecar.load(path)
    except SidecarError as error:
        return None, f"the sidecar cannot be used ({error})"
    mode = found.render.mode
    if mode not in MODES:
        return None, f"the sidecar {path} is of another mode ({mode!r})"
    content, on_disk = planned.content(), found.content()
    if on_disk != content:
        changed = [name for name in content if on_disk.get(name) != content[name]]
        return None, f"the {', '.join(changed)} changed since {path} was written"
    if found.image_record.file != planned.image_record.file:
        return None, f"the sidecar {path} names the image {found.image_record.file}, not {planned.image_record.file}"
    problem = images.image_problem(found)
    if problem is not None:
        return None, str(problem)
    return mode, ""


def camera_verdicts(out_dir: Path, planned: dict[str, Sidecar]) -> dict[str, tuple[str | None, str]]:
    """``{camera: rendered_mode(...)}``: each camera's render on disk against the sidecar it should have."""
    return {name: rendered_mode(sidecar, out_dir / f"{name}.json") for name, sidecar in planned.items()}


def stale_cameras(out: str | Path, scenario: scenes.Scenario) -> dict[str, str]:
    """``{camera: why}`` for each camera of ``scenario`` whose render in :func:`scenario_folder` is not up to date.

    Up to date is what :func:`render_scenario` skips (in either mode): used by
    ``validate --no-render`` to refuse a render made from another version of the scenario.
    """
    verdicts = camera_verdicts(scenario_folder(out, scenario), planned_sidecars(scenario, out=out))
    return {name: why for name, (found, why) in verdicts.items() if found is None}
