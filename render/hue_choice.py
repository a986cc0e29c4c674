"""Marker hues chosen from the scene's own colours (``[scene] hues = "auto"``, #22 part 4).

A scene file's saturated colours (gold chess pieces, wood grain, a red ball) look like markers
to detection, which finds markers by hue (``validate/detect.py``). With ``hues = "auto"``, before
the first render of such a scenario, :func:`apply` renders each camera once **without markers**,
small (the file's own cameras scaled to at most :data:`PROBE_WIDTH` columns, the scenario's
mode and sampling, in the scene's sandbox), counts per degree of hue the pixels that
detection could take as a marker's seed (``scenes.hues.candidate_histogram``: detection's
own saturation and value thresholds) and gives the features that name no ``hue`` the palette
hues that collide with the fewest of them and lie farthest apart (``scenes.hues.choose``).
A feature's own ``hue`` is always kept (and its collisions are logged).

**A named hue** that the probe finds in the scene's colours is warned about, naming the
scenario file, the feature's ``hue`` field, the feature, the count and the palette hues clear
of the scene; it is not refused. The count is a forecast, not a finding: the probe is small, the
reach is detection's tolerance plus :data:`scenes.hues.MARGIN_DEG`, and a few such pixels need
not make a blob detection keeps; the user named that hue on purpose; and where it does collide,
``validate`` fails ``unexpected_detections`` and its report names each stray blob, its place,
the colour and a hue that would not collide. Two features naming one hue are refused when the
scenario is loaded (``scenes.external``: the field and both features named): that collision is
certain.

**Reproducible.** The probe's histogram depends only on the marker-free scene text, the probe
cameras, the sampling, the render mode, POV-Ray's version and detection's seed thresholds (its
key, :func:`probe_key`); the choice, made from the histogram each time, on the histogram, the
named hues and how many features name none: the same scenario gives the same hues in every
run (POV-Ray is deterministic), at every ``--width`` (the probe is made from the file's own
size). The hues are the features' marker colours, so the sidecars and ``scene.pov`` record
them, and ``validate`` detects those. The histogram is kept in ``out/<name>/hues.json`` with
its key, and with the last choice made from it (for the reader): a second run reads it
instead of rendering (a damaged or other-keyed file is rendered again), so naming a hue or
adding a feature chooses again without a render; a process keeps its answers in memory too.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

import numpy as np

import scenes
from core import files
from core.features import Marker
from core.fields import Table
from scenes import external
from scenes.hues import MARGIN_DEG, SEED_MIN_SATURATION, SEED_MIN_VALUE, candidate_histogram, choose, collisions
from scenes.markers import HUE_ORDER, PALETTE

from . import povray, sandbox
from .uptodate import quality_of

logger = logging.getLogger(__package__)

#: Columns of the marker-free probe render, at most (the file's own width when smaller).
PROBE_WIDTH = 160
FORMAT = "pushbroom-hue-choice"
VERSION = 1
#: The kept choice, in the scenario's folder.
FILE_NAME = "hues.json"

#: Probes made (or read) in this process: probe key -> histogram ``(360,)``.
_PROBED: dict[str, np.ndarray] = {}
#: Choices made in this process: (probe key, features to colour, named hues) -> HueChoice as a dict.
_CHOSEN: dict[tuple, dict] = {}


def applies(scene: scenes.SceneSpec) -> bool:
    """Whether ``scene``'s features still wait for their hues (a scene file with ``hues = "auto"``)."""
    return scene.generator == external.GENERATOR and scene.params.get("hue_choice") == external.AUTO_HUES


def probe_cameras(scenario: scenes.Scenario):
    """The probe's cameras: the file's own, scaled to at most :data:`PROBE_WIDTH` columns (heights alike)."""
    width, height = tuple(scenario.own_size or (scenario.width, scenario.cameras[0].height))
    if width <= PROBE_WIDTH:
        small = scenario if (scenario.width, scenario.cameras[0].height) == (width, height) else None
        small = small or scenes.load_scenario(scenario.path)
    else:
        small = scenes.load_scenario(
            scenario.path, width=PROBE_WIDTH, height=max(2, round(height * PROBE_WIDTH / width))
        )
    return small.cameras


def _marker_free_text(scene: scenes.SceneSpec) -> str:
    return external.scene_text(replace(scene, features=()), lambda feature: "")


def probe_key(text: str, cameras, mode: str, quality, version: str) -> str:
    """What the probe's histogram depends on (module docstring), as a SHA-256."""
    digest = hashlib.sha256()
    head = [FORMAT, VERSION, mode, repr(quality.settings(mode)), version, SEED_MIN_SATURATION, SEED_MIN_VALUE]
    digest.update(json.dumps(head).encode() + b"\0" + text.encode() + b"\0")
    for camera in cameras:
        cam_from_world, centre = camera.frames(np.arange(camera.width, dtype=np.float64))
        digest.update(np.ascontiguousarray(cam_from_world).tobytes() + np.ascontiguousarray(centre).tobytes())
        digest.update(np.array([camera.f, camera.p_v, camera.height], dtype=np.float64).tobytes())
    return digest.hexdigest()


def _read(path: Path, key: str) -> tuple[np.ndarray, dict] | None:
    """``(histogram (360,) int64, {"features", "choice"} as kept)`` when ``path`` holds ``key``'s probe, else None."""
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise TypeError("not a JSON object")
        if data.get("format") != FORMAT or data.get("version") != VERSION or data.get("key") != key:
            return None
        histogram = data["histogram"]
        if not (
            isinstance(histogram, list)
            and len(histogram) == 360
            and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in histogram)
        ):
            raise ValueError("histogram: expected 360 counts >= 0")
        return np.asarray(histogram, dtype=np.int64), {"features": data.get("features"), "choice": data.get("choice")}
    except (OSError, ValueError, KeyError, TypeError) as error:
        if path.exists():
            logger.warning(f"{path}: the kept hue probe cannot be read ({error}); it is rendered again")
        return None


def probe(
    scenario: scenes.Scenario, executable: str, unsafe: bool = False, jobs: int | None = None
) -> tuple[np.ndarray, float]:
    """``(histogram (360,), seconds)``: the seed candidates of marker-free renders of the probe cameras.

    ``unsafe``: without the sandbox (``--unsafe-no-sandbox``, :func:`render.sandbox.for_scene`);
    ``jobs``: concurrent POV-Ray processes of each render (``--jobs``; None: the mode's default).
    """
    from .options import RenderOptions
    from .pipeline import render_camera

    text = _marker_free_text(scenario.scene)
    box = sandbox.for_scene(scenario.scene, str(scenario.path), executable, unsafe=unsafe)
    images = []
    start = time.monotonic()
    workdir = Path(tempfile.mkdtemp(prefix="pushbroom-hues-"))
    try:
        for name, camera in zip(scenario.CAMERA_NAMES, probe_cameras(scenario), strict=True):
            result = render_camera(
                text,
                camera,
                workdir / name,
                mode=scenario.render.mode,
                quality=quality_of(scenario),
                executable=executable,
                options=RenderOptions(jobs=jobs),
                label=f"{scenario.name}/{name} hue probe",
                box=box,
            )
            images.append(np.asarray(result.image, dtype=np.float64) / np.iinfo(result.image.dtype).max)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return candidate_histogram(images), time.monotonic() - start


def apply(
    scenario: scenes.Scenario, folder: Path | None = None, unsafe: bool = False, jobs: int | None = None
) -> scenes.Scenario:
    """``scenario`` with the hues of its features chosen (itself when it asks for none: module docstring).

    ``folder``: the scenario's output folder, where the choice is kept (None: only in memory;
    the caller holds its lock, :mod:`render.locks`); ``unsafe``: the probe runs without the
    sandbox (``--unsafe-no-sandbox``); ``jobs``: the probe renders' processes (``--jobs``).
    The returned scene's ``params["hue_choice"]`` is ``"chosen"`` and ``params["hue_probe"]``
    holds the choice (``scenes.hues.HueChoice.as_dict`` and the ids of the features it coloured).
    """
    scene = scenario.scene
    if not applies(scene) or not scene.features:
        return scenario
    named_ids = set(scene.params.get("named_hues") or ())
    named = [f.marker.hue for f in scene.features if f.id in named_ids]
    free = [f for f in scene.features if f.id not in named_ids]
    if not free:  # every feature names its hue: nothing to choose, nothing to render
        params = {**scene.params, "hue_choice": "chosen", "hue_probe": None}
        return replace(scenario, scene=replace(scene, params=MappingProxyType(params)))
    executable = povray.find_povray()
    cameras = probe_cameras(scenario)
    key = probe_key(
        _marker_free_text(scene),
        cameras,
        scenario.render.mode,
        quality_of(scenario),
        povray.povray_version(executable),
    )
    path = Path(folder) / FILE_NAME if folder is not None else None
    kept = _read(path, key) if path is not None else None
    if key not in _PROBED and kept is not None:
        _PROBED[key] = kept[0]
    if key not in _PROBED:
        try:
            counts, seconds = probe(scenario, executable, unsafe, jobs)
        except sandbox.SandboxUnavailable as error:
            Table({}, str(scenario.path), "scene").fail("hues", f"cannot render the scene to choose the hues: {error}")
        _PROBED[key] = counts
        logger.info(
            f"{scenario.name}: marker-free renders ({cameras[0].width} x {cameras[0].height}, "
            f"{int(counts.sum())} saturated pixels, {seconds:.1f} s)"
        )
    counts = _PROBED[key]
    chosen_for = (key, len(free), tuple(named))
    if chosen_for not in _CHOSEN:
        choice = choose(counts, len(free), named).as_dict()
        _CHOSEN[chosen_for] = choice
        logger.info(
            f"{scenario.name}: hues chosen from the scene's colours: "
            + ", ".join(f"feature {f.id} {h:g}" for f, h in zip(free, choice["hues"], strict=True))
            + f" (collisions {choice['collisions']}, tolerance {choice['tolerance_deg']:g} deg)"
        )
        within = choice["tolerance_deg"] + MARGIN_DEG
        clear = [h for h in HUE_ORDER if h not in named + choice["hues"] and not collisions(counts, h, within)]
        for (index, feature), hits in zip(
            [(n, f) for n, f in enumerate(scene.features) if f.id in named_ids], choice["named_collisions"], strict=True
        ):
            if hits:  # a warning, not an error: module docstring, "A named hue"
                logger.warning(
                    f"{scenario.path}: scene.features[{index}].hue: feature {feature.id} ({feature.name})'s own hue "
                    f"{feature.marker.hue:g} has {hits} pixels of its colour in the scene's marker-free probe "
                    f"(within {within:g} degrees): they may be found as markers; drop its hue to have one "
                    "chosen"
                    + (f", or name one clear of the scene: {', '.join(map('{:g}'.format, clear))}" if clear else "")
                )
    choice = _CHOSEN[chosen_for]
    record = {"features": [f.id for f in free], "choice": choice}
    # kept in the folder (also when this process probed for another folder), with the choice it made last
    if path is not None and (kept is None or kept[1] != record):
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
        if os.access(path.parent, os.W_OK):
            files.write_json(
                path,
                {"format": FORMAT, "version": VERSION, "key": key, **record, "histogram": np.asarray(counts).tolist()},
            )
    palette = {m.hue: m for m in PALETTE}
    hue_of = dict(zip([f.id for f in free], choice["hues"], strict=True))
    features = tuple(
        replace(f, marker=_recoloured(f.marker, palette[hue_of[f.id]])) if f.id in hue_of else f for f in scene.features
    )
    params = {
        **scene.params,
        "hue_choice": "chosen",
        "hue_probe": {**choice, "features": [f.id for f in free]},
    }
    return replace(scenario, scene=replace(scene, features=features, params=MappingProxyType(params)))


def _recoloured(marker: Marker, entry: Marker) -> Marker:
    return Marker(radius=marker.radius, rgb=entry.rgb, srgb8=entry.srgb8, hue=entry.hue)


__all__ = ["FILE_NAME", "PROBE_WIDTH", "applies", "apply", "probe", "probe_cameras", "probe_key"]
