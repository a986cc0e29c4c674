"""argparse types shared by the command lines of ``render`` and ``validate``."""

from __future__ import annotations

import argparse


def whole_number(least: int):
    """argparse type: a whole number >= ``least``; the message names what came.

    >>> whole_number(1)("3")
    3
    >>> whole_number(2)("1")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a whole number >= 2, got 1
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {value}")
        return value
    parse.__name__ = f"whole number >= {least}"
    return parse
