r"""The checks of one stereo pair (issue 4): projection, epipolar both ways, structure.

Inputs are a :class:`Pair`: the two cameras *under test* (normally rebuilt from the
sidecars, or deliberately wrong, see :func:`perturbed_camera`), the features' known 3D
positions and marker colours, the ground-truth observations the renderer stored, and the
detections found in the pixels (``validate.detect``). Nothing here reads files.

Per feature seen by both cameras (numbers in pixels unless said otherwise):

projection (per camera)
    ``error_px = |detected - truth|`` (truth: the sidecar's ``(u, v)``), and
    ``reprojection_px = |camera.project(position) - truth|``: the camera under test
    reproduces the renderer's projection.
epipolar, ``1to2`` and ``2to1``
    ``pushbroom.epipolar.distance_to_curve`` of the image-2 point from the curve of the image-1
    point (Eqs. 14-16), ``v_residual`` and ``perpendicular``, for the truth positions (tests
    the geometry) and for the detected positions (tests the whole chain); ``2to1`` swaps the
    cameras.
structure
    ``pushbroom.structure.structure_from_correspondence`` (Eq. 11) from the truth and from
    the detected positions; ``error_m`` against the known position and ``relative`` =
    ``error_m / depth`` (depth: ``z_k`` in camera 1). The detected error is judged against
    ``bound_m``, the first-order effect of detection errors of ``detection_px``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pushbroom import PushbroomCamera, Trajectory
from pushbroom.epipolar import distance_to_curve
from pushbroom.structure import structure_from_correspondence
from pushbroom.trajectory import POSE_FIELDS

from .detect import Detection
from .jacobian import central_difference
from .table1 import Table1Row, check_table1, table1_row, worst_relative
from .thresholds import THRESHOLDS, Thresholds

#: Pixels: a detection farther than this from every truth observation of its feature is
#: "unexpected" (a marker where the geometry says there is none).
ASSOCIATION_PX = 3.0
#: Pixels: step of the central differences for the structure error bound.
JACOBIAN_STEP_PX = 1e-3


@dataclass(frozen=True)
class Observation:
    """A ground-truth observation from a sidecar: ``(u, v)`` pixels, ``depth`` = ``z_k`` metres."""

    u: float
    v: float
    depth: float


@dataclass(frozen=True)
class Feature:
    """A feature point: ``id``, ``name``, world ``position (3,)`` metres, marker ``rgb (3,)`` linear."""

    id: int
    name: str
    position: np.ndarray
    rgb: np.ndarray


@dataclass(frozen=True)
class Pair:
    """One rendered stereo pair, ready to check.

    Attributes
    ----------
    name : str                     the scenario's name
    cameras : (cam1, cam2)         the cameras under test
    features : tuple of Feature
    truth : (dict, dict)           per camera: feature id -> tuple of visible Observations
    detections : (list, list)      per camera: every Detection in that panorama
    not_seen : (set, set)          per camera: ids the scenario declares not seen

    Image sizes are the cameras': ``(camera.height, camera.width)``.
    """

    name: str
    cameras: tuple[PushbroomCamera, PushbroomCamera]
    features: tuple[Feature, ...]
    truth: tuple[dict, dict]
    detections: tuple[list, list]
    not_seen: tuple[frozenset, frozenset] = (frozenset(), frozenset())


@dataclass(frozen=True)
class _OffsetTrajectory(Trajectory):
    """A trajectory with a constant offset added to its pose parameters (a wrong camera)."""

    base: Trajectory
    offset: np.ndarray
    width: int = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "width", self.base.width)

    def poses(self, u) -> np.ndarray:
        return self.base.poses(u) + self.offset


def perturbed_camera(camera: PushbroomCamera, parameter: str, delta: float) -> PushbroomCamera:
    """``camera`` with one pose parameter offset by ``delta`` at all times.

    ``parameter`` is one of ``theta, phi, psi`` (radians) or ``tx, ty, tz`` (metres). The
    validator must fail on such a camera (issue 4, check 5).
    """
    if parameter not in POSE_FIELDS:
        raise ValueError(f"parameter: expected one of {POSE_FIELDS}, got {parameter!r}")
    offset = np.zeros(6)
    offset[POSE_FIELDS.index(parameter)] = float(delta)
    return PushbroomCamera(
        f=camera.f, height=camera.height, trajectory=_OffsetTrajectory(camera.trajectory, offset), p_v=camera.p_v
    )


def nearest_detection(obs: Observation, blobs) -> Detection | None:
    """The blob nearest to a truth observation, or None when there is none.

    The one association rule of the validator: the checks pair each truth observation with
    it (:func:`check_pair`), and Figure 4 marks it (``validate.figure``).
    """
    index = _nearest_index(obs, blobs)
    return None if index is None else blobs[index]


def _nearest_index(obs: Observation, blobs) -> int | None:
    if not blobs:
        return None
    return int(np.argmin([np.hypot(b.u - obs.u, b.v - obs.v) for b in blobs]))


def _associate(truth: tuple[Observation, ...], blobs: list[Detection]):
    """Nearest blob of the feature for each truth observation; (matches, unexpected blobs)."""
    matches = []
    used = set()
    for obs in truth:
        best = _nearest_index(obs, blobs)
        matches.append(None if best is None else blobs[best])
        if best is not None:
            used.add(best)
    unexpected = [
        b for n, b in enumerate(blobs)
        if n not in used and all(np.hypot(b.u - o.u, b.v - o.v) > ASSOCIATION_PX for o in truth)
    ]
    return matches, unexpected


def _projection(camera, feature, truth: Observation, blob) -> dict:
    """One observation's record: truth, reprojection by the camera under test, detection."""
    obs = camera.project(feature.position[None])
    near = [
        float(np.hypot(u - truth.u, v - truth.v)) for u, v, ok in zip(obs.u, obs.v, obs.visible) if ok
    ]
    record = {
        "truth": {"u": truth.u, "v": truth.v, "depth": truth.depth},
        "reprojection_px": min(near) if near else float("inf"),
        "detected": None,
        "error_px": None,
        "du": None,
        "dv": None,
        "cut_off": False,
    }
    if blob is not None:
        record["detected"] = {"u": blob.u, "v": blob.v, "area": blob.area, "touches_border": blob.touches_border}
        record["du"] = blob.u - truth.u
        record["dv"] = blob.v - truth.v
        record["error_px"] = float(np.hypot(record["du"], record["dv"]))
        record["cut_off"] = bool(blob.touches_border)
    return record


def _structure_bound(cam1, cam2, u1, v1, u2, v2, limits: Thresholds) -> float:
    """``sum_c |d p / d x_c| * detection_px`` over ``x = (u1, v1, u2, v2)``, metres (first order)."""
    def points(x):  # (N, 4) -> (N, 3)
        return structure_from_correspondence(cam1, cam2, x[:, 0], x[:, 1], x[:, 2], x[:, 3]).points

    jacobian = central_difference(points, [[u1, v1, u2, v2]], JACOBIAN_STEP_PX)[:, 0]  # (4 coords, 3)
    return float(np.linalg.norm(jacobian, axis=1).sum() * limits.detection_px)


#: ``check_pair(table1=AUTO)``: find the Table 1 row from the cameras under test.
AUTO = "auto"


def check_pair(pair: Pair, limits: Thresholds = THRESHOLDS, *, table1: Table1Row | str | None = AUTO) -> dict:
    """Run every check on one pair; returns the scenario's record of ``report.json``.

    Parameters
    ----------
    pair : Pair
    limits : Thresholds
    table1 : Table1Row, ``"auto"`` or None
        The Table 1 row to check (``validate.table1``): ``"auto"`` finds it from the cameras
        (:func:`validate.table1.table1_row`; skipped when they belong to none), None skips
        the check, a :class:`Table1Row` is checked as given (e.g. deliberately wrong).

    Returns
    -------
    dict
        ``{"name", "passed", "checks": {check: {"passed", "worst", "threshold", "unit",
        "count"}}, "features": [per-feature records], "unexpected_detections": [...],
        "table1": {...}}`` as documented field by field in ``docs/validate.md``.
    """
    cam1, cam2 = pair.cameras
    features = []
    unexpected_all = []
    stereo = []  # (record, truth1, truth2, blob1, blob2)
    for feature in pair.features:
        record = {"id": feature.id, "name": feature.name, "position": [float(x) for x in feature.position]}
        chosen = []
        for index, camera in enumerate(pair.cameras):
            key = f"cam{index + 1}"
            truth = tuple(pair.truth[index].get(feature.id, ()))
            blobs = [d for d in pair.detections[index] if d.feature_id == feature.id]
            matches, unexpected = _associate(truth, blobs)
            unexpected_all += [
                {"camera": key, "id": feature.id, "u": b.u, "v": b.v, "touches_border": b.touches_border}
                for b in unexpected
            ]
            record[key] = {
                "declared_not_seen": feature.id in pair.not_seen[index],
                "observations": [
                    _projection(camera, feature, obs, blob) for obs, blob in zip(truth, matches)
                ],
            }
            chosen.append((truth[0], matches[0]) if truth else (None, None))
        (truth1, blob1), (truth2, blob2) = chosen
        if truth1 is not None and truth2 is not None:
            stereo.append((record, truth1, truth2, blob1, blob2))
        features.append(record)

    _stereo_checks(cam1, cam2, stereo, limits)
    if isinstance(table1, str):
        if table1 != AUTO:
            raise ValueError(f"table1: expected a Table1Row, {AUTO!r} or None, got {table1!r}")
        row, reason = table1_row(cam1, cam2)
    else:
        row, reason = table1, (None if table1 is not None else "not asked for (check_pair(table1=None))")
    if row is not None:
        check_table1(row, cam1, cam2, stereo, limits)
    for record in features:
        record["failures"] = _feature_failures(record, limits)
        record["passed"] = not record["failures"]
    checks = _summarise(features, unexpected_all, limits, table1=row is not None)
    return {
        "name": pair.name,
        "passed": all(c["passed"] for c in checks.values()),
        "checks": checks,
        "features": features,
        "unexpected_detections": unexpected_all,
        "table1": {
            "row": None if row is None else row.row,
            "title": None if row is None else row.title,
            "parameters": None if row is None else row.as_dict(),
            "skipped": reason,
        },
    }


def _distances(cam_a, cam_b, ua, va, ub, vb) -> list[dict]:
    distance = distance_to_curve(cam_a, cam_b, ua, va, ub, vb)
    return [
        {"v_residual": float(r), "perpendicular": float(p)}
        for r, p in zip(np.asarray(distance.v_residual), np.asarray(distance.perpendicular))
    ]


def epipolar_noise_gain(cam_a, cam_b, ua, va, ub, vb) -> np.ndarray:
    """How much per-coordinate detection noise moves each point's epipolar distance, ``(N,)``.

    To first order the signed perpendicular distance of image-b point ``(ub, vb)`` from the
    curve of image-a point ``(ua, va)`` is ``v_residual / sqrt(1 + slope^2)``, and
    ``|d v_residual / d (ub, vb)| = sqrt(1 + slope^2)``. Independent errors of standard
    deviation ``sigma`` in all four coordinates therefore give the distance a standard
    deviation of ``gain * sigma`` with ``gain = |grad_(ua, va, ub, vb) v_residual| /
    |grad_(ub, vb) v_residual|`` (>= 1: the image-b point's own error, plus the curve moved
    by the image-a point's). Central differences of ``JACOBIAN_STEP_PX``; NaN where the
    curve is undefined there.
    """
    x = np.stack([np.asarray(c, dtype=np.float64) for c in (ua, va, ub, vb)], axis=-1)  # (N, 4)
    grad = central_difference(lambda x: distance_to_curve(cam_a, cam_b, *x.T).v_residual, x,
                              JACOBIAN_STEP_PX)  # (4, N)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.linalg.norm(grad, axis=0) / np.linalg.norm(grad[2:], axis=0)


def _stereo_checks(cam1, cam2, stereo, limits: Thresholds) -> None:
    """Fill ``epipolar`` and ``structure`` of each feature seen by both cameras (in place)."""
    if not stereo:
        return
    t1 = np.array([[s[1].u, s[1].v] for s in stereo])
    t2 = np.array([[s[2].u, s[2].v] for s in stereo])
    truth_12 = _distances(cam1, cam2, t1[:, 0], t1[:, 1], t2[:, 0], t2[:, 1])
    truth_21 = _distances(cam2, cam1, t2[:, 0], t2[:, 1], t1[:, 0], t1[:, 1])
    truth_points = structure_from_correspondence(cam1, cam2, t1[:, 0], t1[:, 1], t2[:, 0], t2[:, 1]).points
    detected = [n for n, s in enumerate(stereo) if s[3] is not None and s[4] is not None]
    det_12, det_21, det_points, det_lsq = {}, {}, {}, {}
    if detected:
        d1 = np.array([[stereo[n][3].u, stereo[n][3].v] for n in detected])
        d2 = np.array([[stereo[n][4].u, stereo[n][4].v] for n in detected])
        det_12 = dict(zip(detected, _distances(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1])))
        det_21 = dict(zip(detected, _distances(cam2, cam1, d2[:, 0], d2[:, 1], d1[:, 0], d1[:, 1])))
        gain_12 = epipolar_noise_gain(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1])
        gain_21 = epipolar_noise_gain(cam2, cam1, d2[:, 0], d2[:, 1], d1[:, 0], d1[:, 1])
        for n, g12, g21 in zip(detected, gain_12, gain_21):
            det_12[n]["noise_gain"] = float(g12)
            det_21[n]["noise_gain"] = float(g21)
        structure = structure_from_correspondence(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1])
        det_points = dict(zip(detected, structure.points))
        det_lsq = dict(zip(detected, structure.points_lsq))
    for n, (record, truth1, truth2, blob1, blob2) in enumerate(stereo):
        position = np.array(record["position"])
        depth = truth1.depth
        record["epipolar"] = {
            "1to2": {"truth": truth_12[n], "detected": det_12.get(n)},
            "2to1": {"truth": truth_21[n], "detected": det_21.get(n)},
        }
        error_truth = float(np.linalg.norm(truth_points[n] - position))
        entry = {
            "depth_m": depth,
            "truth": {"point": truth_points[n].tolist(), "error_m": error_truth, "relative": error_truth / depth},
            "detected": None,
        }
        if n in det_points:
            error = float(np.linalg.norm(det_points[n] - position))
            entry["detected"] = {
                "point": det_points[n].tolist(),
                "error_m": error,
                "relative": error / depth,
                "bound_m": limits.structure_detected_bound_factor
                * _structure_bound(cam1, cam2, blob1.u, blob1.v, blob2.u, blob2.v, limits),
                "lsq_error_m": float(np.linalg.norm(det_lsq[n] - position)),
            }
        record["structure"] = entry


def _check(values, threshold, unit) -> dict:
    """Summary of one check: the worst value vs. the threshold; a non-finite value fails."""
    values = [v for v in values if v is not None]
    finite = [v for v in values if np.isfinite(v)]
    worst = max(values) if values else None
    return {
        "passed": bool(values) and len(finite) == len(values) and worst <= threshold,
        "worst": None if worst is None else float(worst),
        "threshold": threshold,
        "unit": unit,
        "count": len(values),
    }


def _rms_check(distances, gains, offsets, limits: Thresholds) -> dict:
    """The aggregate epipolar check: RMS of the detected distances vs. detection noise.

    ``distances``: every detected perpendicular distance, both directions (px);
    ``gains``: their :func:`epipolar_noise_gain`; ``offsets``: every judged observation's
    ``du`` and ``dv`` (detected - the sidecar's truth, px). The detector's noise per
    coordinate is ``sigma = max(RMS(offsets), detection_noise_floor_px)``: it is measured in
    the same images against the renderer's projections and does not depend on the cameras
    under test. With right cameras the distances are that noise propagated, RMS
    ``expected = sigma * sqrt(mean(gain^2))``; the check passes when ``RMS(distances) <=
    epipolar_rms_factor * expected``. A wrong camera adds a systematic distance to every
    feature, which the RMS accumulates while single distances stay within
    ``epipolar_detected_px``.
    """
    values = [v for v in distances if v is not None]
    sigma = max(float(np.sqrt(np.mean(np.square(offsets)))) if offsets else float("nan"),
                limits.detection_noise_floor_px)
    expected = sigma * float(np.sqrt(np.mean(np.square(gains)))) if gains else float("nan")
    rms = float(np.sqrt(np.mean(np.square(values)))) if values else float("nan")
    threshold = limits.epipolar_rms_factor * expected
    return {
        "passed": bool(values) and bool(np.isfinite(rms) and np.isfinite(threshold)) and rms <= threshold,
        "worst": rms,
        "threshold": threshold,
        "unit": "px RMS",
        "count": len(values),
        "detection_sigma_px": sigma,
        "expected_px": expected,
    }


def _feature_failures(record: dict, limits: Thresholds) -> list[str]:
    """Names of the checks this feature fails (same rules as the scenario summary)."""
    failures = []

    def fails(value, threshold):
        return value is None or not np.isfinite(value) or value > threshold

    for key in ("cam1", "cam2"):
        for obs in record[key]["observations"]:
            if fails(obs["reprojection_px"], limits.reprojection_px):
                failures.append(f"{key}.reprojection")
            if obs["detected"] is None:
                failures.append(f"{key}.missing_detection")
            elif not obs["cut_off"] and fails(obs["error_px"], limits.detection_px):
                failures.append(f"{key}.detection")
    if "epipolar" in record:
        for direction in ("1to2", "2to1"):
            truth = record["epipolar"][direction]["truth"]
            if fails(_worst(abs(truth["v_residual"]), truth["perpendicular"]), limits.epipolar_truth_px):
                failures.append(f"epipolar_truth.{direction}")
            detected = record["epipolar"][direction]["detected"]
            if detected is not None and fails(detected["perpendicular"], limits.epipolar_detected_px):
                failures.append(f"epipolar_detected.{direction}")
        structure = record["structure"]
        if fails(structure["truth"]["relative"], limits.structure_truth_relative):
            failures.append("structure_truth")
        detected = structure["detected"]
        if detected is not None and fails(detected["error_m"], detected["bound_m"]):
            failures.append("structure_detected")
    if "table1" in record:
        entry = record["table1"]
        if fails(worst_relative(entry["truth"]), limits.table1_relative):
            failures.append("table1_truth")
        if entry["detected"] is not None:
            if fails(worst_relative(entry["detected"]), limits.table1_relative):
                failures.append("table1_detected")
            if fails(entry["detected"]["bound_ratio"], 1.0):
                failures.append("table1_detected_bound")
    return failures


def _worst(*values) -> float:
    """The largest of ``values``; infinity when any is NaN or infinite (a failed measurement)."""
    return max(values) if all(np.isfinite(values)) else float("inf")


def _summarise(features, unexpected, limits: Thresholds, *, table1: bool = False) -> dict:
    detection, reprojection, missing, visible = [], [], 0, 0
    epi_truth, epi_detected, st_truth, st_ratio = [], [], [], []
    offsets, gains = [], []  # detected - truth (du, dv); noise gains of the detected distances
    stereo_detected = 0
    for record in features:
        for key in ("cam1", "cam2"):
            for obs in record[key]["observations"]:
                reprojection.append(obs["reprojection_px"])
                visible += 1
                if obs["detected"] is None:
                    missing += 1
                elif not obs["cut_off"]:
                    detection.append(obs["error_px"])
                    offsets += [obs["du"], obs["dv"]]
        if "epipolar" in record:
            for direction in ("1to2", "2to1"):
                truth = record["epipolar"][direction]["truth"]
                epi_truth.append(_worst(abs(truth["v_residual"]), truth["perpendicular"]))
                detected = record["epipolar"][direction]["detected"]
                if detected is not None:
                    epi_detected.append(_worst(detected["perpendicular"]))
                    gains.append(detected.get("noise_gain", float("nan")))
            st_truth.append(record["structure"]["truth"]["relative"])
            detected = record["structure"]["detected"]
            if detected is not None:
                stereo_detected += 1
                st_ratio.append(detected["error_m"] / max(detected["bound_m"], 1e-300))
    judged_unexpected = sum(not u["touches_border"] for u in unexpected)
    checks = {
        "detection": _check(detection, limits.detection_px, "px"),
        "missing_detections": {
            "passed": missing == 0, "worst": missing, "threshold": 0, "unit": "count",
            "count": visible,
        },
        # Blobs cut by the image edge are listed but not judged: "worst" counts only the
        # judged ones, so that it never exceeds the threshold of a passing check.
        "unexpected_detections": {
            "passed": judged_unexpected == 0,
            "worst": judged_unexpected, "threshold": 0, "unit": "count", "count": len(unexpected),
        },
        "reprojection": _check(reprojection, limits.reprojection_px, "px"),
        "epipolar_truth": _check(epi_truth, limits.epipolar_truth_px, "px"),
        "epipolar_detected": _check(epi_detected, limits.epipolar_detected_px, "px"),
        "epipolar_detected_rms": _rms_check(epi_detected, gains, offsets, limits),
        "structure_truth": _check(st_truth, limits.structure_truth_relative, "relative to depth"),
        "structure_detected": _check(st_ratio, 1.0, "error / bound"),
        "features": {
            "passed": stereo_detected >= limits.min_features,
            "worst": stereo_detected, "threshold": limits.min_features,
            "unit": "count (at least)", "count": stereo_detected,
        },
    }
    if table1:  # only for a pair whose cameras belong to a row of Table 1 (validate.table1)
        entries = [r["table1"] for r in features if "table1" in r]
        detected = [e["detected"] for e in entries if e["detected"] is not None]
        checks["table1_truth"] = _check([worst_relative(e["truth"]) for e in entries], limits.table1_relative,
                                        "relative")
        checks["table1_detected"] = _check([worst_relative(e) for e in detected], limits.table1_relative,
                                           "relative")
        checks["table1_detected_bound"] = _check([e["bound_ratio"] for e in detected], 1.0,
                                                 "error / bound")
    return checks
