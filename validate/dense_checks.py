r"""Dense checks 1-4 (5: :mod:`validate.absolute`, 6: :mod:`validate.pose_fit`): every pixel against the dense truth.

For a pair with cameras *under test* ``(cam1, cam2)`` and the renderer's dense files
(``cam<n>.dense.npz``, ``cam1_to_cam2.npz``, ``cam2_to_cam1.npz``, named by the sidecars'
``dense`` field), both directions ``a -> b`` in ``(1 -> 2, 2 -> 1)``:

1. ``dense_reprojection``: every ground-truth point of camera ``a`` projected by camera ``a``
   (``PushbroomCamera.project``, all roots, one sample per column) has a root on its own
   pixel centre: the nearest root's ``hypot(u - column, v - row)``, all hit pixels, both
   cameras.
2. ``dense_epipolar``: every *visible* correspondence ``(u_b, v_b)`` lies on the epipolar curve
   of its pixel ``(u_a, v_a)`` (``pushbroom.curve_at``, Eqs. 14-16): ``|v_b - v_curve(u_b)|``.
3. ``dense_photometric``: the images agree with the correspondence. Camera ``b`` under test
   projects the ground-truth point of each judged pixel of image ``a`` (the root nearest the
   stored correspondence; the stored one itself when camera ``b`` is the renderer's,
   :func:`same_camera`); image ``b`` is sampled there (bilinear, luminance in linear light)
   and compared with image ``a``'s pixel. Judged: visible correspondences on the environment
   (not a marker, not nothing), the 3 x 3 neighbourhood in ``a`` and the 4 x 4 bilinear and
   gradient support in ``b`` all on the same object (no object boundary), and on a glossy
   object (its finish has a highlight: :attr:`scenes.SceneObject.glossy`) no possible highlight
   (the half vector of a light and either view within ``highlight_angle_rad`` of the
   normal; the lights of :func:`scenes.scene_lights`). Reported: the
   median ``|r|`` and the fraction within ``photometric_tolerance``, and the misalignment:
   the affine field by which image ``b`` must be moved to match image ``a`` at the judged
   pixels (:func:`misalignment_field`, robust Gauss-Newton), its largest value over the
   judged pixels. A wrong camera moves image ``b``'s samples by a smooth field,
   which this estimate over tens of thousands of pixels shows far below a pixel. Direction
   ``1 -> 2`` tests camera 2 (camera 1's points are the renderer's), ``2 -> 1`` camera 1.
4. ``dense_consistency``: camera ``a``'s point and camera ``b``'s points bilinearly
   interpolated at the visible correspondence are the same surface point within
   ``consistency_cells`` of the target cell's size; and ``dense_markers``: each detected
   marker centroid, rounded to a pixel, lies on a pixel whose object id is that marker's.

Each returns a :class:`validate.rules.CheckResult`; :mod:`validate.dense` loads the inputs
(:class:`DenseData`) and runs them. Thresholds: ``validate.thresholds.DenseThresholds``;
fields: docs/validate.md, "Dense checks".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pushbroom import curve_at
from render.dense import VISIBLE

from .rules import RULES, CheckResult
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence
    from typing import Any

    from numpy.typing import ArrayLike

    from pushbroom import PushbroomCamera
    from validate.detect import Detection


#: The dense checks, in report order.
CHECK_NAMES = (
    "dense_reprojection",
    "dense_epipolar",
    "dense_photometric",
    "dense_consistency",
    "dense_markers",
    "dense_absolute",
    "dense_pose",
)
#: Rec. 709 luminance weights of linear RGB.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class DenseData:
    """The dense ground truth of a pair: per camera ``(truth, correspondence to the other, linear image)``.

    ``ids``: per camera the object-id image its adapter renders (``render.id_render.IdImage``,
    check 5, :mod:`validate.absolute`), or None (``ids_skipped`` says why).
    """

    truths: tuple
    maps: tuple
    linear: tuple
    lights: np.ndarray
    folder: Path
    glossy_ids: frozenset = frozenset()
    cameras: tuple = ()
    ids: tuple | None = None
    ids_skipped: str | None = None
    #: Object ids whose colour depends on the view everywhere (a scene file's reflective,
    #: refractive, ... surfaces, #22): check 3 leaves out their pixels and counts them.
    view_dependent_ids: frozenset = frozenset()


def same_camera(a, b) -> bool:
    """Whether two cameras are the same: intrinsics, and poses at 4 samples per column over ``[-1, W]``."""
    if (a.f, a.p_v, a.height, a.width) != (b.f, b.p_v, b.height, b.width):
        return False
    u = np.linspace(-1.0, a.width, 4 * (a.width + 1) + 1)
    return bool(np.array_equal(a.trajectory.poses(u), b.trajectory.poses(u)))


def luminance(linear: ArrayLike) -> np.ndarray:
    """Linear luminance ``(H, W)`` of a linear RGB image ``(H, W, 3)``."""
    return np.asarray(linear, dtype=np.float64) @ LUMINANCE


def bilinear(image: np.ndarray, u: ArrayLike, v: ArrayLike) -> np.ndarray:
    """``image (H, W)`` sampled at ``(u, v)`` (column, row; pixel centres at integers), exact bilinear.

    Points whose 2 x 2 support leaves the image give NaN.
    """
    h, w = image.shape
    x0, y0 = np.floor(u), np.floor(v)
    inside = (x0 >= 0) & (y0 >= 0) & (x0 <= w - 2) & (y0 <= h - 2)
    xi = np.where(inside, x0, 0).astype(int)
    yi = np.where(inside, y0, 0).astype(int)
    fx, fy = u - x0, v - y0
    value = (1 - fy) * ((1 - fx) * image[yi, xi] + fx * image[yi, xi + 1]) + fy * (
        (1 - fx) * image[yi + 1, xi] + fx * image[yi + 1, xi + 1]
    )
    return np.where(inside, value, np.nan)


def _bilinear_channels(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`bilinear` of each channel of ``image (H, W, C)`` at once: ``(N, C)``, the same numbers."""
    h, w = image.shape[:2]
    x0, y0 = np.floor(u), np.floor(v)
    inside = (x0 >= 0) & (y0 >= 0) & (x0 <= w - 2) & (y0 <= h - 2)
    at = np.where(inside, y0 * w + x0, 0).astype(np.intp)  # flat index of the support's top left
    flat = image.reshape(h * w, -1)  # one gather per corner along the flat rows (~2x faster than [yi, xi])
    fx, fy = (u - x0)[:, None], (v - y0)[:, None]
    value = (1 - fy) * ((1 - fx) * np.take(flat, at, axis=0) + fx * np.take(flat, at + 1, axis=0)) + fy * (
        (1 - fx) * np.take(flat, at + w, axis=0) + fx * np.take(flat, at + w + 1, axis=0)
    )
    return np.where(inside[:, None], value, np.nan)


def sampled_with_gradients(y_b: np.ndarray) -> np.ndarray:
    """``(H, W, 3)``: ``y_b`` and its central-difference gradients along ``u`` and ``v`` (for the fits)."""
    grad_v, grad_u = np.gradient(y_b)
    return np.stack([y_b, grad_u, grad_v], axis=-1)


# --- check 1 -----------------------------------------------------------------------------


def own_pixel_error(camera: PushbroomCamera, truth, stride: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns of the hit pixels (every ``stride``-th) and the nearest root's distance from each, px."""
    hit = truth.hit.copy()
    if stride > 1:
        hit[:, :] &= (np.arange(hit.shape[0])[:, None] % stride == 0) & (np.arange(hit.shape[1])[None] % stride == 0)
    rows, cols = np.nonzero(hit)
    # the root on its own column: the nearest root of every root project finds (_nearest)
    _, _, error = _nearest(camera, truth.point[rows, cols], cols.astype(float), rows.astype(float), 1, False)
    return rows, cols, error


#: Columns about the guess within which :func:`_nearest` looks first (``PushbroomCamera.project_near``).
NEAR_REACH = 2.0


def _nearest(camera, points, near_u, near_v, samples_per_column: int, in_front: bool) -> tuple[np.ndarray, ...]:
    """Of every root of ``camera.project(points)`` (``in_front``: only those in front), the one nearest
    ``(near_u, near_v)`` per point: ``u, v`` (NaN if none) and its distance (inf if none), ``(N,)`` each.

    The roots within :data:`NEAR_REACH` columns of ``near_u`` come first (``project_near``: the
    scan of those samples only); where the nearest of them lies within that reach, no root
    farther in ``u`` can be nearer; the other points are projected over the whole panorama.
    """
    near_u, near_v = np.asarray(near_u, dtype=np.float64), np.asarray(near_v, dtype=np.float64)
    u, v, best = (np.full(len(points), value) for value in (np.nan, np.nan, np.inf))

    def take(obs, index):
        distance = np.hypot(obs.u - near_u[index][obs.point], obs.v - near_v[index][obs.point])
        if in_front:
            distance = np.where(obs.in_front, distance, np.inf)
        nearest = np.full(len(index), np.inf)
        np.minimum.at(nearest, obs.point, distance)
        chosen = (distance == nearest[obs.point]) & np.isfinite(distance)
        best[index] = nearest
        u[index[obs.point[chosen]]], v[index[obs.point[chosen]]] = obs.u[chosen], obs.v[chosen]

    everything = np.arange(len(points))
    take(camera.project_near(points, near_u, NEAR_REACH, samples_per_column), everything)
    far = everything[~(best <= NEAR_REACH)]
    if len(far):
        u[far], v[far], best[far] = np.nan, np.nan, np.inf
        take(camera.project(points[far], samples_per_column=samples_per_column), far)
    return u, v, best


def check_reprojection(
    cameras: Sequence[PushbroomCamera], data: DenseData, limits: DenseThresholds = DENSE
) -> CheckResult:
    """Check 1: every ground-truth point projects back to its own pixel, both cameras."""
    errors, per_camera = [], []
    for camera, truth in zip(cameras, data.truths, strict=True):
        _, _, error = own_pixel_error(camera, truth)
        errors.append(error)
        per_camera.append(
            {
                "camera": truth.camera,
                "worst": float(error.max()) if len(error) else None,
                "median": float(np.median(error)) if len(error) else None,
                "over_threshold": int((error > limits.reprojection_px).sum()),
                "count": int(len(error)),
            }
        )
    return CheckResult.of_array(RULES["dense_reprojection"], np.concatenate(errors), limits, cameras=per_camera)


# --- check 2 -----------------------------------------------------------------------------


def check_epipolar(cameras: Sequence[PushbroomCamera], data: DenseData, limits: DenseThresholds = DENSE) -> CheckResult:
    """Check 2: every visible correspondence lies on its pixel's epipolar curve, both ways."""

    residuals, per_direction = [], []
    for a, b in ((0, 1), (1, 0)):
        corr = data.maps[a]
        rows, cols = np.nonzero(corr.status == VISIBLE)
        v_curve, _ = curve_at(cameras[a], cameras[b], cols.astype(float), rows.astype(float), corr.u[rows, cols])
        residual = np.abs(corr.v[rows, cols] - v_curve)
        residual = np.where(np.isfinite(residual), residual, np.inf)
        residuals.append(residual)
        per_direction.append(
            {
                "direction": f"{corr.source}->{corr.target}",
                "count": int(len(residual)),
                "worst": float(residual.max()) if len(residual) else None,
                "median": float(np.median(residual)) if len(residual) else None,
            }
        )
    return CheckResult.of_array(RULES["dense_epipolar"], np.concatenate(residuals), limits, directions=per_direction)


# --- check 3 -----------------------------------------------------------------------------


def _uniform(ids: np.ndarray, rows, cols, radius: int = 1) -> np.ndarray:
    """Whether the ``(2 radius + 1)^2`` neighbourhood of each pixel is one object (inside the image)."""
    h, w = ids.shape
    ok = (rows >= radius) & (rows < h - radius) & (cols >= radius) & (cols < w - radius)
    r, c = np.where(ok, rows, radius), np.where(ok, cols, radius)
    centre = ids[r, c]
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            ok &= ids[r + dr, c + dc] == centre
    return ok


def _support_same(ids: np.ndarray, u, v, wanted, margin: int = 1) -> np.ndarray:
    """The pixels within ``margin`` of the 2 x 2 bilinear support of ``(u, v)`` are all ``wanted``."""
    h, w = ids.shape
    x0, y0 = np.floor(u), np.floor(v)
    ok = (
        np.isfinite(u)
        & np.isfinite(v)
        & (x0 >= margin)
        & (y0 >= margin)
        & (x0 <= w - 2 - margin)
        & (y0 <= h - 2 - margin)
    )
    xi, yi = np.where(ok, x0, margin).astype(int), np.where(ok, y0, margin).astype(int)
    for dy in range(-margin, 2 + margin):
        for dx in range(-margin, 2 + margin):
            ok &= ids[yi + dy, xi + dx] == wanted
    return ok


def smoothed(image: np.ndarray, sigma: float) -> np.ndarray:
    """``image (H, W)`` convolved with a Gaussian of ``sigma`` px (none for 0), borders reflected."""
    if sigma <= 0:
        return np.asarray(image, dtype=np.float64)
    import cv2  # OpenCV loads only when an image is encoded or detected

    return cv2.GaussianBlur(np.asarray(image, dtype=np.float64), (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def _margin(limits: DenseThresholds) -> int:
    """Pixels around a sample that its (smoothed) value and gradient depend on."""
    return 1 + int(np.ceil(3 * limits.smoothing_sigma_px))


def _no_highlight(points, normals, centres, lights, angle: float) -> np.ndarray:
    """No light's half vector with any of the view directions (toward ``centres``) within ``angle`` of the normal."""
    ok = np.ones(len(points), dtype=bool)
    limit = np.cos(angle)
    unit = lambda x: x / np.linalg.norm(x, axis=-1, keepdims=True)
    for light in lights:
        to_light = unit(light - points)
        for centre in centres:
            half = unit(to_light + unit(centre - points))
            ok &= np.abs(np.sum(half * normals, axis=1)) < limit
    return ok


def nearest_root(
    camera: PushbroomCamera, points: np.ndarray, near_u: np.ndarray, near_v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``camera``'s observation of each point nearest ``(near_u, near_v)`` (in front), ``(N,)`` u and v; NaN if none."""
    u, v, _ = _nearest(camera, np.asarray(points, dtype=np.float64), near_u, near_v, 4, True)
    return u, v


def judged_pixels(
    data: DenseData, a: int, limits: DenseThresholds = DENSE, stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of image ``a``'s pixels judged by check 3 (before the target support test)."""

    truth, corr = data.truths[a], data.maps[a]
    mask = (corr.status == VISIBLE) & (truth.object_id < 0)
    if stride > 1:
        mask &= (np.arange(mask.shape[0])[:, None] % stride == 0) & (np.arange(mask.shape[1])[None] % stride == 0)
    rows, cols = np.nonzero(mask)
    keep = _uniform(truth.object_id, rows, cols, _margin(limits))
    return rows[keep], cols[keep]


def matched_pixels(
    cameras: Sequence[PushbroomCamera],
    data: DenseData,
    a: int,
    limits: DenseThresholds = DENSE,
    stride: int = 1,
    judged: Any | None = None,
    counts: dict | None = None,
) -> tuple[np.ndarray, ...]:
    """The pixels of image ``a`` that check 3 judges and where camera ``1 - a`` under test sees their points.

    Returns ``rows, cols (N,)`` (image ``a``), ``u_b, v_b (N,)`` (image ``b``: the stored
    correspondence for the renderer's camera, else :func:`nearest_root`) and ``points (N, 3)``
    (world, camera ``a``'s ground truth): :func:`judged_pixels` whose support in ``b`` is on
    the same object, which no highlight reaches and which is not on a view-dependent surface
    (``DenseData.view_dependent_ids``; module docstring, check 3). ``counts``, when given,
    receives ``excluded_view_dependent``: the pixels left out for that last reason.
    """
    b = 1 - a
    truth_a, truth_b, corr = data.truths[a], data.truths[b], data.maps[a]
    rows, cols = judged if judged is not None else judged_pixels(data, a, limits, stride)
    points = truth_a.point[rows, cols]
    if data.cameras and same_camera(cameras[b], data.cameras[b]):  # the renderer's camera: its stored map
        u_b, v_b = corr.u[rows, cols], corr.v[rows, cols]
    else:
        u_b, v_b = nearest_root(cameras[b], points, corr.u[rows, cols], corr.v[rows, cols])
    ids = truth_a.object_id[rows, cols]
    ok = _support_same(truth_b.object_id, u_b, v_b, ids, _margin(limits))
    _, centre_a = cameras[a].frames(cols.astype(float))
    _, centre_b = cameras[b].frames(np.where(np.isfinite(u_b), u_b, 0.0))
    glossy = np.isin(ids, list(data.glossy_ids))
    ok &= ~glossy | _no_highlight(
        points, truth_a.normal[rows, cols], (centre_a, centre_b), data.lights, limits.highlight_angle_rad
    )
    view_dependent = np.isin(ids, list(data.view_dependent_ids)) & ok
    if counts is not None:
        counts["excluded_view_dependent"] = int(view_dependent.sum())
    ok &= ~view_dependent
    return rows[ok], cols[ok], u_b[ok], v_b[ok], points[ok]


def luminances(data: DenseData, a: int, limits: DenseThresholds = DENSE) -> tuple[np.ndarray, np.ndarray]:
    """Images ``a`` and ``1 - a`` as check 3 compares them: linear luminance ``(H, W)``, smoothed."""
    return tuple(smoothed(luminance(data.linear[k]), limits.smoothing_sigma_px) for k in (a, 1 - a))


def photometric_direction(
    cameras: Sequence[PushbroomCamera],
    data: DenseData,
    a: int,
    limits: DenseThresholds = DENSE,
    stride: int = 1,
    judged: Any | None = None,
) -> dict:
    """Check 3 in direction ``a -> 1 - a``: residuals, their statistics and the misalignment field.

    ``judged``: ``(rows, cols)`` from :func:`judged_pixels` (computed when None); camera
    ``1 - a`` of ``cameras`` is the one under test here. ``matched`` in the result is what
    :func:`matched_pixels` returned (the pose fit, :mod:`validate.pose_fit`, reuses it; not
    reported).
    """
    b = 1 - a
    truth_a, truth_b = data.truths[a], data.truths[b]
    counts: dict = {}
    matched = matched_pixels(cameras, data, a, limits, stride, judged, counts)
    rows, cols, u_b, v_b, _ = matched
    y_a, y_b = luminances(data, a, limits)
    residual = bilinear(y_b, u_b, v_b) - y_a[rows, cols]
    magnitude = np.abs(residual)
    within = float(np.mean(magnitude <= limits.photometric_tolerance)) if len(residual) else 0.0
    chance = chance_fraction(y_a, y_b, rows, cols, u_b, v_b, limits)
    h, w = truth_a.hit.shape
    field = misalignment_field(y_a, y_b, rows, cols, u_b, v_b, (h, w), limits.misalignment_iterations)
    tiles = tile_misalignment(y_a, y_b, rows, cols, u_b, v_b, (h, w), limits)
    residual_map = np.full((h, w), np.nan)
    residual_map[rows, cols] = residual
    threshold, reason = misalignment_threshold(tiles["noise_px"], limits)
    above = (within - chance) / (1 - chance) if chance < 1 else 0.0
    return {
        "direction": f"{truth_a.camera}->{truth_b.camera}",
        "passed": bool(
            len(residual) > 0
            and above >= limits.photometric_min_above_chance
            and tiles["misalignment_px"] is not None
            and tiles["misalignment_px"] <= threshold
        ),
        "count": int(len(residual)),
        "excluded_view_dependent": counts["excluded_view_dependent"],
        "median_abs": float(np.median(magnitude)) if len(residual) else None,
        "fraction_within": within,
        "chance_fraction": chance,
        "above_chance": float(above),
        "threshold_px": threshold,
        "threshold_reason": reason,
        **tiles,
        "field_px": field["field_px"],
        "corners_px": field["corners_px"],
        "worst_field_px": field["worst_misalignment_px"],
        "residual_map": residual_map,
        "matched": matched,
    }


def chance_fraction(y_a, y_b, rows, cols, u_b, v_b, limits: DenseThresholds = DENSE) -> float:
    """The fraction of judged pixels that agree by chance: image ``b`` sampled ``chance_shift_px`` away.

    The mean over the four displacements ``(+-s, 0)`` and ``(0, +-s)`` of the fraction of
    ``|Y_b(u_b + du, v_b + dv) - Y_a| <= photometric_tolerance`` (samples that leave the image
    are left out): flat regions agree wherever they are sampled, texture only where it is
    sampled right. 1.0 when nothing can be sampled.
    """
    s = limits.chance_shift_px
    fractions = []
    for du, dv in ((s, 0), (-s, 0), (0, s), (0, -s)):
        residual = bilinear(y_b, u_b + du, v_b + dv) - y_a[rows, cols]
        residual = residual[np.isfinite(residual)]
        if len(residual):
            fractions.append(float(np.mean(np.abs(residual) <= limits.photometric_tolerance)))
    return float(np.mean(fractions)) if fractions else 1.0


def tile_index(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], tiles: tuple[int, int]) -> np.ndarray:
    """The tile of each pixel ``(rows, cols)`` of an image of ``shape (H, W)`` cut into ``tiles`` (columns, rows).

    Tiles are numbered row by row: ``(row * down // H) * across + column * across // W``.
    """
    (h, w), (across, down) = shape, tiles
    return (np.asarray(rows) * down // h) * across + np.asarray(cols) * across // w


def tile_misalignment(
    y_a: np.ndarray,
    y_b: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    u_b: np.ndarray,
    v_b: np.ndarray,
    shape: tuple[int, int],
    limits: DenseThresholds = DENSE,
) -> dict:
    """The misalignment judged by check 3: per tile of image ``a`` the field, its median over the tiles.

    Image ``a`` is cut into ``misalignment_tiles`` (columns, rows); in each tile with at least
    ``min_tile_pixels`` judged pixels :func:`misalignment_field` is fitted to that tile's
    pixels alone and evaluated at their mean position: the tile's shift ``|delta|`` (px).
    ``misalignment_px`` is the median over the tiles: a wrong camera moves the samples by a
    smooth field that shifts most tiles, while a bias of the fit on some texture (one prop,
    a checker edge) shifts a few, which the median leaves out.

    The image's own precision (:func:`tile_noise`): each tile's quadrants (split at its
    median row and column) are fitted alone; the scatter of their four shifts about their
    mean, divided by 2 (four independent quarters), is the tile's standard error per axis.
    It contains what a per-pixel error model leaves out: the residuals of neighbouring pixels
    are correlated (one edge, one texture patch, the edge positions of an image rendered
    without antialiasing quantised to half a pixel), so the analytic standard error of a
    tile's shift is 10-100x too small (measured on tiny.toml at 160 x 96). A smooth
    misalignment moves the four quadrants alike and leaves the scatter alone. ``noise_px``
    is the median over the tiles. Returns ``misalignment_px`` (None without tiles),
    ``noise_px`` (None without a tile of 3 fitted quadrants) and ``tiles``
    ``[{tile, pixels, shift_px, noise_px}]``.
    """
    across, down = limits.misalignment_tiles
    tile = tile_index(rows, cols, shape, limits.misalignment_tiles)
    tiles = []
    stack = sampled_with_gradients(y_b)  # once for every tile's fits
    for n in range(across * down):
        sel = tile == n
        if sel.sum() < limits.min_tile_pixels:
            continue
        shift = _tile_shift(y_a, y_b, rows[sel], cols[sel], u_b[sel], v_b[sel], shape, limits, stack)
        noise = tile_noise(y_a, y_b, rows[sel], cols[sel], u_b[sel], v_b[sel], shape, limits, stack)
        tiles.append(
            {
                "tile": [n % across, n // across],
                "pixels": int(sel.sum()),
                "shift_px": [float(shift[0]), float(shift[1])],
                "noise_px": noise,
            }
        )
    shifts = [float(np.hypot(*t["shift_px"])) for t in tiles]
    noises = [t["noise_px"] for t in tiles if t["noise_px"] is not None]
    return {
        "misalignment_px": float(np.median(shifts)) if shifts else None,
        "noise_px": float(np.median(noises)) if noises else None,
        "tiles": tiles,
    }


def _tile_shift(
    y_a, y_b, rows, cols, u_b, v_b, shape, limits: DenseThresholds, with_gradients=None
) -> np.ndarray | None:
    """The affine misalignment field of these pixels alone, at their mean position: ``(du, dv)`` px."""
    h, w = shape
    iterations = limits.misalignment_iterations
    fit = misalignment_field(y_a, y_b, rows, cols, u_b, v_b, shape, iterations, with_gradients)["field_px"]
    if fit is None:
        return None
    s = float(np.mean(cols / max(w - 1, 1) * 2 - 1))
    t = float(np.mean(rows / max(h - 1, 1) * 2 - 1))
    return np.array((fit[0] + fit[1] * s + fit[2] * t, fit[3] + fit[4] * s + fit[5] * t))


def tile_noise(
    y_a, y_b, rows, cols, u_b, v_b, shape, limits: DenseThresholds = DENSE, with_gradients=None
) -> float | None:
    """A tile's shift's standard error per axis (px), from its quadrants' scatter (:func:`tile_misalignment`).

    The quadrants split the tile's pixels at their median row and column; one with fewer than
    ``min_quadrant_pixels`` is left out, and with fewer than 3 fitted quadrants the tile has
    no estimate (None). With ``q`` quadrant shifts ``d_i`` (2-vectors) and mean ``d``:
    ``sqrt(sum |d_i - d|^2 / (2 (q - 1) q))``. ``with_gradients``: as :func:`misalignment_field`'s.
    """
    with_gradients = sampled_with_gradients(y_b) if with_gradients is None else with_gradients
    row0, col0 = np.median(rows), np.median(cols)
    shifts = []
    for lower in (False, True):
        for right in (False, True):
            q = ((rows >= row0) == lower) & ((cols >= col0) == right)
            if q.sum() >= limits.min_quadrant_pixels:
                shift = _tile_shift(y_a, y_b, rows[q], cols[q], u_b[q], v_b[q], shape, limits, with_gradients)
                if shift is not None and np.isfinite(shift).all():
                    shifts.append(shift)
    if len(shifts) < 3:
        return None
    d = np.array(shifts)
    return float(np.sqrt(np.sum((d - d.mean(axis=0)) ** 2) / (2 * (len(d) - 1) * len(d))))


def misalignment_threshold(noise_px: float | None, limits: DenseThresholds = DENSE) -> tuple[float, str]:
    """Check 3's misalignment threshold for a direction whose tiles measure a shift to ``noise_px``, and why.

    ``misalignment_px`` where the image measures that well; ``misalignment_noise_factor``
    times the noise where it cannot (a small image, one rendered without antialiasing):
    a right render's median tile shift is about 1.18 times the noise (the median of a
    Rayleigh distribution), so a fixed threshold below that fails right renders by chance.
    """
    floor = limits.misalignment_noise_factor * noise_px if noise_px is not None else 0.0
    if floor <= limits.misalignment_px:
        return limits.misalignment_px, "fixed"
    return floor, (
        f"the image measures a tile's shift to {noise_px:.3f} px (its quadrants' scatter): "
        f"{limits.misalignment_px:g} px is below what it can resolve; judged at "
        f"{limits.misalignment_noise_factor:g} x that"
    )


def tukey_weights(residual: np.ndarray, good: np.ndarray) -> np.ndarray:
    """Tukey's biweight of each residual ``(N,)``: scale 1.4826 x the median ``|r|`` over ``good``, cut 4.685 x that.

    0 outside ``good`` (it may hold NaN residuals, which get weight 0 either way); all 0 where
    nothing is ``good`` (no median to scale by, and no warning about it).
    """
    if not np.any(good):
        return np.zeros(np.shape(residual))
    cut = 4.685 * (1.4826 * np.median(np.abs(residual[good])) + 1e-9)
    return np.where(good & (np.abs(residual) < cut), (1 - (residual / cut) ** 2) ** 2, 0.0)


def misalignment_field(
    y_a: np.ndarray,
    y_b: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    u_b: np.ndarray,
    v_b: np.ndarray,
    shape: tuple[int, int],
    iterations: int = 6,
    with_gradients: np.ndarray | None = None,
) -> dict:
    r"""The affine field by which image ``b`` is misaligned against the correspondence, robustly fitted.

    Model: the sample of pixel ``(c, r)`` of image ``a`` belongs at ``(u_b, v_b) + delta(s, t)``
    with ``delta = (a_0 + a_1 s + a_2 t, b_0 + b_1 s + b_2 t)`` and ``s, t`` in ``[-1, 1]``
    across image ``a``'s width and height. Gauss-Newton on ``Y_b(u_b + du, v_b + dv) -
    Y_a(c, r)`` (gradients of ``Y_b`` by central differences, resampled each iteration),
    Tukey-biweight reweighted from the second iteration on (scale: 1.4826 x the median
    absolute residual, cut-off 4.685 x that), so that fine texture and edges that the two
    pixel footprints average differently do not pull the fit. Returns the six coefficients
    (px), the field at the four corners of the image and ``worst_misalignment_px``, the
    largest ``|delta|`` at the judged pixels (None with fewer than 6 samples): where the
    field is measured, not extrapolated. ``with_gradients``: :func:`sampled_with_gradients`
    of ``y_b``, when the caller fits many tiles of one image (computed here when None).
    """
    h, w = shape
    s = cols / max(w - 1, 1) * 2 - 1
    t = rows / max(h - 1, 1) * 2 - 1
    basis = np.stack([np.ones_like(s), s, t], axis=1)
    if len(rows) < 6:
        return {"field_px": None, "corners_px": None, "worst_misalignment_px": None}
    stack = sampled_with_gradients(y_b) if with_gradients is None else with_gradients
    x = np.zeros(6)
    weights = np.ones(len(rows))
    for iteration in range(iterations):
        du, dv = basis @ x[:3], basis @ x[3:]
        at_u, at_v = u_b + du, v_b + dv
        sampled = _bilinear_channels(stack, at_u, at_v)
        residual = sampled[:, 0] - y_a[rows, cols]
        g = sampled[:, 1:]
        good = np.isfinite(residual) & np.isfinite(g).all(axis=1)
        if not good.any():  # the field moved every sample off the image (a wrong image): keep the last
            break
        if iteration > 0:
            weights = tukey_weights(residual, good)
        root = np.sqrt(np.where(good, weights, 0.0))
        design = np.nan_to_num(np.concatenate([g[:, :1] * basis, g[:, 1:] * basis], axis=1)) * root[:, None]
        # The least-squares step through its 6 x 6 normal equations (the same solution to
        # rounding, ~20x faster than an SVD of the N x 6 design; lstsq keeps a singular system's
        # minimum-norm step, as on the design itself).
        rhs = np.nan_to_num(residual) * root
        x = x - np.linalg.lstsq(design.T @ design, design.T @ rhs, rcond=None)[0]
    corners = np.array([[1.0, cs, ct] for ct in (-1.0, 1.0) for cs in (-1.0, 1.0)])
    at_corners = np.stack([corners @ x[:3], corners @ x[3:]], axis=1)
    at_pixels = np.hypot(basis @ x[:3], basis @ x[3:])
    return {
        "field_px": [float(c) for c in x],
        "corners_px": at_corners.tolist(),
        "worst_misalignment_px": float(at_pixels.max()),
    }


def check_photometric(
    cameras: Sequence[PushbroomCamera],
    data: DenseData,
    limits: DenseThresholds = DENSE,
    stride: int = 1,
    directions: Sequence[int] = (0, 1),
    judged: Any | None = None,
) -> Photometric:
    """Check 3, both ways: passes when every direction agrees well above chance and no tile is misaligned.

    A direction (:func:`photometric_direction`, its ``passed``) needs ``above_chance``
    ``(fraction_within - chance_fraction) / (1 - chance_fraction)`` at least
    ``photometric_min_above_chance`` (:func:`chance_fraction`) and its misalignment at most its
    own :func:`misalignment_threshold` (``threshold_px``, ``threshold_reason``); the check's
    ``threshold`` is the largest of the directions'.

    Returns the check and the residual map ``(H, W)`` of each direction (for the dense figure).
    """
    results = [
        photometric_direction(cameras, data, a, limits, stride, None if judged is None else judged[a])
        for a in directions
    ]
    passed = all(r["passed"] for r in results)
    worst = max((r["misalignment_px"] for r in results if r["misalignment_px"] is not None), default=None)
    rule = RULES["dense_photometric"]
    result = CheckResult(
        passed=bool(passed),
        worst=worst,
        threshold=max([rule.threshold(limits), *(r["threshold_px"] for r in results)]),
        unit=rule.unit,
        count=int(sum(r["count"] for r in results)),
        extra={
            "fraction_within": min(r["fraction_within"] for r in results),
            "above_chance": min(r["above_chance"] for r in results),
            "min_above_chance": limits.photometric_min_above_chance,
            "tolerance": limits.photometric_tolerance,
            "directions": [{k: v for k, v in r.items() if k not in ("residual_map", "matched")} for r in results],
        },
    )
    return Photometric(result, tuple(r["residual_map"] for r in results), tuple(r["matched"] for r in results))


# --- check 4 -----------------------------------------------------------------------------


def check_consistency(data: DenseData, limits: DenseThresholds = DENSE) -> CheckResult:
    """Check 4a: both cameras' points agree at every visible correspondence (interpolation explains the rest)."""

    ratios, per_direction = [], []
    for a, b in ((0, 1), (1, 0)):
        truth_a, truth_b, corr = data.truths[a], data.truths[b], data.maps[a]
        rows, cols = np.nonzero((corr.status == VISIBLE) & (truth_a.object_id != 0))
        u, v = corr.u[rows, cols], corr.v[rows, cols]
        h, w = truth_b.hit.shape
        x0, y0 = np.floor(u).astype(int), np.floor(v).astype(int)
        inside = (x0 >= 0) & (y0 >= 0) & (x0 <= w - 2) & (y0 <= h - 2)
        rows, cols, u, v, x0, y0 = rows[inside], cols[inside], u[inside], v[inside], x0[inside], y0[inside]
        corners = [truth_b.point[y0 + dy, x0 + dx] for dy in (0, 1) for dx in (0, 1)]
        same = np.ones(len(rows), dtype=bool)
        for dy in (0, 1):
            for dx in (0, 1):
                same &= truth_b.object_id[y0 + dy, x0 + dx] == truth_a.object_id[rows, cols]
        fx, fy = (u - x0)[:, None], (v - y0)[:, None]
        interpolated = (1 - fy) * ((1 - fx) * corners[0] + fx * corners[1]) + fy * (
            (1 - fx) * corners[2] + fx * corners[3]
        )
        cell = np.max([np.linalg.norm(p - q, axis=1) for n, p in enumerate(corners) for q in corners[n + 1 :]], axis=0)
        gap = np.linalg.norm(interpolated - truth_a.point[rows, cols], axis=1)
        ratio = (gap / np.maximum(cell, 1e-12))[same]
        ratios.append(ratio)
        worst = int(np.argmax(ratio)) if len(ratio) else None
        per_direction.append(
            {
                "direction": f"{truth_a.camera}->{truth_b.camera}",
                "count": int(len(ratio)),
                "worst_cells": float(ratio.max()) if len(ratio) else None,
                "worst_at": None
                if worst is None
                else {  # where: the pixel of camera a, its object id, and the point (world metres)
                    "column": int(cols[same][worst]),
                    "row": int(rows[same][worst]),
                    "object_id": int(truth_a.object_id[rows[same][worst], cols[same][worst]]),
                    "point": [float(c) for c in truth_a.point[rows[same][worst], cols[same][worst]]],
                },
                "median_gap_m": float(np.median(gap[same])) if same.any() else None,
            }
        )
    return CheckResult.of_array(RULES["dense_consistency"], np.concatenate(ratios), limits, directions=per_direction)


def check_markers(
    detections: Sequence[Sequence[Detection]], data: DenseData, limits: DenseThresholds = DENSE
) -> CheckResult:
    """Check 4b: each detected marker centroid lies on a pixel of that marker's object id."""
    found, wrong = 0, []
    total = 0
    for blobs, truth in zip(detections, data.truths, strict=True):
        h, w = truth.hit.shape
        for blob in blobs:
            if blob.touches_border:
                continue
            r, c = int(round(blob.v)), int(round(blob.u))
            if not (0 <= r < h and 0 <= c < w):
                continue
            total += 1
            if truth.object_id[r, c] == blob.feature_id:
                found += 1
            else:
                wrong.append(
                    {
                        "camera": truth.camera,
                        "feature": int(blob.feature_id),
                        "u": float(blob.u),
                        "v": float(blob.v),
                        "object_id": int(truth.object_id[r, c]),
                    }
                )
    fraction = found / total if total else 0.0
    rule = RULES["dense_markers"]
    return CheckResult(
        passed=bool(total) and fraction >= limits.marker_id_fraction,
        worst=1.0 - fraction,
        threshold=rule.threshold(limits),
        unit=rule.unit,
        count=total,
        extra={"on_own_id": found, "off": wrong},
    )


@dataclass(frozen=True)
class Photometric:
    """Check 3's result and its residual maps: ``residual_maps`` one ``(H, W)`` per direction (NaN: not judged);
    ``matched`` per direction what :func:`matched_pixels` returned (for :func:`validate.pose_fit.estimate_pose`)."""

    check: CheckResult
    residual_maps: tuple
    matched: tuple = ()
