r"""Epipolar curves sampled for drawing: real and fake pieces, broken at poles and edges.

``pushbroom.epipolar.epipolar_curve`` gives ``v2 = f(u2)`` at any ``u2`` (Eqs. 14-16) with
each point labelled real or fake (footnote 3: behind camera 1 or camera 2). A polyline of it
must break where the label changes (types (a)-(c) of ERRATA "Fake structures"), at a pole
(``z_k2 = 0``: ``v2`` runs to infinity, type (c)) and where the curve leaves the detector, and
must be dense where the curve is steep. :func:`sample_curve`:

1. samples ``u2`` uniformly (``samples_per_column``) over the panorama ``[-0.5, W - 0.5]``;
2. gives each sample a *state*: real / fake / undefined (parallel, non-finite), and inside or
   outside the band ``-0.5 - margin <= v2 <= H - 0.5 + margin``;
3. between neighbours of different state, bisects ``u2`` to ``boundary_u`` columns and
   inserts both ends, so each piece ends at its transition;
4. between neighbours of one state, inserts midpoints until ``|dv2| <= max_step_px``;
5. cuts the samples into maximal runs of one inside state: the pieces.

The drawing clips the pieces to the image (a piece ends just outside the detector, within
the margin, so clipping puts its end exactly on the edge).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pushbroom.epipolar import epipolar_curve

if TYPE_CHECKING:
    from pushbroom import PushbroomCamera


REAL, FAKE, UNDEFINED = 1, 2, 0


@dataclass(frozen=True)
class CurvePiece:
    """A maximal run of one kind: ``kind`` "real" or "fake", ``points (K, 2)`` ``(u2, v2)`` px."""

    kind: str
    points: np.ndarray


def _state(cam1, cam2, u1, v1, u2, low, high):
    curve = epipolar_curve(cam1, cam2, np.array([u1]), np.array([v1]), np.asarray(u2, dtype=np.float64))
    v2 = np.asarray(curve.v2)[0]
    fake = np.asarray(curve.fake)[0]
    parallel = np.asarray(curve.parallel)[0]
    finite = np.isfinite(v2)
    label = np.where(~finite | parallel, UNDEFINED, np.where(fake, FAKE, REAL))
    inside = finite & (v2 >= low) & (v2 <= high)
    return v2, label * 2 + inside  # state code: label and inside together


def sample_curve(
    cam1: PushbroomCamera,
    cam2: PushbroomCamera,
    u1: float,
    v1: float,
    *,
    samples_per_column: int = 2,
    max_step_px: float = 0.5,
    margin_px: float = 4.0,
    boundary_u: float = 1e-9,
    max_rounds: int = 40,
) -> list[CurvePiece]:
    """Pieces of the epipolar curve in image 2 of the image-1 point ``(u1, v1)``.

    Parameters
    ----------
    cam1, cam2 : PushbroomCamera
    u1, v1 : float
        The image-1 point, pixels.
    samples_per_column : int
        Initial uniform sampling of ``u2``.
    max_step_px : float
        Largest ``|v2|`` step between neighbours after refinement (steep parts, poles).
    margin_px : float
        Pieces continue this far beyond the detector (then the drawing clips them).
    boundary_u : float
        Columns: how closely a transition (label change, leaving the band) is located.

    Returns
    -------
    list of CurvePiece
        In order of ``u2``; only pieces inside the band, of kind "real" or "fake".
    """
    width, height = cam2.width, cam2.height
    low, high = -0.5 - margin_px, height - 0.5 + margin_px
    u = np.linspace(-0.5, width - 0.5, int(width * samples_per_column) + 1)
    v, state = _state(cam1, cam2, u1, v1, u, low, high)

    # 3. Transitions: bisect each change of state, insert both ends.
    change = np.nonzero(state[:-1] != state[1:])[0]
    if len(change):
        lo, hi = u[change].copy(), u[change + 1].copy()
        state_lo = state[change]
        for _ in range(200):
            if np.all(hi - lo <= boundary_u):
                break
            mid = 0.5 * (lo + hi)
            _, state_mid = _state(cam1, cam2, u1, v1, mid, low, high)
            same = state_mid == state_lo
            lo = np.where(same, mid, lo)
            hi = np.where(same, hi, mid)
        extra = np.concatenate([lo, hi])
        v_extra, state_extra = _state(cam1, cam2, u1, v1, extra, low, high)
        u = np.concatenate([u, extra])
        v = np.concatenate([v, v_extra])
        state = np.concatenate([state, state_extra])
        order = np.argsort(u, kind="stable")
        u, v, state = u[order], v[order], state[order]

    # 4. Refine steep stretches of one state.
    for _ in range(max_rounds):
        inside = (state % 2 == 1) & (state // 2 != UNDEFINED)
        steep = (state[:-1] == state[1:]) & inside[:-1] & (np.abs(np.diff(v)) > max_step_px) & (np.diff(u) > boundary_u)
        where = np.nonzero(steep)[0]
        if not len(where):
            break
        mid = 0.5 * (u[where] + u[where + 1])
        v_mid, state_mid = _state(cam1, cam2, u1, v1, mid, low, high)
        u = np.insert(u, where + 1, mid)
        v = np.insert(v, where + 1, v_mid)
        state = np.insert(state, where + 1, state_mid)

    # 5. Cut into runs of one drawable state.
    pieces = []
    start = 0
    for end in range(1, len(u) + 1):
        if end == len(u) or state[end] != state[start]:
            label, inside = divmod(int(state[start]), 2)
            if inside and label != UNDEFINED and end - start >= 2:
                kind = "real" if label == REAL else "fake"
                pieces.append(CurvePiece(kind, np.column_stack([u[start:end], v[start:end]])))
            start = end
    return pieces


#: A sign change of z_k2 is drawn as a pole only if |v2 - p_v| there exceeds this many heights.
POLE_V_FACTOR = 100.0


def poles(
    cam1: PushbroomCamera, cam2: PushbroomCamera, u1: float, v1: float, *, samples_per_column: int = 2
) -> np.ndarray:
    """``u2`` of the curve's poles (``z_k2`` changes sign, ``v2`` runs to infinity), columns.

    Where ``z_k2`` and ``y_k2`` vanish together (the ray meets view plane 2 at camera 2's
    centre, e.g. where a rig's second slit passes the first one's position) the curve stays
    finite through the sign change: that is a real/fake transition, not a pole, and is not
    returned.
    """
    u = np.linspace(-0.5, cam2.width - 0.5, int(cam2.width * samples_per_column) + 1)
    curve = epipolar_curve(cam1, cam2, np.array([u1]), np.array([v1]), u)
    depth2 = np.asarray(curve.depth2)[0]
    # At a pole depth2 crosses 0 continuously (at |A| = 0 it jumps through infinity instead).
    sign = np.sign(depth2)
    found = []
    for n in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
        lo, hi = u[n], u[n + 1]
        d_lo = depth2[n]
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            d_mid = np.asarray(epipolar_curve(cam1, cam2, np.array([u1]), np.array([v1]), np.array([mid])).depth2)[0, 0]
            if np.sign(d_mid) == np.sign(d_lo):
                lo, d_lo = mid, d_mid
            else:
                hi = mid
        near = epipolar_curve(cam1, cam2, np.array([u1]), np.array([v1]), np.array([lo, hi]))
        continuous = np.max(np.abs(near.depth2[0])) <= max(abs(depth2[n]), abs(depth2[n + 1]))
        diverges = np.min(np.abs(near.v2[0] - cam2.p_v)) > POLE_V_FACTOR * cam2.height
        if continuous and diverges:  # not a jump through infinity, nor a removable 0/0
            found.append(0.5 * (lo + hi))
    return np.array(found)
