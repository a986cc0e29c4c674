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


def srgb8_from_linear(linear: ArrayLike) -> tuple[int, ...]:
    """The 8-bit values POV-Ray stores for a linear colour ``(3,)`` (``assumed_gamma 1``, sRGB file)."""
    return tuple(int(c) for c in np.round(255.0 * srgb_from_linear(linear)).astype(int))
