"""Panorama files: OpenImageIO writes (atomic), with the camera in the image metadata.

PNG holds 8-bit sRGB (no antialiasing: the values POV-Ray's own 8-bit output would hold)
or 16-bit sRGB (antialiased); OpenEXR holds linear half floats. Metadata keys are strings
``pushbroom:<name>`` holding JSON (PNG stores them as text chunks, EXR as string attributes).
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import files
from core.colour import linear_from_srgb16
from core.sidecar import Sidecar

FORMATS = ("png", "exr")


def write_image(path: Path, pixels16: np.ndarray, metadata: dict, bits: int = 16) -> Path:
    """Write ``pixels16`` ``(H, W, 3) uint16`` (sRGB-encoded) to ``path`` atomically.

    ``path``'s suffix picks the format: ``.png`` (``bits`` 8 or 16) or ``.exr`` (linear
    half float). ``metadata`` values are stored as JSON strings under ``pushbroom:<key>``.
    The file is written to a temporary name in the same folder, then renamed: a killed
    write leaves the old file or the new one, never a partial file under ``path``.
    """
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

    path = Path(path)
    kind = path.suffix.lower().lstrip(".")
    if kind not in FORMATS:
        raise ValueError(f"{path}: image format: expected one of {FORMATS}, got {kind!r}")
    pixels16 = np.asarray(pixels16)
    if pixels16.ndim != 3 or pixels16.shape[2] != 3 or pixels16.dtype != np.uint16:
        raise ValueError(f"{path}: pixels: expected (H, W, 3) uint16, got {pixels16.shape} {pixels16.dtype}")
    height, width = pixels16.shape[:2]
    if kind == "exr":
        data, pixel_type = linear_from_srgb16(pixels16).astype(np.float32), oiio.HALF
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
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

    path = Path(path)
    with files.atomic(path) as temporary:  # .cam1.tmp-<pid>.png: the suffix picks the format
        output = oiio.ImageOutput.create(str(temporary))
        if output is None or not output.open(str(temporary), spec):
            raise OSError(f"{path}: cannot write: {oiio.geterror()}")
        try:
            if not output.write_image(data):
                raise OSError(f"{path}: cannot write: {output.geterror()}")
        finally:
            output.close()
    return path


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))


def png_problem(data: bytes) -> str | None:
    """Why ``data`` is not a whole, undamaged PNG, or None when it is (no decoder, so no libpng noise).

    Checks the signature, every chunk's length and CRC, the header, the end chunk (and
    nothing after it), and that the pixel data inflates to exactly the size the header gives.
    """
    if not data:
        return "the file is empty"
    if not data.startswith(PNG_SIGNATURE):
        return f"not a PNG (the first bytes are {data[:8]!r}, not the PNG signature)"
    pos, header, pixels, ended = len(PNG_SIGNATURE), None, [], False
    while pos < len(data) and not ended:
        if pos + 12 > len(data):
            return f"the PNG is truncated ({len(data)} bytes, no end chunk)"
        length = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if end > len(data):
            return f"the PNG is truncated ({len(data)} bytes: chunk {kind!r} at byte {pos} runs past the end)"
        if zlib.crc32(data[pos + 4 : pos + 8 + length]) != int.from_bytes(data[end - 4 : end], "big"):
            return f"the PNG is corrupt (chunk {kind!r} at byte {pos}: CRC mismatch)"
        body = data[pos + 8 : pos + 8 + length]
        if header is None and kind != b"IHDR":
            return f"the PNG is corrupt (the first chunk is {kind!r}, not IHDR)"
        if kind == b"IHDR":
            header = body
        elif kind == b"IDAT":
            pixels.append(body)
        ended = kind == b"IEND"
        pos = end
    if not ended:
        return f"the PNG is truncated ({len(data)} bytes, no end chunk)"
    if pos != len(data):
        return f"the PNG is corrupt ({len(data) - pos} bytes after its end chunk)"
    if len(header) != 13 or header[9] not in _PNG_CHANNELS:
        return "the PNG is corrupt (its IHDR header is malformed)"
    width, height = int.from_bytes(header[0:4], "big"), int.from_bytes(header[4:8], "big")
    bits_per_pixel = header[8] * _PNG_CHANNELS[header[9]]
    passes = ((0, 0, 1, 1),) if header[12] == 0 else _ADAM7
    expected = 0
    for x0, y0, dx, dy in passes:
        columns, rows = max(0, math.ceil((width - x0) / dx)), max(0, math.ceil((height - y0) / dy))
        if columns and rows:
            expected += rows * (1 + math.ceil(columns * bits_per_pixel / 8))
    inflate, produced = zlib.decompressobj(), 0
    try:
        for chunk in pixels:  # streamed, in bounded pieces: a hostile file cannot make us allocate much
            while chunk and produced <= expected:
                out = inflate.decompress(chunk, 1 << 20)
                produced += len(out)
                chunk = inflate.unconsumed_tail
    except zlib.error as error:
        return f"the PNG is corrupt (its pixel data does not inflate: {error})"
    if produced != expected or not inflate.eof:
        return (
            f"the PNG is corrupt (its pixel data inflates to {produced} bytes{'' if inflate.eof else ' and stops'}, "
            f"its header says {expected})"
        )
    return None


def read_image(path: Path) -> tuple[np.ndarray, dict]:
    """A panorama and its ``pushbroom:`` metadata: ``(H, W, 3)`` array (file's type), dict."""
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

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


def metadata(sidecar: Sidecar) -> dict:
    """The ``pushbroom:`` metadata of a camera's panorama: its sidecar's camera record, repeated.

    ``camera``, ``scenario`` (names), ``intrinsics``, ``trajectory_spec``, ``column_poses``
    ``(W, 6)`` rad / m and ``pose_fields``; :func:`image_problem` checks an image against it.
    """
    block = sidecar.camera_record.block
    return {
        "camera": sidecar.camera_name,
        "scenario": sidecar.scenario.name,
        "intrinsics": block["intrinsics"],
        "trajectory_spec": block["trajectory"]["spec"],
        "column_poses": block["trajectory"]["column_poses"],
        "pose_fields": block["trajectory"]["pose_fields"],
    }


@dataclass(frozen=True)
class ImageProblem:
    """Why a sidecar's panorama is not the one it describes: ``field`` and ``text``.

    ``text`` follows "the image <path>", e.g. ``is 7 x 5 with 3 channels, the sidecar records ...``.
    """

    image: Path
    field: str
    text: str

    def __str__(self) -> str:
        return f"the image {self.image} {self.text}"


def image_problem(sidecar: Sidecar) -> ImageProblem | None:
    """What is wrong with the panorama of a loaded sidecar, or None when it is the one described.

    Checks, in this order: the file exists and is a regular file; its bytes are a whole,
    undamaged image (PNG: every chunk's CRC, the pixel data inflating to exactly the size
    the header gives; EXR: every pixel decodes); its size is the sidecar's with 3
    channels; its ``pushbroom:`` metadata names the sidecar's camera and scenario with the
    same intrinsics and column poses (so ``cam2.png`` copied over ``cam1.png`` is caught).
    """
    import OpenImageIO as oiio  # OpenImageIO loads only when an image is read or written

    image = Path(sidecar.image)
    if not image.exists():
        return ImageProblem(image, "<file>", "is missing")
    if not image.is_file():
        return ImageProblem(image, "<file>", "is not a regular file")
    kind = image.suffix.lower().lstrip(".")
    if kind == "png":
        problem = png_problem(image.read_bytes())
        if problem:
            return ImageProblem(image, "<png>", f"cannot be read ({problem})")
    reader = oiio.ImageInput.open(str(image))
    if reader is None:
        return ImageProblem(image, "<file>", f"cannot be read ({oiio.geterror().strip() or 'unknown format'})")
    try:
        spec = reader.spec()
        found = (spec.width, spec.height, spec.nchannels)
        metadata = {a.name.split(":", 1)[1]: a.value for a in spec.extra_attribs if a.name.startswith("pushbroom:")}
        pixels = (
            reader.read_image(format="float")
            if kind == "exr" and found[:2] == (sidecar.camera.width, sidecar.camera.height)
            else 0
        )
        decode_error = reader.geterror() if pixels is None else ""
    finally:
        reader.close()
    expected = sidecar.camera.width, sidecar.camera.height, 3
    if found != expected:
        return ImageProblem(
            image,
            "size",
            f"is {found[0]} x {found[1]} with {found[2]} channels, "
            f"the sidecar records {expected[0]} x {expected[1]} with 3",
        )
    if pixels is None:
        return ImageProblem(image, "<exr>", f"cannot be read ({decode_error.strip() or 'the pixels do not decode'})")
    return _metadata_problem(image, metadata, sidecar)


def _metadata_problem(image: Path, metadata: dict, sidecar: Sidecar) -> ImageProblem | None:
    """The image's ``pushbroom:`` metadata against the sidecar (render writes both from one camera)."""
    try:
        values = {key: json.loads(value) for key, value in metadata.items()}
    except (TypeError, ValueError):
        return ImageProblem(image, "metadata", "has pushbroom: metadata that is not JSON")
    block = sidecar.camera_record.block
    wanted = {
        "camera": sidecar.camera_name,
        "scenario": sidecar.scenario.name,
        "intrinsics": block["intrinsics"],
    }
    for key, value in wanted.items():
        if key not in values:
            return ImageProblem(
                image,
                f"metadata.{key}",
                f"has no pushbroom:{key} metadata (render writes it); it is not a panorama render wrote",
            )
        if values[key] != value:
            return ImageProblem(
                image,
                f"metadata.{key}",
                f"is the panorama of {key} {values[key]!r} (its metadata), "
                f"the sidecar {sidecar.path.name} describes {value!r}",
            )
    poses = values.get("column_poses")
    try:
        same = np.array_equal(np.asarray(poses, dtype=np.float64), np.asarray(block["trajectory"]["column_poses"]))
    except (TypeError, ValueError):
        same = False
    if not same:
        return ImageProblem(
            image,
            "metadata.column_poses",
            f"was rendered with other column poses than the sidecar {sidecar.path.name} records",
        )
    return None
