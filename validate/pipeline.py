"""``validate.main``: render what is missing, check each pair, draw Figure 4, write the report.

Paths, for ``out`` = ``DIR`` and a scenario named ``NAME``:

- reads ``DIR/NAME/cam1.json``, ``cam2.json`` (sidecars; ``DIR/NAME@WxH/`` for a size
  override, ``render.scenario_folder``) and the panoramas they name (``render`` writes them;
  it is called first and skips what is up to date);
- writes ``DIR/figures/NAME.png`` (Figure 4), ``DIR/report.json``, ``DIR/report.md``.
"""

from __future__ import annotations

import contextlib
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import render
import scenes
from core import CAMERA_NAMES
from core.sidecar import Sidecar
from pushbroom import POSE_FIELDS
from render.images import image_problem
from scenes.hues import hsv_of, hue_distance, seed_candidates, tolerance

from .ahead import Ahead
from .checks import Pair, check_pair
from .dense import linear_panoramas, load_dense, validate_dense
from .detect import detect_markers
from .figure import draw_figure4
from .images import ImageError, read_panorama, write_png
from .report import build_report, merged_with_previous, summary, write_report
from .thresholds import THRESHOLDS, Thresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from pushbroom import PushbroomCamera


logger = logging.getLogger(__package__)


class ValidationInputError(ValueError):
    """Inputs that cannot be validated (sidecars disagree, image size wrong); names the file."""


def load_pair(
    sidecars: Sequence[str | Path], *, name: str | None = None, cameras: Sequence[PushbroomCamera] | None = None
) -> tuple[Pair, tuple[np.ndarray, ...]]:
    """Build a :class:`validate.checks.Pair` from two sidecars, detecting markers in the images.

    Parameters
    ----------
    sidecars : (path1, path2)
        ``cam1.json``, ``cam2.json`` of one scenario.
    name : str, optional
        The pair's name (default: the sidecars' folder name).
    cameras : (PushbroomCamera, PushbroomCamera), optional
        Cameras under test instead of those rebuilt from the sidecars (a wrong camera
        must fail).

    Returns
    -------
    (Pair, (encoded1, encoded2))
        The pair and both panoramas (sRGB-encoded ``(H, W, 3)`` float RGB).

    Raises
    ------
    core.sidecar.SidecarError
        A sidecar is missing or malformed (the message names the file and the field).
    ValidationInputError, validate.images.ImageError
        The sidecars disagree about the features, or an image is missing or of the wrong size.
    """

    truths = [Sidecar.load(path) for path in sidecars]
    for gt in truths:  # the reader render's up-to-date check uses: whole image, the sidecar's camera
        problem = image_problem(gt)
        if problem is not None:
            raise ImageError(
                f"{problem.image}: {problem.field}: the image {problem.text}; re-render it "
                "(validate --force, or python -m render SCENARIO.toml --force)"
            )
    reference = {f.id: f for f in truths[0].features}
    for gt in truths[1:]:
        ids = {f.id: f for f in gt.features}
        if set(ids) != set(reference):
            raise ValidationInputError(
                f"{gt.path}: features: ids {sorted(ids)} differ from {truths[0].path}'s {sorted(reference)}"
            )
        for fid, feature in ids.items():
            if not np.allclose(feature.position, reference[fid].position, rtol=0, atol=1e-12):
                raise ValidationInputError(
                    f"{gt.path}: features[id={fid}].position: {feature.position.tolist()} differs from "
                    f"{truths[0].path}'s {reference[fid].position.tolist()}"
                )
    features = [f.feature for f in truths[0].features]
    markers = [(f.id, f.rgb) for f in features]
    truth, detections, images, not_seen = [], [], [], []
    for gt in truths:
        encoded, linear = read_panorama(gt.image)
        expected = (gt.camera.height, gt.camera.width)
        if encoded.shape[:2] != expected:
            raise ImageError(
                f"{gt.image}: size: the sidecar {gt.path.name} says {expected[1]} x {expected[0]} "
                f"(W x H), the image is {encoded.shape[1]} x {encoded.shape[0]}; re-render it "
                f"(validate --force, or python -m render SCENARIO.toml --force)"
            )
        truth.append({f.id: f.visible for f in gt.features if f.visible})
        detections.append(detect_markers(linear, markers))
        images.append(encoded)
        not_seen.append(frozenset(gt.not_seen))
    pair = Pair(
        name=name or Path(sidecars[0]).parent.name,
        cameras=tuple(cameras) if cameras is not None else tuple(gt.camera for gt in truths),
        features=tuple(features),
        truth=tuple(truth),
        detections=tuple(detections),
        not_seen=tuple(not_seen),
        sidecars=tuple(truths),
    )
    return pair, tuple(images)


def motion_title(pair: Pair) -> str:
    """E.g. ``"6 DOF (theta, phi, psi, tx, ty, tz vary)"``, from the cameras' column poses."""
    varying = np.zeros(6, bool)
    fixed_zero = np.ones(6, bool)
    for camera in pair.cameras:
        poses = camera.trajectory.column_poses()
        varying |= np.ptp(poses, axis=0) > 1e-12
        fixed_zero &= np.all(np.abs(poses) < 1e-12, axis=0)
    names = [s if varying[n] else ("0" if fixed_zero[n] else f"{s} fixed") for n, s in enumerate(POSE_FIELDS)]
    return f"{int(varying.sum())} DOF ({', '.join(names)})"


#: Pixels: an unexpected blob this near another feature's true position is said to be beside its marker.
RIM_REACH_PX = 6.0


def describe_unexpected(
    unexpected: Sequence[dict],
    images: Sequence[np.ndarray],
    used_hues,
    hue_of: dict | None = None,
    truth: Sequence[dict] | None = None,
) -> list[dict]:
    """Each unexpected blob with what caused it and a hue that would not (#22).

    ``colour_srgb8``: the panorama's mean colour over the blob's seeds within 3 px of its
    centroid: the pixels detection could take as a seed (``scenes.hues.seed_candidates``) whose
    hue is within detection's tolerance for ``used_hues`` of the feature's hue (``hue_of``:
    feature id -> hue); else over every seed candidate there, else over the 3 x 3 pixels at it
    (sRGB-encoded ``images``, as :func:`load_pair` gives them); ``beside_marker``: the id of
    another feature whose true position in that camera (``truth``: per camera, id ->
    observations) is within :data:`RIM_REACH_PX` of the blob, whose antialiased rim, mixed with
    the scene behind it, has the blob's hue (else None); ``colour_hue_deg`` and
    ``colour_saturation`` its HSV hue and saturation; ``suggested_hue``: the palette hue not
    used by a feature farthest (round the hue circle) from every blob's colour, or None.
    """
    import colorsys

    from scenes.markers import PALETTE

    reach = tolerance([h for h in used_hues if h is not None])
    out = []
    for blob in unexpected:
        image = np.asarray(images[CAMERA_NAMES.index(blob["camera"])], dtype=np.float64)
        row, col = int(round(blob["v"])), int(round(blob["u"]))
        near = image[max(row - 3, 0) : row + 4, max(col - 3, 0) : col + 4].reshape(-1, 3)
        seeds = near[seed_candidates(near)]
        if len(seeds) and (hue_of or {}).get(blob["id"]) is not None:
            own = seeds[hue_distance(hsv_of(seeds)[0], hue_of[blob["id"]]) <= reach]
            seeds = own if len(own) else seeds
        patch = seeds if len(seeds) else image[max(row - 1, 0) : row + 2, max(col - 1, 0) : col + 2].reshape(-1, 3)
        rgb = np.clip(patch.mean(axis=0), 0.0, 1.0)
        hue, saturation, _ = colorsys.rgb_to_hsv(*rgb)
        seen = (truth or [{}, {}])[CAMERA_NAMES.index(blob["camera"])]
        beside = [
            (float(np.hypot(o.u - blob["u"], o.v - blob["v"])), fid)
            for fid, observations in seen.items()
            if fid != blob["id"]
            for o in observations
        ]
        beside = min((b for b in beside if b[0] <= RIM_REACH_PX), default=(None, None))[1]
        out.append(
            {
                **blob,
                "beside_marker": beside,
                "colour_srgb8": [int(round(255 * c)) for c in rgb],
                "colour_hue_deg": round(360.0 * hue, 1),
                "colour_saturation": round(saturation, 3),
            }
        )
    free = [m.hue for m in PALETTE if m.hue not in set(used_hues)]

    def gap(hue):
        return min((abs((hue - b["colour_hue_deg"] + 180) % 360 - 180) for b in out), default=180.0)

    best = max(free, key=gap) if free else None
    return [{**b, "suggested_hue": best} for b in out]


def validate_pair(
    pair: Pair,
    images: Sequence[np.ndarray],
    figure_path: str | Path | None = None,
    *,
    limits: Thresholds = THRESHOLDS,
    min_width: int = 960,
    title: str | None = None,
) -> dict:
    """Check one pair and (optionally) draw its Figure 4; returns the scenario's record."""
    record = check_pair(pair, limits)
    record["unexpected_detections"] = describe_unexpected(
        record["unexpected_detections"],
        images,
        [f.marker.hue for f in pair.features],
        {f.id: f.marker.hue for f in pair.features},
        pair.truth,
    )
    record["motion"] = motion_title(pair)
    if figure_path is not None:
        row = (record.get("table1") or {}).get("title")  # e.g. "concentric mosaics (Table 1, row 3)"
        if title is None and row:
            name, _, where = row.rpartition(" (")
            title = f"{where.rstrip(')')}: {name} - {pair.name}, {record['motion']}"
        title = title or f"Figure 4 reproduced - {pair.name}: epipolar curves, {record['motion']}"
        figure = draw_figure4(pair, images, title=title, min_width=min_width)
        write_png(figure_path, figure)
        record["figure"] = str(figure_path)
    return record


def main(
    scenarios: Sequence[str | Path],
    out: str | Path,
    *,
    mode: str | None = None,
    force: bool = False,
    width: int | None = None,
    height: int | None = None,
    min_width: int = 960,
    render_missing: bool = True,
    limits: Thresholds = THRESHOLDS,
    dense: bool = True,
    ahead: int = 0,
) -> dict:
    """Render what is missing, validate each scenario, write figures and the report.

    Parameters
    ----------
    scenarios : sequence of path
        Scenario TOML files (``scenes/scenarios/*.toml``).
    out : path
        Output folder: renders in ``out/<name>/``, figures in ``out/figures/``, the report in
        ``out/report.json`` and ``out/report.md``.
    mode, force : passed to ``render`` (render mode; re-render even if up to date).
    width, height : int, optional
        Size override for the scenarios (``scenes.load_scenario``), e.g. for CI.
    min_width : int
        Figures of narrower panoramas are upscaled to at least this width.
    render_missing : bool
        Call ``render`` first (it skips what is up to date); else use what is on disk.
    dense : bool
        Trace the dense ground truth (``render``), run the dense checks (``validate.dense``)
        and draw ``figures/NAME-dense.png``.
    ahead : int
        Worker processes that render, check and draw the scenarios, in order, from the start
        (:class:`validate.ahead.Ahead`; ``python -m validate`` passes two per usable core); the records are taken
        in order, and a scenario whose worker failed is run again here (its failure reported
        as without workers). 0: every scenario here, one after another. Only with
        ``render_missing`` and more than one scenario. The results are the same either way.

    Returns
    -------
    dict
        The report (see ``docs/validate.md``); ``report["passed"]`` is False when any check fails.
    """

    if isinstance(min_width, bool) or not isinstance(min_width, (int, np.integer)) or min_width < 1:
        raise ValueError(f"min_width: expected a whole number of pixels >= 1, got {min_width!r}")
    out = Path(out)
    loaded = scenes.load_scenarios(scenarios, width=width, height=height, out=out)  # all checked before any work
    records = []
    with contextlib.ExitStack() as stack:
        steps = [
            (path, scenario, out, render.RenderOptions(mode=mode, force=force, dense=dense))
            for path, scenario in zip(scenarios, loaded, strict=True)
        ]
        settings = {"render_missing": render_missing, "limits": limits, "min_width": min_width}
        workers = None
        if ahead and render_missing and len(loaded) > 1:
            calls = [(str(path), width, height, out, options, settings) for path, _, _, options in steps]
            workers = stack.enter_context(Ahead(_validate_step, calls, ahead))
        for index, step in enumerate(steps):
            record = workers.result(index) if workers is not None else None
            records.append(record if record is not None else _validate_one(*step, **settings))
    report = build_report(records, limits)
    json_path, md_path = write_report(merged_with_previous(report, out), out)  # every scenario's latest record
    logger.info(summary(report))
    logger.info(f"validate: wrote {json_path} and {md_path}")
    return report


def _validate_step(path: str, width, height, out: Path, options: render.RenderOptions, settings: dict) -> dict:
    """:func:`_validate_one` in a worker of :class:`validate.ahead.Ahead`, the scenario loaded as :func:`main` does."""
    (scenario,) = scenes.load_scenarios([path], width=width, height=height, out=out)
    return _validate_one(path, scenario, out, options, **settings)


def _validate_one(
    path,
    scenario,
    out: Path,
    options: render.RenderOptions,
    *,
    render_missing: bool,
    limits: Thresholds,
    min_width: int,
) -> dict:
    """One scenario of :func:`main`: render what is missing (``options``), check it, draw its figures; its record."""
    dense = options.dense
    # render holds the folder while validate reads it, so no other run replaces a camera in between
    with render.session(scenario, out, options, render=render_missing) as rendered:
        for name, why in rendered.stale.items():  # --no-render: refuse what render would render again
            raise ValidationInputError(
                f"{rendered.camera(name).sidecar}: the render is not up to date with {path}: {why}; render "
                f"it again: run validate without --no-render, or python -m render {path} --out {out}"
            )
        sidecars = list(rendered.sidecars)
        logger.info(f"validate: {scenario.name}: checking {rendered.folder}")
        pair, images = load_pair(sidecars, name=scenario.name)
        data = None
        if dense and scenes.has_object_table(scenario.scene):  # a bad dense file is refused before any check runs
            data = load_dense(pair.sidecars, linear_panoramas(images), scenario.scene)
    record = validate_pair(pair, images, out / "figures" / f"{scenario.name}.png", limits=limits, min_width=min_width)
    if dense:
        outcome = validate_dense(
            pair, scenario.scene, images, out / "figures" / f"{scenario.name}-dense.png", cache_ids=True, data=data
        )
        record = outcome.add_to(record)
        if outcome.figure is not None:
            record["dense_figure"] = f"figures/{scenario.name}-dense.png"
    # Paths in the report are relative to `out`, so reports from two folders compare.
    record["figure"] = f"figures/{scenario.name}.png"
    record["scenario_file"] = str(path)
    record["sidecars"] = [str(sidecar.relative_to(out)) for sidecar in sidecars]
    record["size"] = {"width": scenario.width, "heights": [c.height for c in scenario.cameras]}
    logger.info(f"validate: {scenario.name}: {'pass' if record['passed'] else 'FAIL'}; figure {out / record['figure']}")
    return record
