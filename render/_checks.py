"""Checks of render parameters: a bad value raises ValueError naming the parameter."""

from __future__ import annotations


def check_count(value, name: str, *, optional: bool = False) -> int | None:
    """``value`` as an int >= 1 (``None`` passes when ``optional``); else ValueError naming ``name``.

    >>> check_count(0, "band")
    Traceback (most recent call last):
    ...
    ValueError: band: expected a whole number >= 1, got 0
    """
    if value is None and optional:
        return None
    try:
        ok = not isinstance(value, bool) and int(value) == value and value >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name}: expected a whole number >= 1{' or None' if optional else ''}, got {value!r}")
    return int(value)
