"""The dense checks of a pair: load the dense ground truth its sidecars name, run the checks, draw the figure.

:func:`load_dense` reads the files of both cameras (``render.dense``) into a
:class:`validate.dense_checks.DenseData`, with the scene's lights and glossy objects from the
scene model; :func:`check_dense` runs the five checks (:mod:`validate.dense_checks`, which
says what each one measures) and :func:`validate_dense` is one pair's whole dense step,
whose :class:`DenseOutcome` goes into the report's record (:meth:`DenseOutcome.add_to`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import scenes
from core.colour import linear_from_srgb
from render import dense
from render.id_render import render_ids
from render.sandbox import SandboxUnavailable

from .absolute import check_absolute
from .dense_figure import draw_dense_figure
from .images import write_png
from .pose_fit import check_pose, estimate_pose
from .rules import CheckResult
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from core.sidecar import Sidecar
    from scenes import SceneSpec
    from validate.checks import Pair


from .dense_checks import (  # noqa: F401  (the checks, also validate.dense's)
    CHECK_NAMES,
    LUMINANCE,
    DenseData,
    Photometric,
    bilinear,
    check_consistency,
    check_epipolar,
    check_markers,
    check_photometric,
    check_reprojection,
    judged_pixels,
    luminance,
    misalignment_field,
    nearest_root,
    own_pixel_error,
    photometric_direction,
    same_camera,
    smoothed,
    tile_misalignment,
)

logger = logging.getLogger(__package__)


class DenseInputError(ValueError):
    """The dense files of a pair are missing or do not fit its sidecars; names the file and field."""


def load_dense(sidecars: Sequence[Sidecar], linear_images: Sequence[np.ndarray], scene: SceneSpec) -> DenseData:
    """The dense files the two loaded sidecars name (their ``dense`` field), with the pair's linear images.

    ``scene`` is the scenario's scene (``Scenario.scene``): its lights and glossy objects
    (``scenes.scene_lights``, ``scenes.scene_objects``) decide where highlights are judged.
    """

    truths, maps = [], []
    for sidecar, image in zip(sidecars, linear_images, strict=True):
        path, ref = Path(sidecar.path), sidecar.dense
        if ref is None:
            raise DenseInputError(
                f"{path}: dense: missing: the dense ground truth was not traced "
                "(render without --no-dense: python -m render SCENARIO.toml)"
            )
        name = sidecar.camera_name
        other = next(n for n in (s.camera_name for s in sidecars) if n != name)
        try:  # every file strictly, its SHA-256, the key, against the camera, the EXR: as render checks them
            truth, corr = dense.read_verified(path.parent, ref, sidecar.camera, name, other)
        except dense.DenseError as error:
            raise DenseInputError(f"{error.one_line()} (render again: python -m render SCENARIO.toml)") from None
        if corr.key == "":
            raise DenseInputError(
                f"{path.parent / ref.correspondence}: key: empty; render again (python -m render SCENARIO.toml)"
            )
        if truth.hit.shape != image.shape[:2]:
            raise DenseInputError(
                f"{path.parent / ref.file}: hit: {truth.hit.shape[1]} x {truth.hit.shape[0]}, "
                f"the panorama is {image.shape[1]} x {image.shape[0]}"
            )
        truths.append(truth)
        maps.append(corr)
    return DenseData(
        tuple(truths),
        tuple(maps),
        tuple(linear_images),
        scenes.scene_lights(scene),
        Path(sidecars[0].path).parent,
        frozenset(o.id for o in scenes.scene_objects(scene) if o.glossy),
        tuple(sidecar.camera for sidecar in sidecars),
        view_dependent_ids=frozenset(o.id for o in scenes.scene_objects(scene) if o.view_dependent),
    )


@dataclass(frozen=True)
class DenseChecks:
    """All dense checks of a pair: ``checks`` name -> CheckResult (report order), check 3's ``residual_maps``,
    check 5's ``id_masks`` (per camera the ``(H, W)`` pixels whose id disagrees, or None)."""

    checks: dict[str, CheckResult]
    residual_maps: tuple = ()
    id_masks: tuple = ()

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks.values())


@dataclass(frozen=True)
class DenseOutcome:
    """What :func:`validate_dense` found for one pair: the checks, or why there are none; the figure drawn.

    ``checks`` name -> CheckResult (empty when skipped); ``skipped`` why no dense check ran
    (None when they ran); ``figure`` the dense figure's path (None when not drawn).
    """

    checks: dict[str, CheckResult]
    skipped: str | None = None
    figure: Path | None = None

    def add_to(self, record: dict) -> dict:
        """The scenario's record of the report with these checks added (``checks``, ``passed``, ``dense_*``)."""
        if self.skipped is not None:
            return {**record, "dense_skipped": self.skipped}
        record = {
            **record,
            "checks": {**record["checks"], **{name: c.as_dict() for name, c in self.checks.items()}},
            "passed": bool(record["passed"]) and all(c.passed for c in self.checks.values()),
        }
        if self.figure is not None:
            record["dense_figure"] = str(self.figure)
        return record


def check_dense(pair: Pair, data: DenseData, limits: DenseThresholds = DENSE) -> DenseChecks:
    """All dense checks of a pair with its cameras under test."""
    cameras = pair.cameras
    photometric = check_photometric(cameras, data, limits)
    pose = estimate_pose(cameras, data, limits, matched=photometric.matched)
    photometric = replace(
        photometric, check=replace(photometric.check, extra={**photometric.check.extra, "pose_correction": pose})
    )
    absolute, masks = check_absolute(data.ids, data.truths, limits, skipped=data.ids_skipped)
    checks = {
        "dense_reprojection": check_reprojection(cameras, data, limits),
        "dense_epipolar": check_epipolar(cameras, data, limits),
        "dense_photometric": photometric.check,
        "dense_consistency": check_consistency(data, limits),
        "dense_markers": check_markers(pair.detections, data, limits),
        "dense_absolute": absolute,
        "dense_pose": check_pose(data.ids, data.truths, cameras, limits, skipped=data.ids_skipped),
    }
    return DenseChecks(checks, photometric.residual_maps, masks)


def with_ids(data: DenseData, pair: Pair, scene: SceneSpec, cache: bool = False) -> DenseData:
    """``data`` with each camera's object-id image rendered by its sidecar's adapter (check 5).

    The render uses the probe cache of the output folder (``<out>/povray-probe.json``, beside
    the scenario folder) and the sandbox of a scene file of the user's. ``cache``: reuse and
    keep the id images in the pair's folder (``ids/<camera>.npz``, :mod:`render.id_render`).
    """
    if scenes.id_scene_text(scene) is None:
        return replace(data, ids=None, ids_skipped=NO_ID_TEXT)
    probe = Path(pair.sidecars[0].path).parent.parent / "povray-probe.json"
    ids = tuple(render_ids(sidecar, scene, probe_cache=probe, cache=cache) for sidecar in pair.sidecars)
    return replace(data, ids=ids)


def with_mirror_free_images(data: DenseData, pair: Pair, scene: SceneSpec) -> tuple[DenseData, list | None]:
    """``data`` whose images are the cameras' mirror-free renders (a scene file's), and what they changed.

    Check 3 (and its ``pose_correction`` fit) then compare the renders at ``+Q5``: the panorama itself
    wherever reflection, refraction, transmission, normal perturbation and media leave its pixels
    unchanged (bit for bit), the same rays without them elsewhere, so a mirror or glass is judged
    by what does not depend on the view (highlights are left out by geometry, as before). The
    second item is the report's ``view_mask`` list (camera, pixels changed, POV-Ray level, file),
    or None for a generated scene (``data`` unchanged). Each render is read from beside the
    panorama when it was made for that panorama, else rendered (one render per camera) and kept.
    """
    from render import view_mask

    if not view_mask.applies(scene):
        return data, None
    cache = Path(pair.sidecars[0].path).parent.parent / "povray-probe.json"
    try:
        masks = [view_mask.view_mask(sidecar, scene, probe_cache=cache) for sidecar in pair.sidecars]
    except SandboxUnavailable as error:  # rendered with --unsafe-no-sandbox, and no mask kept: the panoramas
        logger.warning(f"{pair.name}: check 3 compares the panoramas, not their +Q5 renders: {error}")
        return data, None
    info = [
        {
            "camera": sidecar.camera_name,
            "pixels": m.pixels,
            "of": int(m.mask.size),
            "quality": m.quality,
            "seconds": m.seconds,
            "file": m.file.name,
        }
        for sidecar, m in zip(pair.sidecars, masks, strict=True)
    ]
    return replace(data, linear=tuple(m.linear for m in masks)), info


#: Why a pair has no check 5: the id image is made by editing the project's scene text.
NO_ID_TEXT = (
    "not applicable: the id image is the project's scene text with each object instance id-coded; "
    "a scene file of the user's places its own objects"
)


#: Why a pair has no dense checks: its scene names none of its objects.
NO_OBJECTS = (
    "no object table: the scene text declares no Pushbroom_scene (a scene file with [scene] dense = false); "
    "markers only"
)


def linear_panoramas(encoded_images: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The linear images :func:`load_dense` takes, from ``load_pair``'s sRGB-encoded panoramas."""
    return [linear_from_srgb(np.asarray(e, dtype=np.float64)) for e in encoded_images]


def validate_dense(
    pair: Pair,
    scene: SceneSpec,
    encoded_images: Sequence[np.ndarray],
    figure_path: str | Path | None = None,
    *,
    limits: DenseThresholds = DENSE,
    ids: bool = True,
    cache_ids: bool = False,
    data: DenseData | None = None,
) -> DenseOutcome:
    """Run the dense checks on a pair and draw its dense figure (at ``figure_path``, when given).

    ``pair`` is ``validate.pipeline.load_pair``'s (its ``sidecars`` name the dense files),
    ``scene`` the scenario's scene, ``encoded_images`` the sRGB panoramas of ``load_pair``.
    ``ids``: render each camera's object-id image for check 5 (:func:`with_ids`; False: check 5
    says it was not run); ``cache_ids``: reuse the id images an earlier run kept in the pair's
    folder when they are still this render's, and keep them (``python -m validate``);
    ``data``: the pair's dense files as :func:`load_dense` read them (``validate.main`` reads them
    before the sparse checks, so that a bad file is refused before any check runs), else read here.
    A scene that does not name its objects has no dense ground truth: the outcome is
    ``skipped`` (:data:`NO_OBJECTS`). :meth:`DenseOutcome.add_to` puts it into the report's record.
    """

    if not scenes.has_object_table(scene):
        return DenseOutcome({}, skipped=NO_OBJECTS)
    if data is None:
        data = load_dense(pair.sidecars, linear_panoramas(encoded_images), scene)
    if ids:
        data = with_ids(data, pair, scene, cache_ids)
    else:
        data = replace(data, ids_skipped="not run (validate_dense(ids=False))")
    data, masks = with_mirror_free_images(data, pair, scene)
    result = check_dense(pair, data, limits)
    result = _with_view_dependent(result, scene, masks)
    if figure_path is None:
        return DenseOutcome(result.checks)
    figure = draw_dense_figure(
        data.truths,
        data.maps,
        result.residual_maps,
        id_masks=result.id_masks,
        title=f"Dense ground truth and checks - {pair.name}",
        summary_lines=[summary_line(result.checks, limits)],
    )
    write_png(figure_path, figure)
    return DenseOutcome(result.checks, figure=Path(figure_path))


#: What check 3 does with the view-dependence masks' pixels (report.json's ``view_mask_reason``).
VIEW_MASK_REASON = (
    "check 3 compares each camera's render at +Q{quality} (the same rays without reflected, refracted "
    "and transmitted rays, normal perturbation and media: render/view_mask.py); it is the panorama bit "
    "for bit except on these pixels, whose colour depends on the view"
)


def _with_view_dependent(result: DenseChecks, scene: SceneSpec, masks: list | None = None) -> DenseChecks:
    """Check 3's record with the view-dependent surfaces it left out (object, id, why) and those the SDL shows (#22).

    ``masks``: :func:`with_mirror_free_images`' list, reported as ``view_mask`` (the pixels each camera's
    mirror-free render changes) with ``view_mask_reason``.
    """
    objects = [o for o in scenes.scene_objects(scene) if o.view_dependent or o.materials]
    if not objects and masks is None:
        return result
    check = result.checks["dense_photometric"]
    directions = check.extra.get("directions", ())
    if masks is not None:
        mask_extra = {
            "view_mask": masks,
            "view_mask_reason": VIEW_MASK_REASON.format(quality=masks[0]["quality"] if masks else "?"),
        }
        check = replace(check, extra={**check.extra, **mask_extra})
        if not objects:
            return replace(result, checks={**result.checks, "dense_photometric": check})
    excluded = sum(d.get("excluded_view_dependent", 0) for d in directions)
    left_out = [
        {"object": o.identifier, "id": o.id, "description": o.description, "reason": o.view_dependent}
        for o in objects
        if o.view_dependent
    ]
    found = [
        {"object": o.identifier, "id": o.id, "description": o.description, "materials": o.materials}
        for o in objects
        if o.materials and not o.view_dependent
    ]
    extra = {**check.extra, "excluded_view_dependent": int(excluded), "view_dependent": left_out}
    if found:
        extra["view_dependent_found"] = found
        extra["view_dependent_hint"] = (
            "these surfaces' SDL has view-dependent terms but they are judged: declare them in [scene] "
            "objects and view_dependent to leave them out (docs/scenes.md, 'Real materials')"
        )
    return replace(result, checks={**result.checks, "dense_photometric": replace(check, extra=extra)})


def summary_line(checks: dict[str, CheckResult], limits: DenseThresholds = DENSE) -> str:
    """One line on the dense checks: each one's worst value and pass/fail.

    Checks 1 and 2 below ``limits.figure_floor_px`` print as ``< 1e-08``: rounding, whose digits
    would make the figure change with the solver's last bits.
    """

    def part(name, label, digits, floor=None):
        check = checks[name]
        if check.worst is None:
            worst = "-"
        elif floor is not None and check.worst < floor:
            worst = f"< {floor:.0e}"
        else:
            worst = f"{check.worst:.{digits}g}"
        return f"{label} {worst} {check.unit} {'ok' if check.passed else 'FAIL'}"

    photometric, markers = checks["dense_photometric"].extra, checks["dense_markers"]
    return "; ".join(
        [
            part("dense_reprojection", "1 reprojection", 2, limits.figure_floor_px),
            part("dense_epipolar", "2 epipolar", 2, limits.figure_floor_px),
            part("dense_photometric", "3 misalignment", 2)
            + f" ({100 * photometric['fraction_within']:.1f}% within {photometric['tolerance']:g}"
            + (
                f", {photometric['excluded_view_dependent']} px of view-dependent surfaces left out"
                if photometric.get("excluded_view_dependent")
                else ""
            )
            + (
                f"; +Q{photometric['view_mask'][0]['quality']} renders, "
                + "/".join(str(m["pixels"]) for m in photometric["view_mask"])
                + " px changed"
                if photometric.get("view_mask")
                else ""
            )
            + ")",
            part("dense_consistency", "4 consistency", 2),
            f"markers on their id {markers.extra['on_own_id']}/{markers.count} {'ok' if markers.passed else 'FAIL'}",
            part("dense_absolute", "5 absolute", 2),
        ]
    )
