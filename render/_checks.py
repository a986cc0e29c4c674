"""``check_count``: a render parameter (``jobs``, ``band``, ...) as a whole number >= 1.

The check itself is :func:`pushbroom._checks.whole`, the project's one whole-number check
(pure, the lowest layer); this name stays for the modules that import it from here.
"""

from __future__ import annotations

from pushbroom._checks import whole


def check_count(value: object, name: str, *, optional: bool = False) -> int | None:
    """``value`` as an int >= 1 (``None`` passes when ``optional``); else ValueError naming ``name``.

    >>> check_count(0, "band")
    Traceback (most recent call last):
    ...
    ValueError: band: expected a whole number >= 1, got 0
    """
    return whole(value, name, 1, optional=optional)
