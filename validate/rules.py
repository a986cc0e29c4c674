"""Check results and the tables of rules they are judged by (marker checks and dense checks).

A :class:`Rule` is one line of a table: the check's ``name`` (its key in ``report.json``'s
``checks``), how its ``threshold`` is read from the limits (:class:`validate.thresholds.Thresholds`
or :class:`~validate.thresholds.DenseThresholds`), its ``unit`` and the ``reason`` it exists.
A :class:`CheckResult` is what one rule found on one pair: the worst value against the
threshold. Both are dataclasses; :meth:`CheckResult.as_dict` makes the plain data that
``report.json`` holds (its format unchanged: docs/validate.md).

:data:`MARKER_RULES` are the checks of :func:`validate.checks.check_pair`. Those with a
``scope`` are measured per feature: the per-feature verdict (a feature's ``failures``) and
the pair's summary loop over the same rules and the same ``measure``, so they cannot
disagree; the others (``scope = "pair"``) judge the pair as a whole. :data:`DENSE_RULES` are
the checks of :mod:`validate.dense` (whole-pair checks).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from core import CAMERA_NAMES

from .table1 import worst_relative

if TYPE_CHECKING:
    from .results import FeatureResult, ObservationResult, StructureResult

#: Where a per-feature rule takes its values from, in the order a feature's record is walked:
#: each camera's observations (``"projection"``: what the camera under test predicts, then
#: ``"detection"``: what the detector found), each epipolar direction, the structure entry,
#: the Table 1 entry. ``"pair"``: the rule judges the whole pair.
SCOPES = ("projection", "detection", "direction", "structure", "table1", "pair")


@dataclass(frozen=True)
class Rule:
    """One pass/fail rule of a check table.

    Attributes
    ----------
    name : str            the check's key in ``report.json`` (``checks.<name>``)
    threshold : callable  ``limits -> number``: the limit, read from the thresholds table
    unit : str            of the value and the threshold, as the report prints it
    reason : str          what the rule catches (docs/validate.md explains each)
    scope : str           one of :data:`SCOPES`: where its per-feature values come from
    label : str           a failing feature's entry in ``failures``: ``{camera}``, ``{direction}``
                          are filled in (per-feature rules only)
    measure : callable    ``entry -> value or None`` for per-feature rules, ``entry`` one of the
                          scope's parts of a :class:`validate.results.FeatureResult` (None: not
                          measured there); a value above the threshold or not finite fails
    absent : bool         the rule counts entries whose ``measure`` is True (a missing
                          detection) and passes at zero, instead of judging values
    """

    name: str
    threshold: Callable[[Any], float | int]
    unit: str
    reason: str
    scope: str = "pair"
    label: str = ""
    measure: Callable[[Any], Any] | None = None
    absent: bool = False

    def __post_init__(self):
        if self.scope not in SCOPES:
            raise ValueError(f"rule {self.name}: scope: expected one of {SCOPES}, got {self.scope!r}")

    def fails(self, value: Any, limits: Any) -> bool:
        """Whether one measured value fails (per feature): missing, not finite or above the threshold."""
        if self.absent:
            return bool(value)
        return value is None or not np.isfinite(value) or value > self.threshold(limits)


@dataclass(frozen=True)
class CheckResult:
    """What one rule found on one pair.

    Attributes
    ----------
    passed : bool
    worst : float, int or None   the worst value judged (None: nothing was judged)
    threshold : float or int     the rule's limit
    unit : str
    count : int                  how many values were judged
    extra : dict                 the check's own further numbers (plain data in the report)
    """

    passed: bool
    worst: float | int | None
    threshold: float | int
    unit: str
    count: int
    extra: Mapping[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The check's entry of ``report.json``: ``passed, worst, threshold, unit, count`` and the extras."""
        return {
            "passed": self.passed,
            "worst": self.worst,
            "threshold": self.threshold,
            "unit": self.unit,
            "count": self.count,
            **self.extra,
        }

    @classmethod
    def of_values(cls, rule: Rule, values: Iterable, limits: Any, **extra) -> CheckResult:
        """The worst of ``values`` (None entries skipped) against the threshold; a non-finite value fails."""
        threshold = rule.threshold(limits)
        values = [v for v in values if v is not None]
        finite = [v for v in values if np.isfinite(v)]
        worst = max(values) if values else None
        return cls(
            passed=bool(values) and len(finite) == len(values) and worst <= threshold,
            worst=None if worst is None else float(worst),
            threshold=threshold,
            unit=rule.unit,
            count=len(values),
            extra=extra,
        )

    @classmethod
    def of_array(cls, rule: Rule, values, limits: Any, **extra) -> CheckResult:
        """As :meth:`of_values` for a float array (the dense checks): ``worst`` is inf when any value is not finite."""
        threshold = rule.threshold(limits)
        values = np.asarray(values, dtype=np.float64)
        finite = np.isfinite(values)
        worst = float(values.max()) if len(values) and finite.all() else (None if not len(values) else float("inf"))
        return cls(
            passed=bool(len(values)) and bool(finite.all()) and worst <= threshold,
            worst=worst,
            threshold=threshold,
            unit=rule.unit,
            count=int(len(values)),
            extra=extra,
        )

    @classmethod
    def of_count(
        cls, rule: Rule, found: int, count: int, limits: Any, *, at_least: bool = False, **extra
    ) -> CheckResult:
        """A count against the threshold: at most it (default), or ``at_least`` it."""
        threshold = rule.threshold(limits)
        passed = found >= threshold if at_least else found <= threshold
        return cls(passed=bool(passed), worst=found, threshold=threshold, unit=rule.unit, count=count, extra=extra)


def _worst(*values) -> float:
    """The largest of ``values``; infinity when any is NaN or infinite (a failed measurement)."""
    return max(values) if all(np.isfinite(values)) else float("inf")


def _judged_error(obs: ObservationResult):
    """A matched detection's error; None when missing.

    A detection cut by the image edge (``cut_off``) is judged by what the cut cannot explain:
    the centroid of part of the marker's blob lies inside the whole blob, so within the
    marker's footprint (``cut_allowance_px``) of where the whole blob's would be; its error
    beyond that allowance must be within the same threshold as an uncut detection's. A cut
    that nothing bounds (an infinite footprint) is not judged (None), as :func:`_judged_distance`
    and :func:`_structure_ratio` leave theirs, rather than passed at 0.
    """
    if obs.detected is None:
        return None
    if obs.cut_off:
        if not np.isfinite(obs.cut_allowance_px):
            return None
        return max(0.0, obs.error_px - obs.cut_allowance_px)
    return obs.error_px


def _judged_distance(entry) -> float | None:
    """A direction's detected epipolar distance, beyond what cuts by the image edge can explain; None when missing.

    Where a detection of the two is cut (``Distance.cut_allowance_px``, the cuts' footprints
    carried to the distance), only the distance beyond that allowance is judged, as
    :func:`_judged_error` judges the detection itself.
    """
    if entry.detected is None:
        return None
    distance = _worst(entry.detected.perpendicular)
    allowance = entry.detected.cut_allowance_px
    if allowance is None or not np.isfinite(distance):
        return distance
    if not np.isfinite(allowance):  # nothing bounds the cut (an infinite footprint, an undefined gain)
        return None
    return max(0.0, distance - allowance)


def _structure_ratio(entry: StructureResult):
    """The detected point's error over its bound (a cut detection widens the bound: ``StructurePoint.cut_bound_m``)."""
    detected = entry.detected
    if detected is None or (detected.cut_bound_m is not None and not np.isfinite(detected.cut_bound_m)):
        return None  # not measured, or a cut that nothing bounds (an infinite footprint): not judged
    return detected.error_m / max(detected.bound_m, 1e-300)


#: The checks of one pair from its markers (``validate.checks``), in the order of the report.
MARKER_RULES: tuple[Rule, ...] = (
    Rule(
        "detection",
        lambda t: t.detection_px,
        "px",
        "a detected marker centroid is where the sidecar says its feature projects",
        scope="detection",
        label="{camera}.detection",
        measure=_judged_error,
    ),
    Rule(
        "missing_detections",
        lambda t: 0,
        "count",
        "every observation the geometry predicts has a marker blob in the image",
        scope="detection",
        label="{camera}.missing_detection",
        measure=lambda obs: obs.detected is None,
        absent=True,
    ),
    Rule(
        "unexpected_detections",
        lambda t: 0,
        "count",
        "no marker blob where the geometry predicts none (blobs cut by the image edge are listed, not judged)",
    ),
    Rule(
        "reprojection",
        lambda t: t.reprojection_px,
        "px",
        "the camera under test projects the feature where the renderer did",
        scope="projection",
        label="{camera}.reprojection",
        measure=lambda obs: obs.reprojection_px,
    ),
    Rule(
        "epipolar_truth",
        lambda t: t.epipolar_truth_px,
        "px",
        "the true partner lies on the epipolar curve of the true point (the geometry alone)",
        scope="direction",
        label="epipolar_truth.{direction}",
        measure=lambda e: _worst(abs(e.truth.v_residual), e.truth.perpendicular),
    ),
    Rule(
        "epipolar_detected",
        lambda t: t.epipolar_detected_px,
        "px",
        "the detected partner lies near the epipolar curve of the detected point (the whole chain)",
        scope="direction",
        label="epipolar_detected.{direction}",
        measure=_judged_distance,
    ),
    Rule(
        "epipolar_detected_rms",
        lambda t: t.epipolar_rms_factor,
        "px RMS",
        "the detected distances are no larger than the detection noise explains (a small systematic error)",
    ),
    Rule(
        "structure_truth",
        lambda t: t.structure_truth_relative,
        "relative to depth",
        "Eq. 11 recovers the known point from the true correspondence",
        scope="structure",
        label="structure_truth",
        measure=lambda e: e.truth.relative,
    ),
    Rule(
        "structure_detected",
        lambda t: 1.0,
        "error / bound",
        "the point from the detected correspondence is within the first-order bound of detection errors",
        scope="structure",
        label="structure_detected",
        measure=_structure_ratio,
    ),
    Rule(
        "features",
        lambda t: t.min_features,
        "count (at least)",
        "enough features are seen and detected in both images to judge the pair",
    ),
)

#: The Table 1 rules, judged only for a pair whose cameras belong to a row (``validate.table1``).
TABLE1_RULES: tuple[Rule, ...] = (
    Rule(
        "table1_truth",
        lambda t: t.table1_relative,
        "relative",
        "the row's closed forms agree with the general solver at the true correspondence",
        scope="table1",
        label="table1_truth",
        measure=lambda e: worst_relative(e.truth),
    ),
    Rule(
        "table1_detected",
        lambda t: t.table1_relative,
        "relative",
        "... and at the detected correspondence",
        scope="table1",
        label="table1_detected",
        measure=lambda e: worst_relative(e.detected),
    ),
    Rule(
        "table1_detected_bound",
        lambda t: 1.0,
        "error / bound",
        "the row's depth and curve at the detected correspondence are within the detection-driven bound",
        scope="table1",
        label="table1_detected_bound",
        measure=lambda e: None if e.detected is None else e.detected["bound_ratio"],
    ),
)

#: The dense checks (``validate.dense``), in the order of the report.
DENSE_RULES: tuple[Rule, ...] = (
    Rule(
        "dense_reprojection",
        lambda t: t.reprojection_px,
        "px",
        "check 1: every ground-truth point projects back onto its own pixel centre",
    ),
    Rule(
        "dense_epipolar",
        lambda t: t.epipolar_px,
        "px",
        "check 2: every visible correspondence lies on its pixel's epipolar curve, both ways",
    ),
    Rule(
        "dense_photometric",
        lambda t: t.misalignment_px,
        "px",
        "check 3: image 2 at the correspondence looks like image 1 and is not shifted against it",
    ),
    Rule(
        "dense_consistency",
        lambda t: t.consistency_cells,
        "cells",
        "check 4a: both cameras' ground-truth points agree at each correspondence",
    ),
    Rule(
        "dense_markers",
        lambda t: 1.0 - t.marker_id_fraction,
        "fraction off",
        "check 4b: detected marker centroids lie on their marker's object id",
    ),
    Rule(
        "dense_absolute",
        lambda t: t.absolute_px,
        "px",
        "check 5: each camera alone: its adapter's pixel-centre rays hit the traced object at every pixel "
        "(object boundaries displaced by at most this, per axis)",
    ),
    Rule(
        "dense_pose",
        lambda t: t.absolute_px,
        "px",
        "check 6: each camera alone: no significant constant pose offset explains check 5's flipped boundaries "
        "(one that moves them by more than this RMS, at z >= pose_min_z, fails)",
    ),
)

#: Every rule by name.
RULES: Mapping[str, Rule] = {rule.name: rule for rule in MARKER_RULES + TABLE1_RULES + DENSE_RULES}


def feature_failures(
    record: FeatureResult, limits: Any, rules: Iterable[Rule] = MARKER_RULES + TABLE1_RULES
) -> list[str]:
    """A feature's ``failures``: the label of each per-feature rule it fails, in record order.

    Each camera's observations in turn (per observation: projection, then detection rules),
    then the epipolar directions, the structure entry, the Table 1 entry.
    """
    rules = [rule for rule in rules if rule.scope != "pair"]
    failures = []
    for camera in CAMERA_NAMES:
        for obs in record.cameras[camera].observations:
            for scope in ("projection", "detection"):
                failures += [
                    rule.label.format(camera=camera)
                    for rule in rules
                    if rule.scope == scope and _judged_fails(rule, obs, limits)
                ]
    if record.epipolar is not None:
        for direction, entry in record.epipolar.items():
            failures += [
                rule.label.format(direction=direction)
                for rule in rules
                if rule.scope == "direction" and _judged_fails(rule, entry, limits)
            ]
    for scope in ("structure", "table1"):
        entry = getattr(record, scope)
        if entry is not None:
            failures += [rule.label for rule in rules if rule.scope == scope and _judged_fails(rule, entry, limits)]
    return failures


def _judged_fails(rule: Rule, entry, limits) -> bool:
    value = rule.measure(entry)
    if value is None and not rule.absent:
        return False  # not measured here (no detection, cut by the edge)
    return rule.fails(value, limits)


def rule_values(rule: Rule, records: Iterable[FeatureResult]) -> list:
    """Every value a per-feature rule measures over the pair's feature records (None: not measured)."""
    values = []
    for record in records:
        if rule.scope in ("projection", "detection"):
            entries = [obs for camera in CAMERA_NAMES for obs in record.cameras[camera].observations]
        elif rule.scope == "direction":
            entries = list(record.epipolar.values()) if record.epipolar is not None else []
        else:
            entry = getattr(record, rule.scope)
            entries = [] if entry is None else [entry]
        values += [rule.measure(entry) for entry in entries]
    return values
