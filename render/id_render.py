"""The object-id image of a camera: its rays, as the panorama's render adapter traces them, id-coded.

:func:`render_ids` renders :func:`scenes.id_scene_text` (every named object flat, emissive,
coloured by its index in the object table; markers included) with the adapter of the mode
the panorama was rendered in (the sidecar's ``render.mode``; single-pass bands of the
sidecar's ``band_columns``), one sample per pixel, and decodes the colours back into object
ids. One sample per pixel is the pixel-centre ray, the ray the dense ground truth traces
(``render.dense_trace``) for the same pixel with the renderer's camera, so each pixel's id
must be the traced ``object_id`` unless the adapter's rays are not the camera's
(``validate.absolute``). The render runs in a scratch folder of this process
(``<folder>/ids/<camera>/run-<pid>/``; in a temporary folder when the scenario folder is
read-only), removed after.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import scenes
from core.colour import linear_from_srgb
from core.sidecar import Sidecar

from . import povray, sandbox, tempfiles
from .adapters import Quality
from .options import DEFAULT_BAND, RenderOptions
from .pipeline import render_camera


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


#: ``object_id`` of a pixel whose colour decodes to no object of the table.
UNDECODED = np.iinfo(np.int32).min


def render_ids(
    sidecar: Sidecar,
    scene: scenes.SceneSpec,
    *,
    executable: str | None = None,
    probe_cache: Path | None = None,
    options: RenderOptions | None = None,
) -> IdImage | None:
    """Render and decode the id image of the camera of ``sidecar`` (loaded from its folder); None when
    the scene has no id text (:func:`scenes.id_scene_text`)."""
    text = scenes.id_scene_text(scene)
    if text is None:
        return None
    executable = executable or povray.find_povray()
    mode = sidecar.render.mode
    band = sidecar.render.details.get("band_columns") if mode == "single-pass" else None
    options = options or RenderOptions()
    options = RenderOptions.of(options, band=int(band) if band else DEFAULT_BAND, force=True)
    folder = Path(sidecar.path).parent
    if os.access(folder, os.W_OK):
        workdir = tempfiles.run_folder(folder / "ids" / sidecar.camera_name)
    else:  # a read-only folder of renders (validate --no-render): the scratch goes elsewhere
        workdir = tempfiles.run_folder(Path(tempfile.mkdtemp(prefix="pushbroom-ids-")) / sidecar.camera_name)
    if probe_cache is not None and not os.access(Path(probe_cache).parent, os.W_OK):
        probe_cache = None  # probe again rather than write beside a read-only folder
    box = sandbox.for_scene(scene, str(sidecar.scenario.file), executable)
    start = time.monotonic()
    try:
        result = render_camera(
            text,
            sidecar.camera,
            workdir,
            mode=mode,
            quality=Quality(antialias=False, threads=options.threads),
            executable=executable,
            options=options,
            probe_cache=probe_cache,
            label=f"{folder.name}/{sidecar.camera_name} ids",
            box=box,
        )
    finally:
        tempfiles.remove_run_folder(workdir)
        for parent in (workdir.parent, workdir.parent.parent):
            with contextlib.suppress(OSError):
                parent.rmdir()  # only when empty
    seconds = time.monotonic() - start
    codes, off = scenes.id_codes(linear_from_srgb(result.image / 65535.0))
    table = np.array([0] + [o.id for o in scenes.scene_objects(scene)], dtype=np.int64)
    bad = (off > 0.25) | (codes >= len(table))
    ids = np.where(bad, UNDECODED, table[np.minimum(codes, len(table) - 1)]).astype(np.int32)
    return IdImage(ids, int(bad.sum()), mode, int(band) if band else None, round(seconds, 3))


__all__ = ["UNDECODED", "IdImage", "render_ids"]
