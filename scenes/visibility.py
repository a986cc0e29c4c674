r"""Which features a camera sees, and placing features that both cameras see cleanly.

Rules, applied by :func:`scenes.load_scenario` at the scenario file's own size: for each
camera and feature, :meth:`PushbroomCamera.project` (:data:`SAMPLES_PER_COLUMN` samples per
column) gives the observations. A feature the camera is declared to see (not listed in its
``not_seen``) must have exactly one visible observation, at least :data:`MARGIN_FRACTION` of
the image size (and at least :data:`MARGIN_MIN_PX`) from every border, with the straight line
from the camera centre at that instant to the marker clear of every object (bounding boxes
padded by :data:`OCCLUSION_PAD_RADII` marker radii) and of the other markers, and not
smeared along ``u`` (:data:`MAX_SMEAR`); a feature in ``not_seen`` must have no such
observation. Positions are world coordinates, metres; image coordinates are pixels.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from core.fields import Table
from pushbroom import PushbroomCamera

from .markers import PALETTE, Marker, marker
from .spec import Feature, SceneSpec, read_only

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


@dataclass(frozen=True)
class Placement:
    """``feature_count`` features to draw from the seed inside ``feature_region``."""

    count: int
    region: tuple[float, ...]  # x0, y0, z0, x1, y1, z1, world, metres
    radius: float  # marker radius, metres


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
            origin, end, np.asarray(other.position), OCCLUSION_PAD_RADII * other.marker.radius + pad
        ):
            return f"feature {other.id} ({other.name})"
    return None


def _clear_of_objects(position, radius, occluders) -> str | None:
    pad = OCCLUSION_PAD_RADII * radius
    for prop in occluders:
        if np.all(position > np.array(prop.lo) - pad) and np.all(position < np.array(prop.hi) + pad):
            return f"inside or within {pad:g} m of a {prop.kind} at {np.round(prop.centre, 2).tolist()}"
    return None


def check_features_clear(scene: SceneSpec, occluders, table: Table) -> None:
    """Every explicit feature keeps its padding clear of every object (else ``table.fail``)."""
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


@dataclass(frozen=True)
class _View:
    """What :func:`sighting` needs of one camera and one position before the occlusion test."""

    obs: object  # pushbroom's observations of the position
    near: tuple[tuple[int, np.ndarray], ...]  # (observation, camera centre at its u) inside the margins


def _view(camera: PushbroomCamera, position) -> _View:
    obs = camera.project(np.asarray(position)[None], samples_per_column=SAMPLES_PER_COLUMN)
    mu = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.width)
    mv = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.height)
    near = (
        obs.in_front
        & (obs.u >= -mu)
        & (obs.u <= camera.width - 1 + mu)
        & (obs.v >= -mv)
        & (obs.v <= camera.height - 1 + mv)
    )
    return _View(obs, tuple((m, camera.frames(obs.u[m])[1]) for m in np.flatnonzero(near)))


def sighting(camera: PushbroomCamera, feature: Feature, features, occluders, view: _View | None = None) -> Sighting:
    """Whether ``camera`` sees ``feature``, by the rules of the module docstring.

    ``view``: ``_view(camera, feature.position)`` when the caller has it already (the same
    numbers; :func:`place_features` asks about each drawn position again for every candidate).
    """
    view = view or _view(camera, feature.position)
    obs = view.obs
    mu = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.width)
    mv = max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.height)
    clear = [(m, occluded_by(centre, feature, features, occluders)) for m, centre in view.near]
    unblocked = [m for m, blocker in clear if blocker is None]
    if not unblocked:
        if clear:
            m, blocker = clear[0]
            return Sighting(
                float(obs.u[m]),
                float(obs.v[m]),
                float(obs.depth[m]),
                False,
                f"hidden by {blocker} at (u, v) = ({obs.u[m]:.1f}, {obs.v[m]:.1f})",
            )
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
        problem = (
            f"smeared along u at (u, v) = ({u:.1f}, {v:.1f}): the view plane sweeps it slowly "
            f"(marker {footprint[0]:.1f} x {footprint[1]:.1f} px)"
        )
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


def check_visibility(scene, camera, cam_name, declared, occluders, cams: Table) -> None:
    """``camera`` sees cleanly every feature not in ``declared`` (its ``not_seen``) and none in it."""
    ids = {f.id for f in scene.features}
    for n, fid in enumerate(declared):
        if fid not in ids:
            cams.fail(f"{cam_name}.not_seen[{n}]", f"no feature has id {fid} (ids: {sorted(ids)})")
    for feature in scene.features:
        look = sighting(camera, feature, scene.features, occluders)
        label = f"feature {feature.id} ({feature.name})"
        if feature.id in declared:
            if look.seen:
                cams.fail(
                    f"{cam_name}.not_seen",
                    f"{label} is declared not seen, but {cam_name} sees it"
                    + (f" at (u, v) = ({look.u:.1f}, {look.v:.1f})" if look.u is not None else "")
                    + "; remove it from not_seen",
                )
        elif not look.seen or look.problem:
            cams.fail(
                f"{cam_name}.not_seen",
                f"{label} at {np.round(feature.position, 3).tolist()} is not "
                f"cleanly seen by {cam_name}: {look.problem}; move it, or list it in not_seen",
            )


def place_features(scene: SceneSpec, placement: Placement, cameras, occluders, table: Table, ground=None) -> SceneSpec:
    """Draw ``feature_count`` positions in ``feature_region`` that both cameras see cleanly.

    ``ground(x, z, radius) -> y``, when given (a generator's ``ground``, scenes/terrain.py), puts
    each drawn position on the ground: its ``y`` replaces the region's.
    """
    rng = random.Random(scene.seed * 1_000_003 + 17)
    lo, hi = np.array(placement.region[:3]), np.array(placement.region[3:])
    features: list[Feature] = []
    kept: list[list[_View]] = [[] for _ in cameras]  # each camera's view of each placed feature
    for _attempt in range(4000):
        if len(features) == placement.count:
            break
        n = len(features)
        position = lo + (hi - lo) * np.array([rng.random() for _ in range(3)])
        if ground is not None:
            position[1] = ground(position[0], position[2], placement.radius)
        candidate = Feature(n + 1, f"f{n + 1}", read_only(position), marker(n, placement.radius))
        if _clear_of_objects(position, placement.radius, occluders):
            continue
        if any(np.linalg.norm(position - f.position) < 0.3 for f in features):
            continue
        trial = features + [candidate]
        seen = [views + [_view(cam, position)] for cam, views in zip(cameras, kept, strict=True)]
        looks = [
            [sighting(cam, f, trial, occluders, view) for f, view in zip(trial, row, strict=True)]
            for cam, row in zip(cameras, seen, strict=True)
        ]
        if not all(look.seen and look.problem is None for row in looks for look in row):
            continue
        spacing = [max(MIN_SPACING_PX, MIN_SPACING_FRACTION * cam.width) for cam in cameras]
        if all(
            np.hypot(row[-1].u - look.u, row[-1].v - look.v) >= gap
            for row, gap in zip(looks, spacing, strict=True)
            for look in row[:-1]
        ):
            features.append(candidate)
            kept = seen
    if len(features) < placement.count:
        table.fail(
            "feature_count",
            f"could place only {len(features)} of {placement.count} features that both "
            "cameras see cleanly inside feature_region; enlarge the region or lower the count",
        )
    return SceneSpec(scene.generator, scene.seed, scene.params, tuple(features))


# --- features on traced surfaces (a scene file that declares its objects) -------------------

#: Candidate surface points: about this many rays of cam1's pixel grid are traced.
SURFACE_RAYS = 600
#: A marker's centre sits this many radii off the traced surface, along its normal.
SURFACE_OFFSET_RADII = 1.5
#: Radians. Only surfaces that both cameras see at most this far from face-on.
MAX_OBLIQUITY_RAD = 1.2
#: Markers keep this many radii apart in space.
MIN_SEPARATION_RADII = 4.0
#: A marker's centre keeps at least this many radii from every surface, traced in this many
#: directions (its own surface is 1.5 radii away: no other object may come nearer than that).
MIN_CLEARANCE_RADII = 1.4
CLEARANCE_RAYS = 64


#: Behind the marker, each line of sight must hit within this many radii of the plane of the
#: marker's own surface point: no object edge or step beside it (that biases its centroid).
MAX_BACKGROUND_STEP_RADII = 0.5
#: The lines of sight go to the marker's centre and to RIM_POINTS points on a circle of
#: SIGHT_RIM_RADII radii around it, across the line of sight: all of the marker is seen.
SIGHT_RIM_RADII = 1.25
RIM_POINTS = 8


def sight_targets(position, centre, rim: float) -> np.ndarray:
    """``(1 + RIM_POINTS, 3)``: ``position`` and points ``rim`` from it, across the line from ``centre``."""
    view = np.asarray(position, dtype=np.float64) - centre
    view /= np.linalg.norm(view)
    a = np.cross(view, [0.0, 1.0, 0.0] if abs(view[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(view, a)
    angle = 2 * np.pi * np.arange(RIM_POINTS) / RIM_POINTS
    rim_points = position + rim * (np.cos(angle)[:, None] * a + np.sin(angle)[:, None] * b)
    return np.concatenate([np.asarray(position, dtype=np.float64)[None], rim_points])


def sphere_directions(count: int) -> np.ndarray:
    """``(count, 3)`` unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    n = np.arange(count) + 0.5
    polar, azimuth = np.arccos(1 - 2 * n / count), np.pi * (1 + 5**0.5) * n
    return np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], axis=1)


def surface_rays(camera: PushbroomCamera) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions ``(N, 3)`` (world, metres) of a grid of ``camera``'s pixel-centre rays.

    About :data:`SURFACE_RAYS` rays, inside the margins of :func:`sighting`.
    """
    mu = int(np.ceil(max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.width)))
    mv = int(np.ceil(max(MARGIN_MIN_PX, MARGIN_FRACTION * camera.height)))
    step = max(1, int(round(np.sqrt((camera.width - 2 * mu) * (camera.height - 2 * mv) / SURFACE_RAYS))))
    cols = np.arange(mu, camera.width - mu, step, dtype=np.float64)
    rows = np.arange(mv, camera.height - mv, step, dtype=np.float64)
    cam_from_world, centre = camera.frames(cols)
    direction = camera.f * cam_from_world[None, :, 2] + (rows[:, None, None] - camera.p_v) * cam_from_world[None, :, 1]
    return np.broadcast_to(centre[None], direction.shape).reshape(-1, 3), direction.reshape(-1, 3)


def place_on_surfaces(scene: SceneSpec, placement: dict, cameras, trace, table: Table) -> tuple[Feature, ...]:
    """``placement["count"]`` features on traced surfaces that both cameras see cleanly; seeded.

    ``trace(origins, directions)`` returns ``(N, 7)`` hits (flag, point, normal), world
    metres (``render.dense_trace.trace_rays``). Candidates: the hits of :func:`surface_rays` of
    cam1, moved :data:`SURFACE_OFFSET_RADII` radii off the surface along the normal (turned
    toward the camera). A candidate *qualifies* when both cameras see it alone by the rules
    of :func:`sighting`, face-on within :data:`MAX_OBLIQUITY_RAD`, with the traced lines
    from each camera centre to it and to points around it (:func:`sight_targets`) clear of
    the declared objects and, beyond it, meeting its own surface's plane within
    :data:`MAX_BACKGROUND_STEP_RADII`, and no surface nearer than
    :data:`MIN_CLEARANCE_RADII` (traced in :data:`CLEARANCE_RAYS` directions). Chosen
    farthest first: the first qualifying candidate in the order of a ``random.Random``
    seeded by ``placement["seed"]``, then each time the one farthest, in the nearer of the
    two images, from those kept, that passes :func:`sighting` with them (no marker hides
    another) and keeps :data:`MIN_SEPARATION_RADII` in space and the spacing of
    :func:`place_features` in both images from them. Hues:
    ``placement["hues"]`` in order. ``table.fail`` (``feature_count``) when too few are found.
    """
    count, radius = int(placement["count"]), float(placement["radius_m"])
    palette = {m.hue: m for m in PALETTE}
    rng = random.Random(int(placement["seed"]) * 1_000_003 + 29)
    origins, directions = surface_rays(cameras[0])
    hits = trace(origins, directions)
    found = hits[:, 0] == 1
    normal = hits[found, 4:7]
    normal = np.where((np.sum(normal * directions[found], axis=1) > 0)[:, None], -normal, normal)
    positions = hits[found, 1:4] + SURFACE_OFFSET_RADII * radius * normal
    order = list(range(len(positions)))
    rng.shuffle(order)

    def feature(n, position):
        entry = palette[placement["hues"][n]]
        return Feature(
            n + 1,
            f"f{n + 1}",
            read_only(np.array(position)),
            Marker(radius=radius, rgb=entry.rgb, srgb8=entry.srgb8, hue=entry.hue),
        )

    # alone: seen cleanly by both cameras, face-on enough; then one trace for the lines of sight
    alone, seen = [], {}
    for index in order:
        candidate = feature(0, positions[index])
        looks = [sighting(camera, candidate, [candidate], ()) for camera in cameras]
        if not all(look.seen and look.problem is None for look in looks):
            continue
        centres = [camera.frames(look.u)[1] for camera, look in zip(cameras, looks, strict=True)]
        views = [(c - positions[index]) / np.linalg.norm(c - positions[index]) for c in centres]
        if min(float(np.dot(normal[index], view)) for view in views) < np.cos(MAX_OBLIQUITY_RAD):
            continue
        alone.append((index, centres))
        seen[index] = looks
    clear = []
    if alone:  # one trace: the lines of sight of each (centre and rim, both cameras), then its clearance
        starts, ends = [], []
        for index, centres in alone:
            for centre in centres:
                for target in sight_targets(positions[index], centre, SIGHT_RIM_RADII * radius):
                    starts.append(centre)
                    ends.append(target)
        starts, ends = np.array(starts), np.array(ends)
        lines = len(starts) // len(alone)
        around = sphere_directions(CLEARANCE_RAYS)
        centres = np.repeat(np.array([positions[index] for index, _ in alone]), len(around), axis=0)
        rays = trace(
            np.concatenate([starts, centres]), np.concatenate([ends - starts, np.tile(around, (len(alone), 1))])
        )
        sight, near = rays[: len(starts)], rays[len(starts) :]
        blocked = (sight[:, 0] == 1) & (
            np.linalg.norm(sight[:, 1:4] - starts, axis=1) < np.linalg.norm(ends - starts, axis=1)
        )
        # behind the marker, every line of sight meets its own surface (no edge of an object beside it)
        index_of = np.repeat([index for index, _ in alone], lines)
        foot = positions[index_of] - SURFACE_OFFSET_RADII * radius * normal[index_of]
        off_plane = np.abs(np.sum((sight[:, 1:4] - foot) * normal[index_of], axis=1))
        blocked |= (sight[:, 0] != 1) | (off_plane > MAX_BACKGROUND_STEP_RADII * radius)
        gap = np.where(near[:, 0] == 1, np.linalg.norm(near[:, 1:4] - centres, axis=1), np.inf)
        room = gap.reshape(len(alone), -1).min(axis=1) >= MIN_CLEARANCE_RADII * radius
        clear = [
            index for n, (index, _) in enumerate(alone) if not blocked[lines * n : lines * (n + 1)].any() and room[n]
        ]
    # farthest first: the first clear candidate in seeded order, then each time the one farthest
    # (in the nearer of the two images) from those kept that passes every rule with them
    where = {index: [(look.u, look.v) for look in looks] for index, looks in seen.items()}
    minimum = [max(MIN_SPACING_PX, MIN_SPACING_FRACTION * cam.width) for cam in cameras]
    kept: list[Feature] = []
    kept_looks: list = []  # per kept feature, its sighting in each camera
    pending = list(clear)
    while pending and len(kept) < count:
        if kept:
            image = np.array([where[index] for index in pending])  # (M, 2 cameras, 2)
            placed = np.array([[(look.u, look.v) for look in row] for row in kept_looks])  # (K, 2, 2)
            gap = np.linalg.norm(image[:, None] - placed[None], axis=-1).min(axis=1)  # (M, 2)
            pending = [pending[n] for n in np.argsort(-gap.min(axis=1), kind="stable")]
        for index in list(pending):
            pending.remove(index)
            position = positions[index]
            if any(np.linalg.norm(position - f.position) < MIN_SEPARATION_RADII * radius for f in kept):
                continue
            trial = kept + [feature(len(kept), position)]
            looks = [[sighting(cam, f, trial, ()) for f in trial] for cam in cameras]
            if not all(look.seen and look.problem is None for row in looks for look in row):
                continue
            if all(
                np.hypot(row[-1].u - look.u, row[-1].v - look.v) >= gap
                for row, gap in zip(looks, minimum, strict=True)
                for look in row[:-1]
            ):
                kept = trial
                kept_looks = [[looks[c][n] for c in range(len(cameras))] for n in range(len(trial))]
                break
    if len(kept) < count:
        table.fail(
            "feature_count",
            f"found only {len(kept)} of {count} places on the visible surfaces of the "
            f"declared objects ({int(found.sum())} of {len(found)} traced rays of cam1 hit them, "
            f"{len(alone)} places both cameras see, {len(clear)} with clear lines of sight and room); lower "
            "feature_count, declare more objects, or give [[scene.features]]",
        )
    return tuple(kept)
