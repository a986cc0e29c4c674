"""Input checks at the public edge: shapes, finiteness, whole numbers (``pushbroom``, ``render``, ``scenes``).

Every check raises ``ValueError`` whose message names the argument, what was expected and
what came, e.g. ``points: expected shape (N, 3), got (5, 2)``.
"""

from __future__ import annotations

import numpy as np


def as_array(value, name: str, shape: str | None = None, *, finite: bool = True) -> np.ndarray:
    """Return ``value`` as a float64 array, checking its shape and finiteness.

    ``shape`` is a comma-separated pattern: an integer fixes a dimension, a name
    (``N``, ``W``) admits any size, and a leading ``...`` admits any leading dimensions.

    >>> as_array([[1, 2, 3]], "points", "N,3").shape
    (1, 3)
    >>> as_array([1, 2], "points", "N,3")
    Traceback (most recent call last):
    ...
    ValueError: points: expected shape (N, 3), got (2,)
    """
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "USV":  # text is not a number, even when it spells one
            raise TypeError
        array = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        text = repr(value)
        raise ValueError(
            f"{name}: expected numbers"
            f"{' of shape (' + shape.replace(',', ', ') + ')' if shape else ''}, "
            f"got {text if len(text) <= 80 else text[:77] + '...'}"
        ) from None
    if shape is not None:
        check_shape(array, name, shape)
    if finite and not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"{name}: expected finite values, got {bad} NaN or infinite of {array.size}")
    return array


def check_shape(array: np.ndarray, name: str, shape: str) -> None:
    """Raise ``ValueError`` unless ``array.shape`` matches the pattern ``shape``."""
    parts = [p.strip() for p in shape.split(",") if p.strip()]
    leading = bool(parts) and parts[0] == "..."
    dims = parts[1:] if leading else parts
    expected = "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"
    ok = array.ndim >= len(dims) if leading else array.ndim == len(dims)
    if ok:
        tail = array.shape[array.ndim - len(dims) :]
        ok = all(not d.isdigit() or int(d) == n for d, n in zip(dims, tail, strict=True))
    if not ok:
        raise ValueError(f"{name}: expected shape {expected}, got {tuple(array.shape)}")


def real(value, name: str, expected: str = "a finite number") -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is one finite real number.

    Booleans, text, ``None`` and arrays of more than one value are rejected.

    >>> real(None, "f")
    Traceback (most recent call last):
    ...
    ValueError: f: expected a finite number, got None
    """
    try:
        ok = not isinstance(value, (bool, np.bool_, str, bytes)) and np.ndim(value) == 0
        number = float(value) if ok else np.nan
    except (TypeError, ValueError, OverflowError):
        number = np.nan
    if not np.isfinite(number):
        raise ValueError(f"{name}: expected {expected}, got {value!r}")
    return number


def positive(value, name: str) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is a finite number > 0."""
    expected = "a finite number > 0"
    number = real(value, name, expected)
    if number <= 0:
        raise ValueError(f"{name}: expected {expected}, got {value!r}")
    return number


def whole_problem(value, minimum: int, unit: str | None = None) -> str | None:
    """What is wrong with ``value`` as a whole number >= ``minimum`` (``None`` when nothing is).

    The one whole-number test of the project: ``pushbroom`` (:func:`whole`), ``render``'s
    parameters (``jobs``, ``band``, ``threads``) and its command-line types
    (``render.argtypes.whole_number``) all use it. Booleans and text are not numbers; a float
    that is whole (``3.0``) is.

    >>> whole_problem(3, 1) is None
    True
    >>> whole_problem(0, 1)
    'expected a whole number >= 1, got 0'
    """
    try:
        ok = not isinstance(value, (bool, np.bool_, str, bytes)) and int(value) == value and value >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    return None if ok else f"expected a whole number{f' of {unit}' if unit else ''} >= {minimum}, got {value!r}"


def whole(value, name: str, minimum: int, unit: str | None = None, *, optional: bool = False) -> int | None:
    """Return ``value`` as an int, raising ``ValueError`` unless it is a whole number >= ``minimum``.

    ``unit`` names what is counted in the message; ``optional``: ``None`` passes (and is returned).

    >>> whole("ten", "height", 1, "pixels")
    Traceback (most recent call last):
    ...
    ValueError: height: expected a whole number of pixels >= 1, got 'ten'
    >>> whole(0, "band", 1, optional=True)
    Traceback (most recent call last):
    ...
    ValueError: band: expected a whole number >= 1 or None, got 0
    """
    if value is None and optional:
        return None
    problem = whole_problem(value, minimum, unit)
    if problem is not None:
        if optional:
            problem = problem.replace(", got", " or None, got", 1)
        raise ValueError(f"{name}: {problem}")
    return int(value)


def read_only(array: np.ndarray) -> np.ndarray:
    """Mark ``array`` read-only and return it (cached arrays are never mutated)."""
    array.flags.writeable = False
    return array
