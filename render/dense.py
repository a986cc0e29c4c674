r"""Dense ground truth, the data and its files: per pixel what its ray hits, and where it is in the other camera.

:class:`DenseTruth` (per camera, per pixel ``(u, v) = (column, row)``: the hit point, its
``z_k``, ray range, surface normal and object id) and :class:`Correspondence` (every hit pixel
of one camera in the other: every root of Eq. 6 with its status: behind, outside, occluded or
visible). They are traced by POV-Ray (:mod:`render.dense_trace`) and kept up to date beside the
panoramas (:mod:`render.dense_stage`).

Files (``out/<scenario>/``; every field in docs/render.md, "Dense ground truth"):
``cam1.dense.npz`` (float64, :func:`load`), ``cam1.dense.exr`` (float32, named channels,
for image tools) and ``cam1_to_cam2.npz`` / ``cam2_to_cam1.npz`` (:func:`load_correspondence`),
named by :func:`file_names` and referenced by the sidecars' optional ``dense`` field; every
file is written atomically (:func:`core.files.atomic`). Bad files raise :class:`DenseError`
naming the file and the field. The tracing tolerances are here too, in one place.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from core import files
from core.cli import ToolError

from . import images

FORMAT = "pushbroom-dense"
CORRESPONDENCE_FORMAT = "pushbroom-correspondence"
VERSION = 1
#: Rays per parse of the generic passes (object ids, occlusion). The dense pass splits the
#: columns into ``jobs`` bands (one parse each, all at once), at most :data:`MAX_BAND` wide.
RAYS_PER_RUN = 60_000
MAX_BAND = 1024
#: Metres. A hit counts as "inside" an object's bounding box within this margin (POV-Ray's
#: extents are single precision: ~1e-6 m off at 10 m).
EXTENT_MARGIN_M = 1e-5
#: Metres. The other camera's ray toward a point is occluded when it hits something more than
#: this before the point (the point itself is hit at its distance to ~1e-12 m).
OCCLUSION_TOLERANCE_M = 1e-6
#: Roots of Eq. 6 are bracketed this many times per column (as the sidecar's observations).
SAMPLES_PER_COLUMN = 4

#: Correspondence status codes (``status``, ``all_status``).
NO_POINT, VISIBLE, OCCLUDED, OUTSIDE, BEHIND = 0, 1, 2, 3, 4
STATUS_NAMES = {NO_POINT: "no_point", VISIBLE: "visible", OCCLUDED: "occluded", OUTSIDE: "outside", BEHIND: "behind"}

#: Channels of the OpenEXR file, in order.
EXR_CHANNELS = ("Z", "range", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "object_id", "hit")


class DenseError(ToolError):
    """The dense pass cannot run or its files cannot be read; the message names file and field."""


# --- the data ----------------------------------------------------------------------------


@dataclass(frozen=True)
class DenseTruth:
    """Per-pixel ground truth of one camera: ``(H, W)`` arrays, row ``v``, column ``u``.

    Attributes
    ----------
    point : (H, W, 3) float64     world point hit by the pixel-centre ray, metres; NaN: no hit
    hit : (H, W) bool             the ray hits a scene object
    z_k : (H, W) float64          depth along the column's optical axis ``k(u)``, metres
                                  (``k(u) . (point - t(u))``, the ``z_k`` of Eq. 2); NaN: no hit
    ray_range : (H, W) float64    distance from the camera centre ``t(u)`` to the point along
                                  the ray, metres (``|point - t(u)| >= z_k``); NaN: no hit
    normal : (H, W, 3) float64    unit world-frame surface normal at the point (geometric,
                                  POV-Ray's ``trace`` normal, pointing out of the object); NaN
    object_id : (H, W) int32      the object hit: feature id for a marker, ``-(n + 1)`` for
                                  environment object ``n``, 0 for no hit (docs/scenes.md)
    object_ids : (N,) int32       the scene's object table: ids ...
    object_names : (N,) str       ... and SDL identifiers
    camera : str                  ``"cam1"`` or ``"cam2"``
    key : str                     what it was traced from (scene and camera hash)
    """

    point: np.ndarray
    hit: np.ndarray
    z_k: np.ndarray
    ray_range: np.ndarray
    normal: np.ndarray
    object_id: np.ndarray
    object_ids: np.ndarray
    object_names: np.ndarray
    camera: str
    key: str

    @property
    def height(self) -> int:
        return self.hit.shape[0]

    @property
    def width(self) -> int:
        return self.hit.shape[1]


@dataclass(frozen=True)
class Correspondence:
    """Where the points of camera ``source``'s pixels are seen by camera ``target``: ``(H, W)`` of ``source``.

    Attributes
    ----------
    u, v : (H, W) float64          the primary observation in the target image, pixels; NaN
                                   where there is none (the first visible one, else the first
                                   occluded, else outside, else behind)
    status : (H, W) uint8          status of the primary observation: 0 no point (the pixel
                                   hits nothing), 1 visible, 2 occluded, 3 outside (in front
                                   but off the detector or outside the time range, or never
                                   on a view plane), 4 behind (``z_k <= 0``)
    count : (H, W) int16           how many observations (roots of Eq. 6) the point has
    all_u, all_v : (H, W, K) float64   every observation, sorted by time; NaN padding
    all_depth : (H, W, K) float64  ``z_k`` in the target camera, metres
    all_status : (H, W, K) uint8   status of each (0 = padding)
    source, target : str           camera names
    key : str                      the dense keys of both cameras
    """

    u: np.ndarray
    v: np.ndarray
    status: np.ndarray
    count: np.ndarray
    all_u: np.ndarray
    all_v: np.ndarray
    all_depth: np.ndarray
    all_status: np.ndarray
    source: str
    target: str
    key: str


def has_object_table(scene_text: str) -> bool:
    """Whether the scene text ends with the object table of ``scenes.text`` (``Pushbroom_scene``)."""
    return "#declare Pushbroom_scene = union {" in scene_text


def dense_key(scene_sha: str, camera_block: dict) -> str:
    """The hash of what a camera's dense truth is traced from: scene text, intrinsics, poses."""
    text = json.dumps({"scene": scene_sha, "camera": camera_block, "version": VERSION}, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()


# --- files -------------------------------------------------------------------------------


def _save_npz(path: Path, arrays: dict) -> Path:
    path = Path(path)
    with files.atomic(path) as temporary, open(temporary, "wb") as stream:
        np.savez_compressed(stream, **arrays)
        stream.flush()
        os.fsync(stream.fileno())
    return path


def save(path, truth: DenseTruth) -> Path:
    """Write ``truth`` as ``.npz`` (float64; fields of :class:`DenseTruth`) atomically."""
    arrays = {f.name: getattr(truth, f.name) for f in fields(DenseTruth)}
    arrays.update(
        format=np.array(FORMAT), version=np.array(VERSION), camera=np.array(truth.camera), key=np.array(truth.key)
    )
    return _save_npz(path, arrays)


def save_correspondence(path, corr: Correspondence) -> Path:
    """Write a :class:`Correspondence` as ``.npz`` atomically."""
    arrays = {f.name: np.array(getattr(corr, f.name)) for f in fields(Correspondence)}
    arrays.update(format=np.array(CORRESPONDENCE_FORMAT), version=np.array(VERSION))
    return _save_npz(path, arrays)


def _open_npz(path, expected_format: str) -> dict:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise DenseError(f"{path}: <file>: missing (render the scenario: python -m render)") from None
    except (OSError, ValueError) as error:
        raise DenseError(f"{path}: <npz>: cannot be read ({error})") from None
    if str(arrays.get("format", "")) != expected_format:
        raise DenseError(f"{path}: format: expected {expected_format!r}, got {str(arrays.get('format'))!r}")
    if int(arrays.get("version", -1)) != VERSION:
        raise DenseError(f"{path}: version: expected {VERSION}, got {arrays.get('version')}")
    return arrays


def _build(cls, arrays: dict, path) -> object:
    values = {}
    for f in fields(cls):
        if f.name not in arrays:
            raise DenseError(f"{path}: {f.name}: missing")
        value = arrays[f.name]
        values[f.name] = str(value) if f.type == "str" else value
    return cls(**values)


def load(path) -> DenseTruth:
    """Read a camera's ``cam<n>.dense.npz``; :class:`DenseError` names the file and the field."""
    truth = _build(DenseTruth, _open_npz(path, FORMAT), path)
    shape = truth.hit.shape
    for name in ("point", "normal"):
        if getattr(truth, name).shape != shape + (3,):
            raise DenseError(f"{path}: {name}: expected {shape + (3,)}, got {getattr(truth, name).shape}")
    for name in ("z_k", "ray_range", "object_id"):
        if getattr(truth, name).shape != shape:
            raise DenseError(f"{path}: {name}: expected {shape}, got {getattr(truth, name).shape}")
    return truth


def load_correspondence(path) -> Correspondence:
    """Read ``cam1_to_cam2.npz`` / ``cam2_to_cam1.npz``; :class:`DenseError` names the file and the field."""
    corr = _build(Correspondence, _open_npz(path, CORRESPONDENCE_FORMAT), path)
    for name in ("all_u", "all_v", "all_depth", "all_status"):
        if getattr(corr, name).shape[:2] != corr.status.shape:
            raise DenseError(f"{path}: {name}: expected {corr.status.shape} x K, got {getattr(corr, name).shape}")
    return corr


def write_exr(path, truth: DenseTruth) -> Path:
    """The float32 OpenEXR of ``truth`` (channels :data:`EXR_CHANNELS`; 0 where nothing is hit)."""
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

    path = Path(path)
    planes = [
        truth.z_k,
        truth.ray_range,
        *np.moveaxis(truth.normal, -1, 0),
        *np.moveaxis(truth.point, -1, 0),
        truth.object_id,
        truth.hit,
    ]
    data = np.nan_to_num(np.stack(planes, axis=-1).astype(np.float32), nan=0.0)
    spec = oiio.ImageSpec(truth.width, truth.height, len(EXR_CHANNELS), oiio.FLOAT)
    spec.channelnames = EXR_CHANNELS
    spec.attribute("compression", "zip")
    spec.attribute("Software", "pushbroom-stereo render.dense")
    spec.attribute("pushbroom:camera", truth.camera)
    spec.attribute(
        "pushbroom:object_ids",
        json.dumps(dict(zip(truth.object_names.tolist(), truth.object_ids.tolist(), strict=True))),
    )
    return images.write_spec(path, spec, data)


def file_names(camera: str, other: str) -> dict:
    """The dense files of ``camera`` (names in its scenario folder)."""
    return {"file": f"{camera}.dense.npz", "exr": f"{camera}.dense.exr", "correspondence": f"{camera}_to_{other}.npz"}
