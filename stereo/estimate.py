"""A matcher's answer for one pair: a correspondence per pixel of camera 1, and its structure.

Every array is ``(H1, W)``, row ``v1``, column ``u1`` of camera 1 (pixel centres at integers).
``u2`` is the column (time) and ``v2`` the row in camera 2, pixels. The depth ``z_k`` (metres,
along camera 1's optical axis ``k(u1)``) and the world point (metres, +Y down) come from
Eq. 11 (:func:`pushbroom.structure_from_correspondence`), one vectorised call per pair.

Files (:func:`save_estimate`), beside the pair like its dense ground truth (docs/render.md,
"Dense ground truth": ``.npz`` in float64, a float32 OpenEXR with 0 where there is nothing):
``<pair folder>/stereo/<matcher>.npz`` with ``u2, v2, valid, confidence, z_k, point, matcher,
pair`` (NaN where not valid) and ``<matcher>.exr`` with the float32 channels
:data:`EXR_CHANNELS` (0 where not valid; ``valid`` 1 / 0).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.files import temporary_name
from pushbroom import structure_from_correspondence
from render.images import write_spec

from .pair import StereoError, StereoPair

FORMAT = "pushbroom-stereo-estimate"
VERSION = 1
#: Channels of the OpenEXR file, in order.
EXR_CHANNELS = ("u2", "v2", "z_k", "valid", "confidence")


@dataclass(frozen=True)
class Estimate:
    """Per pixel of camera 1, ``(H1, W)``.

    Attributes
    ----------
    u2 : float64          column (time) in camera 2, pixels; NaN where not valid
    v2 : float64          row in camera 2, pixels; NaN where not valid
    valid : bool          the matcher gives a correspondence here
    confidence : float32 in [0, 1] or None   higher = surer (None: the matcher gives none)
    """

    u2: np.ndarray
    v2: np.ndarray
    valid: np.ndarray
    confidence: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.valid.shape)

    @classmethod
    def from_result(cls, result, shape: tuple[int, int], matcher_name: str) -> Estimate:
        """A matcher's return value checked and normalised: an Estimate, ``(u2, v2)`` or ``(u2, v2, valid)``.

        Without ``valid``, a pixel is valid where both ``u2`` and ``v2`` are finite. The
        result has NaN ``u2, v2`` off the valid pixels.

        Raises
        ------
        StereoError
            naming the matcher and the field: not one of the accepted forms, a wrong shape,
            a non-numeric array, a non-finite value on a valid pixel, a confidence outside [0, 1].
        """
        shape = tuple(int(n) for n in shape)
        who = f"matcher {matcher_name!r}"
        confidence = None
        if isinstance(result, Estimate):
            u2, v2, valid, confidence = result.u2, result.v2, result.valid, result.confidence
        elif isinstance(result, tuple | list) and len(result) in (2, 3):
            u2, v2 = result[0], result[1]
            valid = result[2] if len(result) == 3 else None
        else:
            raise StereoError(
                f"{who}: <result>: expected an Estimate, (u2, v2) or (u2, v2, valid), got {type(result).__name__}"
                + (f" of length {len(result)}" if isinstance(result, tuple | list) else "")
            )

        def numeric(name, value):
            array = np.asarray(value)
            if array.shape != shape:
                raise StereoError(f"{who}: {name}: expected shape (H, W) = {shape}, got {array.shape}")
            if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
                raise StereoError(f"{who}: {name}: expected numbers, got dtype {array.dtype}")
            return array.astype(np.float64)

        u2, v2 = numeric("u2", u2), numeric("v2", v2)
        finite = np.isfinite(u2) & np.isfinite(v2)
        if valid is None:
            valid = finite
        else:
            valid = np.asarray(valid)
            if valid.shape != shape:
                raise StereoError(f"{who}: valid: expected shape (H, W) = {shape}, got {valid.shape}")
            if valid.dtype != bool:
                raise StereoError(f"{who}: valid: expected a bool mask, got dtype {valid.dtype}")
            bad = valid & ~finite
            if bad.any():
                v, u = np.argwhere(bad)[0]
                raise StereoError(
                    f"{who}: u2, v2: {int(bad.sum())} valid pixels are not finite (first at row {v}, column {u})"
                )
        if confidence is not None:
            confidence = numeric("confidence", confidence)
            inside = (confidence >= 0) & (confidence <= 1)
            if not inside[valid].all():
                raise StereoError(f"{who}: confidence: expected values in [0, 1] on the valid pixels")
            confidence = np.where(valid, confidence, 0.0).astype(np.float32)
        return cls(np.where(valid, u2, np.nan), np.where(valid, v2, np.nan), valid.copy(), confidence)


def structure(pair: StereoPair, estimate: Estimate) -> tuple[np.ndarray, np.ndarray]:
    """Depth and world point of every valid pixel by Eq. 11.

    Returns
    -------
    z_k : (H1, W) float64, metres   depth in camera 1 at ``u1`` along ``k(u1)``
    points : (H1, W, 3) float64, world metres
        Both NaN where not valid, where ``A`` of Eq. 11 is degenerate, and where the point is
        fake structure (behind either camera, footnote 3).
    """
    height, width = estimate.shape
    v1, u1 = np.mgrid[0:height, 0:width].astype(np.float64)
    z_k = np.full((height, width), np.nan)
    points = np.full((height, width, 3), np.nan)
    index = np.flatnonzero(estimate.valid)
    if len(index):
        cam1, cam2 = pair.cameras
        flat = (u1.ravel()[index], v1.ravel()[index], estimate.u2.ravel()[index], estimate.v2.ravel()[index])
        result = structure_from_correspondence(cam1, cam2, *flat)
        real = ~result.degenerate & (result.depth1 > 0) & (result.depth2 > 0)
        z_k.ravel()[index] = np.where(real, result.depth1, np.nan)
        points.reshape(-1, 3)[index] = np.where(real[:, None], result.points, np.nan)
    return z_k, points


def file_stem(matcher_name: str) -> str:
    """A safe file name for a matcher (``module:function`` -> ``module_function``)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", matcher_name) or "matcher"


def save_estimate(
    pair: StereoPair, estimate: Estimate, matcher_name: str, folder: str | Path | None = None
) -> tuple[Path, ...]:
    """Write ``<folder>/<matcher>.npz`` and ``<matcher>.exr`` atomically (default folder ``<pair>/stereo``).

    Returns the two paths, ``.npz`` first.
    """
    folder = Path(pair.folder) / "stereo" if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    z_k, points = structure(pair, estimate)
    has_confidence = estimate.confidence is not None
    confidence = estimate.confidence if has_confidence else np.zeros(estimate.shape, np.float32)
    stem = file_stem(matcher_name)
    npz = folder / f"{stem}.npz"
    temporary = temporary_name(npz)
    try:
        with open(temporary, "wb") as stream:
            np.savez_compressed(
                stream,
                format=np.array(FORMAT),
                version=np.array(VERSION),
                u2=estimate.u2,
                v2=estimate.v2,
                valid=estimate.valid,
                confidence=confidence.astype(np.float32),
                has_confidence=np.array(has_confidence),
                z_k=z_k,
                point=points,
                matcher=np.array(matcher_name),
                pair=np.array(pair.name),
            )
        temporary.replace(npz)
    finally:
        temporary.unlink(missing_ok=True)

    import OpenImageIO as oiio  # OpenImageIO loads only when an EXR is written

    planes = [estimate.u2, estimate.v2, z_k, estimate.valid, confidence]
    data = np.nan_to_num(np.stack(planes, axis=-1).astype(np.float32), nan=0.0)
    height, width = estimate.shape
    spec = oiio.ImageSpec(width, height, len(EXR_CHANNELS), oiio.FLOAT)
    spec.channelnames = EXR_CHANNELS
    spec.attribute("compression", "zip")
    spec.attribute("Software", "pushbroom-stereo stereo.estimate")
    spec.attribute("pushbroom:matcher", matcher_name)
    spec.attribute("pushbroom:pair", pair.name)
    exr = write_spec(folder / f"{stem}.exr", spec, data)
    return npz, exr


def load_estimate(path: str | Path) -> Estimate:
    """Read an estimate's ``.npz`` back; :class:`StereoError` naming the file and the field."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise StereoError(f"{path}: <file>: missing") from None
    except (OSError, ValueError) as error:
        raise StereoError(f"{path}: <npz>: cannot be read ({error})") from None
    if str(arrays.get("format", "")) != FORMAT:
        raise StereoError(f"{path}: format: expected {FORMAT!r}, got {str(arrays.get('format'))!r}")
    if int(arrays.get("version", -1)) != VERSION:
        raise StereoError(f"{path}: version: expected {VERSION}, got {arrays.get('version')}")
    for name in ("u2", "v2", "valid", "confidence"):
        if name not in arrays:
            raise StereoError(f"{path}: {name}: missing")
    confidence = arrays["confidence"] if bool(arrays.get("has_confidence", True)) else None
    result = Estimate(arrays["u2"], arrays["v2"], arrays["valid"], confidence)
    try:
        return Estimate.from_result(result, arrays["valid"].shape, str(arrays.get("matcher", path.stem)))
    except StereoError as error:
        raise StereoError(f"{path}: {error}") from None
