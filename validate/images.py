"""Reading panoramas and writing figures: colour encodings and atomic PNG writes.

Arrays are ``(row, col, channel)`` = ``(v, u, c)`` with channels in **RGB** order (OpenCV's
BGR appears only inside the drawing and writing calls, where it is converted on the line).
A PNG panorama stores sRGB-encoded values (``Marker.srgb8`` is "as stored in an 8-bit PNG");
an OpenEXR panorama stores linear values.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from core import files

# The sRGB transfer function (IEC 61966-2-1) has one definition: core.colour.
from core.colour import linear_from_srgb, linear_from_srgb16, srgb_from_linear
from render.images import PNG_SIGNATURE, png_problem


class ImageError(ValueError):
    """A panorama that cannot be read, or is not an RGB image; the message names the file."""


def read_panorama(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a panorama as ``(encoded, linear)``, both ``(H, W, 3)`` float64 RGB in ``[0, 1]``.

    ``encoded`` is what a display shows (sRGB), ``linear`` is proportional to radiance
    (what antialiasing averaged). PNG (8 or 16 bit) is decoded as sRGB; EXR as linear.
    """
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: panorama not found")
    if path.suffix.lower() == ".exr":
        import OpenImageIO as oiio  # EXR needs OpenImageIO; OpenCV builds often lack it

        image_in = oiio.ImageInput.open(str(path))
        if image_in is None:
            raise ImageError(f"{path}: cannot open: {oiio.geterror()}")
        try:
            pixels = image_in.read_image(format="float")
        finally:
            image_in.close()
        if pixels is None or pixels.ndim != 3 or pixels.shape[2] < 3:
            raise ImageError(f"{path}: expected an RGB image, got {None if pixels is None else pixels.shape}")
        linear = np.clip(np.asarray(pixels[..., :3], dtype=np.float64), 0.0, 1.0)
        return srgb_from_linear(linear), linear
    if path.suffix.lower() == ".png":  # checked first: OpenCV's libpng prints its errors on stderr
        problem = png_problem(path.read_bytes())
        if problem:
            raise ImageError(
                f"{path}: cannot be read as an image: {problem}; "
                "re-render it (python -m render SCENARIO.toml --force, or validate --force)"
            )
    stored = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if stored is None:
        raise ImageError(
            f"{path}: cannot be read as an image: {_why_unreadable(path)}; "
            "re-render it (python -m render SCENARIO.toml --force, or validate --force)"
        )
    if stored.ndim != 3 or stored.shape[2] < 3:
        raise ImageError(f"{path}: expected an RGB image, got shape {stored.shape}")
    if stored.dtype == np.uint8:
        scale = 255.0
    elif stored.dtype == np.uint16:
        scale = 65535.0
    else:
        raise ImageError(f"{path}: expected 8- or 16-bit channels, got {stored.dtype}")
    rgb = stored[..., 2::-1]  # BGR(A) to RGB
    encoded = rgb.astype(np.float64) / scale
    # a 16-bit panorama's linear values from the table of its codes (the same numbers)
    return encoded, linear_from_srgb16(rgb) if stored.dtype == np.uint16 else linear_from_srgb(encoded)


def _why_unreadable(path: Path) -> str:
    """Why OpenCV could not decode ``path``: empty, not a PNG, a PNG cut short or damaged."""
    data = path.read_bytes()
    if not data:
        return "the file is empty"
    if path.suffix.lower() == ".png" or data.startswith(PNG_SIGNATURE):
        return png_problem(data) or f"the PNG is corrupt ({len(data)} bytes: it does not decode)"
    return f"not an image format OpenCV reads ({len(data)} bytes)"


def to_display8(encoded: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` RGB in ``[0, 1]`` to 8-bit **BGR** for OpenCV drawing."""
    return np.ascontiguousarray((np.clip(encoded, 0, 1) * 255 + 0.5).astype(np.uint8)[..., ::-1])


#: zlib level of the figures: 6 writes the same pixels ~6x faster than 9, files ~3 % larger
#: (fig4a's dense figure at the CI size: 0.64 s -> 0.10 s; docs/bench.md, "CI time").
PNG_COMPRESSION = 6


def write_png(path: str | Path, bgr8: np.ndarray) -> Path:
    """Write an 8-bit BGR image atomically (:func:`core.files.write_bytes`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, data = cv2.imencode(".png", bgr8, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:
        raise ImageError(f"{path}: PNG encoding failed")
    files.write_bytes(path, data.tobytes())
    return path


def read_png8(path: str | Path) -> np.ndarray:
    """Read an 8-bit BGR PNG (a figure); raises :class:`ImageError` naming the file."""
    path = Path(path)
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ImageError(f"{path}: not found or not an image")
    return image
