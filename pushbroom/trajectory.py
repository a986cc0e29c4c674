r"""Trajectories: the pose of a pushbroom camera at any continuous time ``u`` (Eq. 1, T_s = 1).

A pose is the paper's six-vector ``(theta, phi, psi, tx, ty, tz)``: the angles of Eq. 17
(radians) and the camera centre ``t`` in world coordinates (metres). Column ``k`` of a
panorama is exposed at ``u = k``; a trajectory of ``width`` columns covers
``u = 0 .. width - 1`` and is evaluated a little beyond (sampled poses extrapolate their end
segments) so that roots near the ends are found and reported as outside the time range.

The classes are the paper's motion classes, each validating its parameters on construction:

============================  ==========================================================
class                         motion
============================  ==========================================================
:class:`SampledTrajectory`    per-column (or keyframe) poses, piecewise linear in u
:class:`General6DOF`          all six parameters: offset + rate u + amplitude sin(...)
:class:`VerticalViewPlane`    5 DOF, ``psi = 0`` (Section 3, view plane stays vertical)
:class:`VerticalViewPlane4DOF` 4 DOF, ``theta = psi = 0`` (Table 1, row 1)
:class:`Polycentric`          Fig. 3: circle of radius R about ``t_c``, slit angle ``tau``
:class:`ConcentricMosaic`     polycentric with ``t_c = 0`` (pairs use ``tau, -tau``)
:class:`LinearPushbroom`      Gupta & Hartley: fixed orientation, constant velocity
:class:`ParallelPerspective`  linear pushbroom with ``theta = psi = 0`` (pairs ``phi, -phi``)
:class:`CrossedSlits`         Zomet et al.'s X-slits: centre along slit 1, view planes about
                              slit 2 (docs/crossed-slits.md)
:class:`SatellitePushbroom`   linear pushbroom looking down from orbit, attitude jitter (issue 23)
============================  ==========================================================

>>> traj = Polycentric(width=360, radius=1.0, tau=0.2, xi_rate=np.radians(1.0))
>>> traj.poses(0.0).round(3).tolist()
[0.0, 0.2, 0.0, 0.0, 0.0, 1.0]
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from .checks import as_array, positive, read_only, whole
from .rotation import angles_from_rotation, rotation

#: Names of the six pose parameters, in the paper's order.
POSE_FIELDS = ("theta", "phi", "psi", "tx", "ty", "tz")


class Trajectory:
    """Base class: subclasses implement :meth:`poses`; ``width`` is the number of columns."""

    width: int

    def poses(self, u: ArrayLike) -> np.ndarray:
        """Pose parameters at times ``u``: ``(...)`` in, ``(..., 6)`` out."""
        raise NotImplementedError

    def pose_fields(self, u: ArrayLike, wanted: slice) -> np.ndarray:
        """The pose parameters ``wanted`` (a slice of :data:`POSE_FIELDS`) at times ``u``: ``(..., n)``.

        ``poses(u)[..., wanted]``; a class whose poses are computed field by field gives the same
        numbers without the others (:meth:`General6DOF.pose_fields`, for
        :meth:`PushbroomCamera.view_plane_distance`).
        """
        return self.poses(u)[..., wanted]

    def frames(self, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``cam_from_world`` ``(..., 3, 3)`` (rows ``i, j, k``) and centre ``t`` ``(..., 3)``."""
        pose = self.poses(u)
        return rotation(pose[..., 0], pose[..., 1], pose[..., 2]), pose[..., 3:]

    def column_poses(self) -> np.ndarray:
        """Poses of the columns ``u = 0 .. width - 1``: ``(width, 6)``."""
        return self.poses(np.arange(self.width, dtype=np.float64))


def _check_width(width) -> int:
    return whole(width, "width", 2, "columns")


def _six(value, name: str) -> np.ndarray:
    return read_only(as_array(value, name, "6").copy())


@dataclass(frozen=True)
class SampledTrajectory(Trajectory):
    """Poses given at increasing times, linearly interpolated in each of the six parameters.

    Parameters
    ----------
    poses : (K, 6) float
        ``(theta, phi, psi, tx, ty, tz)`` at each sample time. Angles are interpolated as
        given (no wrapping): give them unwrapped.
    times : (K,) float, optional
        Strictly increasing sample times; default ``0 .. K - 1`` (one pose per column).
    width : int, optional
        Columns of the panorama; default ``K`` for per-column poses, else
        ``floor(times[-1]) + 1``.

    Outside ``[times[0], times[-1]]`` the first and last segments are extrapolated.
    """

    poses_at_samples: np.ndarray
    times: np.ndarray | None = None
    width: int = 0

    def __post_init__(self):
        poses = as_array(self.poses_at_samples, "poses", "K,6").copy()
        if len(poses) < 2:
            raise ValueError(f"poses: expected at least 2 samples, got {len(poses)}")
        times = (
            np.arange(len(poses), dtype=np.float64) if self.times is None else as_array(self.times, "times", "K").copy()
        )
        if len(times) != len(poses):
            raise ValueError(f"times: expected {len(poses)} values (one per pose), got {len(times)}")
        if np.any(np.diff(times) <= 0):
            raise ValueError("times: expected strictly increasing sample times")
        width = self.width or (len(poses) if self.times is None else int(np.floor(times[-1])) + 1)
        object.__setattr__(self, "poses_at_samples", read_only(poses))
        object.__setattr__(self, "times", read_only(times))
        object.__setattr__(self, "width", _check_width(width))

    def poses(self, u: ArrayLike) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        segment = np.clip(np.searchsorted(self.times, u, side="right") - 1, 0, len(self.times) - 2)
        t0, t1 = self.times[segment], self.times[segment + 1]
        weight = ((u - t0) / (t1 - t0))[..., None]
        p0, p1 = self.poses_at_samples[segment], self.poses_at_samples[segment + 1]
        return p0 + weight * (p1 - p0)


@dataclass(frozen=True)
class General6DOF(Trajectory):
    """Smooth 6 DOF motion: ``pose(u) = offset + rate u + amplitude sin(2 pi u / period + phase)``.

    Parameters
    ----------
    width : int
        Panorama columns ``W``; column ``k`` is exposed at time ``u = k`` (Eq. 1, ``T_s = 1``).
    offset, rate, amplitude, period, phase : (6,) float
        In the pose order ``(theta, phi, psi, tx, ty, tz)``: the angles of Eq. 17 in radians,
        the camera centre ``t`` in world metres (+X right, +Y down, +Z forward). ``offset``
        and ``amplitude`` in radians / metres, ``rate`` per column, ``period`` in columns
        (> 0), ``phase`` in radians. Defaults: 0, except ``period`` 1.

    ``poses(u)`` maps ``(...)`` times to ``(..., 6)`` poses; ``frames(u)`` gives
    ``cam_from_world (..., 3, 3)`` (rows ``i, j, k``, Eqs. 18-20) and ``t (..., 3)``.
    """

    width: int
    offset: np.ndarray = field(default_factory=lambda: np.zeros(6))
    rate: np.ndarray = field(default_factory=lambda: np.zeros(6))
    amplitude: np.ndarray = field(default_factory=lambda: np.zeros(6))
    period: np.ndarray = field(default_factory=lambda: np.ones(6))
    phase: np.ndarray = field(default_factory=lambda: np.zeros(6))

    #: Indices of pose parameters that the class holds at zero (none for 6 DOF).
    fixed_zero: tuple[int, ...] = field(default=(), init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "width", _check_width(self.width))
        for name in ("offset", "rate", "amplitude", "period", "phase"):
            object.__setattr__(self, name, _six(getattr(self, name), name))
        if np.any(self.period <= 0):
            raise ValueError(f"period: expected 6 values > 0 (columns), got {self.period.tolist()}")
        for index in self.fixed_zero:
            for name in ("offset", "rate", "amplitude"):
                if getattr(self, name)[index] != 0:
                    raise ValueError(
                        f"{name}: {type(self).__name__} holds {POSE_FIELDS[index]} = 0, "
                        f"got {name}[{POSE_FIELDS[index]}] = {float(getattr(self, name)[index])!r}"
                    )

    def poses(self, u: ArrayLike) -> np.ndarray:
        return self.pose_fields(u, slice(None))

    def pose_fields(self, u: ArrayLike, wanted: slice) -> np.ndarray:
        """The parameters ``wanted`` of :meth:`poses`, ``(..., n)``: the same numbers, computed in place.

        ``offset + rate u + amplitude sin(2 pi u / period + phase)``, each operation as
        written (left to right; ``offset + rate u`` commutes exactly), in three buffers
        instead of eight: :meth:`PushbroomCamera.view_plane_distance` asks for
        ``phi .. tz`` alone, in the root solver's loop.
        """
        u = np.asarray(u, dtype=np.float64)[..., None]
        wave = u * (2 * np.pi) / self.period[wanted]
        wave += self.phase[wanted]
        np.sin(wave, out=wave)
        wave *= self.amplitude[wanted]
        pose = self.rate[wanted] * u
        pose += self.offset[wanted]
        pose += wave
        return pose


@dataclass(frozen=True)
class VerticalViewPlane(General6DOF):
    """The vertical view plane class (Section 3): 5 DOF, ``psi = 0`` at all times."""

    fixed_zero: tuple[int, ...] = field(default=(2,), init=False, repr=False)


@dataclass(frozen=True)
class VerticalViewPlane4DOF(General6DOF):
    """The 4 DOF subclass of Table 1, row 1: ``theta = psi = 0`` at all times."""

    fixed_zero: tuple[int, ...] = field(default=(0, 2), init=False, repr=False)


@dataclass(frozen=True)
class Polycentric(Trajectory):
    """A camera on a circle (Fig. 3, Table 1 row 2).

    Pose ``(0, xi + tau, 0, t_cx + R sin xi, t_cy, t_cz + R cos xi)`` with
    ``xi = xi0 + xi_rate u``: ``R`` the radius (metres), ``centre`` the centre ``t_c``,
    ``tau`` the slit angle from the circle's normal (radians), ``xi_rate`` radians per column.
    """

    width: int
    radius: float
    tau: float
    xi_rate: float
    xi0: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        object.__setattr__(self, "width", _check_width(self.width))
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        for name in ("tau", "xi_rate", "xi0"):
            object.__setattr__(self, name, float(as_array(getattr(self, name), name, "")))
        if self.xi_rate == 0:
            raise ValueError("xi_rate: expected a non-zero rotation rate (radians per column), got 0")
        object.__setattr__(self, "centre", read_only(as_array(self.centre, "centre", "3").copy()))

    def poses(self, u: ArrayLike) -> np.ndarray:
        xi = self.xi0 + self.xi_rate * np.asarray(u, dtype=np.float64)
        zero = np.zeros_like(xi)
        c = self.centre
        return np.stack(
            [zero, xi + self.tau, zero, c[0] + self.radius * np.sin(xi), c[1] + zero, c[2] + self.radius * np.cos(xi)],
            axis=-1,
        )


@dataclass(frozen=True)
class ConcentricMosaic(Polycentric):
    """Concentric mosaic (Table 1 row 3): a polycentric camera about the origin.

    A symmetric-slit stereo pair is ``ConcentricMosaic(..., tau=tau)`` and
    ``ConcentricMosaic(..., tau=-tau)`` with equal radius.
    """

    def __post_init__(self):
        super().__post_init__()
        if np.any(self.centre != 0):
            raise ValueError(f"centre: a concentric mosaic turns about the origin, got {self.centre.tolist()}")


@dataclass(frozen=True)
class LinearPushbroom(Trajectory):
    """Gupta & Hartley's linear pushbroom: fixed orientation, centre ``t(u) = origin + velocity u``.

    Parameters
    ----------
    width : int
        Panorama columns ``W`` (column ``k`` at time ``u = k``).
    velocity : (3,) float
        World metres per column, non-zero.
    origin : (3,) float
        Centre at ``u = 0``, world metres (+X right, +Y down, +Z forward); default 0.
    theta, phi, psi : float
        The fixed angles of Eq. 17, radians; default 0.

    ``poses(u)``: ``(...)`` -> ``(..., 6)`` ``(theta, phi, psi, tx, ty, tz)``.
    """

    width: int
    velocity: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    theta: float = 0.0
    phi: float = 0.0
    psi: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "width", _check_width(self.width))
        object.__setattr__(self, "origin", read_only(as_array(self.origin, "origin", "3").copy()))
        velocity = as_array(self.velocity, "velocity", "3").copy()
        if not np.any(velocity):
            raise ValueError("velocity: expected a non-zero velocity (metres per column), got 0")
        object.__setattr__(self, "velocity", read_only(velocity))
        for name in ("theta", "phi", "psi"):
            object.__setattr__(self, name, float(as_array(getattr(self, name), name, "")))

    def poses(self, u: ArrayLike) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)[..., None]
        angles = np.broadcast_to(np.array([self.theta, self.phi, self.psi]), u.shape[:-1] + (3,))
        return np.concatenate([angles, self.origin + self.velocity * u], axis=-1)


@dataclass(frozen=True)
class ParallelPerspective(LinearPushbroom):
    """Parallel-perspective mosaic (Table 1 row 4): linear pushbroom with ``theta = psi = 0``.

    A symmetric-slit pair is ``phi`` and ``-phi`` with the same motion.
    """

    def __post_init__(self):
        super().__post_init__()
        if self.theta != 0 or self.psi != 0:
            raise ValueError(f"theta, psi: parallel perspective holds both at 0, got {self.theta!r}, {self.psi!r}")


#: Relative size of ``|det[velocity, slit_direction, slit_point - origin]|`` (over the product
#: of the three lengths) below which :class:`CrossedSlits` rejects its slits as coplanar.
SKEW_MIN = 1e-9


@dataclass(frozen=True)
class CrossedSlits(Trajectory):
    r"""Zomet et al.'s crossed-slits (X-slits) camera as a pushbroom: every view ray meets two lines.

    Slit 1 is the path: the centre moves along it at constant velocity, ``t(u) = origin +
    velocity u`` (as :class:`LinearPushbroom`). Slit 2 is the fixed line ``slit_point + w
    e`` (``e`` the unit ``slit_direction``); the view plane at ``u`` is the plane through
    ``t(u)`` and slit 2, so every ray of the column, a line through ``t(u)`` in that plane,
    meets slit 2 (docs/crossed-slits.md derives the rest). The camera axes are derived, not
    chosen: with ``g(u) = slit_point - t(u)`` and ``g_perp = g - (g . e) e`` (from the centre
    to the foot of its perpendicular on slit 2, length ``rho(u) > 0``),

    .. math::  j = e, \qquad k = \sigma\, g_\perp / \rho, \qquad i = j \times k,

    ``sigma = side``: ``+1`` looks towards slit 2 (the slit between camera and scene),
    ``-1`` away from it (slit 2 behind the camera). The detector runs along slit 2, which
    makes the map from the panorama to Zomet's image plane affine in ``v`` per column
    (:func:`pushbroom.crossed_slits.slit_coordinates`). The pose ``(theta, phi, psi, tx, ty,
    tz)`` is :func:`pushbroom.rotation.angles_from_rotation` of these rows (Eq. 17 inverted,
    radians) plus ``t(u)``: ``poses(u)`` maps ``(...)`` to ``(..., 6)``. With slit 2
    moved to infinity (``slit_point = origin + D m``, ``D -> inf``) the axes tend to constant
    ones: the linear pushbroom is the limit.

    Parameters
    ----------
    width : int
        Panorama columns ``W`` (column ``k`` at time ``u = k``).
    velocity : (3,) float
        World metres per column along slit 1, non-zero.
    slit_point : (3,) float
        A point of slit 2, world metres.
    slit_direction : (3,) float
        Direction of slit 2 (any length, normalised here), the detector's ``+v``.
    origin : (3,) float
        Centre at ``u = 0`` (a point of slit 1), world metres; default 0.
    side : int
        ``+1`` (default) or ``-1``, as above.

    The two slits must be skew (neither parallel nor meeting): ``ValueError`` otherwise.
    Angles come from ``angles_from_rotation`` (``phi`` in ``[-pi/2, pi/2]``): keep ``k`` off
    ``+-Z`` flips within the sweep (a sampled copy of the poses interpolates them).
    """

    width: int
    velocity: np.ndarray
    slit_point: np.ndarray
    slit_direction: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    side: int = 1

    def __post_init__(self):
        object.__setattr__(self, "width", _check_width(self.width))
        vectors = {}
        for name in ("velocity", "slit_point", "slit_direction", "origin"):
            vectors[name] = as_array(getattr(self, name), name, "3").copy()
        for name in ("velocity", "slit_direction"):
            if not np.any(vectors[name]):
                raise ValueError(f"{name}: expected a non-zero vector, got {vectors[name].tolist()}")
        direction = vectors["slit_direction"] / np.linalg.norm(vectors["slit_direction"])
        offset = vectors["slit_point"] - vectors["origin"]
        scale = np.linalg.norm(vectors["velocity"]) * max(float(np.linalg.norm(offset)), 1e-300)
        skew = abs(float(np.linalg.det(np.stack([vectors["velocity"], direction, offset])))) / scale
        if skew < SKEW_MIN:
            raise ValueError(
                f"slit_point: the slits must be skew (neither parallel nor meeting), got "
                f"|det[velocity, slit_direction, slit_point - origin]| / lengths = {skew:.3g}"
            )
        if self.side not in (1, -1) or isinstance(self.side, bool):
            raise ValueError(f"side: expected +1 (looking towards slit 2) or -1 (away), got {self.side!r}")
        object.__setattr__(self, "velocity", read_only(vectors["velocity"]))
        object.__setattr__(self, "slit_point", read_only(vectors["slit_point"]))
        object.__setattr__(self, "slit_direction", read_only(direction))
        object.__setattr__(self, "origin", read_only(vectors["origin"]))
        object.__setattr__(self, "side", int(self.side))

    def centre(self, u: ArrayLike) -> np.ndarray:
        """``t(u) = origin + velocity u``: ``(...)`` -> ``(..., 3)``, world metres."""
        return self.origin + self.velocity * np.asarray(u, dtype=np.float64)[..., None]

    def perpendicular(self, u: ArrayLike) -> np.ndarray:
        """``g_perp(u)``, from ``t(u)`` to the nearest point of slit 2: ``(..., 3)``, metres."""
        g = self.slit_point - self.centre(u)
        return g - np.sum(g * self.slit_direction, axis=-1, keepdims=True) * self.slit_direction

    def axes(self, u: ArrayLike) -> np.ndarray:
        """The derived ``cam_from_world`` (rows ``i, j, k``) at ``u``: ``(...)`` -> ``(..., 3, 3)``."""
        g_perp = self.perpendicular(u)
        k = self.side * g_perp / np.linalg.norm(g_perp, axis=-1, keepdims=True)
        j = np.broadcast_to(self.slit_direction, k.shape)
        return np.stack([np.cross(j, k), j, k], axis=-2)

    def poses(self, u: ArrayLike) -> np.ndarray:
        return np.concatenate([angles_from_rotation(self.axes(u)), self.centre(u)], axis=-1)


#: The trajectory classes by name, as :func:`make_trajectory` takes them.
TRAJECTORY_CLASSES = {
    cls.__name__: cls
    for cls in (
        SampledTrajectory,
        General6DOF,
        VerticalViewPlane,
        VerticalViewPlane4DOF,
        Polycentric,
        ConcentricMosaic,
        LinearPushbroom,
        ParallelPerspective,
        CrossedSlits,
    )
}


def make_trajectory(class_name: str, **parameters: ArrayLike) -> Trajectory:
    """The trajectory class ``class_name`` built from keyword ``parameters``, every name checked.

    Direct construction (``General6DOF(widht=...)``) raises Python's ``TypeError``; this
    factory, for data-driven callers (scenario files, sidecars), raises ``ValueError`` that
    names the unknown class or parameter and lists the valid ones. Units are the classes':
    radians, metres, columns (see each class).

    >>> make_trajectory("LinearPushbroom", width=10, velocity=[1.0, 0, 0]).poses(2.0).tolist()
    [0.0, 0.0, 0.0, 2.0, 0.0, 0.0]
    >>> make_trajectory("LinearPushbroom", width=10, velocity=[1.0, 0, 0], speed=2)
    Traceback (most recent call last):
    ...
    ValueError: speed: unknown parameter of LinearPushbroom; expected width, velocity, origin, theta, phi, psi
    """

    cls = TRAJECTORY_CLASSES.get(class_name) if isinstance(class_name, str) else None
    if cls is None:
        raise ValueError(f"class_name: expected one of {', '.join(TRAJECTORY_CLASSES)}, got {class_name!r}")
    accepted = [f for f in fields(cls) if f.init]
    names = [f.name for f in accepted]
    for key in parameters:
        if key not in names:
            raise ValueError(f"{key}: unknown parameter of {class_name}; expected {', '.join(names)}")
    for f in accepted:
        if f.name not in parameters and f.default is MISSING and f.default_factory is MISSING:
            required = [g.name for g in accepted if g.default is MISSING and g.default_factory is MISSING]
            raise ValueError(f"{f.name}: missing parameter of {class_name} (required: {', '.join(required)})")
    return cls(**parameters)


# --- the satellite pushbroom (issue 23) -------------------------------------------------------


@dataclass(frozen=True)
class SatellitePushbroom(Trajectory):
    """A satellite's linear pushbroom over terrain: looking down from ``altitude``, flying along ``+X``.

    The ground is the world's ``X-Z`` plane (``-Y`` up, CONVENTIONS.md); the camera flies
    east (``+X``) at ``step`` metres per column, its detector ``j`` across the track (``-Z``:
    row 0 is the north end, as on a map), its view plane's normal ``i`` along the track.
    Attitude: ``theta = -pi/2 + roll``, ``phi = yaw``, ``psi = -look`` (``look > 0`` tilts the
    optical axis ``k`` forward, towards ``+X``; the along-track stereo pair is ``look`` and
    ``-look``, base-to-height ``B/H = 2 tan(look)``), plus the jitter of each angle
    ``(theta, phi, psi)``::

        jitter(u) = amplitude sin(2 pi u / period + phase)
                    + sum_k a_k sin(2 pi (u + 0.5) / P_k + phi_k)    (the random term)

    The random term is 4 sinusoids per angle of periods ``P_k = random_period * U(1, 4)``
    columns and phases ``U(0, 2 pi)`` drawn from ``seed``, weights normal, scaled so that
    its RMS is ``rms``. The centre at the middle column ``u_c = (W - 1) / 2`` is
    ``centre - altitude / k_y * k`` (``k`` without jitter: the middle column looks at
    ``centre``), and ``t(u) = t(u_c) + (step (u - u_c), 0, 0)``.

    Parameters
    ----------
    width : int                     columns ``W``
    altitude : float, m, > 0        height of the camera above ``centre``
    step : float, m, > 0            along-track motion per column (the along-track GSD)
    look, roll, yaw : float, rad    nominal attitude (default 0); ``|look|, |roll| < 1.2``
    centre : (3,) float, m          the ground point the middle column sees (default 0)
    amplitude, period, phase : (3,) jitter sinusoid per angle (rad, columns > 0, rad)
    rms : (3,) float, rad           RMS of the random term per angle (default 0)
    random_period : float, columns  the random term's shortest period scale (default ``width``)
    seed : int                      the random term's seed
    """

    width: int
    altitude: float
    step: float
    look: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    amplitude: np.ndarray = field(default_factory=lambda: np.zeros(3))
    period: np.ndarray = field(default_factory=lambda: np.ones(3))
    phase: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rms: np.ndarray = field(default_factory=lambda: np.zeros(3))
    random_period: float | None = None
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "width", _check_width(self.width))
        object.__setattr__(self, "altitude", positive(self.altitude, "altitude"))
        object.__setattr__(self, "step", positive(self.step, "step"))
        for name in ("look", "roll", "yaw"):
            value = float(as_array(getattr(self, name), name, ""))
            if name != "yaw" and not abs(value) < 1.2:
                raise ValueError(f"{name}: expected |{name}| < 1.2 rad (the view must reach the ground), got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "centre", read_only(as_array(self.centre, "centre", "3").copy()))
        for name in ("amplitude", "period", "phase", "rms"):
            object.__setattr__(self, name, read_only(as_array(getattr(self, name), name, "3").copy()))
        if np.any(self.period <= 0):
            raise ValueError(f"period: expected 3 values > 0 (columns), got {self.period.tolist()}")
        if np.any(self.rms < 0):
            raise ValueError(f"rms: expected 3 values >= 0 (radians), got {self.rms.tolist()}")
        scale = float(self.width) if self.random_period is None else positive(self.random_period, "random_period")
        object.__setattr__(self, "random_period", scale)
        seed = whole(self.seed, "seed", 0, "")
        object.__setattr__(self, "seed", seed)
        rng = np.random.default_rng(seed)
        periods = scale * rng.uniform(1.0, 4.0, (3, 4))
        phases = rng.uniform(0.0, 2 * np.pi, (3, 4))
        weights = rng.normal(size=(3, 4))
        weights *= (self.rms * np.sqrt(2.0 / np.sum(weights**2, axis=1)))[:, None]
        for name, value in (("_periods", periods), ("_phases", phases), ("_weights", weights)):
            object.__setattr__(self, name, read_only(value))
        nominal = rotation(-np.pi / 2 + self.roll, self.yaw, -self.look)
        k = nominal[2]
        object.__setattr__(self, "_middle", read_only(self.centre - self.altitude / k[1] * k))

    def jitter(self, u: ArrayLike) -> np.ndarray:
        """The attitude jitter ``(theta, phi, psi)`` at times ``u``: ``(...)`` -> ``(..., 3)`` radians."""
        u = np.asarray(u, dtype=np.float64)[..., None]
        sinusoid = self.amplitude * np.sin(2 * np.pi * u / self.period + self.phase)
        t = (u + 0.5)[..., None]
        random = np.sum(self._weights * np.sin(2 * np.pi * t / self._periods + self._phases), axis=-1)
        return sinusoid + random

    def poses(self, u: ArrayLike) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        angles = np.array([-np.pi / 2 + self.roll, self.yaw, -self.look]) + self.jitter(u)
        along = self.step * (u - (self.width - 1) / 2)
        centre = self._middle + along[..., None] * np.array([1.0, 0.0, 0.0])
        return np.concatenate([angles, centre], axis=-1)


TRAJECTORY_CLASSES["SatellitePushbroom"] = SatellitePushbroom
