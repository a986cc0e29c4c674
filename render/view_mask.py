"""Where a scene file's rendered colour depends on the view: the pixels a second, mirror-free render changes.

POV-Ray's quality level ``+Q<n>`` switches parts of its shading off (its source,
``QUALITY_<n>`` in ``frame.h``): below 8 no reflected rays and no normal perturbation (``Q_REFLECT``,
``Q_NORMAL``), below 6 no refracted or transmitted rays either (``Q_REFRACT``), below 9 no media,
photons or subsurface light. Level :data:`QUALITY` (5) keeps what does not depend on the view
direction, pigments with their patterns, ambient and diffuse light, shadows (with area lights),
and the highlights (``specular``, ``phong``: measured, equal at ``+Q5`` and ``+Q9``; dense check
3 leaves them out by geometry, ``scenes.SceneObject.glossy``), and it uses a ``quick_color``
where one is given. Rendered again at that level with the panorama's own mode, camera and sampling,
a pixel whose stored value changes is one whose colour the view may change: a mirror, glass, a
bump-mapped or ``quick_color`` surface, media (the last two are not view-dependent: left out all
the same). Every other pixel is bit-identical (measured: 0 of 12 288 pixels differ on a matte
scene). Dense check 3 compares these mirror-free renders in place of the panoramas
(``validate.dense.with_mirror_free_images``); the mask says how many pixels they change, and is
reported.

:func:`view_mask` keeps the result beside the panorama, ``<camera>.view_mask.npz`` (the mask,
the +Q5 render, the SHA-256 of the panorama file it was compared with, the level and
:func:`mask_key`), and renders it only when that file is missing, damaged or of another key
(another panorama, scene text, POV-Ray or ``render/*.py``): one more render of each camera, of the
scene files of the user's only (``[scene] file``; the project's generated scenes declare their
finishes). The render runs in a scratch folder of this process
(``<folder>/view_mask/<camera>/run-<pid>/``; below a temporary folder, removed whole, when the
folder is read-only: :func:`render.pipeline.rendered_again`), in the scene's sandbox.
"""

from __future__ import annotations

import hashlib
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import scenes
from core import files
from core.colour import linear_from_srgb, linear_from_srgb16
from core.sidecar import Sidecar, sha256_text

from . import id_render, images, povray, sandbox
from .adapters import Quality
from .options import RenderOptions
from .pipeline import rendered_again, settings_of

logger = logging.getLogger(__package__)

#: POV-Ray's quality level of the mirror-free render.
QUALITY = 5
FORMAT = "pushbroom-view-mask"
VERSION = 3


@dataclass(frozen=True)
class ViewMask:
    """One camera's view-dependence mask: ``mask (H, W) bool`` (True: the colour changes without mirrors).

    ``linear``: the mirror-free render itself, ``(H, W, 3)`` linear RGB as the panorama is read
    (stored as the panorama is: 8 or 16-bit sRGB, or half-float linear); ``pixels``: how many;
    ``quality``: the level of the second render; ``seconds``: its render
    time (None when read from its file); ``file``: where it is kept.
    """

    mask: np.ndarray
    linear: np.ndarray
    pixels: int
    quality: int
    seconds: float | None
    file: Path


def mask_file(sidecar: Sidecar) -> Path:
    """Where camera ``sidecar``'s mask is kept: ``<folder>/<camera>.view_mask.npz``."""
    return Path(sidecar.path).parent / f"{sidecar.camera_name}.view_mask.npz"


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _linear(stored: np.ndarray, suffix: str) -> np.ndarray:
    """Linear RGB of pixels as a panorama file stores them (an EXR linear, a PNG sRGB of its integer type)."""
    if suffix.lower() == ".exr":
        return np.asarray(stored, dtype=np.float64)
    if stored.dtype == np.uint16:  # from the table of the 16-bit codes (the same numbers)
        return linear_from_srgb16(stored)
    return linear_from_srgb(np.asarray(stored, dtype=np.float64) / np.iinfo(stored.dtype).max)


def mask_key(image_sha: str, scene_sha: str, povray_version: str) -> str:
    """What a kept mask depends on: the panorama's and the scene's SHA-256, POV-Ray's version,
    the source of ``render/*.py`` and :data:`QUALITY` (a ``quick_color`` changes the +Q5 render, not the panorama)."""
    parts = [FORMAT, str(VERSION), str(QUALITY), image_sha, scene_sha, povray_version, id_render._source_sha256()]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def _read(path: Path, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The mask kept in ``path`` when it was made with :func:`mask_key` ``key``; None when not, or damaged."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["format"]) != FORMAT or int(data["version"]) != VERSION or str(data["key"]) != key:
                return None
            return np.asarray(data["mask"], dtype=bool), np.asarray(data["image"])
    except Exception as error:  # noqa: BLE001 - any damage (truncated zip, bad member, missing field): render again
        logger.warning(f"{path}: the kept view-dependence mask is damaged ({type(error).__name__}); rendering it again")
        return None


def applies(scene: scenes.SceneSpec) -> bool:
    """Whether ``scene`` gets a mask: a scene file of the user's with dense ground truth."""
    return scene.generator == scenes.external.GENERATOR and scenes.has_object_table(scene)


def view_mask(
    sidecar: Sidecar,
    scene: scenes.SceneSpec,
    *,
    executable: str | None = None,
    probe_cache: Path | None = None,
    options: RenderOptions | None = None,
) -> ViewMask | None:
    """Camera ``sidecar``'s mask (read from its file, or rendered and kept); None for a generated scene."""
    if not applies(scene):
        return None
    image = Path(sidecar.image)
    image_sha = _file_sha256(image)
    path = mask_file(sidecar)
    executable = executable or povray.find_povray()
    key = mask_key(image_sha, str(sidecar.scene.sha256), povray.povray_version(executable))
    kept = _read(path, key)
    if kept is not None:
        return ViewMask(kept[0], _linear(kept[1], image.suffix), int(kept[0].sum()), QUALITY, None, path)
    text = sidecar.scene.text
    if text is None or sha256_text(text) != sidecar.scene.sha256:
        text = (image.parent / (sidecar.scene.file or "scene.pov")).read_text()
        if sha256_text(text) != sidecar.scene.sha256:
            raise ValueError(
                f"{sidecar.path}: scene.sha256: the scene text rendered is not on disk "
                "(render again: python -m render SCENARIO.toml)"
            )
    record = sidecar.render
    _, _, options = settings_of(sidecar, options)
    quality = Quality(
        antialias=bool(record.antialias),
        supersample=int(record.supersample or 1),
        sampling=record.sampling or "uniform",
        adaptive_threshold=float(record.adaptive_threshold) if record.adaptive_threshold is not None else 0.3,
        threads=options.threads,
        povray_quality=QUALITY,
    )
    folder = image.parent
    writable = os.access(folder, os.W_OK)
    box = sandbox.for_scene(scene, str(sidecar.scenario.file), executable, unsafe=options.unsafe_no_sandbox)
    start = time.monotonic()
    label = f"{folder.name}/{sidecar.camera_name} +Q{QUALITY}"
    with rendered_again(
        sidecar,
        text,
        "view_mask",
        quality=quality,
        executable=executable,
        options=options,
        probe_cache=probe_cache,
        label=label,
        box=box,
    ) as (result, workdir):
        seconds = time.monotonic() - start
        workdir.mkdir(parents=True, exist_ok=True)
        second = workdir / f"q{QUALITY}{image.suffix}"  # stored as the panorama is: the same rounding
        images.write_image(second, result.image, {}, bits=sidecar.image_record.bits or 16)
        stored, _ = images.read_image(image)
        again, _ = images.read_image(second)
        second.unlink()
    if stored.shape != again.shape:
        raise ValueError(f"{image}: {stored.shape[1]} x {stored.shape[0]}, its +Q{QUALITY} render {again.shape}")
    mask = np.any(stored != again, axis=2)
    if writable:
        with files.atomic(path) as temporary, open(temporary, "wb") as handle:
            np.savez_compressed(
                handle,
                format=FORMAT,
                version=VERSION,
                image_sha256=image_sha,
                key=key,
                quality=QUALITY,
                mask=mask,
                image=again,
            )
    logger.info(
        f"{folder.name}/{sidecar.camera_name}: view-dependence mask: {int(mask.sum())} of {mask.size} pixels "
        f"change at +Q{QUALITY} (rendered in {seconds:.1f} s) -> {path if writable else 'not kept (read-only)'}"
    )
    return ViewMask(mask, _linear(again, image.suffix), int(mask.sum()), QUALITY, round(seconds, 3), path)


__all__ = ["QUALITY", "ViewMask", "applies", "mask_file", "view_mask"]
