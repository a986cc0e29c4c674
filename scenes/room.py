r"""The ``room`` generator: a furnished, textured room in POV-Ray 3.7 SDL.

World frame per CONVENTIONS.md: metres, ``+X`` right, ``+Y`` **down**, ``+Z`` forward. The
room is the box ``x in extent_x``, ``z in extent_z``, floor at ``y = floor_y`` (> 0, below
the cameras), ceiling at ``y = ceiling_y`` (< 0). Inside stand ``props`` objects drawn from
the seed (crates, pillars, balls, stacked crates, plinths), on the floor within
``prop_region`` (and, if ``keep_clear`` is set, outside a disc around the camera rig), plus
framed panels on the walls of ``panel_walls`` (default: the far, ``+Z``, wall). Textures are procedural
patterns of POV-Ray itself (checker, brick, wood, granite, marble, agate, bozo) with colour
maps of this module only, every colour of HSV saturation below :data:`MAX_SATURATION`, so
that the fully saturated markers (:mod:`scenes.markers`) are found by hue without ambiguity.
Two point lights under the ceiling and a soft ambient term light the room; nothing reflects.

The random draws use :class:`random.Random` (Mersenne Twister, stable across Python
versions), so a seed gives the same text everywhere.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from core.fields import Table

#: Upper bound of the HSV saturation of every environment colour (linear pigment values).
MAX_SATURATION = 0.35

#: Parameters and defaults (metres).
DEFAULTS = {
    "floor_y": 1.4,
    "ceiling_y": -2.2,
    "extent_x": [-9.0, 9.0],
    "extent_z": [-5.0, 12.0],
    "props": 9,
    "prop_region": [-6.5, 3.5, 6.5, 9.5],  # x_min, z_min, x_max, z_max
    "panels": 4,
    "panel_walls": ["far"],  # walls that get `panels` panels each: far (+Z), near (-Z), left (-X), right (+X)
    "keep_clear": [0.0, 0.0, 0.0],  # x, z, radius: no prop footprint within radius of (x, z); 0 = off
    "surfaces": "patterns",  # floor, ceiling and walls: "patterns" (Fig. 4's room) or "multiscale"
}

#: Values of ``surfaces``: the room's own textures (:data:`ROOM_TEXTURES_BY_SURFACES`).
SURFACES = ("patterns", "multiscale")

#: Wall names accepted in ``panel_walls``.
WALLS = ("far", "near", "left", "right")


def read_params(table: Table) -> dict:
    """Validate ``scene.params`` for this generator; every default filled in."""
    params = {
        "floor_y": table.number("floor_y", DEFAULTS["floor_y"], lo=0.0, lo_open=True),
        "ceiling_y": table.number("ceiling_y", DEFAULTS["ceiling_y"], hi=0.0),
        "extent_x": table.numbers("extent_x", 2, DEFAULTS["extent_x"]),
        "extent_z": table.numbers("extent_z", 2, DEFAULTS["extent_z"]),
        "props": table.integer("props", DEFAULTS["props"], lo=0, hi=40),
        "prop_region": table.numbers("prop_region", 4, DEFAULTS["prop_region"]),
        "panels": table.integer("panels", DEFAULTS["panels"], lo=0, hi=8),
        "panel_walls": _walls(table),
        "keep_clear": table.numbers("keep_clear", 3, DEFAULTS["keep_clear"]),
        "surfaces": table.string("surfaces", DEFAULTS["surfaces"], choices=SURFACES),
    }
    if params["keep_clear"][2] < 0:
        table.fail("keep_clear", f"expected [x, z, radius] with radius >= 0, got {params['keep_clear']}")
    if params["ceiling_y"] == 0:
        table.fail("ceiling_y", "expected a value < 0 (the ceiling is above the cameras), got 0")
    for key in ("extent_x", "extent_z"):
        lo, hi = params[key]
        if not lo < 0 < hi:
            table.fail(key, f"expected [min, max] with min < 0 < max (cameras near the origin), got {[lo, hi]}")
    x0, z0, x1, z1 = params["prop_region"]
    (ex0, ex1), (ez0, ez1) = params["extent_x"], params["extent_z"]
    if not (ex0 < x0 < x1 < ex1 and ez0 < z0 < z1 < ez1):
        table.fail("prop_region", f"expected [x_min, z_min, x_max, z_max] inside the room, got {params['prop_region']}")
    table.done()
    return params


def _walls(table: Table) -> list[str]:
    walls = table.raw("panel_walls", list(DEFAULTS["panel_walls"]))
    if not isinstance(walls, list) or not all(isinstance(w, str) for w in walls):
        table.fail("panel_walls", f"expected an array of wall names {list(WALLS)}, got {walls!r}")
    for n, wall in enumerate(walls):
        if wall not in WALLS:
            table.fail(f"panel_walls[{n}]", f"expected one of {list(WALLS)}, got {wall!r}")
    if len(set(walls)) != len(walls):
        table.fail("panel_walls", f"expected each wall at most once, got {walls}")
    return list(walls)


# --- the room's contents as plain data (for the SDL and for occlusion checks)


@dataclass(frozen=True)
class Prop:
    """One object: ``kind`` in box | cylinder | sphere, axis-aligned bounds after its yaw."""

    kind: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]  # box: full sizes; cylinder: radius, height, -; sphere: radius
    yaw: float  # radians about +Y
    texture: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


def _box(centre, size, yaw, texture, kind="box") -> Prop:
    half = np.array(size) / 2
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    extent = np.array([c * half[0] + s * half[2], half[1], s * half[0] + c * half[2]])
    return Prop(
        kind,
        tuple(centre),
        tuple(size),
        yaw,
        texture,
        tuple(np.array(centre) - extent),
        tuple(np.array(centre) + extent),
    )


def props(seed: int, params: dict) -> tuple[Prop, ...]:
    """The seed's objects, none overlapping another (footprints kept 0.3 m apart)."""
    rng = random.Random(seed)
    x0, z0, x1, z1 = params["prop_region"]
    floor = params["floor_y"]
    out: list[Prop] = []
    kinds = ["crate", "pillar", "ball", "stack", "plinth"]
    for n in range(params["props"]):
        for _attempt in range(200):
            kind = kinds[(n + rng.randrange(len(kinds))) % len(kinds)] if n >= len(kinds) else kinds[n]
            x, z = x0 + (x1 - x0) * rng.random(), z0 + (z1 - z0) * rng.random()
            yaw = rng.uniform(-0.6, 0.6)
            wood = "wood_light" if rng.random() < 0.5 else "wood_dark"
            if kind == "crate":
                side = rng.uniform(0.8, 1.3)
                new = [_box((x, floor - side / 2, z), (side, side, side), yaw, wood)]
            elif kind == "stack":
                a, b = rng.uniform(0.9, 1.3), rng.uniform(0.5, 0.75)
                new = [
                    _box((x, floor - a / 2, z), (a, a, a), yaw, wood),
                    _box((x, floor - a - b / 2, z), (b, b, b), yaw + rng.uniform(-0.4, 0.4), "checker_box"),
                ]
            elif kind == "pillar":
                r, h = rng.uniform(0.25, 0.4), params["floor_y"] - params["ceiling_y"]
                new = [
                    Prop(
                        "cylinder",
                        (x, floor - h / 2, z),
                        (r, h, 0.0),
                        0.0,
                        "marble",
                        (x - r, floor - h, z - r),
                        (x + r, floor, z + r),
                    )
                ]
            elif kind == "ball":
                r = rng.uniform(0.4, 0.65)
                new = [
                    Prop(
                        "sphere",
                        (x, floor - r, z),
                        (r, 0.0, 0.0),
                        0.0,
                        "granite",
                        (x - r, floor - 2 * r, z - r),
                        (x + r, floor, z + r),
                    )
                ]
            else:  # plinth
                w, h = rng.uniform(0.6, 0.9), rng.uniform(1.0, 1.5)
                new = [_box((x, floor - h / 2, z), (w, h, w), yaw, "agate", kind="box")]
            if all(_apart(p, q, 0.3) for p in new for q in out) and all(_clear(p, params) for p in new):
                out.extend(new)
                break
    return tuple(out)


def _apart(p: Prop, q: Prop, gap: float) -> bool:
    return p.hi[0] + gap < q.lo[0] or q.hi[0] + gap < p.lo[0] or p.hi[2] + gap < q.lo[2] or q.hi[2] + gap < p.lo[2]


def _clear(prop: Prop, params: dict) -> bool:
    """The prop's footprint keeps ``keep_clear``'s radius from its centre (always, if radius 0)."""
    x, z, radius = params.get("keep_clear", DEFAULTS["keep_clear"])
    dx = max(prop.lo[0] - x, 0.0, x - prop.hi[0])
    dz = max(prop.lo[2] - z, 0.0, z - prop.hi[2])
    return radius <= 0 or math.hypot(dx, dz) >= radius


def panels(seed: int, params: dict) -> tuple[Prop, ...]:
    """Framed panels, ``panels`` per wall of ``panel_walls``, evenly spaced (a slight random size)."""
    rng = random.Random(seed + 7919)
    (ex0, ex1), (ez0, ez1) = params["extent_x"], params["extent_z"]
    floor, ceiling = params["floor_y"], params["ceiling_y"]
    count = params["panels"]
    y = floor + 0.45 * (ceiling - floor)
    out = []
    for wall in params.get("panel_walls", DEFAULTS["panel_walls"]):
        for n in range(count):
            w, h = rng.uniform(1.2, 2.0), rng.uniform(0.9, 1.4)
            if wall in ("far", "near"):
                x = ex0 + (ex1 - ex0) * (n + 1) / (count + 1)
                z = ez1 - 0.03 if wall == "far" else ez0 + 0.03
                out.append(_box((x, y, z), (w, h, 0.06), 0.0, "panel"))
            else:  # a side wall: the panel turned a quarter about +Y
                z = ez0 + (ez1 - ez0) * (n + 1) / (count + 1)
                x = ex0 + 0.03 if wall == "left" else ex1 - 0.03
                out.append(_box((x, y, z), (w, h, 0.06), math.pi / 2, "panel"))
    return tuple(out)


# --- SDL text


def _v(p) -> str:
    return "<" + ", ".join(f"{float(c):.6g}" for c in p) + ">"


def colour(rgb: Sequence[float]) -> str:
    """An environment pigment colour (linear); the saturation bound is tested on these."""
    return "rgb " + _v(rgb)


#: The highlight (POV-Ray ``specular``) of each texture that has one; the others are matte.
SPECULAR = MappingProxyType({"floor": 0.15, "wood_light": 0.1, "wood_dark": 0.1, "marble": 0.3, "granite": 0.2})


def _multiscale(dark, light, scale, turn) -> str:
    """A matte texture with detail at every scale from ``scale`` down to ``scale / 1024`` metres.

    POV-Ray's ``granite`` is a 1/f fractal sum of 6 octaves of noise, ``|0.5 - noise(4 2^i x)| /
    2^i`` (periods ``scale / 4`` to ``scale / 128``); two of them, the second ``1 / 8`` the size
    of the first (and turned, so that their lattices do not line up), averaged, give the octaves
    from ``scale / 4`` to ``scale / 1024`` with the fine ones stronger than 1/f; ``bozo`` at
    ``scale / 2`` adds the largest. ``scale`` 2 m: 0.5 m to 2 mm, so that the Fig. 4 rooms'
    surfaces (7.7 mm a pixel at 1.7 m, 4.5 cm at 10 m, f = 220 px) have detail at a few pixels
    at every depth; a 3 x 3 supersampled render averages what is finer than a pixel, as a
    camera does. The colour map spreads the pattern's middle over the whole ``dark .. light``
    range (contrast for matching: both patterns lie mostly in 0.2 .. 0.55), low in saturation
    like every environment colour.
    """
    mid = tuple((a + b) / 2 for a, b in zip(dark, light, strict=True))
    colours = f"color_map {{ [0 {colour(dark)}] [0.2 {colour(dark)}] [0.37 {colour(mid)}] [0.55 {colour(light)}] [1 {colour(light)}] }}"
    layers = "".join(
        f"\n      [1 granite {colours} scale {scale / 8**n:.6g} rotate <{turn * (n + 1):g}, {37 * (n + 1) + turn:g}, {11 * n:g}>]"
        for n in range(2)
    )
    return f"""texture {{ pigment {{ average pigment_map {{
      [1 bozo {colours} scale {scale / 2:.6g} rotate <{turn:g}, 0, 0>]{layers} }} }}
    finish {{ ambient 0.12 diffuse 0.75 }} }}"""


#: The largest scale of every ``surfaces = "multiscale"`` texture, metres (:func:`_multiscale`).
MULTISCALE_SCALE = 2.0
#: The room's own textures with ``surfaces = "multiscale"``: (dark, light, turn deg).
_MULTISCALE = {
    "multiscale_floor": ((0.16, 0.15, 0.14), (0.62, 0.58, 0.52), 10),
    "multiscale_ceiling": ((0.30, 0.30, 0.31), (0.78, 0.77, 0.74), 50),
    "multiscale_wall": ((0.28, 0.24, 0.22), (0.70, 0.66, 0.60), 80),
    "multiscale_near_wall": ((0.30, 0.29, 0.28), (0.72, 0.70, 0.66), 120),
}

_TEXTURES = {
    "floor": f"""texture {{ pigment {{ checker {colour((0.58, 0.55, 0.50))} {colour((0.20, 0.19, 0.18))} scale 0.5 }}
    finish {{ ambient 0.12 diffuse 0.75 specular {SPECULAR["floor"]:g} roughness 0.02 }} }}""",
    "brick": f"""texture {{ pigment {{ brick {colour((0.62, 0.60, 0.56))} {colour((0.44, 0.34, 0.30))}
      brick_size <0.5, 0.2, 0.3> mortar 0.035 }}
    normal {{ granite 0.15 scale 0.2 }} finish {{ ambient 0.12 diffuse 0.75 }} }}""",
    "plaster": f"""texture {{ pigment {{ bozo color_map {{ [0 {colour((0.66, 0.64, 0.60))}] [1 {colour((0.50, 0.49, 0.47))}] }} scale 0.6 }}
    finish {{ ambient 0.14 diffuse 0.7 }} }}""",
    "tiles": f"""texture {{ pigment {{ checker {colour((0.70, 0.69, 0.66))} {colour((0.50, 0.50, 0.52))} scale 1.0 }}
    finish {{ ambient 0.2 diffuse 0.7 }} }}""",
    "wood_light": f"""texture {{ pigment {{ wood turbulence 0.08 color_map {{ [0 {colour((0.56, 0.47, 0.38))}]
      [0.6 {colour((0.46, 0.38, 0.31))}] [1 {colour((0.36, 0.30, 0.25))}] }} scale 0.06 rotate <80, 10, 0> }}
    finish {{ ambient 0.12 diffuse 0.75 specular {SPECULAR["wood_light"]:g} }} }}""",
    "wood_dark": f"""texture {{ pigment {{ wood turbulence 0.1 color_map {{ [0 {colour((0.40, 0.34, 0.28))}]
      [0.5 {colour((0.30, 0.25, 0.21))}] [1 {colour((0.22, 0.19, 0.16))}] }} scale 0.05 rotate <5, 80, 0> }}
    finish {{ ambient 0.12 diffuse 0.75 specular {SPECULAR["wood_dark"]:g} }} }}""",
    "checker_box": f"""texture {{ pigment {{ checker {colour((0.75, 0.74, 0.70))} {colour((0.30, 0.32, 0.36))} scale 0.12 }}
    finish {{ ambient 0.12 diffuse 0.75 }} }}""",
    "marble": f"""texture {{ pigment {{ marble turbulence 0.9 color_map {{ [0 {colour((0.80, 0.79, 0.76))}]
      [0.7 {colour((0.66, 0.65, 0.63))}] [1 {colour((0.25, 0.25, 0.27))}] }} scale 0.35 }}
    finish {{ ambient 0.12 diffuse 0.7 specular {SPECULAR["marble"]:g} roughness 0.01 }} }}""",
    "granite": f"""texture {{ pigment {{ granite color_map {{ [0 {colour((0.62, 0.60, 0.58))}] [0.4 {colour((0.42, 0.40, 0.40))}]
      [0.7 {colour((0.50, 0.44, 0.42))}] [1 {colour((0.12, 0.12, 0.13))}] }} scale 0.5 }}
    finish {{ ambient 0.12 diffuse 0.75 specular {SPECULAR["granite"]:g} }} }}""",
    "agate": f"""texture {{ pigment {{ agate agate_turb 0.6 color_map {{ [0 {colour((0.70, 0.68, 0.62))}]
      [0.5 {colour((0.48, 0.50, 0.52))}] [1 {colour((0.28, 0.28, 0.30))}] }} scale 0.4 }}
    finish {{ ambient 0.12 diffuse 0.75 }} }}""",
    **{name: _multiscale(dark, light, MULTISCALE_SCALE, turn) for name, (dark, light, turn) in _MULTISCALE.items()},
    "panel": f"""texture {{ pigment {{ spotted color_map {{ [0 {colour((0.30, 0.34, 0.38))}] [0.5 {colour((0.62, 0.60, 0.52))}]
      [1 {colour((0.18, 0.20, 0.22))}] }} scale 0.15 }}
    finish {{ ambient 0.12 diffuse 0.7 }} }}""",
}


def _prop_sdl(prop: Prop) -> str:
    tex = _TEXTURES[prop.texture]
    if prop.kind == "box":
        half = np.array(prop.size) / 2
        return (
            f"box {{ {_v(-half)}, {_v(half)}\n  {tex}\n"
            f"  rotate <0, {math.degrees(prop.yaw):.6g}, 0> translate {_v(prop.centre)} }}"
        )
    if prop.kind == "cylinder":
        r, h, _ = prop.size
        x, y, z = prop.centre
        return f"cylinder {{ {_v((x, y + h / 2, z))}, {_v((x, y - h / 2, z))}, {r:.6g}\n  {tex} }}"
    return f"sphere {{ {_v(prop.centre)}, {prop.size[0]:.6g}\n  {tex} }}"


def environment_text(seed: int, params: dict) -> str:
    """Everything but the markers and the camera: room, lights, props, panels."""
    (ex0, ex1), (ez0, ez1) = params["extent_x"], params["extent_z"]
    floor, ceiling = params["floor_y"], params["ceiling_y"]
    t = 0.2  # wall thickness
    parts = [
        f"// room generator, seed {seed} (scenes/room.py); world +Y is down (CONVENTIONS.md)",
        "global_settings { assumed_gamma 1.0 max_trace_level 5 ambient_light rgb <1, 1, 1> }",
        "background { rgb <0, 0, 0> }",
    ]
    for n, light in enumerate(lights(params)):
        parts.append(
            f"light_source {{ {_v(light)} rgb {_v((0.62, 0.62, 0.62))} fade_distance 9 fade_power 1 }}  // light {n + 1}"
        )
    floor_, ceiling_, far, near, left, right = (_TEXTURES[name] for name in room_textures(params))
    bodies = [
        f"box {{ {_v((ex0 - t, floor, ez0 - t))}, {_v((ex1 + t, floor + t, ez1 + t))}  // floor\n  {floor_} }}",
        f"box {{ {_v((ex0 - t, ceiling - t, ez0 - t))}, {_v((ex1 + t, ceiling, ez1 + t))}  // ceiling\n  {ceiling_} }}",
        f"box {{ {_v((ex0 - t, ceiling, ez1))}, {_v((ex1 + t, floor, ez1 + t))}  // far wall\n  {far} }}",
        f"box {{ {_v((ex0 - t, ceiling, ez0 - t))}, {_v((ex1 + t, floor, ez0))}  // near wall\n  {near} }}",
        f"box {{ {_v((ex0 - t, ceiling, ez0))}, {_v((ex0, floor, ez1))}  // left wall\n  {left} }}",
        f"box {{ {_v((ex1, ceiling, ez0))}, {_v((ex1 + t, floor, ez1))}  // right wall\n  {right} }}",
    ]
    bodies += [_prop_sdl(p) for p in props(seed, params) + panels(seed, params)]
    parts += [declared(name, body) for (name, _), body in zip(objects(seed, params), bodies, strict=True)]
    return "\n".join(parts) + "\n"


def lights(params: dict) -> tuple[tuple[float, float, float], ...]:
    """The point lights' positions, world metres, as the SDL writes them (6 significant digits)."""
    (ex0, ex1), (ez0, ez1) = params["extent_x"], params["extent_z"]
    ceiling = params["ceiling_y"]
    width_x = ex1 - ex0
    exact = [
        (ex0 + 0.3 * width_x, ceiling + 0.4, ez0 + 0.55 * (ez1 - ez0)),
        (ex0 + 0.7 * width_x, ceiling + 0.4, ez0 + 0.25 * (ez1 - ez0)),
    ]
    return tuple(tuple(float(f"{float(c):.6g}") for c in light) for light in exact)


def declared(identifier: str, body: str) -> str:
    """``#declare identifier = body`` and one instance of it (renders as ``body`` alone)."""
    return f"#declare {identifier} = {body}\nobject {{ {identifier} }}"


#: The room's own objects, in scene order: SDL identifier, description.
ROOM_OBJECTS = (
    ("Room_floor", "floor"),
    ("Room_ceiling", "ceiling"),
    ("Room_far_wall", "far wall (+Z)"),
    ("Room_near_wall", "near wall (-Z)"),
    ("Room_left_wall", "left wall (-X)"),
    ("Room_right_wall", "right wall (+X)"),
)


def objects(seed: int, params: dict) -> tuple[tuple[str, str], ...]:
    """The environment's named objects in scene order: ``(SDL identifier, description)``.

    ``environment_text`` declares each under its identifier (``#declare``) and places one
    instance of it, so that ``trace()`` can be given any of them (``render/dense.py``).
    """
    out = list(ROOM_OBJECTS)
    out += [(f"Room_prop_{n + 1}", f"prop {n + 1} ({p.kind}, {p.texture})") for n, p in enumerate(props(seed, params))]
    out += [(f"Room_panel_{n + 1}", f"wall panel {n + 1}") for n in range(len(panels(seed, params)))]
    return tuple(out)


#: The texture of each of :data:`ROOM_OBJECTS` (in order), per value of ``surfaces``.
ROOM_TEXTURES_BY_SURFACES = MappingProxyType(
    {
        "patterns": ("floor", "tiles", "brick", "plaster", "brick", "brick"),
        "multiscale": (
            "multiscale_floor",
            "multiscale_ceiling",
            "multiscale_wall",
            "multiscale_near_wall",
            "multiscale_wall",
            "multiscale_wall",
        ),
    }
)
#: Figure 4's room (``surfaces = "patterns"``, the default).
ROOM_TEXTURES = ROOM_TEXTURES_BY_SURFACES["patterns"]


def room_textures(params: dict) -> tuple[str, ...]:
    """The texture of each of :data:`ROOM_OBJECTS` for these params (``surfaces``, default ``"patterns"``)."""
    return ROOM_TEXTURES_BY_SURFACES[params.get("surfaces", DEFAULTS["surfaces"])]


def glossy(seed: int, params: dict) -> frozenset[str]:
    """Identifiers of the named objects (:func:`objects`) whose texture has a highlight (:data:`SPECULAR`)."""
    textures = list(room_textures(params)) + [p.texture for p in props(seed, params) + panels(seed, params)]
    names = [name for name, _ in objects(seed, params)]
    return frozenset(name for name, texture in zip(names, textures, strict=True) if SPECULAR.get(texture, 0) > 0)


def occluders(seed: int, params: dict) -> tuple[Prop, ...]:
    """Objects that can hide a marker inside the (convex) room: props and panels."""
    return props(seed, params) + panels(seed, params)
