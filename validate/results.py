"""What the marker checks found per feature: dataclasses, plain data only in :meth:`as_dict`.

One :class:`FeatureResult` per feature of a pair (``validate.checks.check``): per camera the
feature's truth observations with their reprojection and matched detection, and, for a
feature seen by both cameras, the epipolar distances both ways, the recovered structure and
the Table 1 values. ``as_dict`` gives the feature's record of ``report.json`` (fields:
docs/validate.md, format unchanged). Pixels unless said otherwise; metres for 3D points,
world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core import CAMERA_NAMES
from core.observations import Observation

from .detect import Detection


@dataclass(frozen=True)
class ObservationResult:
    """One truth observation of a feature in one camera.

    Attributes
    ----------
    truth : Observation          the sidecar's (``u``, ``v`` px, ``depth`` = ``z_k`` m)
    reprojection_px : float      distance of the nearest visible projection by the camera under
                                 test from ``truth`` (inf: it projects the feature nowhere visible)
    detected : Detection or None the blob matched to it (``validate.checks.nearest_detection``)
    cut_allowance_px : float or None  for a detection cut by the image edge (``cut_off``), how
                                 far the cut can move its centroid: the marker sphere's footprint
                                 in this image (``validate.checks.marker_footprint_px``); None otherwise
    """

    truth: Observation
    reprojection_px: float
    detected: Detection | None
    cut_allowance_px: float | None = None

    @property
    def du(self) -> float | None:
        """Detected - truth, ``u`` (None: not detected)."""
        return None if self.detected is None else self.detected.u - self.truth.u

    @property
    def dv(self) -> float | None:
        return None if self.detected is None else self.detected.v - self.truth.v

    @property
    def error_px(self) -> float | None:
        """``|detected - truth|`` (None: not detected)."""
        return None if self.detected is None else float(np.hypot(self.du, self.dv))

    @property
    def cut_off(self) -> bool:
        """The matched blob touches the image edge: judged by its error beyond ``cut_allowance_px``."""
        return self.detected is not None and bool(self.detected.touches_border)

    def as_dict(self) -> dict:
        blob = self.detected
        return {
            "truth": {"u": self.truth.u, "v": self.truth.v, "depth": self.truth.depth},
            "reprojection_px": self.reprojection_px,
            "detected": None
            if blob is None
            else {"u": blob.u, "v": blob.v, "area": blob.area, "touches_border": blob.touches_border},
            "error_px": self.error_px,
            "du": self.du,
            "dv": self.dv,
            "cut_off": self.cut_off,
            **({"cut_allowance_px": self.cut_allowance_px} if self.cut_allowance_px is not None else {}),
        }


@dataclass(frozen=True)
class CameraResult:
    """A feature in one camera: ``declared_not_seen`` (the scenario says so) and its observations."""

    declared_not_seen: bool
    observations: tuple[ObservationResult, ...]

    def as_dict(self) -> dict:
        return {"declared_not_seen": self.declared_not_seen, "observations": [o.as_dict() for o in self.observations]}


@dataclass(frozen=True)
class Distance:
    """An image point's distance from its partner's epipolar curve (``pushbroom.epipolar.distance_to_curve``).

    ``v_residual`` px (observed ``v`` minus the curve's), ``perpendicular`` px (to the real part
    of the curve), ``noise_gain``: how much detection noise moves it
    (``validate.checks.epipolar_noise_gain``; detected points only); ``cut_allowance_px``:
    where a detection of the two is cut by the image edge, how far the cuts can move the
    distance (``validate.checks.epipolar_cut_allowance``), None otherwise.
    """

    v_residual: float
    perpendicular: float
    noise_gain: float | None = None
    cut_allowance_px: float | None = None

    def as_dict(self) -> dict:
        data = {"v_residual": self.v_residual, "perpendicular": self.perpendicular}
        if self.noise_gain is not None:
            data["noise_gain"] = self.noise_gain
        if self.cut_allowance_px is not None:
            data["cut_allowance_px"] = self.cut_allowance_px
        return data


@dataclass(frozen=True)
class EpipolarResult:
    """One direction (``1to2`` or ``2to1``): the truth points' distance, and the detected points' (or None)."""

    truth: Distance
    detected: Distance | None

    def as_dict(self) -> dict:
        return {"truth": self.truth.as_dict(), "detected": None if self.detected is None else self.detected.as_dict()}


@dataclass(frozen=True)
class StructurePoint:
    """A point recovered by Eq. 11: ``point`` (3,) world m, ``error_m`` from the known position,
    ``relative`` = ``error_m / depth``; from detections also ``bound_m`` (the first-order bound of
    detection errors), ``lsq_error_m`` (the least-squares point's error), ``cut_off`` and
    ``cut_bound_m``."""

    point: tuple[float, float, float]
    error_m: float
    relative: float
    bound_m: float | None = None
    lsq_error_m: float | None = None
    #: A detection it was made from touches the image edge: its centroid is off by up to the
    #: marker's footprint (``ObservationResult.cut_allowance_px``), so ``bound_m`` takes that
    #: camera's two coordinates as off by ``detection_px`` plus the footprint; ``cut_bound_m`` is
    #: what the cuts add to ``bound_m`` (None for a point of two uncut detections).
    cut_off: bool = False
    cut_bound_m: float | None = None

    def as_dict(self) -> dict:
        data = {"point": list(self.point), "error_m": self.error_m, "relative": self.relative}
        if self.bound_m is not None:
            data.update(bound_m=self.bound_m, lsq_error_m=self.lsq_error_m)
        if self.cut_off:
            data["cut_off"] = True
            data["cut_bound_m"] = self.cut_bound_m
        return data


@dataclass(frozen=True)
class StructureResult:
    """``depth_m`` (``z_k`` in camera 1 at the truth), the point from the truth and from the detections (or None)."""

    depth_m: float
    truth: StructurePoint
    detected: StructurePoint | None

    def as_dict(self) -> dict:
        return {
            "depth_m": self.depth_m,
            "truth": self.truth.as_dict(),
            "detected": None if self.detected is None else self.detected.as_dict(),
        }


@dataclass(frozen=True)
class Table1Result:
    """The row against the general solver (``validate.table1``): ``truth`` and ``detected`` (or None)
    tables of ``z_row_m, z_general_m, z_relative, v2_row_px, v2_general_px, v2_relative`` (and,
    detected, ``z_error_m, z_bound_m, v2_error_px, v2_bound_px, bound_ratio``)."""

    truth: dict
    detected: dict | None

    def as_dict(self) -> dict:
        return {"truth": self.truth, "detected": self.detected}


@dataclass
class FeatureResult:
    """Everything the marker checks found for one feature; the stereo parts are filled in by the
    stereo and Table 1 checks for a feature seen by both cameras, ``failures`` by the verdict.

    Attributes
    ----------
    id, name : int, str
    position : (3,) float      world m
    cameras : dict             camera name -> CameraResult
    epipolar : dict or None    ``"1to2"``, ``"2to1"`` -> EpipolarResult
    structure : StructureResult or None
    table1 : Table1Result or None
    failures : list of str     the labels of the per-feature rules it fails (``validate.rules``)
    """

    id: int
    name: str
    position: tuple[float, float, float]
    cameras: dict[str, CameraResult]
    epipolar: dict[str, EpipolarResult] | None = None
    structure: StructureResult | None = None
    table1: Table1Result | None = None
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures

    def as_dict(self) -> dict:
        data = {
            "id": self.id,
            "name": self.name,
            "position": list(self.position),
            **{name: self.cameras[name].as_dict() for name in CAMERA_NAMES},
        }
        if self.epipolar is not None:
            data["epipolar"] = {direction: entry.as_dict() for direction, entry in self.epipolar.items()}
        if self.structure is not None:
            data["structure"] = self.structure.as_dict()
        if self.table1 is not None:
            data["table1"] = self.table1.as_dict()
        data.update(failures=list(self.failures), passed=self.passed)
        return data
