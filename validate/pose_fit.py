r"""Each camera's pose error: from the images (with check 3, reported) and check 5's boundaries (check 6, judged).

Check 3 (:mod:`validate.dense_checks`) judges whether image ``b`` is misaligned against the
dense correspondence; this estimates *by how much the camera is wrong*. The model is the one
:func:`validate.checks.perturbed_camera` draws: a constant offset
``delta = (theta, phi, psi, tx, ty, tz)`` (rad, m) added to camera ``b``'s pose at every
column. Each judged pixel ``(c, r)`` of image ``a`` (:func:`validate.dense_checks.matched_pixels`,
every ``pose_stride``-th row and column, or sparser so that at most ``pose_max_pixels``
are fitted) has its ground-truth point ``X`` and camera ``b``'s
observation of it ``(u_b, v_b)``; to first order the offset moves that observation by
``J delta`` with ``J = d(u_b, v_b) / d delta`` (2 x 6, forward differences of
``PushbroomCamera.project`` with the perturbed camera, the root nearest the unperturbed one).
Gauss-Newton on ``Y_b((u_b, v_b) + J delta) - Y_a(c, r)`` (luminance as check 3 compares it,
image ``b`` sampled by cubic convolution, :func:`cubic`),
Tukey-reweighted from the second iteration as :func:`validate.dense_checks.misalignment_field`,
gives ``delta``.

Its uncertainty is a delete-one-tile jackknife over check 3's tiles of image ``a``
(``misalignment_tiles``): the fit's residuals are correlated between neighbouring pixels
(one edge, one texture patch), so the least-squares covariance is 10-100x too small; dropping
one tile at a time lets each region's bias show as scatter. ``se = sqrt((n - 1) / n sum
(delta_(t) - mean)^2)`` per parameter over the ``n`` tiles with at least ``min_tile_pixels``
fitted pixels; ``z`` is the largest ``|delta_k| / se_k``, ``rms_px`` the RMS of ``|J delta|``
over the fitted pixels (how far the correction moves the samples).

The photometric estimate is not judged (measured, docs/validate.md "Pose correction"): with
the right cameras at 480 x 180 the fit finds corrections that move the samples by
0.001-0.055 px RMS at ``z`` of 4-14 on every shipped pair, in both directions, while check 5
bounds the rays' error to ~0.001 px: a bias of the photometric comparison (two pixel
footprints sampling one texture), so "a significant correction fails" would fail every right
render. It does not cancel between the directions either: the correction of camera 2 from
1 -> 2 plus that of camera 1 from 2 -> 1 moves the samples by 0.002-0.050 px RMS, no less
than either alone. The estimate tracks an injected error (fig4a, camera 2 off by ``tz`` =
4e-3 m: the fitted ``tz`` moves by -4.7e-3) on top of that bias.

Check 6 (:func:`check_pose`, ``dense_pose``) judges each camera's pose absolutely, where there
is no such bias: check 5's id image has one sample per pixel at the pixel centre, like the
trace, so a boundary crossing between two pixel centres flips with probability ``|d|`` for a
boundary displaced by ``d``, and the signed flips are an unbiased linear measurement of
``J delta`` (:func:`boundary_crossings`). Least squares over the crossings gives the offset
(:func:`boundary_pose`), a delete-one-tile jackknife its error, and :func:`pose_verdict`
fails a significant one (``pose_min_z``) that moves the boundaries by more than
``absolute_px`` RMS.

>>> from validate.pose_fit import POSE_FIELDS
>>> POSE_FIELDS
('theta', 'phi', 'psi', 'tx', 'ty', 'tz')
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pushbroom.trajectory import POSE_FIELDS

from .checks import perturbed_camera
from .dense_checks import luminances, matched_pixels, nearest_root, tile_index, tukey_weights
from .rules import RULES, CheckResult
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from pushbroom import PushbroomCamera

    from .dense_checks import DenseData

__all__ = [
    "POSE_FIELDS",
    "pose_jacobian",
    "fit_pose",
    "pose_direction",
    "estimate_pose",
    "boundary_pose",
    "check_pose",
]

#: Forward-difference steps of the pose Jacobian: rad for the angles, m for the translations.
#: They move a sample by ~1e-3 px (f ~ 100-300 px, depths 2-10 m), far above the roots'
#: 1e-9 px and far below where the first order stops holding.
JACOBIAN_STEPS = (1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-4)


def pose_jacobian(
    camera: PushbroomCamera, points: np.ndarray, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``d(u, v) / d delta`` of ``camera``'s observations ``(u, v)`` of ``points`` under a constant pose offset.

    Parameters
    ----------
    camera : PushbroomCamera
        The camera under test.
    points : (N, 3) float
        World points.
    u, v : (N,) float
        ``camera``'s observation of each point (the root to follow).

    Returns
    -------
    jacobian : (N, 2, 6) float
        Pixels per rad (``theta, phi, psi``) and per m (``tx, ty, tz``).
    ok : (N,) bool
        Where every perturbed camera has a root near ``(u, v)``.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points: expected shape (N, 3), got {points.shape}")
    jacobian = np.empty((len(points), 2, 6))
    for k, (name, step) in enumerate(zip(POSE_FIELDS, JACOBIAN_STEPS, strict=True)):
        u_k, v_k = nearest_root(perturbed_camera(camera, name, step), points, u, v)
        jacobian[:, 0, k] = (u_k - u) / step
        jacobian[:, 1, k] = (v_k - v) / step
    ok = np.isfinite(jacobian).all(axis=(1, 2)) & (np.abs(jacobian).max(axis=(1, 2)) < 1.0 / max(JACOBIAN_STEPS))
    return np.where(ok[:, None, None], jacobian, 0.0), ok


#: Keys' cubic convolution parameter (``a = -0.5``: third-order accurate, interpolating).
CUBIC_A = -0.5


def _keys(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Keys' cubic convolution kernel ``W(x)`` and its derivative, support ``|x| < 2``."""
    a, ax, sign = CUBIC_A, np.abs(x), np.sign(x)
    inner, outer = ax <= 1, (ax > 1) & (ax < 2)
    w = np.where(
        inner, (a + 2) * ax**3 - (a + 3) * ax**2 + 1, np.where(outer, a * (ax**3 - 5 * ax**2 + 8 * ax - 4), 0.0)
    )
    dw = sign * np.where(
        inner, 3 * (a + 2) * ax**2 - 2 * (a + 3) * ax, np.where(outer, a * (3 * ax**2 - 10 * ax + 8), 0.0)
    )
    return w, dw


def cubic(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``image (H, W)`` at ``(u, v) (N,)`` by Keys' cubic convolution, with its exact ``d/du`` and ``d/dv``.

    The 4 x 4 support ``floor(u) - 1 .. floor(u) + 2`` (check 3's support test covers it);
    points whose support leaves the image give NaN. Why not bilinear: a bilinear sample's blur
    depends on its fractional position, which pulls a fitted shift toward whole pixels
    ("pixel locking"); measured on concentric at 480 x 180, the right cameras' fitted
    correction moved the samples by 0.011 px RMS with bilinear sampling and 0.0016 px with this.
    """
    h, w = image.shape
    x0, y0 = np.floor(u), np.floor(v)
    inside = np.isfinite(u) & np.isfinite(v) & (x0 >= 1) & (y0 >= 1) & (x0 <= w - 3) & (y0 <= h - 3)
    xi, yi = np.where(inside, x0, 1).astype(int), np.where(inside, y0, 1).astype(int)
    fx, fy = np.where(inside, u - x0, 0.0), np.where(inside, v - y0, 0.0)
    value, d_u, d_v = (np.zeros(len(xi)) for _ in range(3))
    across = [_keys(fx - i) for i in (-1, 0, 1, 2)]  # the four column weights, once (not once per row)
    flat, at = image.reshape(-1), yi * w + xi  # one gather along the flat pixels, as image[yi + j, xi + i]
    for j in (-1, 0, 1, 2):
        wy, dwy = _keys(fy - j)
        for i, (wx, dwx) in zip((-1, 0, 1, 2), across, strict=True):
            pixel = np.take(flat, at + (j * w + i))
            value += wy * wx * pixel
            d_u += wy * dwx * pixel
            d_v += dwy * wx * pixel
    nan = np.where(inside, 1.0, np.nan)
    return value * nan, d_u * nan, d_v * nan


def fit_pose(
    y_a: np.ndarray,
    y_b: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    u_b: np.ndarray,
    v_b: np.ndarray,
    jacobian: np.ndarray,
    groups: np.ndarray,
    iterations: int = 6,
    min_group: int = 1,
) -> dict:
    """The pose offset ``delta (6,)`` that best aligns image ``b`` with image ``a``, and its jackknife error.

    ``y_a, y_b (H, W)`` luminances; ``rows, cols (N,)`` pixels of ``a``; ``u_b, v_b (N,)``
    their observation in ``b``; ``jacobian (N, 2, 6)`` (:func:`pose_jacobian`); ``groups (N,)``
    the jackknife block of each pixel (check 3's tile), blocks with fewer than ``min_group``
    pixels left out of the jackknife. Returns ``delta``, ``se`` (both ``(6,)``, rad and m),
    ``blocks`` (jackknife blocks used), ``rms_px`` (RMS of ``|J delta|``) and ``pixels``
    (pixels with weight).
    """
    delta = np.zeros(6)
    weights = np.ones(len(rows))
    for iteration in range(iterations):
        moved = np.einsum("nij,j->ni", jacobian, delta)
        sample, d_u, d_v = cubic(y_b, u_b + moved[:, 0], v_b + moved[:, 1])
        residual = sample - y_a[rows, cols]
        g = np.stack([d_u, d_v], axis=1)
        good = np.isfinite(residual) & np.isfinite(g).all(axis=1)
        if iteration > 0:
            weights = tukey_weights(residual, good)
        root = np.sqrt(np.where(good, weights, 0.0))
        design = np.nan_to_num(np.einsum("ni,nij->nj", g, jacobian)) * root[:, None]
        target = np.nan_to_num(residual) * root
        scale = np.linalg.norm(design, axis=0) + 1e-300  # columns in rad and m: equilibrated
        linearised_at = delta
        delta = linearised_at - np.linalg.lstsq(design / scale, target, rcond=None)[0] / scale
    # the jackknife at the last linearisation: each block left out in turn
    used = [t for t in np.unique(groups) if np.sum((groups == t) & (root > 0)) >= min_group]
    leave = np.array(
        [
            linearised_at - np.linalg.lstsq(design[groups != t] / scale, target[groups != t], rcond=None)[0] / scale
            for t in used
        ]
    ).reshape(-1, 6)
    n = len(leave)
    se = np.sqrt((n - 1) / n * np.sum((leave - leave.mean(axis=0)) ** 2, axis=0)) if n >= 2 else np.full(6, np.nan)
    moved = np.einsum("nij,j->ni", jacobian, delta)
    fitted = root > 0
    rms = float(np.sqrt(np.mean(np.sum(moved[fitted] ** 2, axis=1)))) if fitted.any() else 0.0
    return {"delta": delta, "se": se, "blocks": n, "rms_px": rms, "pixels": int(fitted.sum())}


def pose_direction(
    cameras: Sequence[PushbroomCamera],
    data: DenseData,
    a: int,
    limits: DenseThresholds = DENSE,
    matched: tuple | None = None,
) -> dict:
    """The fitted pose offset of camera ``1 - a`` from direction ``a -> 1 - a`` and its error.

    ``matched``: what :func:`validate.dense_checks.matched_pixels` returned for this direction
    (check 3 computed it; computed here when None). Returns ``direction``, ``camera`` (the one
    corrected), ``delta`` and ``se`` (``{theta, ..., tz}``, rad and m), ``z`` (the largest
    ``|delta_k| / se_k``, None without 2 tiles), ``rms_px``, ``pixels`` and ``blocks``.
    """
    b = 1 - a
    rows, cols, u_b, v_b, points = matched if matched is not None else matched_pixels(cameras, data, a, limits)
    keep = (rows % limits.pose_stride == 0) & (cols % limits.pose_stride == 0)
    if keep.sum() > limits.pose_max_pixels:  # every k-th of them, in image order
        chosen = np.flatnonzero(keep)
        keep = np.zeros_like(keep)
        keep[chosen[np.linspace(0, len(chosen) - 1, limits.pose_max_pixels).astype(int)]] = True
    rows, cols, u_b, v_b, points = rows[keep], cols[keep], u_b[keep], v_b[keep], points[keep]
    jacobian, ok = pose_jacobian(cameras[b], points, u_b, v_b)
    rows, cols, u_b, v_b, jacobian = rows[ok], cols[ok], u_b[ok], v_b[ok], jacobian[ok]
    groups = tile_index(rows, cols, data.truths[a].hit.shape, limits.misalignment_tiles)
    y_a, y_b = luminances(data, a, limits)
    min_group = max(1, int(limits.min_tile_pixels * keep.sum() / max(len(keep), 1)))
    fit = fit_pose(y_a, y_b, rows, cols, u_b, v_b, jacobian, groups, limits.misalignment_iterations, min_group)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.abs(fit["delta"]) / fit["se"]
    return {
        "direction": f"{data.truths[a].camera}->{data.truths[b].camera}",
        "camera": data.truths[b].camera,
        "delta": dict(zip(POSE_FIELDS, map(float, fit["delta"]), strict=True)),
        "se": dict(zip(POSE_FIELDS, map(float, fit["se"]), strict=True)),
        "z": float(np.nanmax(z)) if np.isfinite(z).any() else None,
        "rms_px": fit["rms_px"],
        "pixels": fit["pixels"],
        "blocks": fit["blocks"],
    }


def estimate_pose(
    cameras: Sequence[PushbroomCamera],
    data: DenseData,
    limits: DenseThresholds = DENSE,
    directions: Sequence[int] = (0, 1),
    matched: Sequence[tuple] | None = None,
) -> list[dict]:
    """:func:`pose_direction` of each direction: the correction of camera 2 (``0``) and of camera 1 (``1``).

    ``matched``: per direction of ``directions`` check 3's pixels (``Photometric.matched``), or None.
    """
    return [
        pose_direction(cameras, data, a, limits, None if matched is None else matched[n])
        for n, a in enumerate(directions)
    ]


# --- the absolute pose of each camera, from check 5's boundaries ----------------------------

#: Largest ``|across / along|`` of a boundary's normal for its crossing to be fitted: a
#: boundary within ~63 degrees of perpendicular to the axis (a crossing along a boundary
#: nearly parallel to the axis moves by much more than the boundary, and its normal, from a
#: 3 x 3 Sobel of one pixel-quantised side, is least certain there).
MAX_SLOPE = 2.0


def _sobel_of_side(ids: np.ndarray, rows: np.ndarray, cols: np.ndarray, side: np.ndarray) -> tuple:
    """Sobel gradient ``(d/du, d/dv)`` of the indicator ``ids == side`` at pixels ``(rows, cols)`` (edges clamped)."""
    h, w = ids.shape
    g_u, g_v = np.zeros(len(rows)), np.zeros(len(rows))
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            same = (ids[np.clip(rows + dr, 0, h - 1), np.clip(cols + dc, 0, w - 1)] == side).astype(float)
            g_u += dc * (2 - abs(dr)) * same
            g_v += dr * (2 - abs(dc)) * same
    return g_u, g_v


def boundary_crossings(image: np.ndarray, truth, camera: PushbroomCamera, limits: DenseThresholds = DENSE) -> dict:
    r"""Check 5's boundary crossings as a linear model of a constant pose offset of ``camera``.

    ``image (H, W)``: the object ids rendered by ``camera``'s adapter (check 5's id image);
    ``truth``: the camera's dense ground truth (``object_id``, ``point``, ``ray_range``).
    Per axis, each crossing (two neighbouring pixels of different traced ids ``A | B``, as
    :func:`validate.absolute.compare_ids`) gives ``s = +1`` when ``A`` reaches into the second
    pixel, ``-1`` when ``B`` reaches into the first, else 0. A boundary displaced by ``d``
    along the axis crosses a pixel centre with probability ``|d|`` (``|d| < 1``, its sub-pixel
    position uniform): ``E[s] = d``, linear in ``d`` and without a sampling bias (the id image
    has one sample per pixel, the pixel centre, like the trace). A boundary whose image
    normal is ``n`` moved by the 2-vector ``m`` crosses the axis ``(n . m) / n_axis`` further:
    ``d = m_axis + (n_across / n_axis) m_across``, and ``m = J delta`` with ``J`` the pose
    Jacobian (:func:`pose_jacobian`) of the point on the nearer side (an occluding contour is
    where the nearer surface ends). ``n`` from the Sobel gradient of side ``A``'s indicator
    at both pixels; crossings with ``|n_across / n_axis| > MAX_SLOPE`` are left out.

    Returns ``design (N, 6)`` (px per rad / m), ``signed (N,)``, ``jacobian (N, 2, 6)``,
    ``rows, cols (N,)`` (the nearer pixel) and ``crossings`` (all crossings, both axes).
    """
    ids = np.asarray(truth.object_id)
    h, w = ids.shape
    parts: dict[str, list] = {k: [] for k in ("design", "signed", "jacobian", "rows", "cols")}
    total = 0
    for axis in (1, 0):  # u (along a row), then v
        first = np.nonzero(ids[:, :-1] != ids[:, 1:]) if axis == 1 else np.nonzero(ids[:-1] != ids[1:])
        r1, c1 = first
        r2, c2 = r1 + (axis == 0), c1 + (axis == 1)
        total += len(r1)
        side_a, side_b = ids[r1, c1], ids[r2, c2]
        signed = (image[r2, c2] == side_a).astype(float) - (image[r1, c1] == side_b).astype(float)
        near = truth.ray_range[r1, c1] <= truth.ray_range[r2, c2]
        rows, cols = np.where(near, r1, r2), np.where(near, c1, c2)
        (u1, v1), (u2, v2) = _sobel_of_side(ids, r1, c1, side_a), _sobel_of_side(ids, r2, c2, side_a)
        g_u, g_v = u1 + u2, v1 + v2
        along, across = (-g_u, -g_v) if axis == 1 else (-g_v, -g_u)  # normal from A to B
        ok = np.abs(along) > 1e-9
        slope = np.where(ok, across / np.where(ok, along, 1.0), 0.0)
        ok &= np.abs(slope) <= MAX_SLOPE
        points = truth.point[rows, cols]
        u, v = nearest_root(camera, points, cols.astype(float), rows.astype(float))
        jacobian, finite = pose_jacobian(camera, points, u, v)
        ok &= finite & np.isfinite(points).all(axis=1)
        along_k, across_k = (0, 1) if axis == 1 else (1, 0)  # components of (u, v)
        design = jacobian[:, along_k, :] + slope[:, None] * jacobian[:, across_k, :]
        for key, value in zip(parts, (design, signed, jacobian, rows, cols), strict=True):
            parts[key].append(value[ok])
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["crossings"] = total
    return out


def boundary_pose(image: np.ndarray, truth, camera: PushbroomCamera, limits: DenseThresholds = DENSE) -> dict:
    """The constant pose offset of ``camera`` that explains check 5's flipped boundaries, and its error.

    Least squares of :func:`boundary_crossings`' ``signed`` on its ``design``: ``delta`` is the
    offset of the pose the adapter rendered from the pose the trace followed (``+delta``:
    :func:`validate.checks.perturbed_camera` by ``+delta`` renders it). Its error: a
    delete-one-tile jackknife over ``misalignment_tiles`` of the image (neighbouring crossings
    of one straight boundary flip together, so they are not independent). Returns ``delta``,
    ``se`` (``{theta, ..., tz}``), ``z`` (largest ``|delta_k| / se_k``; None when undefined),
    ``z_joint`` (``sqrt(delta' C^+ delta)``, ``C`` the jackknife covariance; reported only: flips
    that no pose explains reach 9 on fig4a, docs/validate.md), ``rms_px`` (RMS over the fitted
    crossings of ``|J delta|``: how far the offset moves the boundaries), ``crossings``
    (fitted), ``flips`` (of those) and ``blocks``.
    """
    found = boundary_crossings(image, truth, camera, limits)
    design, signed = found["design"], found["signed"]
    flips = int(np.abs(signed).sum())
    delta, se, blocks, joint = np.zeros(6), np.full(6, np.nan), 0, None
    if flips:
        scale = np.linalg.norm(design, axis=0) + 1e-300
        solve = lambda keep: np.linalg.lstsq(design[keep] / scale, signed[keep], rcond=None)[0] / scale  # noqa: E731
        delta = solve(np.ones(len(signed), dtype=bool))
        groups = tile_index(found["rows"], found["cols"], truth.object_id.shape, limits.misalignment_tiles)
        leave = np.array([solve(groups != t) for t in np.unique(groups)]).reshape(-1, 6)
        blocks = len(leave)
        if blocks >= 2:
            spread = (leave - leave.mean(axis=0)) * scale  # equilibrated: the covariance is well scaled
            covariance = (blocks - 1) / blocks * spread.T @ spread
            se = np.sqrt(np.diag(covariance)) / scale
            joint = float(np.sqrt(max(delta * scale @ np.linalg.pinv(covariance) @ (delta * scale), 0.0)))
    moved = np.einsum("nij,j->ni", found["jacobian"], delta)
    rms = float(np.sqrt(np.mean(np.sum(moved**2, axis=1)))) if len(moved) else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.abs(delta) / se
    return {
        "delta": dict(zip(POSE_FIELDS, map(float, delta), strict=True)),
        "se": dict(zip(POSE_FIELDS, map(float, se), strict=True)),
        "z": float(np.nanmax(z)) if np.isfinite(z).any() else None,
        "z_joint": joint,
        "rms_px": rms,
        "crossings": int(len(signed)),
        "flips": flips,
        "blocks": blocks,
    }


def pose_verdict(pose: dict, limits: DenseThresholds = DENSE) -> tuple[bool, str]:
    """Whether a camera's fitted offset (:func:`boundary_pose`) passes, and why.

    It fails when it rests on more than ``absolute_min_pixels`` flips, is significant (``z``
    at least ``pose_min_z``) and moves the boundaries by more than ``absolute_px`` RMS.
    """
    floor, rms, z = limits.absolute_min_pixels, pose["rms_px"], pose["z"]
    if pose["flips"] <= floor:
        return True, f"{pose['flips']} flipped crossings (at most {floor}): nothing to fit"
    if z is None or z < limits.pose_min_z:
        return True, (
            f"not significant: largest |delta| / se {'-' if z is None else f'{z:.2f}'} < {limits.pose_min_z:g} "
            f"(moves the boundaries {rms:.4f} px RMS)"
        )
    if rms <= limits.absolute_px:
        return True, f"significant (z {z:.2f}) but moves the boundaries only {rms:.4f} px RMS <= {limits.absolute_px:g}"
    worst = max(POSE_FIELDS, key=lambda k: abs(pose["delta"][k]) / pose["se"][k] if pose["se"][k] > 0 else 0.0)
    return False, (
        f"pose offset {worst} {pose['delta'][worst]:+.2e} +- {pose['se'][worst]:.1e} (z {z:.2f} >= "
        f"{limits.pose_min_z:g}) moves the boundaries {rms:.4f} px RMS > {limits.absolute_px:g}"
    )


def check_pose(
    ids: Sequence | None,
    truths: Sequence,
    cameras: Sequence[PushbroomCamera],
    limits: DenseThresholds = DENSE,
    *,
    skipped: str | None = None,
) -> CheckResult:
    """Check 6 (``dense_pose``): each camera's absolute pose offset fitted to check 5's boundaries, judged.

    ``ids``: check 5's id images (``render.id_render.IdImage`` per camera, or None: skipped,
    ``skipped`` says why); ``cameras``: the cameras under test. The check's value is the
    largest ``rms_px`` over the cameras; it passes when every camera's :func:`pose_verdict`
    does (per camera: ``passed``, ``reason`` and :func:`boundary_pose`).
    """
    rule = RULES["dense_pose"]
    threshold = rule.threshold(limits)
    if ids is None or any(i is None for i in ids):
        why = skipped or "no id image (check 5 skipped)"
        return CheckResult(True, None, threshold, rule.unit, 0, {"skipped": why, "cameras": []})
    per_camera = []
    for image, truth, camera in zip(ids, truths, cameras, strict=True):
        pose = boundary_pose(image.object_id, truth, camera, limits)
        ok, reason = pose_verdict(pose, limits)
        per_camera.append({"camera": truth.camera, "passed": ok, "reason": reason, **pose})
    return CheckResult(
        passed=all(c["passed"] for c in per_camera),
        worst=float(max(c["rms_px"] for c in per_camera)),
        threshold=threshold,
        unit=rule.unit,
        count=int(sum(c["crossings"] for c in per_camera)),
        extra={"min_z": limits.pose_min_z, "min_flips": limits.absolute_min_pixels, "cameras": per_camera},
    )
