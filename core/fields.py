"""Typed reading of TOML tables: every problem names the file and the dotted field.

A :class:`Table` wraps one TOML table (a ``dict``) with its file and dotted prefix. Reading a
key checks its type and range and records it as used; :meth:`Table.done` then rejects any key
that was not read, with a "did you mean" hint. Errors are :class:`ScenarioError`
(``scenes.ScenarioError``): scenario files and the trajectory tables of sidecars are read
with it (``scenes/``, :mod:`core.trajectories`).
"""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any


class ScenarioError(ValueError):
    """A bad scenario: the message is ``"<file>: <dotted.field>: <problem>"``."""


#: Bytes: the largest scenario (TOML) file read; the shipped ones are a few kB.
MAX_TOML_BYTES = 4 * 2**20
#: Characters of a quoted value kept in a message (a 10 MB name is cut, not printed whole).
MAX_QUOTED = 80
_QUOTED = re.compile(f"'[^'\\n]{{{MAX_QUOTED + 1},}}'|\"[^\"\\n]{{{MAX_QUOTED + 1},}}\"")


def shorten_quoted(text: str) -> str:
    """``text`` with each quoted value longer than :data:`MAX_QUOTED` characters cut, its length said.

    >>> shorten_quoted("name: got '" + "x" * 200 + "'")
    "name: got 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...' (202 characters)"
    """
    return _QUOTED.sub(lambda m: f"{m[0][: MAX_QUOTED + 1]}...{m[0][0]} ({len(m[0])} characters)", text)


def read_toml(path: Path | str, source: str | None = None) -> dict:
    """The TOML table of the file ``path``, read with bounds; every problem a :class:`ScenarioError`.

    Refused, naming ``source`` (the path as given): a file that is not a regular file (a
    folder, ``/dev/zero``, a pipe), one over :data:`MAX_TOML_BYTES`, text that is not UTF-8,
    TOML syntax errors, and nesting too deep for the parser.
    """
    source = str(path) if source is None else source
    try:
        with open(path, "rb") as stream:
            mode = os.fstat(stream.fileno()).st_mode
            if not stat.S_ISREG(mode):
                kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a device, pipe or socket)"
                raise ScenarioError(f"{source}: cannot read: expected a TOML file, got {kind}")
            data = stream.read(MAX_TOML_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{source}: cannot read: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{source}: cannot read: expected a TOML file, got a folder") from None
    except OSError as error:  # no permission, ...
        raise ScenarioError(f"{source}: cannot read: {error.strerror or error}") from None
    if len(data) > MAX_TOML_BYTES:
        raise ScenarioError(
            f"{source}: cannot read: larger than {MAX_TOML_BYTES // 2**20} MiB; a scenario file is a few kB"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(
            f"{source}: <encoding>: expected UTF-8 text (TOML), got byte "
            f"0x{error.object[error.start]:02x} at offset {error.start}"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: <toml syntax>: {shorten_quoted(str(error))}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: <toml syntax>: arrays or tables nested too deeply") from None


_MISSING = object()

_TYPE_NAMES = {
    bool: "a boolean",
    int: "an integer",
    float: "a number",
    str: "a string",
    dict: "a table",
    list: "an array",
}


def _kind(value) -> str:
    if isinstance(value, bool):
        return f"boolean {value!r}".replace("True", "true").replace("False", "false")
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if isinstance(value, str):
        return f"string {value!r}"
    return f"{type(value).__name__} {value!r}"


class Table:
    """A TOML table being read: ``source`` (file name) and dotted ``prefix`` for messages."""

    def __init__(self, data: Any, source: str, prefix: str):
        self.source, self.prefix = source, prefix
        if not isinstance(data, dict):
            self.fail(None, f"expected a table, got {_kind(data)}")
        self.data = data
        self.used: set[str] = set()

    # --- messages
    def where(self, key: str | None) -> str:
        return ".".join(p for p in (self.prefix, key) if p) or "<top level>"

    def fail(self, key: str | None, problem: str):
        raise ScenarioError(f"{self.source}: {self.where(key)}: {shorten_quoted(problem)}")

    # --- access
    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default=_MISSING):
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                self.fail(key, "missing (required)")
            return default
        return self.data[key]

    def table(self, key: str, default=_MISSING) -> Table:
        value = self.raw(key, {} if default is not _MISSING else _MISSING)
        return Table(value, self.source, self.where(key))

    def string(self, key: str, default=_MISSING, choices=None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"expected one of {', '.join(map(repr, choices))}, got {value!r}" + hint(value, choices))
        return value

    def boolean(self, key: str, default=_MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {_kind(value)}")
        return value

    def integer(self, key: str, default=_MISSING, lo=None, hi=None) -> int:
        value = self.raw(key, default)
        return check_integer(value, self, key, lo, hi)

    def number(self, key: str, default=_MISSING, lo=None, hi=None, lo_open=False) -> float:
        return check_number(self.raw(key, default), self, key, lo, hi, lo_open)

    def numbers(self, key: str, length: int, default=_MISSING) -> list[float]:
        value = self.raw(key, default)
        return check_numbers(value, self, key, length)

    def expect(self, keys, required=()) -> None:
        """Declare the table's keys; reject unknown ones now, before a missing key is reported.

        A misspelt required key (``focal`` for ``f``) is then reported as what it is, an
        unknown key, together with the key it leaves missing, instead of only "missing". The
        hint is the closest known key, else the closest missing required one.
        """
        keys = list(keys)
        unknown = [key for key in self.data if key not in keys]
        if not unknown:
            return
        missing = [key for key in required if key not in self.data]
        key = unknown[0]
        suggestion = hint(key, keys)
        if not suggestion and missing:
            closest = difflib.get_close_matches(str(key), missing, n=1, cutoff=0.0)
            suggestion = f" (did you mean {(closest or missing)[0]!r}?)"
        also = "".join(f"; {self.where(name)}: missing (required)" for name in missing)
        self.fail(key, "unknown key" + suggestion + also)

    def done(self) -> None:
        """Reject keys that were never read."""
        for key in self.data:
            if key not in self.used:
                self.fail(key, "unknown key" + hint(key, sorted(self.used)))


def hint(word: str, choices) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_integer(value, table: Table, key: str, lo=None, hi=None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        table.fail(key, f"expected an integer, got {_kind(value)}")
    _range(value, table, key, lo, hi, False)
    return int(value)


def check_number(value, table: Table, key: str, lo=None, hi=None, lo_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        table.fail(key, f"expected a number, got {_kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        table.fail(key, f"expected a finite number, got {value!r}")
    _range(value, table, key, lo, hi, lo_open)
    return value


def check_numbers(value, table: Table, key: str, length: int) -> list[float]:
    if not isinstance(value, list):
        table.fail(key, f"expected an array of {length} numbers, got {_kind(value)}")
    if len(value) != length:
        table.fail(key, f"expected {length} numbers, got {len(value)}")
    return [check_number(item, table, f"{key}[{n}]") for n, item in enumerate(value)]


def _range(value, table, key, lo, hi, lo_open):
    if lo is not None and (value <= lo if lo_open else value < lo):
        table.fail(key, f"expected a value {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and value > hi:
        table.fail(key, f"expected a value <= {hi}, got {value!r}")
