"""Reading a POV-Ray scene file of the user's: its own camera and its ``assumed_gamma``, from literal SDL.

Only literal values are read (comments skipped): :func:`scene_camera` (one ``camera { }``
statement's ``location``, ``look_at``, ...), :func:`scene_handedness` (the handedness of its
cameras, POV-Ray's rule), :func:`scene_gamma` (``assumed_gamma`` and
``#version``, for the marker pigments of :func:`scenes.external.marker_pigment`).
"""

from __future__ import annotations

import math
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
    moved = re.search(r"\b(translate|rotate|scale|matrix|transform)\b", block)
    if moved is not None:  # POV-Ray moves the camera after its location and look_at: they are not where it is
        result["problem"] = (
            f"its camera (line {lines[0]}) is moved by {moved[1]!r} after its location and look_at, "
            "so they are not where it looks from"
        )
        return result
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


# --- the handedness of the scene's cameras ----------------------------------------------------

#: POV-Ray's default camera vectors (``right`` is ``1.33 x``; only directions matter here).
_DEFAULT_VECTORS = {"right": (1.0, 0.0, 0.0), "up": (0.0, 1.0, 0.0), "direction": (0.0, 0.0, 1.0)}
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: A positive scale factor of a camera vector: a number, ``image_width / image_height``, ...
_FACTOR = rf"(?:{_NUMBER}|image_width|image_height|\(\s*image_width\s*/\s*image_height\s*\))"
_VECTOR_EXPR = re.compile(
    rf"([-+]?)\s*(?:({_NUMBER})\s*\*\s*)?(x|y|z|<\s*{_NUMBER}\s*,\s*{_NUMBER}\s*,\s*{_NUMBER}\s*>)"
    rf"((?:\s*[*/]\s*{_FACTOR})*)(?![\w.(<*/+-])"
)
#: Camera statements that may turn a mirror into the camera (a negative scale, a matrix).
_MIRRORING = re.compile(r"\b(scale|matrix|transform)\b")


def _camera_blocks(clean: str):
    """``(line, block text)`` of every ``camera { ... }`` statement of comment-free ``clean``."""
    for start in re.finditer(r"(?<![#\w])camera\s*\{", clean):
        depth, n = 0, start.end() - 1
        while n < len(clean):
            depth += {"{": 1, "}": -1}.get(clean[n], 0)
            if depth == 0:
                break
            n += 1
        yield clean.count("\n", 0, start.start()) + 1, clean[start.end() : n]


def _vector(expression: str):
    """The direction of a camera vector expression (``-x*image_width/image_height``, ``<1.33,0,0>``), or None."""
    match = _VECTOR_EXPR.match(expression)
    if match is None:
        return None
    sign = -1.0 if match[1] == "-" else 1.0
    if match[2] is not None:
        sign *= 1.0 if float(match[2]) > 0 else -1.0 if float(match[2]) < 0 else 0.0
    for factor in re.findall(_NUMBER, match[4] or ""):
        sign *= 1.0 if float(factor) > 0 else -1.0 if float(factor) < 0 else 0.0
    axis = match[3]
    vector = _AXES[axis] if axis in _AXES else tuple(float(c) for c in axis.strip("<> \t\n").split(","))
    return tuple(sign * c for c in vector)


def camera_handedness(line: int, block: str):
    """``(+1 or -1, None)``: POV-Ray's handedness of one camera, or ``(None, problem)``.

    POV-Ray's ``look_at`` keeps the sign of ``(up x direction) . right`` of the vectors given
    before it (its parser, ``Handedness``): ``+1`` is its default, left-handed camera (``right``
    ``x``, ``up`` ``y``, ``direction`` ``z``), ``-1`` a right-handed one (``right -x``, or ``x``
    with ``up z`` and ``direction y``). Read from literal vectors only; a camera vector after
    ``look_at``, or a ``scale`` / ``matrix`` / ``transform`` in the camera, is a problem.
    """
    if re.match(r"\s*[A-Za-z_]\w*\s*(?:[}\s]|$)", block) and not re.match(
        r"\s*(?:perspective|orthographic|fisheye|ultra_wide_angle|omnimax|panoramic|cylinder|spherical|location|"
        r"look_at|right|up|direction|sky|angle)\b",
        block,
    ):
        return None, f"its camera (line {line}) starts from a declared camera"
    mirror = _MIRRORING.search(block)
    if mirror:
        return None, f"its camera (line {line}) has a {mirror[1]} (which may mirror it)"
    vectors = dict(_DEFAULT_VECTORS)
    look_at = re.search(r"\blook_at\b", block)
    for key in vectors:
        found = list(re.finditer(rf"(?<![\w.]){key}(?![\w.])\s*", block))
        if not found:
            continue
        if look_at and found[-1].start() > look_at.start():
            return None, f"its camera's {key} (line {line}) comes after look_at"
        vector = _vector(block[found[-1].end() :])
        if vector is None:
            rest = block[found[-1].end() :].split("\n")[0]
            expression = re.split(r"\b(?:location|look_at|right|up|direction|sky|angle)\b", rest)[0].strip()
            return None, f"its camera's {key} (line {line}) is not a literal vector expression: {expression!r}"
        vectors[key] = vector
    right, up, direction = (vectors[k] for k in ("right", "up", "direction"))
    cross = (
        up[1] * direction[2] - up[2] * direction[1],
        up[2] * direction[0] - up[0] * direction[2],
        up[0] * direction[1] - up[1] * direction[0],
    )
    value = sum(a * b for a, b in zip(cross, right, strict=True))
    if value == 0:
        return None, f"its camera (line {line}) has right, up and direction in one plane"
    return (1 if value > 0 else -1), None


def _length(expression: str, aspect: float):
    """The length of a camera vector expression (``x*image_width/image_height``, ``<0, 0, 2>``, ``1.33*x``), or None.

    ``image_width / image_height`` is ``aspect`` (the image the scene's author rendered).
    """
    match = _VECTOR_EXPR.match(expression)
    if match is None:
        return None
    length = abs(float(match[2])) if match[2] is not None else 1.0
    axis = match[3]
    if axis not in _AXES:
        length *= math.sqrt(sum(float(c) ** 2 for c in axis.strip("<> \t\n").split(",")))
    values = {"image_width": aspect, "image_height": 1.0}
    for operator, factor in re.findall(
        rf"([*/])\s*(\(\s*image_width\s*/\s*image_height\s*\)|{_FACTOR})", match[4] or ""
    ):
        value = aspect if factor.startswith("(") else values.get(factor) or abs(float(factor))
        if operator == "/" and value == 0:
            return None  # POV-Ray would stop on it too
        length = length * value if operator == "*" else length / value
    return length


def scene_view(text: str, aspect: float = 4.0 / 3.0) -> dict:
    """The field of view of the scene file's camera, read from literal SDL.

    ``{"line", "horizontal", "vertical", "problem"}``, radians, POV-Ray's perspective camera:
    ``right`` (default ``1.33 x``), ``up`` (``y``), ``direction`` (``z``) as literal vector
    expressions (:func:`_length`), and ``angle A``, which sets the ``direction``'s length to
    ``|right| / (2 tan(A / 2))``; horizontal ``2 atan(|right| / 2 |direction|)``, vertical ``2
    atan(|up| / 2 |direction|)``. ``aspect``: the width / height of the image the author
    rendered, for ``image_width / image_height``. ``problem`` (the angles None): no single camera
    statement, another camera type, a vector that is not literal.
    """
    blocks = list(_camera_blocks(_strip_comments(text)))
    if len(blocks) != 1:
        return {
            "line": None,
            "horizontal": None,
            "vertical": None,
            "problem": f"the scene file has {len(blocks)} camera statements",
        }
    line, block = blocks[0]
    result = {"line": line, "horizontal": None, "vertical": None, "problem": None}
    kind = re.match(
        r"\s*(orthographic|fisheye|ultra_wide_angle|omnimax|panoramic|cylinder|spherical|mesh_camera)\b", block
    )
    if kind:
        return {**result, "problem": f"its camera (line {line}) is {kind[1]}, not perspective"}
    lengths = {"right": 1.33, "up": 1.0, "direction": 1.0}
    for key in lengths:
        found = list(re.finditer(rf"(?<![\w.]){key}(?![\w.])\s*", block))
        if found:
            value = _length(block[found[-1].end() :], aspect)
            if value is None or value == 0:
                return {**result, "problem": f"its camera's {key} (line {line}) is not a literal vector expression"}
            lengths[key] = value
    angle = re.search(rf"(?<![\w.])angle\s+({_NUMBER})(?![\w.])", block)
    if re.search(r"(?<![\w.])angle(?![\w.])", block) and angle is None:
        return {**result, "problem": f"its camera's angle (line {line}) is not a literal number"}
    if angle is not None and not 0 < float(angle[1]) < 180:
        return {**result, "problem": f"its camera's angle (line {line}) is {angle[1]}, not between 0 and 180 degrees"}
    if angle is not None:
        lengths["direction"] = 0.5 * lengths["right"] / math.tan(math.radians(float(angle[1])) / 2)
    result["horizontal"] = 2 * math.atan(0.5 * lengths["right"] / lengths["direction"])
    result["vertical"] = 2 * math.atan(0.5 * lengths["up"] / lengths["direction"])
    return result


def scene_handedness(text: str):
    """``("left" | "right", where)`` of the scene file's cameras, or ``(None, problem)``.

    Every camera statement of the file's own text must agree (:func:`camera_handedness`);
    without one, POV-Ray's default camera (left-handed) is the one its author saw.
    """
    clean = _strip_comments(text)
    blocks = list(_camera_blocks(clean))
    if not blocks:
        return "left", "POV-Ray's default camera (the scene file has none)"
    signs = set()
    for line, block in blocks:
        sign, problem = camera_handedness(line, block)
        if problem:
            return None, problem
        signs.add(sign)
    lines = ", ".join(str(line) for line, _ in blocks)
    if len(signs) > 1:
        return None, f"its cameras (lines {lines}) differ in handedness"
    return ("left" if signs.pop() > 0 else "right"), f"the scene camera (line{'s' * (len(blocks) > 1)} {lines})"


# --- the scene's objects: the file with its camera, lights' settings and atmosphere left out ----

#: Top-level statements that are not objects: left out of :func:`objects_text`'s copy (POV-Ray
#: refuses them inside a ``union``; light sources stay: an object of CSG, of no geometry unless
#: ``looks_like``).
NON_OBJECTS = ("camera", "global_settings", "background", "fog", "sky_sphere", "rainbow", "media")
_WORD = re.compile(r"[A-Za-z_]\w*")
_INCLUDE = re.compile(r'#\s*include\s+"([^"]+)"')
#: An ``#include`` of a file name that is not a literal string (``#include Name``, ``#include concat(...)``,
#: its argument with calls in it, two levels deep: ``concat("p", str(N, 0, 0), ".inc")``).
_COMPUTED_INCLUDE = re.compile(
    r'#\s*include\s+(?!")([A-Za-z_]\w*(?:\s*\((?:[^()\n]|\((?:[^()\n]|\([^()\n]*\))*\))*\)?)?)'
)
#: How :func:`objects_text` lists such an include at top level among what it leaves out.
COMPUTED_INCLUDE = "#include of a computed file name:"


def _skip(text: str, n: int) -> int:
    """The index after the comment or string starting at ``n`` (or ``n`` when none starts there)."""
    if text.startswith("//", n):
        end = text.find("\n", n)
        return len(text) if end < 0 else end
    if text.startswith("/*", n):
        end = text.find("*/", n + 2)
        return len(text) if end < 0 else end + 2
    if text[n] == '"':
        end = n + 1
        while end < len(text) and text[end] != '"':
            end += 2 if text[end] == "\\" else 1
        return min(end + 1, len(text))
    return n


def _closing(text: str, n: int, pair: str = "{}") -> int:
    """The index after the ``pair[1]`` that closes the ``pair[0]`` at ``n`` (comments and strings skipped)."""
    depth = 0
    step = {pair[0]: 1, pair[1]: -1}
    while n < len(text):
        after = _skip(text, n)
        if after != n:
            n = after
            continue
        depth += step.get(text[n], 0)
        n += 1
        if depth == 0:
            return n
    return len(text)


def _blank(text: str) -> str:
    return re.sub(r"[^\n]", " ", text)


#: Keywords of object statements: a top-level one is a part of the scene (:func:`objects_text`).
OBJECT_KEYWORDS = frozenset(
    "object sphere box cylinder cone plane torus union merge difference intersection mesh mesh2 height_field "
    "isosurface blob lathe sor prism superellipsoid text julia_fractal parametric polygon triangle "
    "smooth_triangle disc bicubic_patch cubic quartic poly polynomial quadric sphere_sweep light_source "
    "light_group ovus lemon".split()
)
#: The SDL name of part ``k`` of a scene file's objects.
PART_NAME = "Pushbroom_part_{}"
_OPENERS = ("if", "ifdef", "ifndef", "while", "for", "switch", "macro")
#: What may come before a statement (a macro call there is a statement too, not a value).
_STATEMENT_AFTER = ("", "}", ";", ")", "w", '"')


def _next(text: str, n: int) -> int:
    """The index of the next character at or after ``n`` that is no space, comment."""
    while n < len(text):
        skipped = _skip(text, n) if text[n] != '"' else n
        if skipped != n:
            n = skipped
        elif text[n].isspace():
            n += 1
        else:
            break
    return n


def objects_text(text: str, read=None, depth: int = 0, first: int = 1, where: str = "") -> tuple[str, list, list]:
    r"""The scene's objects, each top-level statement its own part: ``(copy, left out, parts)``.

    The copy is ``text`` in place (declarations, macros, ``#if``, loops, line numbers kept),
    with its top-level non-object statements blanked (:data:`NON_OBJECTS`) and every top-level
    object statement (:data:`OBJECT_KEYWORDS`), and every top-level call of a macro the text
    defines, turned into ``#declare Pushbroom_part_<k> = union { <earlier passes> <statement> }``
    (the earlier passes of a loop, kept through ``Pushbroom_previous``): parsed after the scene file itself,
    each part is what that statement instantiates (all its passes, in a ``#while``), where
    the scene places it. Top level is brace depth 0, outside comments, strings and ``#macro``
    bodies; a statement after ``=`` is a declaration and stays. ``read(name)``: the text of an
    ``#include``\ d file (None when it is not the scene's own, e.g. POV-Ray's include folder);
    one with such statements, or a function declaration (an ``#include`` kept would declare it a
    second time), is put in place of its ``#include``, treated the same way (up to 8 levels).
    ``left out``: ``["camera (line 25)", ...]``; ``parts``: ``(number, "union (line 8)",
    statement text)`` in order, numbered from ``first``.
    """
    out, left_out, parts, n, last, level, stack, macros = [], [], [], 0, "", 0, [], set()
    unions = None  # the declared unions (_unions), read when a statement may use one

    def line(at):
        return text.count("\n", 0, at) + 1

    while n < len(text):
        after = _skip(text, n)
        if after != n:
            out.append(text[n:after])
            if text[n] == '"':
                last = '"'
            n = after
            continue
        char = text[n]
        if char == "#":
            directive = re.match(r"#\s*(\w+)(?:\s+([A-Za-z_]\w*))?", text[n:])
            if directive:
                if directive[1] in _OPENERS:
                    stack.append(directive[1])
                    if directive[1] == "macro" and directive[2]:
                        macros.add(directive[2])
                elif directive[1] == "end" and stack:
                    stack.pop()
            function = re.match(r"#\s*declare\s+([A-Za-z_]\w*)\s*=\s*function\b", text[n : n + 200])
            if function and "macro" not in stack:  # POV-Ray refuses to redeclare a function
                out.append(f"#ifdef ({function[1]}) #undef {function[1]} #end ")
            computed = _COMPUTED_INCLUDE.match(text, n)
            if computed and level == 0 and "macro" not in stack and last != "=":
                left_out.append(f"{COMPUTED_INCLUDE} {computed[1]} (line {line(n)}{where})")
            include = _INCLUDE.match(text, n)
            if include and level == 0 and "macro" not in stack and read is not None and depth < 8:
                included = read(include[1])
                if included is not None:
                    copy, inner, inner_parts = objects_text(
                        included, read, depth + 1, first + len(parts), f" of {include[1]}"
                    )
                    # in its place when its copy differs: objects, left out, a function's #undef (an
                    # #include kept would parse it again: POV-Ray refuses to redeclare a function)
                    if inner or inner_parts or copy != included:
                        left_out += inner
                        parts += inner_parts
                        out.append(f"\n// {include[1]}, its objects (scenes/external_sdl.py)\n{copy}\n")
                        n, last = include.end(), '"'
                        continue
        word = _WORD.match(text, n) if (char.isalpha() or char == "_") and (n == 0 or text[n - 1] != "#") else None
        if word:
            top = level == 0 and "macro" not in stack and last != "="
            opening = _next(text, word.end())
            if top and word[0] in NON_OBJECTS and opening < len(text) and text[opening] == "{":
                end = _closing(text, opening)
                left_out.append(f"{word[0]} (line {line(n)}{where})")
                out.append(_blank(text[n:end]))
                n, last = end, "}"
                continue
            statement = top and last in _STATEMENT_AFTER and opening < len(text)
            if statement and (
                (word[0] in OBJECT_KEYWORDS and text[opening] == "{") or (word[0] in macros and text[opening] == "(")
            ):
                end = _closing(text, opening, "{}" if text[opening] == "{" else "()")
                if word[0] == "light_source" and not re.search(r"\blooks_like\b", text[opening:end]):
                    out.append(text[n:end])  # no geometry: it stays as it is (a light of the trace parse)
                    n, last = end, "}"
                    continue
                label = f"{word[0]}{'()' * (word[0] in macros)} (line {line(n)}{where})"
                pieces = [("", text[n:end])]
                if word[0] in ("union", "object"):
                    unions = _unions(text) if unions is None else unions
                    pieces = _children(text, n, end, unions, macros, line, where) or pieces
                statements = []
                for suffix, piece in pieces:
                    number = first + len(parts)
                    name = PART_NAME.format(number)
                    parts.append((number, label + suffix, piece))
                    statements.append(  # a #while's passes add up (POV-Ray's #declare X = ... cannot read X itself)
                        f"#ifdef ({name}) #declare Pushbroom_previous = object {{ {name} }} #end "
                        f"#declare {name} = union {{ #ifdef (Pushbroom_previous) object {{ Pushbroom_previous }} "
                        f"#undef Pushbroom_previous #end {piece} }}"
                    )
                out.append(" ".join(statements) if len(pieces) == 1 else _keep_lines(statements, text[n:end]))
                n, last = end, "}"
                continue
            out.append(word[0])
            n, last = word.end(), "w"
            continue
        if char == "{":
            level += 1
        elif char == "}":
            level = max(level - 1, 0)
        if not char.isspace():
            last = char
        out.append(char)
        n += 1
    copy = "".join(out)
    return (_guard_reset(text, read) + copy if depth == 0 else copy), left_out, parts


#: An identifier a directive tests for being declared: ``#ifdef (X)``, ``#ifndef (X)``, ``defined(X)``.
_TESTED = re.compile(r"(?:#\s*ifn?def\s*\(|(?<![\w.])defined\s*\()\s*([A-Za-z_]\w*)\s*\)")
_DECLARED = re.compile(r"#\s*(?:declare|local|undef)\s+([A-Za-z_]\w*)")  # a file-level #local is global


def _guard_reset(text: str, read=None) -> str:
    r"""``#ifdef (X) #undef X #end`` (one line) for every ``X`` the scene's own files test and declare (or undefine).

    The copy of :func:`objects_text` is parsed after the scene file itself, so an identifier the
    scene declares is already declared when the copy starts, and a test of it goes the other way
    than in the render: an include guard (``#ifndef (Table_Inc) #declare Table_Inc = 1; ... #end``
    in the included file, or around its ``#include``) skipped every object it guards, silently
    (#22, measured: the guarded sphere and box were rendered and not traced). The copy replays
    every ``#declare`` and ``#undef`` of the scene in order (declarations stay; non-inlined
    includes of the scene's own are included again), so with the tested names undeclared at its
    start, each test sees what it saw in the render: exact when nothing before the scene file
    declared them (the driver declares only ``Pushbroom_*`` names). The files are ``text`` and
    those ``read(name)`` gives for its literal ``#include``\ s, recursively (at most 64).
    """
    texts, queue, seen = [], [text], set()
    while queue and len(texts) < 64:
        body = _strip_comments(queue.pop(0))
        texts.append(body)
        for name in _INCLUDE.findall(body) if read is not None else ():
            if name not in seen:
                seen.add(name)
                included = read(name)
                if included is not None:
                    queue.append(included)
    tested = {name for body in texts for name in _TESTED.findall(body)}
    declared = {name for body in texts for name in _DECLARED.findall(body)}
    return "".join(f"#ifdef ({name}) #undef {name} #end " for name in sorted(tested & declared))


#: At most this many parts from one statement, and levels of unions below it (:func:`_children`).
MAX_CHILDREN = 256
MAX_UNION_DEPTH = 6


def _keep_lines(statements: list[str], original: str) -> str:
    """``statements`` on one line (each :func:`_flat`), then the newlines of ``original`` (line numbers kept)."""
    return " ".join(statements) + "\n" * original.count("\n")


def _wrap(sdl: str, modifiers: str) -> str:
    """``object { sdl modifiers }``, or ``sdl`` itself when there are no modifiers."""
    return f"object {{ {sdl} {modifiers} }}" if modifiers.strip() else sdl


def _flat(sdl: str) -> str:
    """``sdl`` on one line: comments removed (strings kept), newlines as spaces."""
    return _strip_comments(sdl).replace("\n", " ")


def _unions(text: str) -> dict:
    """``name -> (start, end)`` of each ``union { }`` the text ``#declare``\\ s once, at top level.

    At top level: outside ``#if``, loops and macros.

    A name declared more than once, or anywhere inside a directive block, maps to None (its value
    where a statement uses it cannot be read from the text alone).
    """
    found, stack, level, n = {}, [], 0, 0
    while n < len(text):
        after = _skip(text, n)
        if after != n:
            n = after
            continue
        char = text[n]
        if char == "#":
            directive = re.match(r"#\s*(\w+)", text[n:])
            if directive and directive[1] in _OPENERS:
                stack.append(directive[1])
            elif directive and directive[1] == "end" and stack:
                stack.pop()
            declared = re.match(r"#\s*(?:declare|local)\s+([A-Za-z_]\w*)\s*=\s*", text[n:])
            if declared:
                name, at = declared[1], n + declared.end()
                union = re.match(r"union\s*\{", text[at:])
                plain = union and level == 0 and not stack and name not in found
                found[name] = (at, _closing(text, at + union.end() - 1)) if plain else None
                n = at
                continue
        level += {"{": 1, "}": -1}.get(char, 0)
        n += 1
    return found


def _body_items(text: str, start: int, end: int, macros) -> tuple[list, str] | None:
    """The child statements and the modifiers of the block ``text[start:end]`` (its braces included), or None.

    ``([(start, end, keyword)], modifiers)``: the object statements at the block's top (every one
    before the first modifier), then the rest of the block verbatim. None when the block holds a
    directive, a macro call, a light source or an object statement after a modifier: its
    children cannot be placed apart.
    """
    children, n, close, modifiers_at = [], text.index("{", start) + 1, end - 1, None
    while n < close:
        after = _skip(text, n)
        if after != n:
            n = after
            continue
        char = text[n]
        if char == "#":
            return None
        word = _WORD.match(text, n) if char.isalpha() or char == "_" else None
        if word:
            opening = _next(text, word.end())
            if word[0] in OBJECT_KEYWORDS and opening < close and text[opening] == "{":
                if modifiers_at is not None or word[0] in ("light_source", "light_group"):
                    return None
                n = _closing(text, opening)
                children.append((word.start(), n, word[0]))
                continue
            if word[0] in macros and opening < close and text[opening] == "(":
                return None
            modifiers_at = word.start() if modifiers_at is None else modifiers_at
            n = word.end()
            continue
        if char == "{":
            n = _closing(text, n)
            continue
        if not char.isspace() and modifiers_at is None:
            modifiers_at = n
        n += 1
    return children, _flat(text[modifiers_at:close]) if modifiers_at is not None else ""


def _children(text: str, start: int, end: int, unions: dict, macros, line, where: str, depth: int = 0):
    """The parts of the statement ``text[start:end]`` below it, ``[(label suffix, SDL)]``, or None (one part).

    A ``union { A B modifiers }`` renders ``A`` and ``B`` each where ``object { A modifiers }``
    is; an ``object { Name modifiers }`` of a ``union`` the text ``#declare``\\ s once
    (:func:`_unions`) renders its children each wrapped in the union's own modifiers, then the
    statement's: so each child, wrapped so, is placed exactly as rendered and gets its own id.
    Down to :data:`MAX_UNION_DEPTH` levels (a child that is a union, or an object of a declared
    union, is split again); a ``merge``, ``difference`` or ``intersection`` is one part (its
    children do not render apart), and so is a statement that draws random numbers (``rand``:
    each part would draw again, and every later draw of the scene would move).
    """
    keyword = _WORD.match(text, start)[0]
    opening = _next(text, start + len(keyword))
    if depth >= MAX_UNION_DEPTH or keyword not in ("union", "object") or text[opening] != "{":
        return None
    if _RANDOM.search(text[start:end]):
        return None  # each part would draw its own numbers, and shift every later draw of the scene
    if keyword == "object":
        name = _WORD.match(text, _next(text, opening + 1))
        if name is None or unions.get(name[0]) is None:
            return None
        after = _next(text, name.end())
        modifiers = _flat(text[after : end - 1])
        if re.search(r"(?<![\w.])(?:" + "|".join(OBJECT_KEYWORDS) + r")\s*\{", modifiers):
            return None
        if _RANDOM.search(text[slice(*unions[name[0]])]):
            return None
        inner = _children(text, *unions[name[0]], unions, macros, line, where, depth + 1)
        if inner is None:
            return None
        return [(f" > {name[0]}{suffix}", _wrap(sdl, modifiers)) for suffix, sdl in inner]
    items = _body_items(text, start, end, macros)
    if items is None or len(items[0]) < 2 and depth == 0:
        return None
    children, modifiers = items
    parts = []
    for child_start, child_end, child in children:
        label = f" > {child} (line {line(child_start)}{where})"
        inner = _children(text, child_start, child_end, unions, macros, line, where, depth + 1)
        for suffix, sdl in inner or [("", _flat(text[child_start:child_end]))]:
            parts.append((label + suffix, _wrap(sdl, modifiers)))
    return parts if 0 < len(parts) <= MAX_CHILDREN else None


#: A draw of POV-Ray's random numbers: a statement that makes one is never split into parts (the
#: parts would each evaluate the draw again, and move every later draw of the scene's stream).
_RANDOM = re.compile(r"(?<![\w.])rand\s*\(")

#: Modifiers that move an object (what a declared object's placement may add).
_MOVES = ("rotate", "translate", "scale", "matrix", "transform")
_CUTS = ("difference", "intersection", "clipped_by")


def placement_reason(text: str, name: str) -> str:
    """Why the object ``name`` declared in ``text`` is not rendered where its declaration is, as read from the SDL.

    Reads every ``object { name ... }`` of the file's own text: the moving modifiers
    (:data:`_MOVES`) of that statement and of the blocks around it, and a CSG cut around it.
    E.g. ``"the scene places it transformed (rotate, line 88) inside union (line 80)"``.
    """
    clean = _strip_comments(text)
    uses = list(re.finditer(rf"(?<![\w#])object\s*\{{\s*{re.escape(name)}(?![\w.])", clean))
    if not uses:
        return f"the scene file places no object {{ {name} }} itself (it may use it inside another object or a macro)"

    def line(n):
        return clean.count("\n", 0, n) + 1

    found = []
    for use in uses:
        opens, n = [], 0
        while n < use.start():
            after = _skip(clean, n)
            if after != n:
                n = after
                continue
            if clean[n] == "{":
                opens.append(n)
            elif clean[n] == "}" and opens:
                opens.pop()
            n += 1
        blocks = [*opens, clean.index("{", use.start())]
        moves, around = [], []
        for start in reversed(blocks):
            end = _closing(clean, start)
            depth, n = 0, start
            while n < end:
                after = _skip(clean, n)
                if after != n:
                    n = after
                    continue
                depth += {"{": 1, "}": -1}.get(clean[n], 0)
                word = _WORD.match(clean, n) if depth == 1 and (clean[n].isalpha() or clean[n] == "_") else None
                if word:
                    if word[0] in _MOVES:
                        moves.append(f"{word[0]}, line {line(n)}")
                    if word[0] in _CUTS:
                        around.append(f"{word[0]}, line {line(n)}")
                    n = word.end()
                    continue
                n += 1
            keyword = re.search(r"([A-Za-z_]\w*)\s*$", clean[:start])
            if start != blocks[-1] and keyword:
                around.append(f"{keyword[1]} (line {line(start)})")
                declared = re.search(r"#\s*(?:declare|local)\s+([A-Za-z_]\w*)\s*=\s*$", clean[: keyword.start()])
                if declared:
                    around.append(f"#declare {declared[1]}")
        if moves or any(a.split(",")[0] in _CUTS or a.split(" ")[0] in _CUTS for a in around):
            where = f" inside {' in '.join(around)}" if around else ""
            kind = "transformed (" + "; ".join(moves) + ")" if moves else "cut"
            found.append(f"the scene places it {kind}{where}")
    if found:
        return "; ".join(dict.fromkeys(found))
    lines = ", ".join(str(line(u.start())) for u in uses)
    return (
        f"the scene places it as declared (line {lines}), yet its own trace is nearer than what is rendered "
        "(re-#declared later, no_image, or placed by something this reader does not follow)"
    )


# --- materials: what makes a surface's colour depend on the view ------------------------------

#: Finish and interior keywords whose non-zero value makes a surface view-dependent: a mirror
#: term (``reflection``, ``metallic`` reflection) or refraction everywhere on the surface, a
#: highlight (``specular``, ``phong``) near the mirror direction of a light.
MIRROR_TERMS = ("reflection",)
HIGHLIGHT_TERMS = ("specular", "phong")
_VALUE = re.compile(rf"\s*(?:\{{\s*)?(?:rgb\s*)?({_NUMBER})")


def declarations(texts) -> dict[str, str]:
    """``name -> value text`` of every ``#declare`` / ``#local`` in ``texts`` (comments removed; the last wins)."""
    table = {}
    for text in texts:
        clean = _strip_comments(text)
        for match in re.finditer(r"#\s*(?:declare|local)\s+([A-Za-z_]\w*)\s*=", clean):
            n = _next(clean, match.end())
            word = _WORD.match(clean, n)
            end = n
            if word and _next(clean, word.end()) < len(clean) and clean[_next(clean, word.end())] == "{":
                end = _closing(clean, _next(clean, word.end()))
                while True:  # layered textures: texture { } texture { } ...
                    more = re.match(r"\s*texture\s*\{", clean[end:])
                    if not more:
                        break
                    end = _closing(clean, end + more.end() - 1)
            else:
                stop = re.search(r"[;\n]", clean[n:])
                end = len(clean) if stop is None else n + stop.start()
            table[match[1]] = clean[n:end]
    return table


def materials(text: str, table: dict[str, str]) -> dict[str, str]:
    """The view-dependent terms of an object's SDL ``text``, following the identifiers it uses in ``table``.

    Returns ``{"reflection" | "refraction" | "specular" | "phong": where}``: a term counts
    unless its value is a literal 0; refraction is an ``ior`` other than a literal 1 with a
    ``filter`` / ``transmit`` colour (``rgbf``, ``rgbt``, ``filter``, ``transmit``).
    ``where`` is the identifier whose text has it (or ``"the statement"``).
    """
    found, seen, queue = {}, set(), [("the statement", _strip_comments(text))]
    while queue:
        where, body = queue.pop()
        for term in (*MIRROR_TERMS, *HIGHLIGHT_TERMS, "metallic"):
            for match in re.finditer(rf"(?<![\w.]){term}(?![\w.])", body):
                value = _VALUE.match(body, match.end())
                if value is None or float(value[1]) != 0.0:
                    key = "reflection" if term == "metallic" else term
                    if term != "metallic" or "reflection" in body:
                        found.setdefault(key, where)
        ior = re.search(rf"(?<![\w.])ior\s+({_NUMBER})?", body)
        if ior and (ior[1] is None or float(ior[1]) != 1.0):
            found.setdefault("ior", where)
        if re.search(r"(?<![\w.])(rgbf|rgbt|rgbft|filter|transmit)(?![\w.])", body):
            found.setdefault("transparent", where)
        for word in set(_WORD.findall(body)):
            if word in table and word not in seen:
                seen.add(word)
                queue.append((word, table[word]))
    result = {k: v for k, v in found.items() if k in (*MIRROR_TERMS, *HIGHLIGHT_TERMS)}
    if "ior" in found and "transparent" in found:
        result["refraction"] = found["ior"]
    return result


def scene_lights(text: str):
    """The scene file's top-level ``light_source`` positions, scene units: ``(list, None)`` or ``(None, problem)``.

    Literal ``<x, y, z>`` (times a literal number) only; a light in a ``#declare`` or a CSG is
    not seen.
    """
    clean = _strip_comments(text)
    lights, depth, n = [], 0, 0
    while n < len(clean):
        after = _skip(clean, n)
        if after != n:
            n = after
            continue
        if depth == 0 and clean.startswith("light_source", n) and (n == 0 or not clean[n - 1].isalnum()):
            match = re.match(
                rf"light_source\s*\{{\s*<\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*>(?:\s*\*\s*({_NUMBER}))?"
                r"(?=[\s,}])",
                clean[n:],
            )
            line = clean.count("\n", 0, n) + 1
            if match is None:
                return None, f"the light_source at line {line} has no literal position"
            block = clean[n : _closing(clean, clean.index("{", n))]
            moved = re.search(r"(?<![\w.])(translate|rotate|scale|matrix|transform)(?![\w.])", block)
            if moved:
                return None, f"the light_source at line {line} is moved ({moved[1]})"
            scale = float(match[4]) if match[4] else 1.0
            lights.append([scale * float(match[k]) for k in (1, 2, 3)])
        depth += {"{": 1, "}": -1}.get(clean[n], 0)
        n += 1
    return lights, None
