r"""The pushbroom camera (Section 2.1): a 1D detector of ``height`` pixels on a trajectory.

Frames and pixels (see ``pushbroom/__init__.py`` for the full statement):

- ``cam_from_world`` is ``R^t`` with rows ``i, j, k``; ``p_k = R^t (p_w - t)`` (Eq. 3).
- The view plane at time ``u`` is ``x_k = 0``, i.e. ``i(u) . (p_w - t(u)) = 0`` (Eq. 6).
- ``v = f y_k / z_k + p_v`` (Eq. 2); ``f``, ``p_v`` in pixels; ``v`` grows downwards along ``+j``.
- Pixel centres are at integer ``(u, v)``; row ``r`` covers ``[r - 0.5, r + 0.5]``, so a point
  is on the detector when it is in front (``z_k > 0``) and ``-0.5 <= v <= height - 0.5``,
  and inside the panorama's time range when ``-0.5 <= u <= width - 0.5``.

>>> import numpy as np
>>> from pushbroom.trajectory import LinearPushbroom
>>> cam = PushbroomCamera(f=100.0, height=101,
...                       trajectory=LinearPushbroom(width=50, velocity=[0.1, 0, 0]))
>>> obs = cam.project([[2.0, 0.5, 10.0]])
>>> obs.u.round(9).tolist(), obs.v.round(9).tolist(), obs.depth.tolist(), obs.visible.tolist()
([20.0], [55.0], [10.0], [True])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .checks import as_array, positive, real, whole
from .tolerances import TOL
from .trajectory import SampledTrajectory, Trajectory

#: Points per chunk in ``project``, so that the sampled (grid x chunk) array stays ~32 MB.
_GRID_CELLS = 1 << 22


@dataclass(frozen=True)
class Observations:
    """Every observation of a set of world points by one pushbroom camera.

    All arrays are ``(M,)``, sorted by point then by time; a point may appear 0, 1 or more
    times (a rotating camera sweeps a point once in front and once behind).

    Attributes
    ----------
    point : (M,) int      index of the world point in the input ``(N, 3)`` array
    u : (M,) float        fractional column (time) at which view plane ``i(u)`` contains it
    v : (M,) float        detector coordinate, Eq. 2 (meaningless where ``depth <= 0``)
    depth : (M,) float    ``z_k``, metres along the optical axis ``k(u)``
    in_front : (M,) bool  ``depth > 0``
    on_detector : (M,) bool  ``in_front`` and ``-0.5 <= v <= height - 0.5`` (``v`` of a point
                             behind the camera is meaningless, so it is never on the detector)
    in_time : (M,) bool   ``-0.5 <= u <= width - 0.5``
    visible : (M,) bool   all three
    """

    point: np.ndarray
    u: np.ndarray
    v: np.ndarray
    depth: np.ndarray
    in_front: np.ndarray
    on_detector: np.ndarray
    in_time: np.ndarray
    visible: np.ndarray

    def __len__(self) -> int:
        return len(self.point)


@dataclass(frozen=True)
class PushbroomCamera:
    """A pushbroom camera (Section 2.1): a 1D detector of ``height`` pixels on a :class:`Trajectory`.

    Parameters
    ----------
    f : float, pixels, > 0
        Focal length of Eq. 2, ``v = f y_k / z_k + p_v``.
    height : int, pixels, >= 1
        Detector pixels ``H`` (image rows); row ``r`` covers ``[r - 0.5, r + 0.5]``.
    trajectory : Trajectory
        Pose ``(theta, phi, psi, tx, ty, tz)`` (radians, world metres) at column time ``u``;
        ``trajectory.width`` is the panorama width ``W`` in columns.
    p_v : float, pixels, optional
        Principal point along the detector (Eq. 2); default ``(height - 1) / 2``.

    Frames: world (right-handed, metres, +Y down); ``cam_from_world(u)`` ``(3, 3)`` has rows
    ``i, j, k`` (Eqs. 17-20) and ``p_k = cam_from_world (p_w - t(u))`` (Eq. 3). A world point
    is imaged at every ``u`` where it lies in the view plane ``i(u) . (p_w - t(u)) = 0``
    (Eq. 6), at row ``v`` of Eq. 2.
    """

    f: float
    height: int
    trajectory: Trajectory
    p_v: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "f", positive(self.f, "f"))
        object.__setattr__(self, "height", whole(self.height, "height", 1, "pixels"))
        p_v = (self.height - 1) / 2 if self.p_v is None else real(self.p_v, "p_v")
        object.__setattr__(self, "p_v", p_v)
        if not isinstance(self.trajectory, Trajectory):
            raise ValueError(f"trajectory: expected a pushbroom.Trajectory, got {type(self.trajectory).__name__}")

    @classmethod
    def from_poses(
        cls, poses: ArrayLike, f: float, p_v: float | None = None, height: int | None = None
    ) -> PushbroomCamera:
        """A camera on per-column poses, linearly interpolated between columns.

        Parameters
        ----------
        poses : (W, 6) float
            ``(theta, phi, psi, tx, ty, tz)`` of column ``k = 0 .. W - 1`` (time ``u = k``):
            the angles of Eq. 17 in radians, the centre ``t`` in world metres.
        f, p_v : float, pixels
            Focal length and principal point of Eq. 2 (``p_v`` default ``(height - 1) / 2``).
        height : int, pixels
            Detector pixels ``H``; required.

        Returns
        -------
        PushbroomCamera on a :class:`SampledTrajectory` of ``W`` columns.
        """
        if height is None:
            raise ValueError("height: expected the detector height in pixels, got None")
        return cls(f=f, height=height, trajectory=SampledTrajectory(poses), p_v=p_v)

    @property
    def width(self) -> int:
        return self.trajectory.width

    def frames(self, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``cam_from_world`` ``(..., 3, 3)`` (rows ``i, j, k``) and centre ``(..., 3)`` at ``u``."""
        return self.trajectory.frames(u)

    def cam_from_world_points(self, u: ArrayLike, points: ArrayLike) -> np.ndarray:
        """Camera coordinates ``p_k = R^t(u) (p_w - t(u))`` (Eq. 3); ``u (...)``, points ``(..., 3)``."""
        cam_from_world, centre = self.frames(u)
        return np.einsum("...ab,...b->...a", cam_from_world, np.asarray(points) - centre)

    def v_from_camera(self, points_in_camera: ArrayLike) -> np.ndarray:
        """Eq. 2: ``v = f y_k / z_k + p_v`` for camera coordinates ``(..., 3)``."""
        p = np.asarray(points_in_camera)
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.f * p[..., 1] / p[..., 2] + self.p_v

    def on_detector(self, v: ArrayLike) -> np.ndarray:
        """``-0.5 <= v <= height - 0.5`` (pixel edges), ``(...)`` bool; NaN is off. Depth not checked."""
        return (v >= -0.5) & (v <= self.height - 0.5)

    def in_time(self, u: ArrayLike) -> np.ndarray:
        """``-0.5 <= u <= width - 0.5`` (the panorama's first and last column edges), ``(...)`` bool."""
        return (u >= -0.5) & (u <= self.width - 0.5)

    def ray(self, u: ArrayLike, v: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """View rays of image points (inverse of Eq. 2 in the view plane): origin and direction.

        Parameters
        ----------
        u, v : (...) float
            Column (time) and detector coordinate, pixels; broadcast against each other.

        Returns
        -------
        origin : (..., 3) float, metres, world frame
            The camera centre ``t(u)``.
        direction : (..., 3) float, world frame, not normalised
            ``k(u) + (v - p_v) / f * j(u)``: its ``z_k`` component is 1, so the point
            ``origin + z * direction`` has depth ``z_k = z`` and projects to ``(u, v)``.
        """
        u, v = np.broadcast_arrays(as_array(u, "u"), as_array(v, "v"))
        cam_from_world, centre = self.frames(u)
        direction = cam_from_world[..., 2, :] + ((v - self.p_v) / self.f)[..., None] * cam_from_world[..., 1, :]
        return centre, direction

    def backproject(self, u: ArrayLike, v: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """View rays of image points: origins ``t(u)`` and *unit* directions, both ``(..., 3)``.

        :meth:`ray` normalised: the point at distance ``r`` along the unit direction is at range
        ``r`` from the centre (its depth ``z_k`` is ``r / |ray direction|``).
        """
        centre, direction = self.ray(u, v)
        return centre, direction / np.linalg.norm(direction, axis=-1, keepdims=True)

    def view_plane_distance(self, u: ArrayLike, points: ArrayLike) -> np.ndarray:
        """``i(u) . (p_w - t(u))``, metres: zero on the view plane (Eq. 6).

        Only row ``i`` of Eq. 17 (Eq. 18: ``cos phi cos psi, cos phi sin psi, -sin phi``) is
        formed, with the same arithmetic as :func:`pushbroom.rotation.rotation` and the same
        contraction as :meth:`cam_from_world_points` (the same bits, a third of the work; the
        root solver of :meth:`project` calls this in its loop). A trajectory with a
        ``frames`` of its own goes through it.
        """
        if type(self.trajectory).frames is not Trajectory.frames:
            return self.cam_from_world_points(u, points)[..., 0]
        return _plane_distance(self.trajectory.pose_fields(u, slice(1, 6)), points)  # theta is not in row i

    def _plane_distance_and_centre(self, u: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`view_plane_distance` and the centres ``t(u)`` (:meth:`frames`' second part), the same bits.

        The trajectory's poses are evaluated once for both (``phi .. tz``: ``t`` is their last
        three, as ``frames`` reads it from ``poses``), not once more in ``frames`` with its
        rotation, which :func:`_beside_touches`' rounding bound does not need.
        """
        if type(self.trajectory).frames is not Trajectory.frames:
            return self.view_plane_distance(u, points), self.frames(u)[1]
        pose = self.trajectory.pose_fields(u, slice(1, 6))
        return _plane_distance(pose, points), pose[..., 2:]

    def _plane_distance_at_samples(self, grid: np.ndarray, at: np.ndarray, points: np.ndarray) -> np.ndarray:
        """:meth:`view_plane_distance` at the grid samples ``grid[at]``, the same bits.

        The poses are evaluated once per sample of ``grid`` and gathered (each is a function of
        its own ``u``, elementwise), not once per point: ``at`` repeats samples (every touch's
        neighbour in :func:`_beside_touches`).
        """
        if type(self.trajectory).frames is not Trajectory.frames:
            return self.view_plane_distance(grid[at], points)
        return _plane_distance(self.trajectory.pose_fields(grid, slice(1, 6))[at], points)

    def project(self, points: ArrayLike, samples_per_column: int = 1) -> Observations:
        """Every observation of each world point: all roots ``u`` of Eq. 6, ``v`` from Eq. 2.

        A point ``p`` is imaged at each time ``u`` at which it lies in the view plane,
        ``i(u) . (p - t(u)) = 0`` (Eq. 6, the ``x_k = 0`` of Eq. 3), at the detector
        coordinate ``v = f y_k / z_k + p_v`` (Eq. 2) with ``p_k = cam_from_world(u) (p - t(u))``
        (Eq. 3). A moving camera may see a point several times or never.

        Parameters
        ----------
        points : (N, 3) float, metres, world frame
        samples_per_column : int
            The sign of ``i(u) . (p - t(u))`` is sampled this many times per column over
            ``[-1, width]``; each sign change is refined to ``TOL.root_u`` columns by
            secant steps kept inside the bracket, a bracket narrower than ``TOL.root_u``
            confirmed about the estimate, and a secant polish from its fresh values; a
            bracket not confirmed so goes on with safeguarded false position (Illinois) /
            bisection (:meth:`_refine_roots`). A root exactly at a sample
            (a point in that sample's view plane) is returned once, at that sample.
            Two roots closer than one sample apart can be missed; raise this for
            fast-turning trajectories.

        Returns
        -------
        Observations
            ``(M,)`` arrays, all roots found, visible or not (see :class:`Observations`):
            ``u`` in columns (time), ``v`` in pixels, ``depth`` ``z_k`` in metres along
            ``k(u)``, ``point`` the index into ``points``.
        """
        points = as_array(points, "points", "N,3")
        grid, normal, offset, centre = self._scan_grid(samples_per_column)
        return self._observations(points, grid, _scan_coarse_to_fine(points, grid, normal, offset, centre), centre)

    def _scan_grid(self, samples_per_column: int) -> tuple[np.ndarray, ...]:
        """:meth:`project`'s sign-scan grid over ``[-1, width]``, ``i(u)`` and ``i . t`` there, the centres."""
        samples_per_column = whole(samples_per_column, "samples_per_column", 1, "samples")
        grid = np.linspace(-1.0, self.width, (self.width + 1) * samples_per_column + 1)
        cam_from_world, centre = self.frames(grid)
        normal = cam_from_world[:, 0, :]  # i(u) at the samples, (G, 3)
        offset = np.einsum("ga,ga->g", normal, centre)  # i . t, (G,)
        return grid, normal, offset, centre

    def project_near(
        self, points: ArrayLike, near_u: ArrayLike, reach: float = 2.0, samples_per_column: int = 1
    ) -> Observations:
        """:meth:`project`'s observations of each point whose ``u`` lies within ``reach`` columns of ``near_u``.

        The sign of Eq. 6 is scanned only at the grid samples (:meth:`project`'s grid) within
        ``reach + 1`` columns of the point's ``near_u`` (``(N,)``; NaN: none), and each sign
        change or sample within rounding of the view plane is refined as :meth:`project` does.
        Every root of :meth:`project` with ``|u - near_u| <= reach`` is found (to rounding: the
        scan's dot products are not BLAS's, so a sample lying on a view plane to ``~1e-17``
        may be bracketed from its other side); roots farther away may be missing. For a
        caller that wants the root nearest a guess: where the nearest found is within
        ``reach`` (in ``u`` and ``v`` together) no root outside can be nearer.
        """
        points = as_array(points, "points", "N,3")
        near_u = np.asarray(near_u, dtype=np.float64).reshape(len(points))
        reach = float(real(reach, "reach"))
        grid, normal, offset, centre = self._scan_grid(samples_per_column)
        step = grid[1] - grid[0]
        span = int(np.ceil((reach + 1.0) / step))
        wanted = np.flatnonzero((near_u + reach + 1.0 >= grid[0]) & (near_u - reach - 1.0 <= grid[-1]))  # NaN: none
        first = np.clip(np.floor((near_u[wanted] - grid[0]) / step), -1, len(grid)).astype(np.int64) - span
        start = np.clip(first, 0, len(grid) - 1)
        at = np.minimum(start[:, None] + np.arange(2 * span + 2), len(grid) - 1)  # (n, m) grid indices
        block = points[wanted]
        g = np.einsum("nma,na->nm", normal[at], block) - offset[at]  # i(u) . p - i(u) . t, as the scan
        negative = g <= 0
        fresh = np.diff(at, axis=1, prepend=-1) != 0  # not a repeat of the last sample (clipped at the end)
        n, m = np.nonzero((negative[:, :-1] != negative[:, 1:]) & fresh[:, 1:])
        tn, tm = np.nonzero((np.abs(g) <= _rounding_bounds(block, centre)[:, None]) & fresh)
        found = {
            "point": wanted[n],
            "lo": at[n, m],
            "g_lo": g[n, m],
            "g_hi": g[n, m + 1],
            "touch_point": wanted[tn],
            "touch_at": at[tn, tm],
        }
        return self._observations(points, grid, found, centre)

    def _observations(self, points: np.ndarray, grid: np.ndarray, found: dict, centre: np.ndarray) -> Observations:
        """The :class:`Observations` of the brackets and touches of a sign scan of ``grid`` (refined, deduplicated).

        ``centre``: the camera centres at the grid samples (for the rounding bound of ``g``).
        """
        beside = self._beside_touches(points, grid, found)
        scan = np.ones(len(found["lo"]), dtype=bool)
        scan[beside["replaced"]] = False  # a bracket with a touch at its end and a root beside it
        lo = np.asarray(found["lo"])[scan]
        bracket_point = np.concatenate((np.asarray(found["point"])[scan], beside["point"]))
        block = points[bracket_point]
        refined = self._refine_roots(
            block,
            np.concatenate((grid[lo], beside["lo"])),
            np.concatenate((grid[lo + 1], beside["hi"])),
            np.concatenate((np.asarray(found["g_lo"])[scan], beside["g_lo"])),
            np.concatenate((np.asarray(found["g_hi"])[scan], beside["g_hi"])),
            _rounding_bounds(block, centre),
        )
        point = np.concatenate((bracket_point, found["touch_point"]))
        u = np.concatenate((refined, grid[found["touch_at"]]))
        at_sample = np.concatenate((np.zeros(len(refined), dtype=bool), np.ones(len(found["touch_at"]), dtype=bool)))
        order = np.lexsort((u, point))
        point, u, at_sample = point[order], u[order], at_sample[order]
        # A root at a grid sample is found by a bracket and by the rounding test above, or by
        # the brackets on both of its sides (a tangent seen with rounding noise): report it once,
        # at the sample itself. A bracket ending at that sample stops up to TOL.root_u short of
        # it (its polish sees only rounding noise there), so of a cluster of roots within
        # 2 TOL.root_u of each other the exact sample is kept, else the cluster's first root.
        starts = np.ones(len(point), dtype=bool)
        starts[1:] = (point[1:] != point[:-1]) | (u[1:] - u[:-1] > 2 * TOL.root_u)
        cluster = np.cumsum(starts) - 1
        first = np.lexsort((~at_sample, cluster))  # per cluster: samples first, then by u
        head = np.ones(len(first), dtype=bool)
        head[1:] = cluster[first][1:] != cluster[first][:-1]
        keep = first[head]
        point, u = point[keep], u[keep]
        p_k = self.cam_from_world_points(u, points[point])
        v = self.v_from_camera(p_k)
        depth = p_k[:, 2]
        in_front = depth > 0
        on_detector = self.on_detector(v) & in_front
        in_time = self.in_time(u)
        return Observations(point, u, v, depth, in_front, on_detector, in_time, in_front & on_detector & in_time)

    def _beside_touches(self, points: np.ndarray, grid: np.ndarray, found: dict) -> dict[str, np.ndarray]:
        """Brackets of roots next to a root at a grid sample that the scan's signs cannot show.

        A point on the view plane of sample ``a`` (a touch: ``|g(a)|`` within rounding) may
        also cross the view plane again before the next sample ``b``. The scan decides
        ``[a, b]`` by the sign of ``g(a)``, which is rounding noise: where it comes out as
        ``g(b)``'s, the second root is hidden (a point 134 m deep, a root at its own sample
        u = 40.75 and another at 40.9707, samples 0.25 apart: found or not by another
        rounding of the same ``~1e-15``). So beside each touch, on each side, ``g`` is
        evaluated :data:`BESIDE_TOUCH` of the step from the sample: where it is beyond rounding
        and its sign differs from ``g(b)``'s, ``[a + delta, b]`` (or ``[b, a - delta]``) is a
        bracket. Where the scan bracketed ``[a, b]`` itself (``g(a)``'s noise came out
        opposite to ``g(b)``), that bracket holds the root at its end ``a`` as well as the
        second, and its refinement may settle on the end (the touch, reported apart): it is
        replaced by the new one (seed 347, 4 samples a column, width 347: a point on the ray of
        u = 229 whose ``g`` rises to 2.5e-6 m and falls back through zero at 229.045). A
        second root within ``delta`` of the sample, or one of a tangent (``g`` beside the
        sample within rounding), is not sought.
        Returns ``point``, ``lo``, ``hi`` (``u``) and ``g_lo``, ``g_hi`` of those brackets, and
        ``replaced``: the indices of the scan's brackets (into ``found``'s) they replace.
        """
        touch_point = np.asarray(found["touch_point"], dtype=np.int64)
        touch_at = np.asarray(found["touch_at"], dtype=np.int64)
        if not len(touch_at):  # most calls: nothing to look beside, and no keys to sort
            return {
                "point": touch_point,
                **{key: np.zeros(0) for key in ("lo", "hi", "g_lo", "g_hi")},
                "replaced": np.zeros(0, dtype=np.int64),
            }
        # Both sides of every touch at once: the left side's rows, then the right side's.
        side = np.repeat(np.array([-1, 1], dtype=np.int64), len(touch_at))
        n, a = np.tile(touch_point, 2), np.tile(touch_at, 2)
        b = a + side
        keep = (b >= 0) & (b < len(grid))
        n, a, b, right = n[keep], a[keep], b[keep], side[keep] > 0
        # The scan's bracket of the interval between a and b, where it has one (-1: none).
        scanned = np.asarray(found["point"], dtype=np.int64) * len(grid) + np.asarray(found["lo"], dtype=np.int64)
        key = n * len(grid) + np.minimum(a, b)
        bracket = np.full(len(key), -1, dtype=np.int64)
        if len(scanned):
            order = np.argsort(scanned, kind="stable")
            at = np.minimum(np.searchsorted(scanned[order], key), len(scanned) - 1)
            bracket = np.where(scanned[order][at] == key, order[at], -1)
        u_near = grid[a] + BESIDE_TOUCH * (grid[b] - grid[a])
        g_near, centre = self._plane_distance_and_centre(u_near, points[n])
        g_far = self._plane_distance_at_samples(grid, b, points[n])
        bound = NEAR_ROUNDING * (8 * np.finfo(float).eps) * (np.abs(points[n]).sum(axis=1) + np.abs(centre).sum(axis=1))
        hidden = (np.abs(g_near) > bound) & (np.abs(g_far) > bound) & ((g_near <= 0) != (g_far <= 0))
        n, right, u_near, u_far = n[hidden], right[hidden], u_near[hidden], grid[b[hidden]]
        g_near, g_far, bracket = g_near[hidden], g_far[hidden], bracket[hidden]
        return {
            "point": n,
            "lo": np.where(right, u_near, u_far),
            "hi": np.where(right, u_far, u_near),
            "g_lo": np.where(right, g_near, g_far),
            "g_hi": np.where(right, g_far, g_near),
            "replaced": bracket[bracket >= 0],
        }

    def _refine_roots(self, points, lo, hi, g_lo, g_hi, noise) -> np.ndarray:
        """Roots of Eq. 6 in the brackets ``[lo, hi]``: safeguarded secant steps, a confirmed bracket, a polish.

        ``g_lo`` and ``g_hi`` are ``i(u) . (p - t(u))`` at the bracket's ends as the sign scan
        evaluated them; their signs (``<= 0`` or ``> 0``) differ and *define* the bracket. The
        ends are never re-evaluated to decide a side: a point lying in the view plane of a
        grid sample has ``|g| ~ 1e-17`` there, and another rounding of the same number can
        flip its sign, which would leave a bracket with equal signs at both ends and send the
        solver to the far end. Only interior points are evaluated, so the returned
        root always lies where the evaluated sign changes, or at an end of the bracket.

        A scan bracket is a fraction of a column on a smooth ``g``, so :data:`SECANT_STEPS`
        secant steps (each kept inside the bracket, which it narrows) take the estimate to
        rounding level; ``g`` is then evaluated :data:`CONFIRM_HALF_WIDTH` either side of it.
        Where those two (clipped to the bracket) straddle the root (lo's side, then hi's), they
        are the root's bracket, narrower than ``TOL.root_u``, and the polish uses their values.
        The other brackets (the estimate not there yet) go on, from the bracket narrowed so
        far, with :meth:`_refine_illinois`.
        """
        lo, hi, g_lo, g_hi = (np.array(a, dtype=float) for a in (lo, hi, g_lo, g_hi))
        noise = np.asarray(noise, dtype=float)  # per bracket: |g| at most this is rounding (_rounding_bounds)
        lo_negative = g_lo <= 0  # the side of lo, fixed for the whole search
        todo = np.flatnonzero(hi - lo > TOL.root_u)
        x = np.empty(len(todo))  # the estimates
        b_lo, b_hi, b_g_lo, b_g_hi = lo[todo], hi[todo], g_lo[todo], g_hi[todo]  # the brackets, narrowed
        negative = lo_negative[todo]
        p, g_p, q, g_q = b_lo, b_g_lo, b_hi, b_g_hi  # per bracket still stepped: the secant's last two points
        active = np.arange(len(todo))
        for step in range(SECANT_STEPS + 1):
            a_lo, a_hi, a_g_lo, a_g_hi = b_lo[active], b_hi[active], b_g_lo[active], b_g_hi[active]
            with np.errstate(divide="ignore", invalid="ignore"):
                step_x = q - g_q * (q - p) / (g_q - g_p)  # the secant
                inner = (a_lo * a_g_hi - a_hi * a_g_lo) / (a_g_hi - a_g_lo)  # false position in the bracket
            usable = np.isfinite(step_x) & (step_x > a_lo) & (step_x < a_hi)
            inside = np.isfinite(inner) & (inner > a_lo) & (inner < a_hi)
            # The estimate, and no more steps, where the secant moved within rounding (converged),
            # where false position falls on an end (the root is there, to rounding), or at the last step.
            settled = (~usable & np.isfinite(inner) & ~inside) | (step == SECANT_STEPS)
            if step:
                settled |= usable & (np.abs(step_x - q) <= SECANT_SETTLED)
            if settled.any():
                at_end = np.where(np.isfinite(inner), np.clip(inner, a_lo, a_hi), q)
                x[active[settled]] = np.where(usable, step_x, at_end)[settled]
                keep = ~settled
                active, step_x, usable, inner, inside = (a[keep] for a in (active, step_x, usable, inner, inside))
                a_lo, a_hi, a_g_lo, a_g_hi = a_lo[keep], a_hi[keep], a_g_lo[keep], a_g_hi[keep]
                p, g_p, q, g_q = p[keep], g_p[keep], q[keep], g_q[keep]
                if not len(active):
                    break
            # the secant inside the bracket, else false position, else the bracket's middle
            step_x = np.where(usable, step_x, np.where(inside, inner, 0.5 * (a_lo + a_hi)))
            g_x = self.view_plane_distance(step_x, points[todo[active]])
            # Within rounding of the view plane: the estimate, and its sign decides nothing.
            trusted = np.abs(g_x) > noise[todo[active]]
            go_hi = (g_x <= 0) == negative[active]  # x is on lo's side: the root lies in [x, hi]
            b_lo[active], b_g_lo[active] = (
                np.where(trusted & go_hi, step_x, a_lo),
                np.where(trusted & go_hi, g_x, a_g_lo),
            )
            b_hi[active], b_g_hi[active] = (
                np.where(trusted & ~go_hi, step_x, a_hi),
                np.where(trusted & ~go_hi, g_x, a_g_hi),
            )
            x[active[~trusted]] = step_x[~trusted]
            p, g_p, q, g_q = (a[trusted] for a in (q, g_q, step_x, g_x))
            active = active[trusted]
            if not len(active):
                break
        # The confirming pair about each estimate, clipped to the scan's bracket: at an end, the
        # end (its side the scan's: an end is never evaluated to decide a side) and a point
        # 2 CONFIRM_HALF_WIDTH inside. The values there are fresh (the polish's); an evaluated
        # side counts only outside rounding.
        block, scan_lo, scan_hi = points[todo], lo[todo], hi[todo]
        below = np.maximum(x - CONFIRM_HALF_WIDTH, scan_lo)
        above = np.minimum(x + CONFIRM_HALF_WIDTH, scan_hi)
        at_lo, at_hi = below == scan_lo, above == scan_hi
        above = np.where(at_lo, scan_lo + 2 * CONFIRM_HALF_WIDTH, above)
        below = np.where(at_hi, scan_hi - 2 * CONFIRM_HALF_WIDTH, below)
        pair = self.view_plane_distance(np.concatenate((below, above)), np.concatenate((block, block)))
        g_below, g_above = pair[: len(x)], pair[len(x) :]
        bound = noise[todo]
        below_on_lo_side = at_lo | (((g_below <= 0) == negative) & (np.abs(g_below) > bound))
        above_on_hi_side = at_hi | (((g_above <= 0) != negative) & (np.abs(g_above) > bound))
        confirmed = below_on_lo_side & above_on_hi_side
        lo[todo], hi[todo], g_lo[todo], g_hi[todo] = b_lo, b_hi, b_g_lo, b_g_hi
        rest = np.ones(len(lo), dtype=bool)
        rest[todo[confirmed]] = False
        rest = np.flatnonzero(rest)
        root = np.empty(len(lo))
        root[todo[confirmed]] = _polish(below[confirmed], above[confirmed], g_below[confirmed], g_above[confirmed])
        root[rest] = self._refine_illinois(points[rest], lo[rest], hi[rest], g_lo[rest], g_hi[rest], lo_negative[rest])
        return root

    def _refine_illinois(self, points, lo, hi, g_lo, g_hi, lo_negative) -> np.ndarray:
        """:meth:`_refine_roots`' brackets, refined by Illinois false position, bisection-safeguarded, and polished.

        ``lo_negative``: the side (``g <= 0``) of each bracket's ``lo`` end, as the scan defined it.
        """
        side = np.zeros(len(lo), dtype=np.int8)  # which end was kept last: -1 lo, +1 hi
        active = np.flatnonzero(hi - lo > TOL.root_u)
        for iteration in range(TOL.root_max_iterations):
            if not len(active):
                break
            # Only the brackets still wider than TOL.root_u are stepped (a finished one never widens).
            a_lo, a_hi, a_g_lo, a_g_hi, a_side = lo[active], hi[active], g_lo[active], g_hi[active], side[active]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = (a_lo * a_g_hi - a_hi * a_g_lo) / (a_g_hi - a_g_lo)
            # Safeguard: every third step, or when false position leaves the bracket, bisect.
            bisect = ~np.isfinite(x) | (x <= a_lo) | (x >= a_hi) | (iteration % 3 == 2)
            x = np.where(bisect, 0.5 * (a_lo + a_hi), x)
            g_x = self.view_plane_distance(x, points[active])
            go_hi = (g_x <= 0) == lo_negative[active]  # x is on lo's side: the root lies in [x, hi]
            # Illinois: halve the function value at the end that stays twice in a row.
            a_g_hi = np.where(go_hi & (a_side == 1) & ~bisect, 0.5 * a_g_hi, a_g_hi)
            a_g_lo = np.where(~go_hi & (a_side == -1) & ~bisect, 0.5 * a_g_lo, a_g_lo)
            exact = g_x == 0
            lo[active] = np.where(go_hi | exact, x, a_lo)
            g_lo[active] = np.where(go_hi, g_x, a_g_lo)
            hi[active] = np.where(~go_hi | exact, x, a_hi)
            g_hi[active] = np.where(~go_hi, g_x, a_g_hi)
            side[active] = np.where(go_hi, 1, -1).astype(np.int8)
            active = active[hi[active] - lo[active] > TOL.root_u]
        # Polish on fresh (unhalved) values.
        return _polish(lo, hi, self.view_plane_distance(lo, points), self.view_plane_distance(hi, points))


#: Most secant steps (evaluations) of :meth:`PushbroomCamera._refine_roots` before its estimate is confirmed.
SECANT_STEPS = 6
#: Columns: a secant step this small leaves the estimate at rounding level; no more steps.
SECANT_SETTLED = 1e-12
#: Columns either side of :meth:`PushbroomCamera._refine_roots`' estimate at which ``g`` is
#: evaluated to confirm a bracket: the pair is ``2 x 0.45 TOL.root_u`` wide, under ``TOL.root_u``.
CONFIRM_HALF_WIDTH = 0.45 * TOL.root_u


def _polish(lo, hi, g_lo, g_hi) -> np.ndarray:
    """The root in each bracket ``[lo, hi]`` from fresh values ``g`` at its ends: one secant step.

    The step takes the root from ``TOL.root_u`` to rounding level (the bracket is ~linear).
    Where the values do not straddle zero (the root sits at an end, within rounding), the end
    nearer the view plane is the root.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        x = lo - g_lo * (hi - lo) / (g_hi - g_lo)
    straddle = np.sign(g_lo) * np.sign(g_hi) < 0
    nearer = np.where(np.abs(g_lo) <= np.abs(g_hi), lo, hi)
    return np.where(straddle & np.isfinite(x), np.clip(x, lo, hi), nearer)


#: Where beside a root at a grid sample :meth:`PushbroomCamera._beside_touches` looks for a
#: second root the scan's signs hide: this fraction of the step from the sample.
BESIDE_TOUCH = 1e-3
#: Fine samples per interval of the coarse scan in :meth:`PushbroomCamera.project`.
COARSE_STEP = 32
#: Coarse intervals per wide interval, the first level of that scan.
COARSE_LEVELS = 8
#: Rounding bounds (``_rounding_bounds``) within which a sample's ``g`` sends its coarse interval to the full fine scan.
NEAR_ROUNDING = 4.0
#: Safety factor on the derivative bounds the coarse scan estimates from the fine samples.
DERIVATIVE_SAFETY = 2.0


def _rounding_bounds(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Per point: ``|g|`` at a sample at most this is a root there (a few ulps of ``i.p`` and ``i.t``), (N,)."""
    rounding = 8 * np.finfo(float).eps * np.abs(centre).sum(axis=1).max(initial=0.0)
    return 8 * np.finfo(float).eps * np.abs(points).sum(axis=1) + rounding


def _scan_full(points, grid, normal, offset, centre) -> dict[str, np.ndarray]:
    """The sign scan of Eq. 6 at every sample of ``grid`` for every point (the reference scan).

    Returns the brackets (``point``, ``lo`` the sample index, ``g_lo``, ``g_hi`` their values as
    scanned) and the samples within rounding of a view plane (``touch_point``, ``touch_at``).
    """
    chunk = max(1, _GRID_CELLS // len(grid))
    bound_all = _rounding_bounds(points, centre)
    found = {name: [] for name in ("point", "lo", "g_lo", "g_hi", "touch_point", "touch_at")}
    for start in range(0, len(points), chunk):
        block = points[start : start + chunk]
        g = normal @ block.T - offset[:, None]  # (G, n)
        negative = g <= 0
        # Flat indices: np.flatnonzero and divmod are ~10x faster than 2D np.nonzero here.
        lo, n = divmod(np.flatnonzero(negative[:-1] != negative[1:]), len(block))
        found["point"].append(n + start)
        found["lo"].append(lo)
        # The bracket's end values as the scan saw them: their signs define the bracket.
        found["g_lo"].append(g[lo, n])
        found["g_hi"].append(g[lo + 1, n])
        bound = bound_all[start : start + chunk]
        at, n = divmod(np.flatnonzero(np.abs(g, out=g) <= bound), len(block))
        found["touch_point"].append(n + start)
        found["touch_at"].append(at)
    return {name: np.concatenate(arrays) for name, arrays in found.items()}


def _interval_bounds(knots, grid, turn, speed, centre, middle):
    """Per interval ``[grid[knots[j]], grid[knots[j + 1]]]``: ``w``, ``s`` (derivative bounds), length ``h``, reach.

    ``w`` and ``s``: the largest ``|i'|`` and ``|t'|`` of the fine steps in the interval and in
    its two neighbours, times :data:`DERIVATIVE_SAFETY`; reach ``|t(a) - c| + s h``.
    """
    step_interval = np.searchsorted(knots, np.arange(len(grid) - 1), side="right") - 1  # fine step -> interval
    intervals = len(knots) - 1
    w = np.zeros(intervals)
    s = np.zeros(intervals)
    np.maximum.at(w, step_interval, turn)
    np.maximum.at(s, step_interval, speed)
    w = DERIVATIVE_SAFETY * np.maximum(w, np.maximum(np.r_[w[1:], 0.0], np.r_[0.0, w[:-1]]))
    s = DERIVATIVE_SAFETY * np.maximum(s, np.maximum(np.r_[s[1:], 0.0], np.r_[0.0, s[:-1]]))
    h = grid[knots[1:]] - grid[knots[:-1]]
    reach = np.linalg.norm(centre[knots[:-1]] - middle, axis=1) + s * h
    return w, s, h, reach


def _plane_distance(pose: np.ndarray, points: ArrayLike) -> np.ndarray:
    """``i(u) . (p_w - t(u))`` from the poses' ``phi .. tz`` ``(..., 5)`` (:meth:`PushbroomCamera.view_plane_distance`).

    Only row ``i`` of Eq. 17 (Eq. 18: ``cos phi cos psi, cos phi sin psi, -sin phi``), with the
    same arithmetic as :func:`pushbroom.rotation.rotation` and the same contraction as
    :meth:`PushbroomCamera.cam_from_world_points`.
    """
    phi, psi = pose[..., 0], pose[..., 1]
    cos_phi = np.cos(phi)
    i = np.empty((*phi.shape, 3), dtype=np.result_type(phi, 1.0))
    i[..., 0], i[..., 1], i[..., 2] = cos_phi * np.cos(psi), cos_phi * np.sin(psi), -np.sin(phi)
    return np.einsum("...b,...b->...", i, np.asarray(points) - pose[..., 2:])


def _may_hold_root(g, bounds, spread, bound) -> np.ndarray:
    """``(I, n)``: where interval ``j`` between the knots at which ``g`` ``(I + 1, n)`` was evaluated may hold a root.

    A sign change of ``g`` at its ends, or ``|g|``'s lower bound ``(|g(a)| + |g(b)| - L h) / 2``
    on it at most ``bound`` (the point's rounding bound), ``L = w (|p - c| + reach) + s``;
    ``spread`` is ``|p - c|`` ``(n,)``, ``bounds`` :func:`_interval_bounds`'s four arrays.
    """
    w, s, h, reach = bounds
    slope = w[:, None] * (reach[:, None] + spread[None, :]) + s[:, None]
    low = 0.5 * (np.abs(g[:-1]) + np.abs(g[1:]) - slope * h[:, None])
    return ((g[:-1] <= 0) != (g[1:] <= 0)) | (low <= bound)


def _scan_coarse_to_fine(points, grid, normal, offset, centre) -> dict[str, np.ndarray]:
    """:func:`_scan_full`'s brackets and touches, evaluating Eq. 6 finely only where a root can be.

    ``g(u) = i(u) . (p - t(u))`` is first evaluated every :data:`COARSE_STEP` x
    :data:`COARSE_LEVELS` samples (the wide intervals), then, inside the wide intervals that
    may hold a root, every :data:`COARSE_STEP` samples (the coarse intervals). On an interval
    ``[a, b]`` of length ``h``, ``|g'| <= L = w (|p - c| + |t(a) - c| + s h) + s`` (``c`` the
    middle of the path's bounding box), with ``w`` and ``s`` bounds on ``|i'|`` (rad per
    column) and ``|t'|`` (m per column) over the interval (the largest finite differences of
    the fine samples in it and its two neighbours, times :data:`DERIVATIVE_SAFETY`), so
    ``|g| >= (|g(a)| + |g(b)| - L h) / 2`` there. Where that bound exceeds the point's
    rounding bound and ``g(a)``, ``g(b)`` have one sign, no sample of the interval can hold a
    sign change or a touch: it is skipped (a wide one with all its coarse intervals). A coarse
    interval left whose ends have one sign is first halved down to its fine samples by the
    same test, and skipped where no half is left (most are: the bound is loose next to a
    root). Every coarse interval left then is scanned at its fine samples with the same
    arithmetic as the full scan (``normal @ points.T - offset``), so the roots are the full
    scan's (a test compares them; where a point lies on a sample's view plane,
    ``|g| ~ 1e-17``, BLAS may round its dot product differently in a matrix of another shape
    and bracket the same sample from its other side).
    """
    count = len(grid)
    coarse = np.unique(np.r_[np.arange(0, count, COARSE_STEP), count - 1])
    if len(coarse) < 3 or len(points) == 0:
        return _scan_full(points, grid, normal, offset, centre)
    du = np.diff(grid)  # (G-1,)
    turn = np.linalg.norm(np.diff(normal, axis=0), axis=1) / du  # |i'| per fine step
    speed = np.linalg.norm(np.diff(centre, axis=0), axis=1) / du  # |t'| per fine step
    middle = 0.5 * (centre.min(axis=0) + centre.max(axis=0))
    wide = np.unique(np.r_[np.arange(0, len(coarse), COARSE_LEVELS), len(coarse) - 1])  # indices into coarse
    wide_bounds = _interval_bounds(coarse[wide], grid, turn, speed, centre, middle)
    coarse_bounds = _interval_bounds(coarse, grid, turn, speed, centre, middle)
    bound_all = _rounding_bounds(points, centre)
    spread_all = np.linalg.norm(points - middle, axis=1)
    found = {name: [] for name in ("point", "lo", "g_lo", "g_hi", "touch_point", "touch_at")}

    def touches(g, at, n_index):
        """Record the samples ``at`` (grid indices, one per row of ``g``) within rounding of a view plane."""
        t, n = divmod(np.flatnonzero(np.abs(g) <= bound_all[n_index]), len(n_index))
        found["touch_point"].append(n_index[n])
        found["touch_at"].append(at[t])

    def groups(intervals, point):
        """``(interval, points)`` for each interval of the pairs ``(intervals[k], point[k])`` (lists of arrays)."""
        intervals, point = (np.concatenate([np.zeros(0, dtype=np.int64), *a]) for a in (intervals, point))
        order = np.argsort(intervals, kind="stable")
        intervals, point = intervals[order], point[order]
        splits = np.flatnonzero(np.diff(intervals)) + 1
        return [
            (int(j[0]), n) for j, n in zip(np.split(intervals, splits), np.split(point, splits), strict=True) if len(j)
        ]

    # the wide intervals, every point
    knots = coarse[wide]
    chunk = max(1, _GRID_CELLS // len(knots))
    pairs = ([], [])
    for start in range(0, len(points), chunk):
        n_index = np.arange(start, min(start + chunk, len(points)))
        g = normal[knots] @ points[n_index].T - offset[knots][:, None]  # (K, n)
        touches(g, knots, n_index)
        j, n = np.nonzero(_may_hold_root(g, wide_bounds, spread_all[n_index], bound_all[n_index]))
        pairs[0].append(j)
        pairs[1].append(n_index[n])
    # the coarse intervals of the wide intervals left, their points, g at their ends
    coarse_pairs = ([], [], [], [])
    for jw, n_index in groups(*pairs):
        first, last = int(wide[jw]), int(wide[jw + 1])  # indices into coarse
        knots = coarse[first : last + 1]
        g = normal[knots] @ points[n_index].T - offset[knots][:, None]  # (m + 1, n)
        touches(g[1:-1], knots[1:-1], n_index)  # the wide knots' own touches were found above
        bounds = tuple(b[first:last] for b in coarse_bounds)
        j, n = np.nonzero(_may_hold_root(g, bounds, spread_all[n_index], bound_all[n_index]))
        for kept, value in zip(coarse_pairs, (j + first, n_index[n], g[j, n], g[j + 1, n]), strict=True):
            kept.append(value)
    # A coarse interval left whose ends have one sign is halved down to its fine samples, a half
    # kept where it may hold a root by the same test (the interval's derivative bounds hold on
    # its halves). Where no half is left it holds no sign change and no touch: it is skipped.
    # Where a half of one fine step changes sign, or a sample comes within NEAR_ROUNDING
    # rounding bounds of zero (these samples are evaluated one by one, not by the matrix
    # product of the scan, and may round differently there), it is scanned like an interval
    # whose ends change sign: at all its fine samples, as the full scan does.
    j_all, n_all, g_a, g_b = (
        np.concatenate([np.zeros(0, dtype=d), *a])
        for a, d in zip(coarse_pairs, (np.int64, np.int64, float, float), strict=True)
    )
    bound = NEAR_ROUNDING * bound_all[n_all]
    exact = ((g_a <= 0) != (g_b <= 0)) | (np.abs(g_a) <= bound) | (np.abs(g_b) <= bound)
    pair = np.flatnonzero(~exact)
    j, n, g_a, g_b = j_all[pair], n_all[pair], g_a[pair], g_b[pair]
    a, b = coarse[j], coarse[j + 1]  # fine indices of the ends
    w, s, _, reach = coarse_bounds
    while len(a):
        exact[pair[(b - a == 1) & ((g_a <= 0) != (g_b <= 0))]] = True
        split = (b - a > 1) & ~exact[pair]
        pair, j, n, a, b, g_a, g_b = (x[split] for x in (pair, j, n, a, b, g_a, g_b))
        middle = (a + b) // 2
        g_m = np.einsum("na,na->n", normal[middle], points[n]) - offset[middle]
        exact[pair[np.abs(g_m) <= NEAR_ROUNDING * bound_all[n]]] = True
        # both halves, [a, middle] and [middle, b], where they may hold a root
        pair, j, n = np.r_[pair, pair], np.r_[j, j], np.r_[n, n]
        a, b, g_a, g_b = np.r_[a, middle], np.r_[middle, b], np.r_[g_a, g_m], np.r_[g_m, g_b]
        slope = w[j] * (reach[j] + spread_all[n]) + s[j]
        low = 0.5 * (np.abs(g_a) + np.abs(g_b) - slope * (grid[b] - grid[a]))
        keep = (((g_a <= 0) != (g_b <= 0)) | (low <= bound_all[n])) & ~exact[pair]
        pair, j, n, a, b, g_a, g_b = (x[keep] for x in (pair, j, n, a, b, g_a, g_b))
    # the fine samples of the coarse intervals left
    for j, n_group in groups([j_all[exact]], [n_all[exact]]):
        first, last = int(coarse[j]), int(coarse[j + 1])
        block = points[n_group]
        g = normal[first : last + 1] @ block.T - offset[first : last + 1, None]  # (m + 1, n)
        negative = g <= 0
        lo, n = divmod(np.flatnonzero(negative[:-1] != negative[1:]), len(block))
        found["point"].append(n_group[n])
        found["lo"].append(lo + first)
        found["g_lo"].append(g[lo, n])
        found["g_hi"].append(g[lo + 1, n])
        # touches at the interior samples (those at the coarse samples were found above)
        touches(g[1:-1], np.arange(first + 1, last), n_group)
    floats = ("g_lo", "g_hi")
    return {
        name: np.concatenate(arrays) if arrays else np.zeros(0, dtype=float if name in floats else np.int64)
        for name, arrays in found.items()
    }
