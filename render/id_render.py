"""The object-id image of a camera: its rays, as the panorama's render adapter traces them, id-coded.

:func:`render_ids` renders :func:`scenes.id_scene_text` (every named object flat, emissive,
coloured by its index in the object table; markers included) with the adapter of the mode
the panorama was rendered in (the sidecar's ``render.mode``; single-pass bands of the
sidecar's ``band_columns``), one sample per pixel, and decodes the colours back into object
ids. One sample per pixel is the pixel-centre ray, the ray the dense ground truth traces
(``render.dense_trace``) for the same pixel with the renderer's camera, so each pixel's id
must be the traced ``object_id`` unless the adapter's rays are not the camera's
(``validate.absolute``). The render runs in a scratch folder of this process
(``<folder>/ids/<camera>/run-<pid>/``; below a temporary folder when the scenario folder is
read-only), removed after (:func:`render.pipeline.rendered_again`).

With ``cache=True`` (``python -m validate``, :func:`validate.dense.validate_dense`'s
``cache_ids``) the decoded image is kept as ``<folder>/ids/<camera>.npz`` (written
atomically), so that a second ``validate`` of the same renders renders no id image again. It is used only when its
key is this render's (:func:`cache_key`: the id scene text, the camera's rays at every column
and half column, ``f``, ``p_v``, the size, the mode and band, the POV-Ray version and the
source of ``render/*.py``) and it reads back whole; otherwise the id image is rendered again
and replaces it. While the functions through which the adapters hand a camera to POV-Ray are
not this package's own (``validate.render_bugs`` replaces them in-process) the file is
neither read nor written: the id image is then always what the code renders now.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import scenes
from core import files
from core.colour import linear_from_srgb16
from core.sidecar import Sidecar

from . import povray, sandbox, single_pass, slits, tempfiles
from .adapters import Quality
from .options import RenderOptions
from .pipeline import rendered_again, settings_of


@dataclass(frozen=True)
class IdImage:
    """One camera's id image: ``object_id (H, W) int32`` (the scene's ids, 0 = nothing hit).

    ``undecoded``: pixels whose colour is not an id's (off its level by more than a quarter
    level: a texture showing through, a mixed pixel); their ``object_id`` is ``UNDECODED``.
    ``mode``, ``band``: how it was rendered; ``seconds`` its render time.
    """

    object_id: np.ndarray
    undecoded: int
    mode: str
    band: int | None
    seconds: float
    reused: bool = False  # read from ``ids/<camera>.npz`` (rendered by an earlier run), not rendered


#: ``object_id`` of a pixel whose colour decodes to no object of the table.
UNDECODED = np.iinfo(np.int32).min

logger = logging.getLogger(__package__)

#: Format of ``ids/<camera>.npz``; bumped when what it holds changes.
CACHE_FORMAT = "pushbroom-id-image-1"

#: The functions through which the adapters hand a camera to POV-Ray, as this package defines them.
_RENDERERS = (single_pass.render_single_pass, single_pass.detector_extent, slits.render_slits)


def _renderers_are_ours() -> bool:
    current = (single_pass.render_single_pass, single_pass.detector_extent, slits.render_slits)
    return all(a is b for a, b in zip(current, _RENDERERS, strict=True))


def _source_sha256() -> str:
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def cache_key(text: str, camera, mode: str, band: int | None, version: str) -> str:
    """The key of an id image: sha256 of everything its pixels depend on (the module's docstring)."""
    u = np.arange(-1, 2 * camera.width, dtype=np.float64) / 2  # every column, its edges and beyond
    cam_from_world, centre = camera.frames(u)
    digest = hashlib.sha256()
    head = [CACHE_FORMAT, mode, band, version, float(camera.f), float(camera.p_v), camera.width, camera.height]
    for part in (json.dumps(head).encode(), text.encode(), _source_sha256().encode()):
        digest.update(part + b"\0")
    digest.update(np.ascontiguousarray(cam_from_world, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(centre, dtype=np.float64).tobytes())
    return digest.hexdigest()


def _read_cached(path: Path, key: str, shape: tuple[int, int]) -> IdImage | None:
    """The id image kept at ``path`` when it is whole and of ``key``; None (and why, logged) otherwise."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as stored:
            meta = json.loads(str(stored["meta"]))
            ids = np.array(stored["object_id"])
        if meta.get("format") != CACHE_FORMAT or meta.get("key") != key:
            logger.info(f"{path}: of another scene, camera or renderer; rendering the id image again")
            return None
        if ids.shape != shape or ids.dtype != np.int32:
            raise ValueError(f"object_id: expected {shape} int32, got {ids.shape} {ids.dtype}")
        band = meta["band"]
        return IdImage(ids, int(meta["undecoded"]), str(meta["mode"]), band, float(meta["seconds"]), reused=True)
    except Exception as error:  # noqa: BLE001 - any damage (truncated zip, missing field) means: render again
        logger.warning(f"{path}: the kept id image is damaged ({type(error).__name__}: {error}); rendering it again")
        return None


def _write_cached(path: Path, key: str, image: IdImage) -> None:
    meta = {"format": CACHE_FORMAT, "key": key, "undecoded": image.undecoded, "mode": image.mode}
    meta |= {"band": image.band, "seconds": image.seconds}
    for stale, _pid in tempfiles.remove_stale(path.parent):  # a killed run's temporary file
        logger.info(f"removed stale temporary file {stale}")
    with files.atomic(path) as temporary, open(temporary, "wb") as stream:
        np.savez_compressed(stream, object_id=image.object_id, meta=np.array(json.dumps(meta)))
        stream.flush()
        os.fsync(stream.fileno())


def render_ids(
    sidecar: Sidecar,
    scene: scenes.SceneSpec,
    *,
    executable: str | None = None,
    probe_cache: Path | None = None,
    options: RenderOptions | None = None,
    cache: bool = False,
) -> IdImage | None:
    """Render and decode the id image of the camera of ``sidecar`` (loaded from its folder); None when
    the scene has no id text (:func:`scenes.id_scene_text`).

    ``cache``: read the image kept in ``<folder>/ids/<camera>.npz`` when it is this render's,
    and keep the one rendered there (the module's docstring; ``validate``'s run over an out
    folder); False (the default) renders and keeps nothing.
    """
    text = scenes.id_scene_text(scene)
    if text is None:
        return None
    executable = executable or povray.find_povray()
    mode, band, options = settings_of(sidecar, options)
    folder = Path(sidecar.path).parent
    camera = sidecar.camera
    kept, key = None, None
    if cache and _renderers_are_ours():
        kept = folder / "ids" / f"{sidecar.camera_name}.npz"
        key = cache_key(text, camera, mode, band, povray.povray_version(executable))
        found = _read_cached(kept, key, (camera.height, camera.width))
        if found is not None:
            return found
    box = sandbox.for_scene(scene, str(sidecar.scenario.file), executable)
    start = time.monotonic()
    quality = Quality(antialias=False, threads=options.threads)
    label = f"{folder.name}/{sidecar.camera_name} ids"
    with rendered_again(
        sidecar,
        text,
        "ids",
        quality=quality,
        executable=executable,
        options=options,
        probe_cache=probe_cache,
        label=label,
        box=box,
    ) as (result, _):
        pass
    seconds = time.monotonic() - start
    codes, off = scenes.id_codes(linear_from_srgb16(result.image))
    table = np.array([0] + [o.id for o in scenes.scene_objects(scene)], dtype=np.int64)
    bad = (off > 0.25) | (codes >= len(table))
    ids = np.where(bad, UNDECODED, table[np.minimum(codes, len(table) - 1)]).astype(np.int32)
    image = IdImage(ids, int(bad.sum()), mode, band, round(seconds, 3))
    if kept is not None and os.access(folder, os.W_OK):
        _write_cached(kept, key, image)
    return image


__all__ = ["CACHE_FORMAT", "UNDECODED", "IdImage", "cache_key", "render_ids"]
