"""argparse types shared by the command lines of ``render`` and ``validate``."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from pushbroom.checks import whole_problem


def whole_number(least: int) -> Callable[[str], int]:
    """argparse type: a whole number >= ``least``; the message names what came.

    The test is :func:`pushbroom.checks.whole_problem`, the project's one whole-number check.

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
            value = text
        problem = whole_problem(value, least)
        if problem is not None:
            raise argparse.ArgumentTypeError(problem)
        return value

    parse.__name__ = f"whole number >= {least}"
    return parse
