r"""The paper's closed forms: ``|A|``, ``s_11 .. s_33`` (Appendix A) and ``e_11 .. e_23`` (Appendix B).

This module reproduces the paper's algebra term by term; the general solvers
(:func:`pushbroom.structure.structure_from_correspondence`, :func:`pushbroom.epipolar.epipolar_curve`)
are what the rest of the project uses, and ``tests/pushbroom/test_closed_form.py`` checks that the two agree.

Inputs, shared by every function
--------------------------------
pose1, pose2 : (..., 6) float
    The paper's pose ``(theta, phi, psi, tx, ty, tz)`` of camera 1 at the instant ``k1`` and of
    camera 2 at ``k2``: angles of ``R^t = Rx^t(theta) Ry^t(phi) Rz^t(psi)`` (Eq. 17, radians)
    and the camera centre ``t`` (world frame, metres).
v1 : (...) float, pixels
    The detector coordinate ``v_k1`` of the image-1 point; the formulas use
    ``v'_k1 = v_k1 - p_v1``.
f1, p_v1 : (...) float, pixels
    Camera 1's focal length (``> 0``) and image centre (Eq. 2).

All leading dimensions broadcast against each other (e.g. ``pose1 (N, 1, 6)``, ``pose2 (1, M, 6)``,
``v1 (N, 1)`` give ``(N, M)`` results). Nothing is divided by ``|A|`` except in
:func:`structure_closed_form`, :func:`epipolar_closed_form` and :func:`depths_closed_form`, which
return ``inf``/``NaN`` where ``|A| = 0`` (camera 1's ray parallel to view plane 2, ERRATA E2) or
``z_k2 = 0`` (the pole of the curve) instead of raising.

How the formulas are written
----------------------------
Each equation is a tuple of its printed terms, one string per printed line, in the printed order,
e.g. the first line of Eq. 25, ``-v'_k1 sin(theta_k1) cos(phi_k1) sin(phi_k2)``, is
``"- v st1 cp1 sp2"``. Tokens: ``v`` = ``v'_k1``, ``f`` = ``f1``; ``tx1 .. tz2`` = ``t_xk1 ..
t_zk2``; ``dtx, dty, dtz`` = ``Delta t_xk ..`` (``t_k2 - t_k1``); ``s``/``c`` + ``t``/``p``/``s``
+ ``1``/``2`` = ``sin``/``cos`` of ``theta``/``phi``/``psi`` at ``k1``/``k2`` (``cp2`` =
``cos phi_k2``); ``cdps``, ``sdps`` = ``cos``, ``sin`` of ``Delta psi_k = psi_k2 - psi_k1``.
:func:`evaluate_terms` evaluates such a tuple; a test injects single-term typos into copies of
these tuples and checks that each one is detected.

Eq. 21's ``Ã`` is read as the *adjugate* of ``A`` (ERRATA E1); Eqs. 22-34 are consistent with it.

>>> import numpy as np
>>> pose1 = np.array([0.1, 0.2, -0.1, 0.0, 0.0, 0.0])
>>> pose2 = np.array([-0.2, 0.6, 0.2, 1.0, 0.1, 0.3])
>>> p_w = structure_closed_form(pose1, pose2, v1=60.0, f1=100.0, p_v1=50.0)
>>> v2 = epipolar_closed_form(pose1, pose2, 60.0, 100.0, 50.0, f2=120.0, p_v2=50.0)
>>> depths = depths_closed_form(pose1, pose2, 60.0, 100.0, 50.0)
>>> from pushbroom.rotation import rotation
>>> p_k2 = rotation(*pose2[:3]) @ (p_w - pose2[3:])
>>> bool(np.isclose(v2, 120.0 * p_k2[1] / p_k2[2] + 50.0)), bool(np.isclose(depths.depth2, p_k2[2]))
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from .checks import as_array
from .rotation import rotation

# --- the printed terms -------------------------------------------------------------------

#: Eq. 25, ``|A|``.
DET_A = (
    "- v st1 cp1 sp2",
    "- f ct1 cp1 sp2",
    "+ v st1 sp1 cp2 cdps",
    "+ f ct1 sp1 cp2 cdps",
    "+ v ct1 cp2 sdps",
    "- f st1 cp2 sdps",
)

#: Eqs. 26-34: ``S_TERMS[(i, j)]`` is ``s_ij`` (1-based, as printed).
S_TERMS = MappingProxyType(
    {
        (1, 1): (  # Eq. 26
            "- v tx1 st1 cp1 sp2",
            "- f tx1 ct1 cp1 sp2",
            "+ v tx1 ct1 cp2 cs1 ss2",
            "- f tx1 st1 cp2 cs1 ss2",
            "+ v tx1 st1 sp1 cp2 ss1 ss2",
            "+ f tx1 ct1 sp1 cp2 ss1 ss2",
            "- v tx2 ct1 cp2 ss1 cs2",
            "+ f tx2 st1 cp2 ss1 cs2",
            "+ v tx2 st1 sp1 cp2 cs1 cs2",
            "+ f tx2 ct1 sp1 cp2 cs1 cs2",
        ),
        (1, 2): (  # Eq. 27
            "- v dty ct1 cp2 ss1 ss2",
            "+ f dty st1 cp2 ss1 ss2",
            "+ v dty st1 sp1 cp2 cs1 ss2",
            "+ f dty ct1 sp1 cp2 cs1 ss2",
        ),
        (1, 3): (  # Eq. 28
            "+ v dtz ct1 sp2 ss1",
            "- f dtz st1 sp2 ss1",
            "- v dtz st1 sp1 sp2 cs1",
            "- f dtz ct1 sp1 sp2 cs1",
        ),
        (2, 1): (  # Eq. 29
            "+ v dtx ct1 cp2 cs1 cs2",
            "- f dtx st1 cp2 cs1 cs2",
            "+ v dtx st1 sp1 cp2 ss1 cs2",
            "+ f dtx ct1 sp1 cp2 ss1 cs2",
        ),
        (2, 2): (  # Eq. 30
            "- v ty1 ct1 cp2 ss1 cs2",
            "+ f ty1 st1 cp2 ss1 cs2",
            "- v ty1 st1 cp1 sp2",
            "- f ty1 ct1 cp1 sp2",
            "+ v ty1 st1 sp1 cp2 cs1 cs2",
            "+ f ty1 ct1 sp1 cp2 cs1 cs2",
            "+ v ty2 ct1 cp2 cs1 ss2",
            "- f ty2 st1 cp2 cs1 ss2",
            "+ v ty2 st1 sp1 cp2 ss1 ss2",
            "+ f ty2 ct1 sp1 cp2 ss1 ss2",
        ),
        (2, 3): (  # Eq. 31
            "- v dtz ct1 sp2 cs1",
            "+ f dtz st1 sp2 cs1",
            "- v dtz st1 sp1 sp2 ss1",
            "- f dtz ct1 sp1 sp2 ss1",
        ),
        (3, 1): (  # Eq. 32
            "+ v dtx st1 cp1 cp2 cs2",
            "+ f dtx ct1 cp1 cp2 cs2",
        ),
        (3, 2): (  # Eq. 33
            "+ v dty st1 cp1 cp2 ss2",
            "+ f dty ct1 cp1 cp2 ss2",
        ),
        (3, 3): (  # Eq. 34
            "+ v tz1 st1 sp1 cp2 cdps",
            "+ f tz1 ct1 sp1 cp2 cdps",
            "+ v tz1 ct1 cp2 cs1 ss2",
            "- f tz1 st1 cp2 cs1 ss2",
            "- v tz1 ct1 cp2 ss1 cs2",
            "+ f tz1 st1 cp2 ss1 cs2",
            "- v tz2 st1 cp1 sp2",
            "- f tz2 ct1 cp1 sp2",
        ),
    }
)

#: Eqs. 38-43: ``E_TERMS[(i, j)]`` is ``e_ij`` (1-based, as printed).
E_TERMS = MappingProxyType(
    {
        (1, 1): (  # Eq. 38
            "+ v dtx st1 st2 cp1 cs2",
            "+ f dtx ct1 st2 cp1 cs2",
            "+ v dtx ct1 ct2 cp2 cs1",
            "- f dtx st1 ct2 cp2 cs1",
            "+ v dtx st1 ct2 sp1 cp2 ss1",
            "+ f dtx ct1 ct2 sp1 cp2 ss1",
            "- v dtx st1 ct2 cp1 sp2 ss2",
            "- f dtx ct1 ct2 cp1 sp2 ss2",
        ),
        (1, 2): (  # Eq. 39
            "+ v dty ct1 ct2 cp2 ss1",
            "- f dty st1 ct2 cp2 ss1",
            "- v dty st1 ct2 sp1 cp2 cs1",
            "- f dty ct1 ct2 sp1 cp2 cs1",
            "+ v dty st1 ct2 cp1 sp2 cs2",
            "+ f dty ct1 ct2 cp1 sp2 cs2",
            "+ v dty st1 st2 cp1 ss2",
            "+ f dty ct1 st2 cp1 ss2",
        ),
        (1, 3): (  # Eq. 40
            "+ v dtz ct1 st2 ss1 cs2",
            "- f dtz st1 st2 ss1 cs2",
            "- v dtz st1 st2 sp1 cs1 cs2",
            "- f dtz ct1 st2 sp1 cs1 cs2",
            "- v dtz st1 st2 sp1 ss1 ss2",
            "- f dtz ct1 st2 sp1 ss1 ss2",
            "- v dtz ct1 st2 cs1 ss2",
            "+ f dtz st1 st2 cs1 ss2",
            "- v dtz ct1 ct2 sp2 cdps",
            "+ f dtz st1 ct2 sp2 cdps",
            "+ v dtz st1 ct2 sp1 sp2 sdps",
            "+ f dtz ct1 ct2 sp1 sp2 sdps",
        ),
        (2, 1): (  # Eq. 41
            "+ v dtx st1 ct2 cp1 cs2",
            "+ f dtx ct1 ct2 cp1 cs2",
            "+ v dtx st1 st2 cp1 sp2 ss2",
            "+ f dtx ct1 st2 cp1 sp2 ss2",
            "- v dtx ct1 st2 cp2 cs1",
            "+ f dtx st1 st2 cp2 cs1",
            "- v dtx st1 st2 sp1 cp2 ss1",
            "- f dtx ct1 st2 sp1 cp2 ss1",
        ),
        (2, 2): (  # Eq. 42
            "+ v dty st1 ct2 cp1 ss2",
            "+ f dty ct1 ct2 cp1 ss2",
            "- v dty ct1 st2 cp2 ss1",
            "+ f dty st1 st2 cp2 ss1",
            "- v dty st1 st2 cp1 sp2 cs2",
            "- f dty ct1 st2 cp1 sp2 cs2",
            "+ v dty st1 st2 sp1 cp2 cs1",
            "+ f dty ct1 st2 sp1 cp2 cs1",
        ),
        (2, 3): (  # Eq. 43
            "- v dtz st1 ct2 sp1 cdps",
            "- f dtz ct1 ct2 sp1 cdps",
            "- v dtz ct1 ct2 sdps",
            "+ f dtz st1 ct2 sdps",
            "+ v dtz ct1 st2 sp2 cdps",
            "- f dtz st1 st2 sp2 cdps",
            "- v dtz st1 st2 sp1 sp2 sdps",
            "- f dtz ct1 st2 sp1 sp2 sdps",
        ),
    }
)

#: Every token a term may use (see the module docstring).
TOKENS = frozenset(
    ["v", "f", "tx1", "ty1", "tz1", "tx2", "ty2", "tz2", "dtx", "dty", "dtz", "cdps", "sdps"]
    + [f"{fn}{angle}{k}" for fn in "sc" for angle in "tps" for k in "12"]
)


# --- evaluation ----------------------------------------------------------------------------


def _parse(term: str) -> tuple[float, tuple[str, ...]]:
    """``"- v st1 cp1"`` -> ``(-1.0, ("v", "st1", "cp1"))``; raises ``ValueError`` on a bad term."""
    parts = term.split()
    if len(parts) < 2 or parts[0] not in "+-":
        raise ValueError(f"term: expected '<+|-> <factor> ...', got {term!r}")
    unknown = [p for p in parts[1:] if p not in TOKENS]
    if unknown:
        raise ValueError(f"term {term!r}: unknown factors {unknown}, expected tokens from {sorted(TOKENS)}")
    return (1.0 if parts[0] == "+" else -1.0), tuple(parts[1:])


def _check(pose1, pose2, v1, f1, p_v1) -> tuple[np.ndarray, ...]:
    pose1 = as_array(pose1, "pose1", "...,6")
    pose2 = as_array(pose2, "pose2", "...,6")
    v1, f1, p_v1 = as_array(v1, "v1"), as_array(f1, "f1"), as_array(p_v1, "p_v1")
    if np.any(f1 <= 0):
        raise ValueError(f"f1: expected a focal length > 0 (pixels), got min {float(np.min(f1))!r}")
    return pose1, pose2, v1, f1, p_v1


def factors(pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike) -> dict[str, np.ndarray]:
    """Every token of the printed terms, evaluated and broadcast to the common shape ``(...)``.

    Parameters are those of the module docstring. Returns a dict from token (``"v"``,
    ``"st1"``, ``"dtx"``, ...) to a ``(...)`` float64 array.
    """
    pose1, pose2, v1, f1, p_v1 = _check(pose1, pose2, v1, f1, p_v1)
    shape = np.broadcast_shapes(pose1.shape[:-1], pose2.shape[:-1], v1.shape, f1.shape, p_v1.shape)
    out = {"v": v1 - p_v1, "f": f1}  # v'_k1 = v_k1 - p_v1 (Eq. 14's notation)
    for k, pose in (("1", pose1), ("2", pose2)):
        for index, angle in enumerate("tps"):  # theta, phi, psi
            out[f"s{angle}{k}"] = np.sin(pose[..., index])
            out[f"c{angle}{k}"] = np.cos(pose[..., index])
        for index, axis in enumerate("xyz"):
            out[f"t{axis}{k}"] = pose[..., 3 + index]
    for axis in "xyz":
        out[f"dt{axis}"] = out[f"t{axis}2"] - out[f"t{axis}1"]  # Delta t = t_k2 - t_k1
    delta_psi = pose2[..., 2] - pose1[..., 2]
    out["cdps"], out["sdps"] = np.cos(delta_psi), np.sin(delta_psi)
    return {name: np.broadcast_to(value, shape) for name, value in out.items()}


def evaluate_terms(terms: tuple[str, ...], values: dict[str, np.ndarray]) -> np.ndarray:
    """Sum of printed ``terms`` (strings, see the module docstring) over ``values`` from :func:`factors`.

    Returns a ``(...)`` float64 array.
    """
    total = None
    for term in terms:
        sign, names = _parse(term)
        product = sign * values[names[0]]
        for name in names[1:]:
            product = product * values[name]
        total = product if total is None else total + product
    if total is None:
        raise ValueError("terms: expected at least one term, got none")
    return total


# --- Appendix A: structure ------------------------------------------------------------------


def determinant_A(pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike) -> np.ndarray:
    """``|A|`` of Eq. 25, ``A = (i_k1, i_k2, r_k1)^t`` (Eq. 12): ``(...)``, pixels.

    Parameters are those of the module docstring. ``|A|`` is ``det A`` with ``r_k1`` of Eq. 8
    unnormalised (units of pixels); it depends neither on ``theta_k2`` nor on the translations.
    """
    return evaluate_terms(DET_A, factors(pose1, pose2, v1, f1, p_v1))


def structure_terms(pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike) -> np.ndarray:
    """``s_11 .. s_33`` of Eqs. 26-34 as ``(..., 3, 3)``: ``s[..., i, j] = s_{i+1, j+1}``.

    Parameters are those of the module docstring. Units: pixels x metres. Row ``i`` sums to
    ``|A| x_w``, ``|A| y_w``, ``|A| z_w`` (Eqs. 22-24, world frame); column ``j`` is the part
    that comes from translation component ``j`` (x, y, z) alone.
    """
    values = factors(pose1, pose2, v1, f1, p_v1)
    rows = [np.stack([evaluate_terms(S_TERMS[(i, j)], values) for j in (1, 2, 3)], axis=-1) for i in (1, 2, 3)]
    return np.stack(rows, axis=-2)


def structure_closed_form(
    pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike
) -> np.ndarray:
    """The point ``p_w`` of Eqs. 22-24, ``|A| p_w = (sum_j s_1j, sum_j s_2j, sum_j s_3j)``.

    Parameters are those of the module docstring. Returns ``(..., 3)``, world frame, metres:
    the intersection of view planes ``k1`` and ``k2`` (Eq. 9) with camera 1's detector plane
    (Eq. 10, first half), i.e. Eq. 11. ``inf``/``NaN`` where ``|A| = 0``.
    """
    values = factors(pose1, pose2, v1, f1, p_v1)
    det = evaluate_terms(DET_A, values)
    sums = np.stack([sum(evaluate_terms(S_TERMS[(i, j)], values) for j in (1, 2, 3)) for i in (1, 2, 3)], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sums / det[..., None]


# --- Appendix B: epipolar curve ----------------------------------------------------------


def epipolar_terms(pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike) -> np.ndarray:
    """``e_11 .. e_23`` of Eqs. 38-43 as ``(..., 2, 3)``: ``e[..., i, j] = e_{i+1, j+1}``.

    Parameters are those of the module docstring. Units: pixels x metres. Row 0 sums to
    ``|A| y_k2`` (Eq. 36), row 1 to ``|A| z_k2`` (Eq. 37): camera-2 coordinates at ``k2`` of the
    point of Eq. 11; column ``j`` is the part from ``Delta t`` component ``j`` alone.
    """
    values = factors(pose1, pose2, v1, f1, p_v1)
    rows = [np.stack([evaluate_terms(E_TERMS[(i, j)], values) for j in (1, 2, 3)], axis=-1) for i in (1, 2)]
    return np.stack(rows, axis=-2)


def epipolar_closed_form(
    pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike, f2: ArrayLike, p_v2: ArrayLike
) -> np.ndarray:
    """``v_k2`` of the epipolar curve, Eq. 35: ``v'_k2 = f2 (e11 + e12 + e13) / (e21 + e22 + e23)``.

    Parameters
    ----------
    pose1, pose2, v1, f1, p_v1
        As in the module docstring; ``pose2`` is camera 2's pose at the column ``u2``.
    f2, p_v2 : (...) float, pixels
        Camera 2's focal length (``> 0``) and image centre.

    Returns
    -------
    v2 : (...) float64, pixels
        ``v'_k2 + p_v2``: the image-2 row at which camera 1's view ray through ``v1`` crosses
        view plane ``k2``. ``|A|`` cancels, so this alone cannot tell real from fake structure
        (use :func:`depths_closed_form`); ``inf``/``NaN`` at the pole ``z_k2 = 0``.
    """
    f2, p_v2 = as_array(f2, "f2"), as_array(p_v2, "p_v2")
    if np.any(f2 <= 0):
        raise ValueError(f"f2: expected a focal length > 0 (pixels), got min {float(np.min(f2))!r}")
    e = epipolar_terms(pose1, pose2, v1, f1, p_v1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return f2 * e[..., 0, :].sum(axis=-1) / e[..., 1, :].sum(axis=-1) + p_v2


# --- ERRATA: degeneracy and the real/fake criterion ----------------------------------------


def ray_determinant(pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike) -> np.ndarray:
    """``f1 (i_k2 . d1)`` with ``d1 = k_k1 + (v'_k1 / f1) j_k1`` (ERRATA E2): ``(...)``, pixels.

    Parameters are those of the module docstring. Equals ``|A|`` of Eq. 25 identically, so
    ``|A| = 0`` exactly when camera 1's view ray ``t_k1 + lambda d1`` is parallel to view
    plane ``k2``. Computed from :func:`pushbroom.rotation` (Eqs. 17-20), not from Eq. 25.
    """
    pose1, pose2, v1, f1, p_v1 = _check(pose1, pose2, v1, f1, p_v1)
    cam1_from_world = rotation(pose1[..., 0], pose1[..., 1], pose1[..., 2])
    cam2_from_world = rotation(pose2[..., 0], pose2[..., 1], pose2[..., 2])
    d1 = cam1_from_world[..., 2, :] + ((v1 - p_v1) / f1)[..., None] * cam1_from_world[..., 1, :]
    return f1 * np.sum(cam2_from_world[..., 0, :] * d1, axis=-1)


@dataclass(frozen=True)
class ClosedFormDepths:
    """Depths of the point of Eq. 11 in both cameras, and the fake-structure flags (footnote 3).

    All arrays ``(...)``. ``depth1 = z_k1`` (camera 1's ray parameter), ``depth2 = z_k2``, metres;
    ``det_A = |A|`` (Eq. 25, pixels). ``behind1 = depth1 <= 0``, ``behind2 = depth2 <= 0``,
    ``fake = behind1 | behind2``, ``parallel = |A| == 0`` (depths ``inf``/``NaN`` there; the flags
    are then False).
    """

    depth1: np.ndarray
    depth2: np.ndarray
    det_A: np.ndarray
    behind1: np.ndarray
    behind2: np.ndarray
    fake: np.ndarray
    parallel: np.ndarray


def depths_closed_form(
    pose1: ArrayLike, pose2: ArrayLike, v1: ArrayLike, f1: ArrayLike, p_v1: ArrayLike
) -> ClosedFormDepths:
    """ERRATA's real/fake criterion: ``z_k1 = f1 i_k2 . (t_k2 - t_k1) / |A|``, ``z_k2 = (e21 + e22 + e23) / |A|``.

    Parameters are those of the module docstring. ``i_k2`` is Eq. 18 at ``k2``, ``|A|`` is Eq. 25,
    ``e_2j`` are Eqs. 41-43 (Eq. 37: ``|A| z_k2 = e21 + e22 + e23``). The point is real when
    both depths are positive, i.e. ``sign |A| = sign(i_k2 . Delta t) = sign(e21 + e22 + e23)``.

    Returns
    -------
    ClosedFormDepths
    """
    values = factors(pose1, pose2, v1, f1, p_v1)
    det = evaluate_terms(DET_A, values)
    # i_k2 = (cos phi cos psi, cos phi sin psi, -sin phi) at k2 (Eq. 18)
    i2_dot_dt = (
        values["cp2"] * values["cs2"] * values["dtx"]
        + values["cp2"] * values["ss2"] * values["dty"]
        - values["sp2"] * values["dtz"]
    )
    z_k2_times_det = sum(evaluate_terms(E_TERMS[(2, j)], values) for j in (1, 2, 3))
    parallel = det == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        depth1 = values["f"] * i2_dot_dt / det
        depth2 = z_k2_times_det / det
    behind1 = ~parallel & (depth1 <= 0)
    behind2 = ~parallel & (depth2 <= 0)
    return ClosedFormDepths(depth1, depth2, det, behind1, behind2, behind1 | behind2, parallel)


__all__ = [
    "DET_A",
    "E_TERMS",
    "S_TERMS",
    "ClosedFormDepths",
    "depths_closed_form",
    "determinant_A",
    "epipolar_closed_form",
    "epipolar_terms",
    "evaluate_terms",
    "factors",
    "ray_determinant",
    "structure_closed_form",
    "structure_terms",
]
