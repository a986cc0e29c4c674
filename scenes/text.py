"""Scene description -> POV-Ray 3.7 SDL text (pure, deterministic from the seed).

:func:`scene_text` is the environment of the scene's generator followed by one marker per
feature. There is no camera in the text: ``render/`` adds it. Markers are written with
``repr`` of their coordinates (exact binary64 round trip), the rest with 6 significant digits.
"""

from __future__ import annotations

from types import MappingProxyType

from . import external, room
from .spec import SceneSpec

#: Generator name -> module with ``read_params(Table)``, ``environment_text(seed, params)``,
#: ``occluders(seed, params)``.
GENERATORS = MappingProxyType({"room": room})


def marker_text(feature) -> str:
    """One feature's marker: a flat emissive sphere that casts no shadow and is never reflected."""
    x, y, z = (repr(float(c)) for c in feature.position)
    r, g, b = (repr(float(c)) for c in feature.marker.rgb)
    return (f"sphere {{ <{x}, {y}, {z}>, {float(feature.marker.radius)!r}  // feature {feature.id} {feature.name}\n"
            f"  texture {{ pigment {{ rgb <{r}, {g}, {b}> }} finish {{ emission 1 ambient 0 diffuse 0 specular 0 }} }}\n"
            f"  no_shadow no_reflection }}")


def markers_text(scene: SceneSpec) -> str:
    """The markers of every feature, in feature order."""
    lines = ["// feature markers (scenes/markers.py): flat emissive, fully saturated hues"]
    lines += [marker_text(feature) for feature in scene.features]
    return "\n".join(lines) + "\n"


def environment_text(scene: SceneSpec) -> str:
    """The scene without its markers (and without a camera)."""
    try:
        generator = GENERATORS[scene.generator]
    except KeyError:
        raise ValueError(f"scene.generator: expected one of {sorted(GENERATORS)}, got {scene.generator!r}") from None
    return generator.environment_text(scene.seed, dict(scene.params))


def scene_text(scene: SceneSpec) -> str:
    """POV-Ray 3.7 SDL of ``scene``: environment, lights and feature markers, no camera.

    >>> from scenes.spec import SceneSpec
    >>> text = scene_text(SceneSpec("room", 3, dict(room.DEFAULTS)))
    >>> text == scene_text(SceneSpec("room", 3, dict(room.DEFAULTS))), "camera" in text
    (True, False)
    """
    if scene.generator == external.GENERATOR:  # a user's file: markers in its frame (scenes/external.py)
        return external.scene_text(scene, marker_text)
    return environment_text(scene) + markers_text(scene)
