"""A small TOML writer for the scenario files the dataset draws (tomllib only reads).

Handles what a scenario needs: strings, booleans, integers, finite floats (``repr``, which
reads back bit-identical), arrays of those, nested tables (``[a.b]``) and arrays of tables
(``[[a.b]]``). Keys are bare words (letters, digits, ``_``, ``-``).

>>> import tomllib
>>> text = dumps({"name": "p", "width": 160, "scene": {"seed": 3, "features": [{"id": 1}]}})
>>> tomllib.loads(text) == {"name": "p", "width": 160, "scene": {"seed": 3, "features": [{"id": 1}]}}
True
"""

from __future__ import annotations

import json
import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(key: str) -> str:
    if not _BARE.match(key):
        raise ValueError(f"TOML key {key!r}: expected letters, digits, '_' or '-'")
    return key


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML value {value!r}: expected a finite number")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string (\" \\ \uXXXX escapes)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise ValueError(f"TOML value {value!r}: unsupported type {type(value).__name__}")


def _is_table_array(value) -> bool:
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, dict) for v in value)


def _table(data: dict, path: tuple[str, ...], lines: list[str], comments: dict) -> None:
    plain = [(k, v) for k, v in data.items() if not isinstance(v, dict) and not _is_table_array(v)]
    for key, value in plain:
        lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in data.items():
        sub = (*path, _key(key))
        if isinstance(value, dict):
            lines.append("")
            if ".".join(sub) in comments:
                lines.append(f"# {comments['.'.join(sub)]}")
            lines.append(f"[{'.'.join(sub)}]")
            _table(value, sub, lines, comments)
        elif _is_table_array(value):
            for item in value:
                lines.append("")
                lines.append(f"[[{'.'.join(sub)}]]")
                _table(item, sub, lines, comments)


def dumps(data: dict, header: str = "", comments: dict | None = None) -> str:
    """``data`` as TOML text; ``header`` lines become ``#`` comments at the top.

    ``comments`` maps a dotted table name (``"scene.params"``) to a comment line above it.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    _table(data, (), lines, comments or {})
    return "\n".join(lines).strip("\n") + "\n"
