"""Panorama files: OpenImageIO writes (atomic), with the camera in the image metadata.

PNG holds 8-bit sRGB (no antialiasing: the values POV-Ray's own 8-bit output would hold)
or 16-bit sRGB (antialiased); OpenEXR holds linear half floats. Metadata keys are strings
``pushbroom:<name>`` holding JSON (PNG stores them as text chunks, EXR as string attributes).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from . import tempfiles

FORMATS = ("png", "exr")


def linear_from_srgb(encoded: np.ndarray) -> np.ndarray:
    """The sRGB decoding (IEC 61966-2-1), ``encoded`` in 0..1."""
    encoded = np.asarray(encoded, dtype=np.float64)
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)


def srgb_from_linear(linear: np.ndarray) -> np.ndarray:
    """The sRGB encoding (IEC 61966-2-1) of ``linear`` in 0..1 (clipped), inverse of :func:`linear_from_srgb`."""
    linear = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(linear <= 0.0031308, linear * 12.92, 1.055 * linear ** (1 / 2.4) - 0.055)


def write_image(path: Path, pixels16: np.ndarray, metadata: dict, bits: int = 16) -> Path:
    """Write ``pixels16`` ``(H, W, 3) uint16`` (sRGB-encoded) to ``path`` atomically.

    ``path``'s suffix picks the format: ``.png`` (``bits`` 8 or 16) or ``.exr`` (linear
    half float). ``metadata`` values are stored as JSON strings under ``pushbroom:<key>``.
    The file is written to a temporary name in the same folder, then renamed: a killed
    write leaves the old file or the new one, never a partial file under ``path``.
    """
    import OpenImageIO as oiio

    path = Path(path)
    kind = path.suffix.lower().lstrip(".")
    if kind not in FORMATS:
        raise ValueError(f"{path}: image format: expected one of {FORMATS}, got {kind!r}")
    pixels16 = np.asarray(pixels16)
    if pixels16.ndim != 3 or pixels16.shape[2] != 3 or pixels16.dtype != np.uint16:
        raise ValueError(f"{path}: pixels: expected (H, W, 3) uint16, got {pixels16.shape} {pixels16.dtype}")
    height, width = pixels16.shape[:2]
    if kind == "exr":
        data, pixel_type = linear_from_srgb(pixels16 / 65535.0).astype(np.float32), oiio.HALF
    elif bits == 8:
        data, pixel_type = np.round(pixels16 / 257.0).astype(np.uint8), oiio.UINT8
    elif bits == 16:
        data, pixel_type = pixels16, oiio.UINT16
    else:
        raise ValueError(f"{path}: bits: expected 8 or 16, got {bits!r}")
    spec = oiio.ImageSpec(width, height, 3, pixel_type)
    spec.attribute("oiio:ColorSpace", "lin_rec709" if kind == "exr" else "sRGB")
    spec.attribute("Software", "pushbroom-stereo render")
    for key, value in metadata.items():
        spec.attribute(f"pushbroom:{key}", json.dumps(value, sort_keys=True))
    return write_spec(path, spec, data)


def write_spec(path: Path, spec, data: np.ndarray) -> Path:
    """Write ``data`` with the OpenImageIO ``spec`` to ``path`` atomically (temporary name, then rename).

    The temporary name keeps the suffix (``.cam1.tmp-<pid>.png``), which picks the format.
    """
    import OpenImageIO as oiio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = tempfiles.temporary_name(path)
    output = oiio.ImageOutput.create(str(temporary))
    if output is None or not output.open(str(temporary), spec):
        raise OSError(f"{path}: cannot write: {oiio.geterror()}")
    try:
        if not output.write_image(data):
            raise OSError(f"{path}: cannot write: {output.geterror()}")
    finally:
        output.close()
    os.replace(temporary, path)
    return path


def read_image(path: Path) -> tuple[np.ndarray, dict]:
    """A panorama and its ``pushbroom:`` metadata: ``(H, W, 3)`` array (file's type), dict."""
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise OSError(f"{path}: cannot read the image: {oiio.geterror()}")
    try:
        spec = image.spec()
        pixels = image.read_image(format=spec.format)
        metadata = {}
        for attribute in spec.extra_attribs:
            if attribute.name.startswith("pushbroom:"):
                metadata[attribute.name.split(":", 1)[1]] = json.loads(attribute.value)
    finally:
        image.close()
    return np.asarray(pixels)[:, :, :3], metadata
