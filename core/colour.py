"""The one sRGB transfer function of the project (IEC 61966-2-1), both directions.

POV-Ray renders with ``assumed_gamma 1`` and stores sRGB: a linear pigment ``rgb`` (0..1)
is stored in an 8-bit file as ``round(255 * srgb_from_linear(rgb))``. Arrays of any shape,
values clipped to ``[0, 1]``, float64 out.

>>> srgb8_from_linear([1.0, 0.5, 0.0])
(255, 188, 0)
>>> round(float(linear_from_srgb(srgb_from_linear(0.25))), 12)
0.25
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike


def srgb_from_linear(linear: ArrayLike) -> np.ndarray:
    """Linear ``[0, 1]`` -> sRGB-encoded ``[0, 1]``, same shape."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def linear_from_srgb(encoded: ArrayLike) -> np.ndarray:
    """Inverse of :func:`srgb_from_linear`: sRGB-encoded ``[0, 1]`` -> linear ``[0, 1]``, same shape."""
    x = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


@functools.cache
def _linear_of_16bit() -> np.ndarray:
    """:func:`linear_from_srgb` of every 16-bit code ``k / 65535``, ``(65536,)`` (read-only)."""
    table = linear_from_srgb(np.arange(65536, dtype=np.uint16) / 65535.0)
    table.flags.writeable = False
    return table


def linear_from_srgb16(pixels16: ArrayLike) -> np.ndarray:
    """``linear_from_srgb(pixels16 / 65535.0)``: for a ``uint16`` array read from a table of the 65536 codes.

    The same numbers bit for bit (each entry is that expression of its code: the same
    elementwise operations), for ~1/6 of the CPU of a panorama's worth of ``np.power``.
    Another dtype is computed by that expression.
    """
    pixels16 = np.asarray(pixels16)
    if pixels16.dtype != np.uint16:
        return linear_from_srgb(pixels16 / 65535.0)
    return _linear_of_16bit()[pixels16]


def srgb8_from_linear(linear: ArrayLike) -> tuple[int, ...]:
    """The 8-bit values POV-Ray stores for a linear colour ``(3,)`` (``assumed_gamma 1``, sRGB file)."""
    return tuple(int(c) for c in np.round(255.0 * srgb_from_linear(linear)).astype(int))
