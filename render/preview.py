"""``python -m render --preview``: where each feature lands in both cameras, and whether it is seen, before rendering.

For each camera and feature: every root of the pushbroom projection on the detector
(:meth:`pushbroom.PushbroomCamera.project`), judged by the loader's rules
(:func:`scenes.visibility.sighting`: the image margins, one marker hiding another, a marker
seen twice) and **traced** against the scene: from the camera's centre at the projected column
to the marker's centre and to :data:`scenes.visibility.RIM_POINTS` points of its rim, with
POV-Ray's ``trace()`` on ``Pushbroom_scene`` without the markers
(:func:`render.dense_trace.trace_rays`, in the scene's sandbox; the same tracer as the dense
truth and the automatic features). ``trace()`` stops at every surface, glass and other
transparent ones too, so a marker behind glass is **occluded**: it would be found off its
place, refracted (#22). Status per observation:

- ``visible``: the lines to the centre and to the whole rim are clear;
- ``partly hidden``: the centre is clear, part of the rim is not (the marker's blob is cut);
- ``occluded``: a surface lies in front of the marker (``at`` names the hit, world metres);
- ``hidden by feature <n>``, ``near the border``, ``seen twice``, ``smeared``, ``outside``: the
  loader's rules (:func:`status_of`).

The same trace gives a coarse picture of the scene (:data:`BACKGROUND_COLUMNS` rays across,
shaded by the surface's slant), under the features in ``out/<name>/preview.png``: both
cameras' images side by side at their aspect, each feature a circle in its marker's colour
(filled: visible; hollow: partly hidden; crossed: occluded) with its id. A table is printed.
Automatic features are placed first and ``hues = "auto"`` is decided first, as a render would
(``render.placement.place``). Nothing else is rendered: a preview takes seconds.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

import scenes
from scenes import external
from scenes.visibility import RIM_POINTS, SAMPLES_PER_COLUMN, sight_targets, sighting

from . import dense_trace, locks, placement, povray, sandbox
from .folders import scenario_folder
from .images import write_image
from .tempfiles import prepare_folder

logger = logging.getLogger(__package__)

#: Rays across each camera's image for the preview's picture of the scene.
BACKGROUND_COLUMNS = 64
#: The picture's panels are scaled up to about this many pixels across.
PANEL_WIDTH = 400
FILE_NAME = "preview.png"
#: Concurrent POV-Ray processes of the preview's trace when ``--jobs`` is not given: the placement's.
TRACE_JOBS = placement.TRACE_JOBS
#: ``python -m render`` options a preview has no use for (it renders nothing, writes no dense
#: truth): each one given is named in a warning, never dropped silently.
IGNORED_OPTIONS = {
    "mode": "--mode",
    "force": "--force",
    "band": "--band",
    "no_dense": "--no-dense",
}


@dataclass(frozen=True)
class Spot:
    """One observation of one feature in one camera: ``(u, v)`` pixels, its ``status`` (module docstring), ``why``."""

    camera: str
    feature_id: int
    u: float | None
    v: float | None
    status: str
    why: str = ""


#: The loader's problems (``scenes.visibility.sighting``) by their first words, and the status each gives.
_STATUS = {"seen more than once": "seen twice", "too near the border": "near the border", "smeared along u": "smeared"}


def status_of(problem: str | None) -> tuple[str, str]:
    """``(status, why)`` of an observation that the loader's rules judge ``problem`` (None: ``"visible"``).

    ``"hidden by feature <n> (<name>)"``, ``"seen twice"``, ``"near the border"``, ``"smeared"``;
    a problem of another kind gives its words before ``" at "``: no rule is dropped.
    """
    if not problem:
        return "visible", ""
    head = problem.split(" at ")[0]
    return next((status for words, status in _STATUS.items() if head.startswith(words)), head), problem


def _traced_text(scene: scenes.SceneSpec) -> str:
    """The scene without markers, with its object table (a scene file's even with ``dense = false``)."""
    if scene.generator == external.GENERATOR and not scene.params.get("dense", True):
        scene = replace(scene, params=MappingProxyType({**scene.params, "dense": True}))
    return scenes.scene_text(replace(scene, features=()))


def _roots(camera, feature):
    obs = camera.project(np.asarray(feature.position)[None], samples_per_column=SAMPLES_PER_COLUMN)  # as sighting
    return [(float(u), float(v)) for u, v, ok in zip(obs.u, obs.v, obs.on_detector & obs.in_front, strict=True) if ok]


def _background_rays(camera):
    """``(origins (M, 3), directions (M, 3), (rows, cols), step)``: every ``step``-th pixel's view ray, world metres."""
    step = max(1, int(np.ceil(camera.width / BACKGROUND_COLUMNS)))
    origins, directions = (a[::step, ::step] for a in dense_trace.pixel_rays(camera))  # (rows, cols, 3)
    return origins.reshape(-1, 3), directions.reshape(-1, 3), directions.shape[:2], step


def preview(
    scenario: scenes.Scenario, out, *, executable: str | None = None, unsafe: bool = False, jobs: int | None = None
):
    """The spots of every feature in both cameras, the picture's path and the scenario as placed.

    ``(list of Spot, Path, Scenario)``: the scenario with its automatic features and hues, as a render would have them.
    ``jobs``: concurrent POV-Ray processes of the trace (``--jobs``; default :data:`TRACE_JOBS`).
    """
    scenario = placement.place(scenario, out, unsafe=unsafe, jobs=jobs)
    scene = scenario.scene
    features = list(scene.features)
    executable = executable or povray.find_povray()
    box = sandbox.for_scene(scene, str(scenario.path), executable, unsafe=unsafe)
    spots, starts, ends, slots = [], [], [], []  # slots: (spot index, radius) per traced observation
    for name, camera in zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True):
        for feature in features:
            roots = _roots(camera, feature)
            if not roots:
                spots.append(Spot(name, feature.id, None, None, "outside", "no observation on the detector"))
                continue
            status, why = status_of(sighting(camera, feature, features, ()).problem)
            for u, v in roots:
                spots.append(Spot(name, feature.id, u, v, status, why))
                _, centre = camera.frames(u)
                for target in sight_targets(feature.position, centre, feature.marker.radius):
                    starts.append(centre)
                    ends.append(target)
                slots.append((len(spots) - 1, float(feature.marker.radius)))
    background = [_background_rays(camera) for camera in scenario.cameras]
    origins = np.concatenate([np.array(starts).reshape(-1, 3)] + [b[0] for b in background])
    directions = np.concatenate([(np.array(ends) - np.array(starts)).reshape(-1, 3)] + [b[1] for b in background])
    hits = dense_trace.trace_rays(
        _traced_text(scene), origins, directions, executable=executable, box=box, jobs=jobs or TRACE_JOBS
    )
    lines, rest = hits[: len(starts)], hits[len(starts) :]
    per = 1 + RIM_POINTS
    for n, (index, radius) in enumerate(slots):
        block = slice(per * n, per * (n + 1))
        start, end, hit = np.array(starts[block]), np.array(ends[block]), lines[block]
        reach = np.linalg.norm(end - start, axis=1)
        dist = np.where(hit[:, 0] == 1, np.linalg.norm(hit[:, 1:4] - start, axis=1), np.inf)
        centre_blocked = dist[0] < reach[0] - radius
        rim_blocked = dist[1:] < reach[1:] * (1.0 - 1e-9)
        spot = spots[index]
        if centre_blocked:
            point = ", ".join(f"{c:.3f}" for c in hit[0, 1:4])
            why = f"a surface at ({point}) m, {reach[0] - dist[0]:.3f} m in front of its centre (glass counts)"
            spots[index] = replace(spot, status="occluded", why=why if not spot.why else f"{why}; {spot.why}")
        elif rim_blocked.any() and spot.status == "visible":
            spots[index] = replace(
                spot, status="partly hidden", why=f"{int(rim_blocked.sum())} of {RIM_POINTS} rim lines meet a surface"
            )
    path = scenario_folder(out, scenario) / FILE_NAME
    picture = draw(scenario, spots, background, rest)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_image(path, (picture.astype(np.uint16) * 257), {}, bits=8)
    return spots, path, scenario


def draw(scenario: scenes.Scenario, spots, background, hits) -> np.ndarray:
    """The preview's picture ``(H, W, 3) uint8``: both cameras side by side (module docstring)."""
    import cv2

    width = max(c.width for c in scenario.cameras)
    scale = max(1.0, PANEL_WIDTH / width)
    gap, title = 12, 18
    panels = []
    colour = {f.id: tuple(int(c) for c in f.marker.srgb8) for f in scenario.scene.features}
    for (name, camera), (_, _, shape, step) in zip(
        zip(scenario.CAMERA_NAMES, scenario.cameras, strict=True), background, strict=True
    ):
        count = shape[0] * shape[1]
        block, hits = hits[:count], hits[count:]
        _, directions, _, _ = _background_rays(camera)
        unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
        shade = np.where(block[:, 0] == 1, 60 + 150 * np.abs(np.sum(block[:, 4:7] * unit, axis=1)), 25)
        coarse = shade.reshape(shape).astype(np.uint8)
        w, h = int(round(camera.width * scale)), int(round(camera.height * scale))
        small = cv2.resize(
            coarse,
            (int(round(shape[1] * step * scale)), int(round(shape[0] * step * scale))),
            interpolation=cv2.INTER_NEAREST,
        )
        panel = np.zeros((h + title, w, 3), np.uint8)
        panel[title:, :] = np.repeat(small[:h, :w, None], 3, axis=2)[:h, :w]
        cv2.putText(
            panel,
            f"{name} ({camera.width} x {camera.height})",
            (4, 13),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.42,
            (230, 230, 230),
            1,
            cv2.LINE_AA,
        )
        for spot in spots:
            if spot.camera != name or spot.u is None:
                continue
            x, y = int(round((spot.u + 0.5) * scale)), int(round((spot.v + 0.5) * scale)) + title
            rgb = colour[spot.feature_id]
            r = max(4, int(round(0.02 * w)))
            if spot.status == "visible":
                cv2.circle(panel, (x, y), r, rgb, -1, cv2.LINE_AA)
                cv2.circle(panel, (x, y), r, (0, 0, 0), 1, cv2.LINE_AA)
            else:
                cv2.circle(panel, (x, y), r, rgb, 2, cv2.LINE_AA)
                if spot.status != "partly hidden":
                    cv2.line(panel, (x - r, y - r), (x + r, y + r), rgb, 2, cv2.LINE_AA)
                    cv2.line(panel, (x - r, y + r), (x + r, y - r), rgb, 2, cv2.LINE_AA)
            label = f"{spot.feature_id}" + ("" if spot.status == "visible" else f" {spot.status}")
            cv2.putText(
                panel, label, (x + r + 2, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA
            )
        panels.append(panel)
    height = max(p.shape[0] for p in panels)
    out = np.full((height, sum(p.shape[1] for p in panels) + gap * (len(panels) - 1), 3), 0, np.uint8)
    x = 0
    for panel in panels:
        out[: panel.shape[0], x : x + panel.shape[1]] = panel
        x += panel.shape[1] + gap
    return out


def table(scenario: scenes.Scenario, spots) -> str:
    """The printed table: one line per feature and observation."""
    rows = [f"{scenario.name}: where each feature lands (u, v px) and whether it is seen"]
    rows.append(f"{'id':>4} {'name':<10} {'hue':>5}  {'camera':<6} {'u':>8} {'v':>8}  status")
    hue = {f.id: f.marker.hue for f in scenario.scene.features}
    label = {f.id: f.name for f in scenario.scene.features}
    for spot in sorted(spots, key=lambda s: (s.feature_id, s.camera)):
        u = "-" if spot.u is None else f"{spot.u:.1f}"
        v = "-" if spot.v is None else f"{spot.v:.1f}"
        rows.append(
            f"{spot.feature_id:>4} {label[spot.feature_id]:<10} {hue[spot.feature_id]:>5g}  {spot.camera:<6} "
            f"{u:>8} {v:>8}  {spot.status}" + (f" ({spot.why})" if spot.why and spot.status != "visible" else "")
        )
    return "\n".join(rows)


def main(
    scenario_paths, out, *, width=None, height=None, unsafe: bool = False, jobs: int | None = None, ignored=()
) -> dict:
    """Preview every scenario file: print its table, write its picture; ``{path: (spots, picture path)}``.

    ``jobs``: the trace's concurrent POV-Ray processes (``--jobs``). ``ignored``: the names of
    :data:`IGNORED_OPTIONS` given on the command line, said in one warning. Each scenario's
    preview holds its folder's lock (:mod:`render.locks`), as a render does: a preview waits
    for a render of the same scenario (and refuses under ``PUSHBROOM_LOCK_TIMEOUT``), never
    writes its choice of hues or its picture beside one.
    """
    if ignored:
        named = ", ".join(IGNORED_OPTIONS[name] for name in ignored)
        logger.warning(f"--preview renders nothing: ignoring {named}")
    loaded = scenes.load_scenarios(scenario_paths, width=width, height=height, out=out)
    results = {}
    for path, scenario in zip(scenario_paths, loaded, strict=True):
        folder = scenario_folder(out, scenario)
        prepare_folder(folder)  # as a render: never through a link into its target, never onto a file
        with locks.folder_lock(folder):
            spots, picture, placed = preview(scenario, out, unsafe=unsafe, jobs=jobs)
        print(table(placed, spots))
        print(f"{scenario.name}: picture -> {picture}")
        results[str(path)] = (spots, picture)
    return results


__all__ = ["FILE_NAME", "Spot", "draw", "main", "preview", "status_of", "table"]
