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
import time
import zipfile
import zlib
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


#: zlib level of the dense ``.npz`` members: level 1 deflates these float64 arrays to within 1 % of
#: ``np.savez_compressed``'s level 6 (fig4a 800 x 300: 7.7 MB against 7.6 MB) in 60 % of its CPU time.
NPZ_COMPRESSLEVEL = 1


#: Members that may be written stored (not deflated): float64 fields whose values zlib level 1
#: often shrinks by only 7-12 % (fig4a 800 x 300: ``z_k``, ``ray_range`` 0.91 of their size, ``u``,
#: ``v``, ``all_*`` 0.91-0.93), for ~70 % of the writing time. Which are is the content's: the
#: same fields of concentric's turn deflate to 0.04-0.28, xslits' ``u`` to 0.66, so each is
#: stored only when a sample of it deflates to more than :data:`NPZ_STORED_RATIO` (:func:`_stored`);
#: ``point`` (0.68) and the masks and ids (~0.01) are always deflated.
NPZ_STORED = frozenset(("z_k", "ray_range", "u", "v", "all_u", "all_v", "all_depth"))
#: A member of :data:`NPZ_STORED` whose sample deflates to more than this share of its size is stored.
NPZ_STORED_RATIO = 0.85


def _stored(name: str, value: np.ndarray) -> bool:
    """Whether member ``name`` is written stored: in :data:`NPZ_STORED`, float, and its sample barely deflates.

    The sample: eight pieces of 1/64 of its bytes each, evenly spread (an eighth of the member:
    its deflating costs an eighth of the member's); deterministic, a function of the content.
    """
    if name not in NPZ_STORED or value.dtype.kind != "f" or value.nbytes < 1 << 16:
        return False
    data = np.ascontiguousarray(value).reshape(-1).view(np.uint8)
    size, piece = len(data), len(data) // 64
    sample = b"".join(data[k * size // 8 : k * size // 8 + piece].tobytes() for k in range(8))
    return len(zlib.compress(sample, NPZ_COMPRESSLEVEL)) > NPZ_STORED_RATIO * len(sample)


def _save_npz(path: Path, arrays: dict) -> Path:
    """The layout of ``np.savez_compressed`` (a ``<name>.npy`` member per array, ZIP64): zlib level 1,
    the dense float members of :data:`NPZ_STORED` stored (:func:`_stored`; ``numpy.load`` reads either)."""
    path = Path(path)
    with files.atomic(path) as temporary, open(temporary, "wb") as stream:
        with zipfile.ZipFile(
            stream, "w", zipfile.ZIP_DEFLATED, allowZip64=True, compresslevel=NPZ_COMPRESSLEVEL
        ) as archive:
            for name, value in arrays.items():
                value = np.asanyarray(value)
                # a name takes the archive's deflate level; a ZipInfo (as ZipFile.open(name, "w") makes one) is stored
                entry = f"{name}.npy"
                if _stored(name, value):
                    entry = zipfile.ZipInfo(entry, date_time=time.localtime(time.time())[:6])
                    entry.compress_type = zipfile.ZIP_STORED
                with archive.open(entry, "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, value, allow_pickle=False)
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
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        # truncated, empty, corrupted, pickled: one line naming the file (render traces it again)
        raise DenseError(f"{path}: <npz>: cannot be read ({type(error).__name__}: {error or 'empty'})") from None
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


# --- checked reading ---------------------------------------------------------------------

#: Relative tolerance of the geometric consistency of a dense file with its camera (``z_k`` and
#: ``ray_range`` recomputed from ``point`` and the column's pose; a traced point is exact to ~1e-12).
CONSISTENCY_RTOL = 1e-6


sha256_file = files.sha256_file


def checksums(folder: Path, names: dict) -> dict:
    """``{"file": sha, "exr": sha, "correspondence": sha}`` of the dense files ``names`` in ``folder``."""
    return {field: sha256_file(Path(folder) / names[field]) for field in ("file", "exr", "correspondence")}


def check_truth(truth: DenseTruth, camera, camera_name: str, path) -> None:
    """Refuse (:class:`DenseError`, naming file and field) a dense file that is not its camera's trace.

    ``camera``: the :class:`pushbroom.PushbroomCamera` it was traced from. Checked: the
    ``camera`` field, the size, hits where and only where there is a point, ``z_k`` and
    ``ray_range`` against ``point`` and each column's pose (``k(u) . (p - t(u))`` and
    ``|p - t(u)|``), unit normals, the object table and ids.
    """
    if truth.camera != camera_name:
        raise DenseError(f"{path}: camera: expected {camera_name!r}, got {truth.camera!r}")
    if truth.hit.shape != (camera.height, camera.width):
        raise DenseError(f"{path}: hit: expected {camera.height} x {camera.width} (H x W), got {truth.hit.shape}")
    finite = np.isfinite(truth.point).all(axis=-1)
    if truth.hit.dtype != bool or not np.array_equal(finite, truth.hit):
        raise DenseError(
            f"{path}: point: finite exactly where hit is true (hit {int(truth.hit.sum())}, finite {int(finite.sum())})"
        )
    rows, cols = np.nonzero(truth.hit)
    if len(rows):
        cam_from_world, centre = camera.frames(cols.astype(np.float64))
        offset = truth.point[rows, cols] - centre
        z_k = np.einsum("na,na->n", cam_from_world[:, 2], offset)
        ray_range = np.linalg.norm(offset, axis=1)
        for name, expected in (("z_k", z_k), ("ray_range", ray_range)):
            found = getattr(truth, name)[rows, cols]
            bad = ~(np.abs(found - expected) <= CONSISTENCY_RTOL * np.maximum(np.abs(expected), 1e-3))
            if bad.any():
                n = int(np.flatnonzero(bad)[0])
                raise DenseError(
                    f"{path}: {name}: {int(bad.sum())} pixels disagree with point and the camera's pose "
                    f"(first at row {rows[n]}, column {cols[n]}: {found[n]!r}, expected {expected[n]!r})"
                )
        length = np.linalg.norm(truth.normal[rows, cols], axis=1)
        if not np.all(np.abs(length - 1.0) <= 1e-6):
            n = int(np.flatnonzero(~(np.abs(length - 1.0) <= 1e-6))[0])
            raise DenseError(
                f"{path}: normal: not a unit vector at row {rows[n]}, column {cols[n]} (length {length[n]!r})"
            )
    if len(truth.object_names) != len(truth.object_ids) or len(set(truth.object_ids.tolist())) != len(truth.object_ids):
        raise DenseError(f"{path}: object_ids: expected one distinct id per name of object_names")
    unknown = np.setdiff1d(np.unique(truth.object_id[truth.hit]), truth.object_ids)
    if len(unknown):
        raise DenseError(f"{path}: object_id: ids {unknown[:5].tolist()} are not in the object table")


def check_correspondence(corr: Correspondence, truth: DenseTruth, source: str, target: str, path) -> None:
    """Refuse a correspondence file that is not ``source``'s points seen by ``target`` (names file and field)."""
    if (corr.source, corr.target) != (source, target):
        raise DenseError(
            f"{path}: source, target: expected {source!r} -> {target!r}, got {corr.source!r} -> {corr.target!r}"
        )
    if corr.status.shape != truth.hit.shape:
        raise DenseError(
            f"{path}: status: expected {truth.hit.shape} (the source camera's H x W), got {corr.status.shape}"
        )
    seen = (corr.all_status == VISIBLE) | (corr.all_status == OCCLUDED)
    if not np.all(corr.all_depth[seen] > 0):
        raise DenseError(
            f"{path}: all_depth: a visible or occluded observation is not in front of the camera (z_k <= 0)"
        )
    if not np.array_equal(corr.status == NO_POINT, ~truth.hit):
        raise DenseError(f"{path}: status: 'no point' exactly where the source camera's ray hits nothing")


def check_exr(path, truth: DenseTruth) -> None:
    """Refuse a ``.dense.exr`` that cannot be read or does not hold ``truth`` (size, channels, depth)."""
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

    path = Path(path)
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise DenseError(f"{path}: <exr>: cannot be read ({oiio.geterror() or 'not an image'})")
    try:
        spec = image.spec()
        names = list(spec.channelnames)  # OpenEXR keeps its channels sorted by name
        if (spec.width, spec.height) != (truth.width, truth.height) or sorted(names) != sorted(EXR_CHANNELS):
            raise DenseError(f"{path}: <exr>: expected {truth.width} x {truth.height} with channels {EXR_CHANNELS}")
        data = image.read_image(oiio.FLOAT)
    finally:
        image.close()
    if data is None or data.shape != (truth.height, truth.width, len(EXR_CHANNELS)):
        raise DenseError(f"{path}: <exr>: its pixels cannot be read ({oiio.geterror() or 'truncated'})")
    z_k = np.nan_to_num(truth.z_k.astype(np.float32), nan=0.0)
    if not np.array_equal(data[..., names.index("Z")], z_k):
        raise DenseError(f"{path}: Z: does not hold the npz's z_k")


def _check_sum(path: Path, sums: dict | None, field: str) -> None:
    """Refuse ``path`` when ``sums`` (a sidecar's ``dense.sha256``) records another SHA-256 for ``field``."""
    expected = (sums or {}).get(field)
    if expected is None:
        return
    try:
        found = sha256_file(path)
    except FileNotFoundError:
        raise DenseError(f"{path}: <file>: missing (render the scenario: python -m render)") from None
    if found != expected:
        raise DenseError(
            f"{path}: sha256: not the file that was traced (recorded {expected[:12]}..., found {found[:12]}...)"
        )


def read_verified_truth(folder, names: dict, sums: dict | None, camera, camera_name: str) -> DenseTruth:
    """A camera's ``.dense.npz`` and ``.dense.exr`` (``names["file"]``, ``names["exr"]`` in ``folder``), checked.

    Each against its recorded SHA-256 (``sums``, when there are any), the npz strictly
    (:func:`load`) and against ``camera`` (:func:`check_truth`), the EXR against the npz
    (:func:`check_exr`, when ``names`` has one). :class:`DenseError` names the file and field.
    """
    folder = Path(folder)
    for field in ("file", "exr"):
        if names.get(field):
            _check_sum(folder / names[field], sums, field)
    truth = load(folder / names["file"])
    check_truth(truth, camera, camera_name, folder / names["file"])
    if names.get("exr"):
        check_exr(folder / names["exr"], truth)
    return truth


def read_verified_correspondence(
    path, sums: dict | None, truth: DenseTruth, camera_name: str, other_name: str
) -> Correspondence:
    """The correspondence ``path`` of ``camera_name -> other_name``, checked: its SHA-256, strictly, its cameras."""
    _check_sum(Path(path), sums, "correspondence")
    corr = load_correspondence(path)
    check_correspondence(corr, truth, camera_name, other_name, path)
    return corr


def read_verified(folder, ref, camera, camera_name: str, other_name: str) -> tuple[DenseTruth, Correspondence]:
    """A camera's dense files, as its sidecar's ``dense`` reference ``ref`` names them, checked through and through.

    :func:`read_verified_truth` and :func:`read_verified_correspondence` (the checks render's
    up-to-date test makes too), and the key the sidecar recorded. :class:`DenseError` names
    the file and field.
    """
    folder = Path(folder)
    names = {"file": ref.file, "exr": ref.exr}
    truth = read_verified_truth(folder, names, ref.sha256, camera, camera_name)
    if truth.key != ref.key:
        raise DenseError(f"{folder / ref.file}: key: traced from another scene or camera than the sidecar's")
    corr = read_verified_correspondence(folder / ref.correspondence, ref.sha256, truth, camera_name, other_name)
    return truth, corr
