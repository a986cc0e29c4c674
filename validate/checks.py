r"""The checks of one stereo pair: projection, epipolar both ways, structure.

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
    ``bound_m``, the first-order effect of detection errors of ``detection_px``, widened where
    a detection touches the image edge (``cut_off``, woodbox, docs/scenes.md) by its marker's
    footprint in both of that camera's coordinates (``cut_bound_m``).

A detection cut by the image edge (``cut_off``) is judged against the marker's footprint
(:func:`marker_footprint_px`), the distance the cut can move a centroid, in every check that
uses it: the detection check judges its error beyond the footprint, the epipolar check the
distance beyond the footprints carried to it (:func:`epipolar_cut_allowance`), the structure
check the point within the widened bound; so a cut marker far out of place still fails.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from core import CAMERA_NAMES
from core.features import Feature
from core.observations import Observation
from core.sidecar import Sidecar
from pushbroom import PushbroomCamera, Trajectory
from pushbroom.epipolar import distance_to_curve
from pushbroom.structure import structure_from_correspondence
from pushbroom.trajectory import POSE_FIELDS

from .dense_checks import nearest_root
from .detect import Detection
from .jacobian import central_difference
from .results import (
    CameraResult,
    Distance,
    EpipolarResult,
    FeatureResult,
    ObservationResult,
    StructurePoint,
    StructureResult,
)
from .rules import MARKER_RULES, RULES, TABLE1_RULES, CheckResult, feature_failures, rule_values
from .table1 import Table1Row, check_table1, table1_row
from .thresholds import THRESHOLDS, Thresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike


#: Pixels: a detection farther than this from every truth observation of its feature is
#: "unexpected" (a marker where the geometry says there is none).
ASSOCIATION_PX = 3.0
#: Pixels: step of the central differences for the structure error bound.
JACOBIAN_STEP_PX = 1e-3


__all__ = [
    "AUTO",
    "Feature",
    "Observation",
    "Pair",
    "PairResult",
    "StereoMatch",
    "check",
    "check_pair",
    "epipolar_noise_gain",
    "marker_footprint_px",
    "nearest_detection",
    "perturbed_camera",
]


@dataclass(frozen=True)
class Pair:
    """One rendered stereo pair, ready to check.

    Attributes
    ----------
    name : str                     the scenario's name
    cameras : (cam1, cam2)         the cameras under test
    features : tuple of Feature    :class:`core.features.Feature` (world metres, marker colour)
    truth : (dict, dict)           per camera: feature id -> tuple of visible
                                   :class:`core.observations.Observation` (the sidecar's)
    detections : (list, list)      per camera: every Detection in that panorama
    not_seen : (set, set)          per camera: ids the scenario declares not seen
    sidecars : (Sidecar, Sidecar)  the loaded sidecars (``validate.load_pair``; empty for a pair built in code)

    Image sizes are the cameras': ``(camera.height, camera.width)``.
    """

    name: str
    cameras: tuple[PushbroomCamera, PushbroomCamera]
    features: tuple[Feature, ...]
    truth: tuple[dict[int, tuple[Observation, ...]], dict[int, tuple[Observation, ...]]]
    detections: tuple[list[Detection], list[Detection]]
    not_seen: tuple[frozenset, frozenset] = (frozenset(), frozenset())
    sidecars: tuple[Sidecar, ...] = ()


@dataclass(frozen=True)
class StereoMatch:
    """A feature seen by both cameras: its :class:`~validate.results.FeatureResult` (filled in
    place by the stereo and Table 1 checks), the first truth :class:`~core.observations.Observation`
    in each image and the detection matched to each (None: not detected)."""

    record: FeatureResult
    truth1: Observation
    truth2: Observation
    blob1: Detection | None
    blob2: Detection | None

    @property
    def detected(self) -> bool:
        """Both images have a detection of it."""
        return self.blob1 is not None and self.blob2 is not None


@dataclass(frozen=True)
class _OffsetTrajectory(Trajectory):
    """A trajectory with a constant offset added to its pose parameters (a wrong camera)."""

    base: Trajectory
    offset: np.ndarray
    width: int = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "width", self.base.width)

    def poses(self, u: ArrayLike) -> np.ndarray:
        return self.base.poses(u) + self.offset


def perturbed_camera(camera: PushbroomCamera, parameter: str, delta: float) -> PushbroomCamera:
    """``camera`` with one pose parameter offset by ``delta`` at all times.

    ``parameter`` is one of ``theta, phi, psi`` (radians) or ``tx, ty, tz`` (metres). The
    validator must fail on such a camera (check 5).
    """
    if parameter not in POSE_FIELDS:
        raise ValueError(f"parameter: expected one of {POSE_FIELDS}, got {parameter!r}")
    offset = np.zeros(6)
    offset[POSE_FIELDS.index(parameter)] = float(delta)
    return PushbroomCamera(
        f=camera.f, height=camera.height, trajectory=_OffsetTrajectory(camera.trajectory, offset), p_v=camera.p_v
    )


def nearest_detection(obs: Observation, blobs: Sequence[Detection]) -> Detection | None:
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
        b
        for n, b in enumerate(blobs)
        if n not in used and all(np.hypot(b.u - o.u, b.v - o.v) > ASSOCIATION_PX for o in truth)
    ]
    return matches, unexpected


def _projection(camera, feature, truth: Observation, blob) -> ObservationResult:
    """One observation's result: truth, reprojection by the camera under test, detection
    (and, for a detection cut by the image edge, the marker's footprint it is judged within)."""
    obs = camera.project(feature.position[None])
    near = [float(np.hypot(u - truth.u, v - truth.v)) for u, v, ok in zip(obs.u, obs.v, obs.visible, strict=True) if ok]
    allowance = marker_footprint_px(camera, feature, truth) if blob is not None and blob.touches_border else None
    return ObservationResult(
        truth=truth, reprojection_px=min(near) if near else float("inf"), detected=blob, cut_allowance_px=allowance
    )


def marker_footprint_px(camera: PushbroomCamera, feature: Feature, truth: Observation) -> float:
    """How far from its centre's projection the marker sphere's image reaches, pixels (first order).

    The sphere of radius ``r`` about ``feature.position`` images, to first order, to the ellipse
    ``J B(r)`` about the centre's projection ``truth``, where ``J = d(u, v) / d(x, y, z)`` (2, 3) is
    the projection's Jacobian there; the ellipse reaches ``r sigma_max(J)`` from its centre.
    ``J`` is taken by central differences of step ``r`` along the world axes, each point's
    observation the one nearest ``truth`` (:func:`validate.dense_checks.nearest_root`).
    Infinite when a shifted point has no observation in front of the camera (nothing bounds
    the cut).
    """
    radius = float(feature.marker.radius)
    if radius <= 0.0:  # a point marker (validate.synthetic draws its discs in pixels): no footprint
        return 0.0
    offsets = np.concatenate([np.eye(3), -np.eye(3)]) * radius
    points = np.asarray(feature.position, dtype=np.float64)[None, :] + offsets
    u, v = nearest_root(camera, points, np.full(6, truth.u), np.full(6, truth.v))
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
        return float("inf")
    image = np.stack([u, v], axis=1)  # (6, 2)
    jacobian = (image[:3] - image[3:]).T / (2.0 * radius)  # (2, 3): columns d(u, v) / dx, dy, dz
    return float(radius * np.linalg.svd(jacobian, compute_uv=False)[0])


def _structure_bound(cam1, cam2, u1, v1, u2, v2, limits: Thresholds, cut=(0.0, 0.0)) -> tuple[float, float]:
    """``(noise, widening)`` m: the parts of ``sum_c |d p / d x_c| e_c`` over ``x = (u1, v1, u2, v2)`` (first order).

    ``e_c`` is ``detection_px`` plus, for the coordinates of a camera whose detection is cut by
    the image edge, ``cut`` of that camera (its marker's footprint, px; 0 when uncut): a cut
    centroid lies within ``detection_px`` of a point of the whole blob, so each of its two
    coordinates is off by at most ``detection_px`` plus the footprint. ``noise`` is the
    ``detection_px`` part, ``widening`` the part the cuts add (0 for two uncut detections;
    infinite when a footprint is). First
    order over the footprint too: the exact move of the point over a 2.3 px footprint was
    0.6 % larger than the widening (synthetic pair, 4 cm markers), well inside the
    ``detection_px`` part of the bound.
    """

    def points(x):  # (N, 4) -> (N, 3)
        return structure_from_correspondence(cam1, cam2, x[:, 0], x[:, 1], x[:, 2], x[:, 3]).points

    jacobian = central_difference(points, [[u1, v1, u2, v2]], JACOBIAN_STEP_PX)[:, 0]  # (4 coords, 3)
    gains = np.linalg.norm(jacobian, axis=1)  # (4,) m per px
    extra = np.repeat(np.asarray(cut, dtype=np.float64), 2)  # (4,): cam1's u, v; cam2's u, v
    widening = float(np.sum(_products(gains, extra)))  # inf where a footprint is (and moves the point)
    return float(gains.sum() * limits.detection_px), widening


def epipolar_cut_allowance(noise_gain: ArrayLike, cut_a: ArrayLike, cut_b: ArrayLike) -> np.ndarray:
    """How far cuts of ``cut_a`` / ``cut_b`` px can move an epipolar distance, px (first order), ``(N,)``.

    The distance of image-b point ``x_b`` from the curve of image-a point ``x_a`` moves by at
    most ``|x_b|`` when ``x_b`` moves (a distance from a fixed curve), and by ``|grad_a| /
    |grad_b|`` per pixel of ``x_a`` (the curve moved; the gradients of ``v_residual``, whose
    quotient is ``sqrt(noise_gain^2 - 1)``, :func:`epipolar_noise_gain`). ``cut_a``, ``cut_b``:
    each detection's marker footprint when it is cut by the image edge, 0 otherwise. Infinite
    where a footprint is, or where a cut point's gain is undefined.
    """
    gain = np.asarray(noise_gain, dtype=np.float64)
    cut_a, cut_b = np.asarray(cut_a, dtype=np.float64), np.asarray(cut_b, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        moved_curve = np.sqrt(np.maximum(gain * gain - 1.0, 0.0))
    moved_curve = np.where(np.isfinite(moved_curve), moved_curve, np.inf)
    return np.where(cut_b > 0.0, cut_b, 0.0) + _products(cut_a, moved_curve)


def _products(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * b``, 0 where either is 0 (an infinite footprint that moves nothing adds nothing)."""
    with np.errstate(invalid="ignore"):
        return np.where((a == 0.0) | (b == 0.0), 0.0, a * b)


#: ``check_pair(table1=AUTO)``: find the Table 1 row from the cameras under test.
AUTO = "auto"


@dataclass(frozen=True)
class PairResult:
    """Every check of one pair (:func:`check`); :meth:`as_dict` is the scenario's record of ``report.json``.

    Attributes
    ----------
    name : str
    checks : dict              check name -> :class:`~validate.rules.CheckResult`, in the report's order
    features : list of FeatureResult   per feature (:mod:`validate.results`), ``failures`` filled in
    unexpected : list of dict  marker blobs far from every truth observation of their feature
    table1_row : Table1Row or None   the Table 1 row checked
    table1_skipped : str or None     why no row was checked
    """

    name: str
    checks: dict[str, CheckResult]
    features: list[FeatureResult]
    unexpected: list[dict]
    table1_row: Table1Row | None = None
    table1_skipped: str | None = None

    @property
    def passed(self) -> bool:
        """Every check passed."""
        return all(c.passed for c in self.checks.values())

    def failed(self) -> list[str]:
        """The names of the checks that failed, in the report's order."""
        return [name for name, c in self.checks.items() if not c.passed]

    def as_dict(self) -> dict:
        row = self.table1_row
        return {
            "name": self.name,
            "passed": self.passed,
            "checks": {name: check.as_dict() for name, check in self.checks.items()},
            "features": [f.as_dict() for f in self.features],
            "unexpected_detections": self.unexpected,
            "table1": {
                "row": None if row is None else row.row,
                "title": None if row is None else row.title,
                "parameters": None if row is None else row.as_dict(),
                "skipped": self.table1_skipped,
            },
        }


def check_pair(pair: Pair, limits: Thresholds = THRESHOLDS, *, table1: Table1Row | str | None = AUTO) -> dict:
    """Run every check on one pair; returns the scenario's record of ``report.json`` (:meth:`PairResult.as_dict`)."""
    return check(pair, limits, table1=table1).as_dict()


def check(pair: Pair, limits: Thresholds = THRESHOLDS, *, table1: Table1Row | str | None = AUTO) -> PairResult:
    """Run every check on one pair.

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
    PairResult
        Its :meth:`~PairResult.as_dict` is ``{"name", "passed", "checks": {check: {"passed",
        "worst", "threshold", "unit", "count"}}, "features": [per-feature records],
        "unexpected_detections": [...], "table1": {...}}`` as documented field by field in
        ``docs/validate.md``.
    """
    cam1, cam2 = pair.cameras
    features = []
    unexpected_all = []
    stereo: list[StereoMatch] = []
    for feature in pair.features:
        record = FeatureResult(
            id=feature.id, name=feature.name, position=tuple(float(x) for x in feature.position), cameras={}
        )
        chosen = []
        for index, (key, camera) in enumerate(zip(CAMERA_NAMES, pair.cameras, strict=True)):
            truth = tuple(pair.truth[index].get(feature.id, ()))
            blobs = [d for d in pair.detections[index] if d.feature_id == feature.id]
            matches, unexpected = _associate(truth, blobs)
            unexpected_all += [
                {"camera": key, "id": feature.id, "u": b.u, "v": b.v, "touches_border": b.touches_border}
                for b in unexpected
            ]
            record.cameras[key] = CameraResult(
                declared_not_seen=feature.id in pair.not_seen[index],
                observations=tuple(
                    _projection(camera, feature, obs, blob) for obs, blob in zip(truth, matches, strict=True)
                ),
            )
            chosen.append((truth[0], matches[0]) if truth else (None, None))
        (truth1, blob1), (truth2, blob2) = chosen
        if truth1 is not None and truth2 is not None:
            stereo.append(StereoMatch(record, truth1, truth2, blob1, blob2))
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
        record.failures = feature_failures(record, limits)
    checks = summarise(features, unexpected_all, limits, table1=row is not None)
    return PairResult(
        name=pair.name,
        checks=checks,
        features=features,
        unexpected=unexpected_all,
        table1_row=row,
        table1_skipped=reason,
    )


def _distances(cam_a, cam_b, ua, va, ub, vb, gains=None, cuts=None) -> list[Distance]:
    """Each point's :class:`Distance`; ``cuts``: ``(cut_a, cut_b)`` footprints of cut detections (0: uncut)."""
    distance = distance_to_curve(cam_a, cam_b, ua, va, ub, vb)
    residuals, perpendiculars = np.asarray(distance.v_residual), np.asarray(distance.perpendicular)
    allowances = [None] * len(residuals)
    if cuts is not None:
        cut_a, cut_b = (np.asarray(c, dtype=np.float64) for c in cuts)
        values = epipolar_cut_allowance(gains, cut_a, cut_b)
        cut = (cut_a > 0.0) | (cut_b > 0.0)
        allowances = [float(a) if c else None for a, c in zip(values, cut, strict=True)]
    gains = [None] * len(residuals) if gains is None else [float(g) for g in gains]
    return [
        Distance(float(r), float(p), g, a)
        for r, p, g, a in zip(residuals, perpendiculars, gains, allowances, strict=True)
    ]


def epipolar_noise_gain(
    cam_a: PushbroomCamera, cam_b: PushbroomCamera, ua: ArrayLike, va: ArrayLike, ub: ArrayLike, vb: ArrayLike
) -> np.ndarray:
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
    grad = central_difference(lambda x: distance_to_curve(cam_a, cam_b, *x.T).v_residual, x, JACOBIAN_STEP_PX)  # (4, N)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.linalg.norm(grad, axis=0) / np.linalg.norm(grad[2:], axis=0)


def _cut_allowance(record: FeatureResult, camera: str) -> float:
    """The footprint (px) of the stereo match's detection in ``camera`` when it is cut by the image edge, else 0."""
    observation = record.cameras[camera].observations[0]  # the stereo match's (check: chosen[0])
    return float(observation.cut_allowance_px) if observation.cut_off else 0.0


def _stereo_checks(cam1, cam2, stereo, limits: Thresholds) -> None:
    """Fill ``epipolar`` and ``structure`` of each feature seen by both cameras (in place)."""
    if not stereo:
        return
    t1 = np.array([[s.truth1.u, s.truth1.v] for s in stereo])
    t2 = np.array([[s.truth2.u, s.truth2.v] for s in stereo])
    truth_12 = _distances(cam1, cam2, t1[:, 0], t1[:, 1], t2[:, 0], t2[:, 1])
    truth_21 = _distances(cam2, cam1, t2[:, 0], t2[:, 1], t1[:, 0], t1[:, 1])
    truth_points = structure_from_correspondence(cam1, cam2, t1[:, 0], t1[:, 1], t2[:, 0], t2[:, 1]).points
    detected = [n for n, s in enumerate(stereo) if s.detected]
    det_12, det_21, det_points, det_lsq = {}, {}, {}, {}
    if detected:
        d1 = np.array([[stereo[n].blob1.u, stereo[n].blob1.v] for n in detected])
        d2 = np.array([[stereo[n].blob2.u, stereo[n].blob2.v] for n in detected])
        gain_12 = epipolar_noise_gain(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1])
        gain_21 = epipolar_noise_gain(cam2, cam1, d2[:, 0], d2[:, 1], d1[:, 0], d1[:, 1])
        cut1, cut2 = (np.array([_cut_allowance(stereo[n].record, key) for n in detected]) for key in CAMERA_NAMES)
        det_12 = dict(
            zip(
                detected,
                _distances(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1], gain_12, (cut1, cut2)),
                strict=True,
            )
        )
        det_21 = dict(
            zip(
                detected,
                _distances(cam2, cam1, d2[:, 0], d2[:, 1], d1[:, 0], d1[:, 1], gain_21, (cut2, cut1)),
                strict=True,
            )
        )
        det_cuts = dict(zip(detected, zip(cut1, cut2, strict=True), strict=True))
        structure = structure_from_correspondence(cam1, cam2, d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1])
        det_points = dict(zip(detected, structure.points, strict=True))
        det_lsq = dict(zip(detected, structure.points_lsq, strict=True))
    for n, match in enumerate(stereo):
        record, blob1, blob2 = match.record, match.blob1, match.blob2
        position = np.array(record.position)
        depth = match.truth1.depth
        record.epipolar = {
            "1to2": EpipolarResult(truth_12[n], det_12.get(n)),
            "2to1": EpipolarResult(truth_21[n], det_21.get(n)),
        }
        error_truth = float(np.linalg.norm(truth_points[n] - position))
        truth = StructurePoint(point=tuple(truth_points[n].tolist()), error_m=error_truth, relative=error_truth / depth)
        found = None
        if n in det_points:
            error = float(np.linalg.norm(det_points[n] - position))
            noise, widening = _structure_bound(cam1, cam2, blob1.u, blob1.v, blob2.u, blob2.v, limits, det_cuts[n])
            bound = limits.structure_detected_bound_factor * noise + widening  # the footprint is geometry, not noise
            cut_off = bool(blob1.touches_border or blob2.touches_border)
            found = StructurePoint(
                point=tuple(det_points[n].tolist()),
                error_m=error,
                relative=error / depth,
                bound_m=bound,
                lsq_error_m=float(np.linalg.norm(det_lsq[n] - position)),
                cut_off=cut_off,
                cut_bound_m=widening if cut_off else None,
            )
        record.structure = StructureResult(depth_m=depth, truth=truth, detected=found)


def _rms_check(features: list[FeatureResult], limits: Thresholds) -> CheckResult:
    """The aggregate epipolar check: RMS of the detected distances vs. detection noise.

    ``distances``: every detected perpendicular distance of two uncut detections, both
    directions (px, the values of rule ``epipolar_detected``; a direction with a detection
    cut by the image edge is left out, as its ``offsets`` are: its error is the cut's, not
    the detector's noise, and its judged distance, beyond the cut's allowance, would dilute
    a systematic error of the uncut ones); ``gains``: their :func:`epipolar_noise_gain`;
    ``offsets``: every uncut observation's ``du`` and ``dv`` (detected - the sidecar's truth,
    px). The detector's noise per coordinate is
    ``sigma = max(RMS(offsets), detection_noise_floor_px)``: it is measured in
    the same images against the renderer's projections and does not depend on the cameras
    under test. With right cameras the distances are that noise propagated, RMS
    ``expected = sigma * sqrt(mean(gain^2))``; the check passes when ``RMS(distances) <=
    epipolar_rms_factor * expected``. A wrong camera adds a systematic distance to every
    feature, which the RMS accumulates while single distances stay within
    ``epipolar_detected_px``.
    """
    uncut = [
        e
        for r in features
        if r.epipolar is not None
        for e in r.epipolar.values()
        if e.detected is not None and e.detected.cut_allowance_px is None
    ]
    values = [RULES["epipolar_detected"].measure(e) for e in uncut]
    gains = [float("nan") if e.detected.noise_gain is None else e.detected.noise_gain for e in uncut]
    offsets = [
        d
        for r in features
        for key in CAMERA_NAMES
        for o in r.cameras[key].observations
        if o.detected is not None and not o.cut_off
        for d in (o.du, o.dv)
    ]
    sigma = max(
        float(np.sqrt(np.mean(np.square(offsets)))) if offsets else float("nan"), limits.detection_noise_floor_px
    )
    expected = sigma * float(np.sqrt(np.mean(np.square(gains)))) if gains else float("nan")
    rms = float(np.sqrt(np.mean(np.square(values)))) if values else float("nan")
    rule = RULES["epipolar_detected_rms"]
    threshold = rule.threshold(limits) * expected
    return CheckResult(
        passed=bool(values) and bool(np.isfinite(rms) and np.isfinite(threshold)) and rms <= threshold,
        worst=rms,
        threshold=threshold,
        unit=rule.unit,
        count=len(values),
        extra={"detection_sigma_px": sigma, "expected_px": expected},
    )


def summarise(
    features: list[FeatureResult], unexpected: list[dict], limits: Thresholds, *, table1: bool = False
) -> dict[str, CheckResult]:
    """The pair's checks from its feature records: one :class:`~validate.rules.CheckResult` per rule.

    Per-feature rules (:data:`validate.rules.MARKER_RULES` with a scope) judge every value
    their ``measure`` finds in the records, the values the per-feature verdict
    (:func:`validate.rules.feature_failures`) judged one by one; the others judge the pair.
    The Table 1 rules only for a pair whose cameras belong to a row of Table 1.
    """
    checks = {}
    for rule in MARKER_RULES + (TABLE1_RULES if table1 else ()):
        if rule.absent:
            values = rule_values(rule, features)
            checks[rule.name] = CheckResult.of_count(rule, sum(bool(v) for v in values), len(values), limits)
        elif rule.scope != "pair":
            checks[rule.name] = CheckResult.of_values(rule, rule_values(rule, features), limits)
        elif rule.name == "unexpected_detections":
            # Blobs cut by the image edge are listed but not judged: "worst" counts only the
            # judged ones, so that it never exceeds the threshold of a passing check.
            judged = sum(not u["touches_border"] for u in unexpected)
            checks[rule.name] = CheckResult.of_count(rule, judged, len(unexpected), limits)
        elif rule.name == "epipolar_detected_rms":
            checks[rule.name] = _rms_check(features, limits)
        elif rule.name == "features":
            # "worst" counts the features whose structure point is judged: every point detected
            # in both images (one from a detection cut by the image edge within its widened
            # bound, ``StructurePoint.cut_bound_m``), as "count"; an unbounded cut (an infinite
            # footprint) is not judged and does not make up the pair's minimum.
            both = [r.structure.detected for r in features if r.structure is not None]
            both = [d for d in both if d is not None]
            judged = sum(d.cut_bound_m is None or bool(np.isfinite(d.cut_bound_m)) for d in both)
            checks[rule.name] = CheckResult.of_count(rule, judged, len(both), limits, at_least=True)
        else:  # a new whole-pair rule needs its own summary here
            raise AssertionError(f"rule {rule.name}: no summary")
    return checks
