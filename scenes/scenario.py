r"""Scenario files: TOML -> :class:`Scenario`, every field validated (see ``docs/scenes.md``).

Errors are :class:`ScenarioError` (a ``ValueError``) with the message
``"<file>: <dotted.field>: <problem>"``, e.g.
``fig4b.toml: cameras.cam2.f: expected a value > 0.0, got -300.0``.

Loading also checks the features against the cameras with :meth:`PushbroomCamera.project`:
a feature a camera is declared to see (not listed in its ``not_seen``) must have exactly one
visible observation, at least :data:`MARGIN_FRACTION` of the image size (and at least
:data:`MARGIN_MIN_PX`) from every border, with the straight line from the camera centre at
that instant to the marker clear of every object (bounding boxes, padded) and of the other
markers; a feature in ``not_seen`` must have no such observation.

Size overrides (``load_scenario(path, width=W', height=H')``) keep the scene and the motion
(features are placed and checked against the cameras at the file's own size):
trajectories are given over normalised time (:mod:`scenes.trajectories`), and each camera's
``f`` and ``p_v`` scale with its height, ``f' = f H'/H``, ``p_v' + 0.5 = (p_v + 0.5) H'/H``,
so that an observation at ``(u, v)`` moves to ``((u + 0.5) W'/W - 0.5, (v + 0.5) H'/H - 0.5)``
exactly, the field of view unchanged.
"""

from __future__ import annotations

import random
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from pushbroom import PushbroomCamera

from ._fields import Table, check_integer, check_numbers, hint
from .markers import PALETTE, marker
from .spec import Feature, RenderSettings, Scenario, ScenarioError, SceneSpec
from .text import GENERATORS
from .trajectories import build_trajectory

#: Minimum distance of a seen feature's projection from the image border, as a fraction of
#: the image width (for ``u``) and height (for ``v``) ...
MARGIN_FRACTION = 0.03
#: ... and in pixels at least.
MARGIN_MIN_PX = 3.0
#: Roots of the view-plane equation are bracketed this many times per column.
SAMPLES_PER_COLUMN = 4
#: Object bounding boxes are padded by this many marker radii for the occlusion test, and a
#: marker keeps at least this many radii from every object.
OCCLUSION_PAD_RADII = 2.0

#: Features placed by the seed keep their images this far apart in both cameras (pixels,
#: or this fraction of the width if more), so that Figure 4's labels do not collide.
MIN_SPACING_PX = 12.0
MIN_SPACING_FRACTION = 0.03
#: A marker whose image is longer along ``u`` than this many times its height (plus 2 px)
#: is "smeared": the view plane crosses it too slowly for a clean centroid.
MAX_SMEAR = 3.0


def load_scenario(path, *, width: int | None = None, height: int | None = None) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    width : int, optional
        Render the panorama this many columns wide instead (same motion, see module doc).
    height : int, optional
        Give ``cam1`` this detector height instead; ``cam2`` scales by the same ratio
        (rounded), and each camera's ``f``, ``p_v`` scale with its own height.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        ``"<file>: <field>: <problem>"``; FileNotFoundError if the file does not exist.
    """
    path = Path(path)
    source = path.name
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: <toml syntax>: {error}") from None
    top = Table(data, source, "")
    name = top.string("name", path.stem)
    top.string("description", "")
    nominal_width = top.integer("width", lo=2)
    if width is not None:
        nominal = Table({"width": width}, "load_scenario(width=...)", "")
        width = nominal.integer("width", lo=2)
    else:
        width = nominal_width

    render = _read_render(top.table("render", {}))
    scene_table = top.table("scene")
    scene, placement = _read_scene(scene_table)

    cams = top.table("cameras")
    for key in cams.data:
        if key not in Scenario.CAMERA_NAMES:
            cams.fail(key, "unknown camera (expected exactly cam1 and cam2)" + hint(key, Scenario.CAMERA_NAMES))
    if height is not None:
        height = check_integer(height, Table({}, "load_scenario(height=...)", ""), "height", lo=2)
    cameras, nominal_cameras, specs, not_seen, ratio = [], [], [], {}, None
    for cam_name in Scenario.CAMERA_NAMES:
        camera, spec, declared, ratio = _read_camera(cams.table(cam_name), width, height, ratio)
        cameras.append(camera)
        specs.append(spec)
        not_seen[cam_name] = declared
        if width == nominal_width and height is None:
            nominal_cameras.append(camera)
        else:  # features are placed and checked at the file's own size, so overrides keep them
            nominal_cameras.append(_read_camera(Table(cams.data[cam_name], source, cams.where(cam_name)),
                                                nominal_width, None, None)[0])
    cams.done()
    top.done()

    occluders = GENERATORS[scene.generator].occluders(scene.seed, dict(scene.params))
    if placement is not None:
        scene = _place_features(scene, placement, nominal_cameras, occluders, scene_table)
    else:
        _check_features_clear(scene, occluders, scene_table)
    for cam_name, camera in zip(Scenario.CAMERA_NAMES, nominal_cameras):
        _check_visibility(scene, camera, cam_name, not_seen[cam_name], occluders, cams)
    for cam_name, spec in zip(Scenario.CAMERA_NAMES, specs):
        spec["not_seen"] = list(not_seen[cam_name])
    return Scenario(name=name, path=path, width=width, scene=scene, cameras=tuple(cameras),
                    camera_specs=tuple(specs), render=render, not_seen=MappingProxyType(not_seen))


# --- sections

def _read_render(table: Table) -> RenderSettings:
    d = RenderSettings()
    settings = RenderSettings(
        antialias=table.boolean("antialias", d.antialias),
        antialias_threshold=table.number("antialias_threshold", d.antialias_threshold, lo=0.0, hi=3.0),
        antialias_depth=table.integer("antialias_depth", d.antialias_depth, lo=1, hi=9),
        image_format=table.string("image_format", d.image_format, choices=("png", "exr")),
        mode=table.string("mode", d.mode, choices=("single-pass", "slits")),
    )
    table.done()
    return settings


@dataclass(frozen=True)
class _Placement:
    count: int
    region: tuple[float, ...]  # x0, y0, z0, x1, y1, z1
    radius: float


def _read_scene(table: Table) -> tuple[SceneSpec, _Placement | None]:
    generator = table.string("generator", choices=tuple(GENERATORS))
    seed = table.integer("seed", lo=0, hi=2**63 - 1)
    params = GENERATORS[generator].read_params(table.table("params", {}))
    radius = table.number("marker_radius", 0.03, lo=0.0, lo_open=True, hi=1.0)
    has_list, has_count = table.has("features"), table.has("feature_count")
    if has_list == has_count:
        table.fail("features", "expected either [[scene.features]] or feature_count (with feature_region), "
                   + ("got both" if has_list else "got neither"))
    placement = None
    features: list[Feature] = []
    if has_count:
        count = table.integer("feature_count", lo=1, hi=len(PALETTE))
        region = table.numbers("feature_region", 6)
        if not all(region[n] < region[n + 3] for n in range(3)):
            table.fail("feature_region", f"expected [x0, y0, z0, x1, y1, z1] with x0 < x1, y0 < y1, z0 < z1, got {region}")
        placement = _Placement(count, tuple(region), radius)
    else:
        items = table.raw("features")
        if not isinstance(items, list) or not items:
            table.fail("features", f"expected an array of feature tables, got {items!r}")
        if len(items) > len(PALETTE):
            table.fail("features", f"expected at most {len(PALETTE)} features (one palette hue each), got {len(items)}")
        ids: set[int] = set()
        for n, item in enumerate(items):
            ft = Table(item, table.source, table.where(f"features[{n}]"))
            fid = ft.integer("id", lo=1)
            if fid in ids:
                ft.fail("id", f"duplicate feature id {fid}")
            ids.add(fid)
            features.append(Feature(
                id=fid,
                name=ft.string("name", f"f{fid}"),
                position=_read_only(np.array(ft.numbers("position", 3))),
                marker=marker(n, ft.number("radius", radius, lo=0.0, lo_open=True, hi=1.0)),
            ))
            ft.done()
    table.done()
    spec = SceneSpec(generator=generator, seed=seed, params=MappingProxyType(params), features=tuple(features))
    return spec, placement


def _read_camera(table: Table, width: int, height_override, ratio):
    f = table.number("f", lo=0.0, lo_open=True)
    height = table.integer("height", lo=2)
    p_v = table.number("p_v", None) if table.has("p_v") else None
    if p_v is not None and not -0.5 <= p_v <= height - 0.5:
        table.fail("p_v", f"expected a principal point on the detector, -0.5 .. {height - 0.5}, got {p_v!r}")
    declared = table.raw("not_seen", [])
    if not isinstance(declared, list):
        table.fail("not_seen", f"expected an array of feature ids, got {declared!r}")
    declared = tuple(sorted(check_integer(d, table, f"not_seen[{n}]", lo=1) for n, d in enumerate(declared)))
    trajectory, traj_spec = build_trajectory(table.raw("trajectory"), width, table.source, table.where("trajectory"))
    table.done()
    if height_override is not None:
        if ratio is None:
            ratio = height_override / height
        new_height = height_override if ratio == height_override / height else max(2, round(height * ratio))
        scale = new_height / height
        f, height = f * scale, new_height
        p_v = None if p_v is None else (p_v + 0.5) * scale - 0.5
    spec = {"f": f, "height": height, "trajectory": traj_spec}
    if p_v is not None:
        spec["p_v"] = p_v
    camera = PushbroomCamera(f=f, height=height, trajectory=trajectory, p_v=p_v)
    return camera, spec, declared, ratio


# --- geometry checks

def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _segment_hits_box(a, b, lo, hi) -> bool:
    """Does the segment ``a -> b`` meet the axis-aligned box ``[lo, hi]``? (slab method)"""
    d = b - a
    t0, t1 = 0.0, 1.0
    for axis in range(3):
        if abs(d[axis]) < 1e-15:
            if a[axis] < lo[axis] or a[axis] > hi[axis]:
                return False
            continue
        ta, tb = (lo[axis] - a[axis]) / d[axis], (hi[axis] - a[axis]) / d[axis]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            return False
    return True


def _segment_hits_sphere(a, b, centre, radius) -> bool:
    d = b - a
    t = np.clip(np.dot(centre - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(a + t * d - centre)) < radius


def occluded_by(origin, feature: Feature, features, occluders) -> str | None:
    """What hides ``feature`` from a camera centre ``origin`` (a description), or None."""
    p = np.asarray(feature.position, dtype=np.float64)
    origin = np.asarray(origin, dtype=np.float64)
    pad = OCCLUSION_PAD_RADII * feature.marker.radius
    # Stop short of the marker itself so a padded box around the marker does not count.
    end = p - (p - origin) * (pad / max(np.linalg.norm(p - origin), 1e-12))
    for prop in occluders:
        if _segment_hits_box(origin, end, np.array(prop.lo) - pad, np.array(prop.hi) + pad):
            return f"a {prop.kind} ({prop.texture}) at {np.round(prop.centre, 2).tolist()}"
    for other in features:
        if other.id != feature.id and _segment_hits_sphere(
                origin, end, np.asarray(other.position), OCCLUSION_PAD_RADII * other.marker.radius + pad):
            return f"feature {other.id} ({other.name})"
    return None


def _clear_of_objects(position, radius, occluders) -> str | None:
    pad = OCCLUSION_PAD_RADII * radius
    for prop in occluders:
        if np.all(position > np.array(prop.lo) - pad) and np.all(position < np.array(prop.hi) + pad):
            return f"inside or within {pad:g} m of a {prop.kind} at {np.round(prop.centre, 2).tolist()}"
    return None


def _check_features_clear(scene: SceneSpec, occluders, table: Table) -> None:
    for n, feature in enumerate(scene.features):
        problem = _clear_of_objects(feature.position, feature.marker.radius, occluders)
        if problem:
            table.fail(f"features[{n}].position", f"feature {feature.id} ({feature.name}) is {problem}")


@dataclass(frozen=True)
class Sighting:
    """How one camera sees one feature: the visible observation, if any, and why not."""

    u: float | None
    v: float | None
    depth: float | None
    seen: bool
    problem: str | None  # why a feature is not (cleanly) seen: None when seen
    footprint: tuple[float, float] | None = None  # marker's extent (du, dv), pixels


def sighting(camera: PushbroomCamera, feature: Feature, features, occluders) -> Sighting:
    """Whether ``camera`` sees ``feature``, by the rules of the module docstring."""
    obs = camera.project(np.asarray(feature.position)[None], samples_per_column=SAMPLES_PER_COLUMN)
    mu = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.width)
    mv = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.height)
    near = (obs.in_front & (obs.u >= -mu) & (obs.u <= camera.width - 1 + mu)
            & (obs.v >= -mv) & (obs.v <= camera.height - 1 + mv))
    clear = []
    for m in np.flatnonzero(near):
        _, centre = camera.frames(obs.u[m])
        clear.append((m, occluded_by(centre, feature, features, occluders)))
    unblocked = [m for m, blocker in clear if blocker is None]
    if not unblocked:
        if clear:
            m, blocker = clear[0]
            return Sighting(float(obs.u[m]), float(obs.v[m]), float(obs.depth[m]), False,
                            f"hidden by {blocker} at (u, v) = ({obs.u[m]:.1f}, {obs.v[m]:.1f})")
        return Sighting(None, None, None, False, "outside the image (no observation in front on the detector)")
    if len(unblocked) > 1:
        where = ", ".join(f"u = {obs.u[m]:.1f}" for m in unblocked)
        return Sighting(None, None, None, True, f"seen more than once ({where})")
    m = unblocked[0]
    u, v, depth = float(obs.u[m]), float(obs.v[m]), float(obs.depth[m])
    footprint = marker_footprint(camera, feature, u, depth)
    inside = (mu <= u <= camera.width - 1 - mu) and (mv <= v <= camera.height - 1 - mv)
    problem = None
    if not inside:
        problem = f"too near the border at (u, v) = ({u:.1f}, {v:.1f}); margins {mu:.1f}, {mv:.1f} px"
    elif footprint[0] > MAX_SMEAR * footprint[1] + 2:
        problem = (f"smeared along u at (u, v) = ({u:.1f}, {v:.1f}): the view plane sweeps it slowly "
                   f"(marker {footprint[0]:.1f} x {footprint[1]:.1f} px)")
    return Sighting(u, v, depth, True, problem, footprint)


def marker_footprint(camera: PushbroomCamera, feature: Feature, u: float, depth: float) -> tuple[float, float]:
    """Extent of the marker's image at observation time ``u``: ``(du, dv)`` pixels.

    ``dv = 2 r f / z_k`` (Eq. 2); ``du = 2 r / |d/du (i(u) . (p - t(u)))|``, the time the
    view plane takes to sweep across the sphere (central difference over 0.5 column).
    """
    r = feature.marker.radius
    p = np.asarray(feature.position)[None]
    g = camera.view_plane_distance(np.array([u - 0.25, u + 0.25]), np.repeat(p, 2, axis=0))
    rate = abs(float(g[1] - g[0])) / 0.5
    return (2 * r / rate if rate > 0 else float("inf"), 2 * r * camera.f / depth)


def _check_visibility(scene, camera, cam_name, declared, occluders, cams: Table) -> None:
    ids = {f.id for f in scene.features}
    for n, fid in enumerate(declared):
        if fid not in ids:
            cams.fail(f"{cam_name}.not_seen[{n}]", f"no feature has id {fid} (ids: {sorted(ids)})")
    for feature in scene.features:
        look = sighting(camera, feature, scene.features, occluders)
        label = f"feature {feature.id} ({feature.name})"
        if feature.id in declared:
            if look.seen:
                cams.fail(f"{cam_name}.not_seen", f"{label} is declared not seen, but {cam_name} sees it"
                          + (f" at (u, v) = ({look.u:.1f}, {look.v:.1f})" if look.u is not None else "")
                          + "; remove it from not_seen")
        elif not look.seen or look.problem:
            cams.fail(f"{cam_name}.not_seen", f"{label} at {np.round(feature.position, 3).tolist()} is not "
                      f"cleanly seen by {cam_name}: {look.problem}; move it, or list it in not_seen")


def _place_features(scene: SceneSpec, placement: _Placement, cameras, occluders, table: Table) -> SceneSpec:
    """Draw ``feature_count`` positions in ``feature_region`` that both cameras see cleanly."""
    rng = random.Random(scene.seed * 1_000_003 + 17)
    lo, hi = np.array(placement.region[:3]), np.array(placement.region[3:])
    features: list[Feature] = []
    for attempt in range(4000):
        if len(features) == placement.count:
            break
        n = len(features)
        position = lo + (hi - lo) * np.array([rng.random() for _ in range(3)])
        candidate = Feature(n + 1, f"f{n + 1}", _read_only(position), marker(n, placement.radius))
        if _clear_of_objects(position, placement.radius, occluders):
            continue
        if any(np.linalg.norm(position - f.position) < 0.3 for f in features):
            continue
        trial = features + [candidate]
        looks = [[sighting(cam, f, trial, occluders) for f in trial] for cam in cameras]
        if not all(look.seen and look.problem is None for row in looks for look in row):
            continue
        spacing = [max(MIN_SPACING_PX, MIN_SPACING_FRACTION * cam.width) for cam in cameras]
        if all(np.hypot(row[-1].u - look.u, row[-1].v - look.v) >= gap
               for row, gap in zip(looks, spacing) for look in row[:-1]):
            features.append(candidate)
    if len(features) < placement.count:
        table.fail("feature_count", f"could place only {len(features)} of {placement.count} features that both "
                   "cameras see cleanly inside feature_region; enlarge the region or lower the count")
    return SceneSpec(scene.generator, scene.seed, scene.params, tuple(features))
