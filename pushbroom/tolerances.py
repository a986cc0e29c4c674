"""Numerical tolerances of the geometry, in one place.

Each field says what it bounds and in which unit. Tests and the validator read these
instead of writing literals of their own.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    #: Width, in columns, to which ``project`` refines each root of i(u).(p - t(u)) = 0.
    root_u: float = 1e-9
    #: Bound on ``|x_k| / |p_k|`` at every root ``project`` returns: how far (radians, the sine
    #: of the angle seen from the camera centre) a returned observation may be off its view
    #: plane (Eq. 6). The secant polish leaves rounding level (~1e-16); this allows a root that
    #: stopped at ``root_u`` columns on a camera turning up to ~0.1 rad per column.
    view_plane_residual: float = 1e-9
    #: Maximum safeguarded iterations per root (bisection alone needs ~32 from 1 column).
    root_max_iterations: int = 200
    #: Condition number of the row-normalised A of Eq. 11 above which a configuration is
    #: flagged degenerate (rank A < 3 to working precision, ERRATA E2).
    max_condition: float = 1e8
    #: |i_k2 . d1| / |d1| (cosine of the angle between camera 1's ray and view plane 2's normal)
    #: below which the ray counts as parallel to view plane 2 (ERRATA E2).
    parallel: float = 1e-12
    #: Pixels: width of the search window, either side, for the perpendicular distance of an
    #: image-2 point from its epipolar curve, beyond the |v residual| itself.
    curve_search_px: float = 3.0


TOL = Tolerances()
