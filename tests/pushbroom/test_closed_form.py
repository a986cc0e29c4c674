"""The paper's closed forms (Appendix A/B, ERRATA) against independent computations.

Three references, none of which uses the printed formulas:

- an independent NumPy solve of Eq. 11 (``rotation`` of Eq. 17, ``A p = b``, the adjugate of
  ``A`` from cross products) and its split by translation component, per printed block;
- the lead's general solvers, ``structure_from_correspondence`` and ``epipolar_curve``;
- exact correspondences built forwards: a point on camera 1's ray, camera 2's view plane moved
  through it, and its true projection.

Agreement is ERRATA's measure ``|closed - truth| / max(|truth|, 1e-6 scale)`` <= 1e-9, where
``scale`` is the size of what rounds (``f1 |d1|`` for ``|A|``, times ``|t|`` for ``s_ij``, ``e_ij``;
the scene's size over the normalised ``|det A|`` for points and depths; for v2 the point's
rounding carried through ``v2 = f2 y_k2 / z_k2 + p_v2``, ``f2 scale_p (|y_k2| + |z_k2|) / z_k2^2 +
p_v2``), on configurations whose ``A`` is not near-singular (normalised ``|det A| > 1e-3``) and,
for the curve, away from its pole (``|z_k2| > 1e-3`` of the scene's size).

The floor matters only where the truth is near 0. For v2 that is where ``f2 y_k2 / z_k2`` cancels
``p_v2``: there the terms are hundreds of pixels, and ``y_k2``, ``z_k2`` carry the point's
rounding (``eps scale_p`` each) through the division, so the floor must be that size, not
``f2 + p_v2`` (which asked a v2 of -0.0008 px for 1e-15 of its terms, a few ulps: hypothesis
found such cases, e.g. seed 725 with intrinsics 0.16, 0.16, 0.16, 0.16 at 1.2e-9).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pushbroom import PushbroomCamera, closed_form, epipolar_curve, rotation, structure_from_correspondence
from pushbroom.closed_form import (
    DET_A,
    E_TERMS,
    S_TERMS,
    depths_closed_form,
    determinant_A,
    epipolar_closed_form,
    epipolar_terms,
    evaluate_terms,
    factors,
    ray_determinant,
    structure_closed_form,
    structure_terms,
)

RTOL = 1e-9  # ERRATA's agreement level, relative
FLOOR = 1e-6  # ERRATA's floor: relative errors are taken against max(|truth|, FLOOR * scale)
#: The general solver's ``det_A`` is ``np.linalg.det``: LU with partial pivoting, whose backward
#: error is ``gamma_3`` (~3 eps) in every entry of A, so ``|d det| <= 3 eps sum_ij |a_ij C_ij|
#: <= 9 eps norms`` (Higham, *Accuracy and Stability of Numerical Algorithms*, ch. 9 and 14),
#: where ERRATA's floor allows ``FLOOR * RTOL * norms``, 4.5 eps norms. Its scale is the norms
#: times this: seed 16404 with intrinsics 0 (a near-singular A, |det| = 1.14e-6 norms) gave
#: 5.3 eps norms and failed at 1.11e-9; 2000 seeded batches give at most 3.3 eps norms where
#: the floor binds (normalised |det A| < 1e-4).
LU_DET_SCALE = 3.0
MIN_HADAMARD = 1e-3  # |det A| / (|a1| |a2| |a3|) below this, A counts as near-singular here
MIN_DEPTH = 1e-3  # |z_k2| / scene size below this, the curve counts as at its pole here
B = 64  # configurations per hypothesis example

UNIT = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


def rel_err(value, truth, scale):
    """ERRATA's measure, elementwise: |value - truth| / max(|truth|, FLOOR * scale)."""
    value, truth = np.asarray(value, float), np.asarray(truth, float)
    floor = np.maximum(FLOOR * np.asarray(scale, float), 1e-300)
    return np.abs(value - truth) / np.maximum(np.abs(truth), floor)


def configs(unit):
    """Map ``(B, 17)`` numbers in [-1, 1] to poses, v1 and intrinsics (the paper's ranges).

    The numbers are rounded to a 1e-9 grid first: hypothesis likes values such as 1e-172,
    whose products underflow, and a translation of 1e-171 m is not a scene.
    """
    unit = np.round(np.asarray(unit, float), 9)
    pose1 = np.concatenate([np.pi * unit[:, 0:3], 10.0 * unit[:, 3:6]], axis=1)
    pose2 = np.concatenate([np.pi * unit[:, 6:9], 10.0 * unit[:, 9:12]], axis=1)
    f1 = 50.0 + 475.0 * (unit[:, 13] + 1.0)
    p_v1 = 100.0 * (unit[:, 14] + 1.0)
    v1 = p_v1 + 400.0 * unit[:, 12]
    f2 = 50.0 + 475.0 * (unit[:, 15] + 1.0)
    p_v2 = 100.0 * (unit[:, 16] + 1.0)
    return dict(pose1=pose1, pose2=pose2, v1=v1, f1=f1, p_v1=p_v1, f2=f2, p_v2=p_v2)


def args(c):
    return c["pose1"], c["pose2"], c["v1"], c["f1"], c["p_v1"]


def reference(pose1, pose2, v1, f1, p_v1, f2=None, p_v2=None):
    """Independent Eq. 11: rows of A, |A|, adjugate, p_w, camera-2 coordinates and the splits."""
    cam1 = rotation(pose1[..., 0], pose1[..., 1], pose1[..., 2])
    cam2 = rotation(pose2[..., 0], pose2[..., 1], pose2[..., 2])
    t1, t2 = pose1[..., 3:], pose2[..., 3:]
    i1, j1, k1 = cam1[..., 0, :], cam1[..., 1, :], cam1[..., 2, :]
    i2, j2, k2 = cam2[..., 0, :], cam2[..., 1, :], cam2[..., 2, :]
    vp = np.asarray(v1 - p_v1)[..., None]
    f1 = np.asarray(f1)[..., None]
    r1 = vp * k1 - f1 * j1  # Eq. 8
    i1, i2, r1, t1, t2 = np.broadcast_arrays(i1, i2, r1, t1, t2)
    rows = np.stack([i1, i2, r1], axis=-2)
    det = np.einsum("...a,...a->...", i1, np.cross(i2, r1))
    # adjugate: columns are cross products of the rows (A adj(A) = |A| I)
    adj = np.stack([np.cross(i2, r1), np.cross(r1, i1), np.cross(i1, i2)], axis=-1)
    # b split by translation component j: b^(j) = (i1_j t1_j, i2_j t2_j, r1_j t1_j)
    b_parts = np.stack([i1 * t1, i2 * t2, r1 * t1], axis=-2)  # (..., 3 rows of b, 3 components j)
    s = np.einsum("...ab,...bj->...aj", adj, b_parts)  # |A| p_w split by j: the printed s_ij
    det_p = s.sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p = det_p / det[..., None]
    # |A| (y_k2, z_k2) split by j: rows j2, k2 of (|A| p_w - |A| t2), component by component
    det_rel = s - det[..., None, None] * np.eye(3) * t2[..., None, :]
    e = np.stack([np.einsum("...a,...aj->...j", j2, det_rel), np.einsum("...a,...aj->...j", k2, det_rel)], axis=-2)
    y2, z2 = np.einsum("...a,...a->...", j2, p - t2), np.einsum("...a,...a->...", k2, p - t2)
    z1 = np.einsum("...a,...a->...", k1, p - t1)
    norms = np.linalg.norm(rows, axis=-1).prod(axis=-1)
    size = np.maximum.reduce([np.linalg.norm(t1, axis=-1), np.linalg.norm(t2, axis=-1), np.linalg.norm(p, axis=-1)])
    out = dict(
        det=det,
        s=s,
        e=e,
        p=p,
        y2=y2,
        z1=z1,
        z2=z2,
        hadamard=np.abs(det) / norms,
        scale_det=norms,
        size=size,
        i2_dot_dt=np.einsum("...a,...a->...", i2, t2 - t1),
    )
    # A point's rounding scale: the scene's size times the conditioning of A (1 / hadamard).
    with np.errstate(divide="ignore"):
        out["scale_p"] = size / out["hadamard"]
    out["well"] = (out["hadamard"] > MIN_HADAMARD) & (size > 1e-3)
    out["off_pole"] = out["well"] & (np.abs(z2) > MIN_DEPTH * size)
    if f2 is not None:
        out["v2"] = f2 * y2 / z2 + p_v2
        # v2's rounding scale: the point's (scale_p in y_k2 and z_k2) through f2 y_k2 / z_k2, plus p_v2.
        with np.errstate(divide="ignore", invalid="ignore"):
            out["scale_v2"] = f2 * out["scale_p"] * (np.abs(y2) + np.abs(z2)) / z2**2 + p_v2
    return out


def seeded(seed, n):
    return configs(np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 17)))


def cameras(c, f1=None, p_v1=None, f2=None, p_v2=None):
    """Two cameras whose column ``n`` is pose ``n`` of the batch (one extra pose so every u is exact)."""

    def camera(poses, f, p_v):
        poses = np.vstack([poses, poses[-1:] + 1.0])  # a final sample only to bracket u = n - 1
        return PushbroomCamera.from_poses(poses, f=f, p_v=p_v, height=400)

    return camera(c["pose1"], f1, p_v1), camera(c["pose2"], f2, p_v2)


# --- Eq. 25 and ERRATA E2 ------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(arrays(np.float64, (B, 17), elements=UNIT))
def test_determinant_is_det_A_and_f1_i2_dot_d1(unit):
    c = configs(unit)
    ref = reference(*args(c))
    scale = ref["scale_det"]
    assert np.max(rel_err(determinant_A(*args(c)), ref["det"], scale)) <= RTOL
    assert np.max(rel_err(ray_determinant(*args(c)), ref["det"], scale)) <= RTOL


# --- Eqs. 26-34 and 38-43, block by block --------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(arrays(np.float64, (B, 17), elements=UNIT))
def test_each_printed_block_matches_its_translation_component(unit):
    c = configs(unit)
    ref = reference(*args(c))
    scale = (
        ref["scale_det"]
        * np.maximum(np.linalg.norm(c["pose1"][:, 3:], axis=1), np.linalg.norm(c["pose2"][:, 3:], axis=1))
    )[:, None, None]
    assert np.max(rel_err(structure_terms(*args(c)), ref["s"], scale)) <= RTOL
    assert np.max(rel_err(epipolar_terms(*args(c)), ref["e"], scale)) <= RTOL


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (B, 17), elements=UNIT))
def test_structure_against_independent_solve(unit):
    c = configs(unit)
    ref = reference(*args(c))
    assume(np.any(ref["well"]))
    p = structure_closed_form(*args(c))
    well = ref["well"]
    assert np.max(rel_err(p[well], ref["p"][well], ref["scale_p"][well, None])) <= RTOL


# --- against the lead's general solvers ------------------------------------------------------


def focal_and_centres(unit: np.ndarray) -> tuple[float, float, float, float]:
    """``f1, p_v1, f2, p_v2`` (pixels) from four numbers in [0, 1]: f in 300..550, p_v in 200..300."""
    return 300 + 250 * unit[0], 200 + 100 * unit[1], 300 + 250 * unit[2], 200 + 100 * unit[3]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), intrinsics=arrays(np.float64, 4, elements=UNIT))
@example(seed=16404, intrinsics=np.zeros(4))  # np.linalg.det 5.3 eps norms off a near-singular A
def test_structure_against_general_solver(seed, intrinsics):
    n = 500
    c = seeded(seed, n)
    f1, p_v1, f2, p_v2 = focal_and_centres(intrinsics)
    cam1, cam2 = cameras(c, f1, p_v1, f2, p_v2)
    u = np.arange(n, dtype=float)
    v2 = np.random.default_rng(seed + 1).uniform(0, 400, n)  # any v2: Eq. 11 does not use it
    general = structure_from_correspondence(cam1, cam2, u, c["v1"], u, v2)
    ref = reference(c["pose1"], c["pose2"], c["v1"], f1, p_v1)
    well = ref["well"]
    assert np.count_nonzero(well) >= 0.9 * n  # generic poses: almost none near-singular
    assert not np.any(general.degenerate[well])
    closed = structure_closed_form(c["pose1"], c["pose2"], c["v1"], f1, p_v1)
    assert np.max(rel_err(closed[well], general.points[well], ref["scale_p"][well, None])) <= RTOL
    det = determinant_A(c["pose1"], c["pose2"], c["v1"], f1, p_v1)
    assert np.max(rel_err(det, general.det_A, LU_DET_SCALE * ref["scale_det"])) <= RTOL  # LU's rounding
    assert np.max(rel_err(det, ref["det"], ref["scale_det"])) <= RTOL  # the independent triple product: ERRATA's
    depths = depths_closed_form(c["pose1"], c["pose2"], c["v1"], f1, p_v1)
    assert np.max(rel_err(depths.depth1[well], general.depth1[well], ref["scale_p"][well])) <= RTOL
    assert np.max(rel_err(depths.depth2[well], general.depth2[well], ref["scale_p"][well])) <= RTOL


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), intrinsics=arrays(np.float64, 4, elements=UNIT))
@example(seed=725, intrinsics=np.full(4, 0.16))  # a v2 of -0.0008 px from terms of 216 px (module docstring)
def test_curve_and_depths_against_epipolar_curve(seed, intrinsics):
    """N x M curves at once: pose1 (N, 1, 6) against pose2 (1, M, 6) also tests broadcasting."""
    n = 80
    c = seeded(seed, n)
    f1, p_v1, f2, p_v2 = focal_and_centres(intrinsics)
    cam1, cam2 = cameras(c, f1, p_v1, f2, p_v2)
    u = np.arange(n, dtype=float)
    general = epipolar_curve(cam1, cam2, u, c["v1"], u)  # (N, M)
    pose1, pose2, v1 = c["pose1"][:, None, :], c["pose2"][None, :, :], c["v1"][:, None]
    ref = reference(pose1, pose2, v1, f1, p_v1, f2, p_v2)
    well, off_pole = ref["well"], ref["off_pole"]
    assert np.count_nonzero(off_pole) >= 0.8 * n * n
    v2 = epipolar_closed_form(pose1, pose2, v1, f1, p_v1, f2, p_v2)
    assert v2.shape == (n, n)
    scale_v2 = ref["scale_v2"][off_pole]
    assert np.max(rel_err(v2[off_pole], general.v2[off_pole], scale_v2)) <= RTOL
    assert np.max(rel_err(v2[off_pole], ref["v2"][off_pole], scale_v2)) <= RTOL

    depths = depths_closed_form(pose1, pose2, v1, f1, p_v1)
    size, scale_p = ref["size"], ref["scale_p"]
    assert np.max(rel_err(depths.depth1[well], general.depth1[well], scale_p[well])) <= RTOL
    assert np.max(rel_err(depths.depth2[well], general.depth2[well], scale_p[well])) <= RTOL
    # The flags agree wherever the sign is not decided by rounding (depth far from 0).
    clear = well & (np.abs(ref["z1"]) > MIN_DEPTH * size) & (np.abs(ref["z2"]) > MIN_DEPTH * size)
    for name in ("behind1", "behind2", "fake"):
        assert np.array_equal(getattr(depths, name)[clear], getattr(general, name)[clear]), name
    # ... and both kinds occur, so the comparison could fail.
    assert 0 < np.count_nonzero(depths.fake[clear]) < np.count_nonzero(clear)
    assert np.any(depths.behind1[clear] & ~depths.behind2[clear])
    assert np.any(depths.behind2[clear] & ~depths.behind1[clear])
    # ERRATA: real iff sign |A| = sign(i_k2 . Dt) = sign(e21 + e22 + e23).
    e2 = epipolar_terms(pose1, pose2, v1, f1, p_v1)[..., 1, :].sum(axis=-1)
    same = (np.sign(depths.det_A) == np.sign(ref["i2_dot_dt"])) & (np.sign(depths.det_A) == np.sign(e2))
    assert np.array_equal(same[clear], ~depths.fake[clear])


# --- exact correspondences, built forwards -------------------------------------------------


def exact_correspondences(seed, n):
    """Points on camera 1's ray at depth > 0, camera 2 moved so its view plane contains them."""
    rng = np.random.default_rng(seed)
    c = seeded(seed, n)
    cam1 = rotation(*c["pose1"][:, :3].T)
    cam2 = rotation(*c["pose2"][:, :3].T)
    d1 = cam1[:, 2] + ((c["v1"] - c["p_v1"]) / c["f1"])[:, None] * cam1[:, 1]
    depth1 = rng.uniform(0.5, 20.0, n)
    point = c["pose1"][:, 3:] + depth1[:, None] * d1
    i2 = cam2[:, 0]
    t2 = c["pose2"][:, 3:] + np.sum(i2 * (point - c["pose2"][:, 3:]), axis=1)[:, None] * i2  # i2.(p - t2) = 0
    c["pose2"] = np.concatenate([c["pose2"][:, :3], t2], axis=1)
    p_k2 = np.einsum("nab,nb->na", cam2, point - t2)
    v2 = c["f2"] * p_k2[:, 1] / p_k2[:, 2] + c["p_v2"]
    return c, point, depth1, p_k2[:, 2], v2


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_exact_correspondence_satisfies_all_four_constraints(seed):
    n = 500
    c, point, depth1, depth2, v2 = exact_correspondences(seed, n)
    ref = reference(*args(c), c["f2"], c["p_v2"])
    keep = ref["off_pole"]
    assert np.count_nonzero(keep) >= 0.8 * n
    size, scale_p = ref["size"][keep], ref["scale_p"][keep]
    p = structure_closed_form(*args(c))
    assert np.max(rel_err(p[keep], point[keep], scale_p[:, None])) <= RTOL
    # Eqs. 6 and 7 for both cameras, with the true v2 in r_k2: distances in metres.
    for pose, v, f, p_v in ((c["pose1"], c["v1"], c["f1"], c["p_v1"]), (c["pose2"], v2, c["f2"], c["p_v2"])):
        cam = rotation(*pose[:, :3].T)
        r = (v - p_v)[:, None] * cam[:, 2] - f[:, None] * cam[:, 1]  # Eq. 8
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        for normal in (cam[:, 0], r):  # Eq. 6 (i), Eq. 7 (r)
            residual = np.sum(normal * (p - pose[:, 3:]), axis=1)
            assert np.max(np.abs(residual[keep]) / size) <= RTOL
    assert (
        np.max(rel_err(epipolar_closed_form(*args(c), c["f2"], c["p_v2"])[keep], v2[keep], ref["scale_v2"][keep]))
        <= RTOL
    )
    depths = depths_closed_form(*args(c))
    assert np.max(rel_err(depths.depth1[keep], depth1[keep], scale_p)) <= RTOL
    assert np.max(rel_err(depths.depth2[keep], depth2[keep], scale_p)) <= RTOL
    assert not np.any(depths.behind1[keep])  # built in front of camera 1
    assert np.array_equal(depths.behind2[keep], depth2[keep] <= 0)


def test_degenerate_when_ray_parallel_to_view_plane_2():
    """ERRATA E2: |A| = 0 exactly when d1 lies in view plane 2, whatever theta_k2 and t."""
    rng = np.random.default_rng(7)
    n = 200
    c = seeded(11, n)
    cam1 = rotation(*c["pose1"][:, :3].T)
    d1 = cam1[:, 2] + ((c["v1"] - c["p_v1"]) / c["f1"])[:, None] * cam1[:, 1]
    # Choose camera 2's phi, psi so that i_k2 is perpendicular to d1 (theta_k2 is free).
    other = np.cross(d1, rng.normal(size=(n, 3)))
    i2 = other / np.linalg.norm(other, axis=1, keepdims=True)
    phi2 = -np.arcsin(i2[:, 2])
    psi2 = np.arctan2(i2[:, 1], i2[:, 0])
    c["pose2"][:, 1], c["pose2"][:, 2] = phi2, psi2
    det = determinant_A(*args(c))
    assert np.max(np.abs(det) / c["f1"]) < 1e-12
    # Moving off the degenerate set gives |A| of the size f1 i_k2 . d1 predicts.
    c["pose2"][:, 1] += 0.1
    assert np.max(rel_err(determinant_A(*args(c)), ray_determinant(*args(c)), c["f1"])) <= RTOL
    assert np.min(np.abs(determinant_A(*args(c))) / c["f1"]) > 1e-6


# --- the tests can fail: injected single-term typos ----------------------------------------


def _swap_index(token):
    return token[:-1] + {"1": "2", "2": "1"}[token[-1]]


def typos(terms):
    """Every single-term typo of a printed equation: (description, mutated terms)."""
    out = []
    for n, term in enumerate(terms):
        sign, *names = term.split()

        def with_term(new, n=n):
            return terms[:n] + ((new,) if new else ()) + terms[n + 1 :]

        out.append((f"term {n}: sign flipped", with_term(" ".join([{"+": "-", "-": "+"}[sign], *names]))))
        out.append((f"term {n}: deleted", with_term(None)))
        for m, name in enumerate(names):
            variants = []
            if name in ("v", "f"):
                variants.append({"v": "f", "f": "v"}[name])  # v' <-> f1
            elif name[0] in "sc" and name[-1] in "12":
                variants.append({"s": "c", "c": "s"}[name[0]] + name[1:])  # sin <-> cos
                variants.append(_swap_index(name))  # k1 <-> k2
                variants += [name[0] + a + name[2] for a in "tps" if a != name[1]]  # theta/phi/psi
            elif name in ("cdps", "sdps"):
                variants.append({"c": "s", "s": "c"}[name[0]] + "dps")
            elif name.startswith("dt"):
                variants += [f"dt{a}" for a in "xyz" if a != name[2]] + [f"t{name[2]}1", f"t{name[2]}2"]
            else:  # t_xk1 ...
                variants.append(_swap_index(name))
                variants += [f"t{a}{name[2]}" for a in "xyz" if a != name[1]]
            for variant in variants:
                changed = names[:m] + [variant] + names[m + 1 :]
                out.append((f"term {n}: {name} -> {variant}", with_term(" ".join([sign, *changed]))))
    return out


EQUATIONS = {"Eq. 25 |A|": (DET_A, None)}
EQUATIONS.update(
    {
        f"Eq. {26 + 3 * (i - 1) + (j - 1)} s_{i}{j}": (S_TERMS[(i, j)], ("s", i - 1, j - 1))
        for i in (1, 2, 3)
        for j in (1, 2, 3)
    }
)
EQUATIONS.update(
    {
        f"Eq. {38 + 3 * (i - 1) + (j - 1)} e_{i}{j}": (E_TERMS[(i, j)], ("e", i - 1, j - 1))
        for i in (1, 2)
        for j in (1, 2, 3)
    }
)


@pytest.fixture(scope="module")
def generic():
    c = seeded(2024, 300)
    return c, factors(*args(c)), reference(*args(c))


@pytest.mark.parametrize("label", list(EQUATIONS))
def test_every_single_term_typo_is_detected(label, generic):
    c, values, ref = generic
    terms, where = EQUATIONS[label]
    truth = ref["det"] if where is None else ref[where[0]][:, where[1], where[2]]
    scale = ref["scale_det"] * 10.0
    assert np.max(rel_err(evaluate_terms(terms, values), truth, scale)) <= RTOL  # as printed: holds
    mutations = typos(terms)
    assert len(mutations) >= 8 * len(terms)
    missed = [
        what for what, mutated in mutations if np.max(rel_err(evaluate_terms(mutated, values), truth, scale)) <= 1e-6
    ]
    assert not missed, f"{label}: typos not detected: {missed}"


@pytest.mark.parametrize("block", [(1, 1), (2, 2), (3, 3)])
def test_a_flipped_sign_in_the_module_breaks_the_public_function(block, monkeypatch, generic):
    """End to end: the same typo planted in the module's table is caught by the general solver."""
    c, _, ref = generic
    well = ref["well"]
    n = len(c["v1"])
    cam1, cam2 = cameras(c, 400.0, 150.0, 400.0, 150.0)
    u = np.arange(n, dtype=float)
    general = structure_from_correspondence(cam1, cam2, u, c["v1"], u, c["v1"])
    pose1, pose2 = c["pose1"], c["pose2"]
    before = structure_closed_form(pose1, pose2, c["v1"], 400.0, 150.0)
    assert np.max(rel_err(before[well], general.points[well], ref["scale_p"][well, None])) <= RTOL
    terms = S_TERMS[block]
    flipped = ("+" if terms[0][0] == "-" else "-") + terms[0][1:]
    monkeypatch.setattr(closed_form, "S_TERMS", {**S_TERMS, block: (flipped,) + terms[1:]})
    after = structure_closed_form(pose1, pose2, c["v1"], 400.0, 150.0)
    assert np.max(rel_err(after[well], general.points[well], ref["scale_p"][well, None])) > 1e-3


# --- input checks -------------------------------------------------------------------------


def test_bad_input_names_the_argument():
    pose = np.zeros(6)
    with pytest.raises(ValueError, match=r"pose1: expected shape \(\.\.\., 6\), got \(5,\)"):
        determinant_A(np.zeros(5), pose, 1.0, 100.0, 0.0)
    with pytest.raises(ValueError, match="pose2: expected finite values"):
        structure_closed_form(pose, np.full(6, np.nan), 1.0, 100.0, 0.0)
    with pytest.raises(ValueError, match="f1: expected a focal length > 0"):
        structure_terms(pose, pose, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="f2: expected a focal length > 0"):
        epipolar_closed_form(pose, pose, 1.0, 100.0, 0.0, -1.0, 0.0)
    with pytest.raises(ValueError, match="v1: expected finite values"):
        depths_closed_form(pose, pose, np.inf, 100.0, 0.0)
    with pytest.raises(ValueError, match="unknown factors"):
        evaluate_terms(("+ v sin1",), factors(pose, pose, 1.0, 100.0, 0.0))


def test_shapes_broadcast():
    c = seeded(5, 12)
    pose1 = c["pose1"].reshape(3, 4, 6)[:, :, None, :]  # (3, 4, 1, 6)
    pose2 = c["pose2"][:5]  # (5, 6)
    assert structure_terms(pose1, pose2, 10.0, 100.0, 0.0).shape == (3, 4, 5, 3, 3)
    assert epipolar_terms(pose1, pose2, 10.0, 100.0, 0.0).shape == (3, 4, 5, 2, 3)
    assert structure_closed_form(pose1, pose2, 10.0, 100.0, 0.0).shape == (3, 4, 5, 3)
    assert determinant_A(c["pose1"][0], c["pose2"][0], 10.0, 100.0, 0.0).shape == ()
