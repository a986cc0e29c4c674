"""Reading a POV-Ray scene file of the user's: its own camera and its ``assumed_gamma``, from literal SDL.

Only literal values are read (comments skipped): :func:`scene_camera` (one ``camera { }``
statement's ``location``, ``look_at``, ...), :func:`scene_gamma` (``assumed_gamma`` and
``#version``, for the marker pigments of :func:`scenes.external.marker_pigment`).
"""

from __future__ import annotations

import re


def scene_gamma(text: str):
    """The ``assumed_gamma`` a scene file sets: ``(G, None)``, ``("off", None)`` or ``(None, problem)``.

    Read from literal ``assumed_gamma <number>`` in the file's own text: every one must agree.
    None at all: 1.0 when the file's last ``#version`` is >= 3.7 (or absent), ``"off"`` below.
    """
    clean = _strip_comments(text)
    values = {float(m[1]) for m in re.finditer(rf"\bassumed_gamma\s+({_NUMBER})(?![\w.])", clean)}
    if re.search(r"\bassumed_gamma\s+(?![-+.\d])", clean):
        return None, "the scene file sets assumed_gamma to something other than a literal number"
    if len(values) > 1:
        return None, f"the scene file sets assumed_gamma to {sorted(values)}"
    if values:
        return values.pop(), None
    versions = re.findall(rf"#version\s+({_NUMBER})", clean)
    return ("off" if versions and float(versions[-1]) < 3.7 else 1.0), None


# --- the scene's own camera -------------------------------------------------------------------

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_LITERAL = re.compile(rf"<\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*>")


def _strip_comments(text: str) -> str:
    """``text`` with ``//`` and ``/* */`` comments blanked (line numbers kept) and strings kept."""
    out, n, size = [], 0, len(text)
    while n < size:
        if text.startswith("//", n):
            end = text.find("\n", n)
            n = size if end < 0 else end
        elif text.startswith("/*", n):
            end = text.find("*/", n + 2)
            end = size if end < 0 else end + 2
            out.append(re.sub(r"[^\n]", " ", text[n:end]))
            n = end
        elif text[n] == '"':
            end = text.find('"', n + 1)
            end = size if end < 0 else end + 1
            out.append(text[n:end])
            n = end
        else:
            out.append(text[n])
            n += 1
    return "".join(out)


def scene_camera(text: str) -> dict:
    """The scene's ``camera { ... }`` statement: literal ``location`` and ``look_at``, scene units.

    Returns ``{"line", "location", "look_at", "problem"}``: ``location`` / ``look_at`` are
    lists of 3 numbers or None, ``problem`` says why a value is missing (no camera, several
    cameras, a value that is not a literal vector). Only the file's own text is read (not
    what it includes), without evaluating ``#if``.
    """
    clean = _strip_comments(text)
    starts = [m for m in re.finditer(r"(?<![#\w])camera\s*\{", clean)]
    if not starts:
        return {"line": None, "location": None, "look_at": None, "problem": "the scene file has no camera statement"}
    lines = [clean.count("\n", 0, m.start()) + 1 for m in starts]
    if len(starts) > 1:
        return {
            "line": lines[-1],
            "location": None,
            "look_at": None,
            "problem": f"the scene file has {len(starts)} camera statements (lines "
            f"{', '.join(map(str, lines))}; which one counts may depend on #if)",
        }
    depth, n = 0, starts[0].end() - 1
    while n < len(clean):
        depth += {"{": 1, "}": -1}.get(clean[n], 0)
        if depth == 0:
            break
        n += 1
    block = clean[starts[0].end() : n]
    result = {"line": lines[0], "location": None, "look_at": None, "problem": None}
    problems = []
    for key in ("location", "look_at"):
        match = re.search(rf"\b{key}\b\s*([^\n]*)", block)
        if match is None:
            problems.append(f"its camera (line {lines[0]}) has no {key}")
            continue
        literal = _LITERAL.match(match[1])
        if literal is None:
            problems.append(f"its camera's {key} (line {lines[0]}) is not a literal vector: {match[1].strip()!r}")
        else:
            result[key] = [float(x) for x in literal.groups()]
    result["problem"] = "; ".join(problems) or None
    return result
