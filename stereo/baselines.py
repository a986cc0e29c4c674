"""The baselines the curve matcher is scored beside: what generic tools make of a pushbroom pair.

Each is a matcher (:mod:`stereo.registry`): ``baseline(pair, *, depth_range=None) ->
(u2, v2, valid)``, ``(H1, W)`` per pixel of camera 1 (``u2`` column = time, ``v2`` row in
camera 2, pixels). They see the panoramas as 8-bit display luminance (sRGB-encoded), which
is what OpenCV's matchers are built for. Where the two detectors have different heights,
camera 2's panorama is resized to camera 1's rows for the whole-image baselines (1, 2) and
rows map back by ``v2 = (v + 0.5) H2 / H1 - 0.5``.

1. :func:`sgbm_rectified`: OpenCV ``StereoSGBM`` on the panoramas as if they were a
   rectified pair: ``u2 = u1 - d``, ``v2 = v1``. The disparity range covers the columns the
   depth range allows (:func:`offset_range`), negative disparities through ``minDisparity``.
2. :func:`dis_flow`: OpenCV DIS optical flow (medium preset), an unconstrained 2D
   correspondence ``(u2, v2) = (u1, v1) + flow``.
3. :func:`affine_tiles`: what satellite pipelines (S2P) do with pushbroom pairs. Per tile of
   camera 1, rays of a grid of the tile's pixels at depths across the depth range give world
   points; each camera is approximated by the affine camera ``x = M X + m`` fitted to them
   by least squares (camera 2 through ``PushbroomCamera.project``, Eq. 6 and Eq. 2); the
   affine epipolar lines are parallel (direction ``M2 n1``, ``n1`` the null vector of
   ``M1``), so rotating image 1 to make them horizontal and mapping image 2 by the affine map
   that puts each point on the same row rectifies the tile pair; ``StereoSGBM`` matches it
   and the disparities map back through the inverse of image 2's map.

The depth range is the user's, or the curve matcher's default (from sparse matches of the
pair, :mod:`stereo.labels`), never the ground truth.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np

from core.colour import srgb_from_linear

from . import labels
from .pair import StereoError, StereoPair

logger = logging.getLogger(__package__)

#: StereoSGBM settings of both SGBM baselines (OpenCV's sample values): block side (px) and
#: the smoothness penalties ``P1 = 8 * 1 * b^2``, ``P2 = 32 * 1 * b^2`` for one channel.
SGBM_BLOCK = 5
SGBM_UNIQUENESS = 10
SGBM_SPECKLE_WINDOW = 100
SGBM_SPECKLE_RANGE = 2
SGBM_DISP12_MAX_DIFF = 1
#: Columns of margin added to each end of a disparity range.
DISPARITY_MARGIN = 2
#: The S2P-style baseline: tile side in camera-1 pixels, the grid of pixels per tile side and
#: the depths across the range at which the affine cameras are fitted, and the context
#: (pixels) rectified around each tile.
TILE = 96
FIT_GRID = 6
FIT_DEPTHS = 6
TILE_CONTEXT = 16


def display8(linear: np.ndarray) -> np.ndarray:
    """``(H, W)`` uint8 sRGB-encoded luminance of a linear RGB ``(H, W, 3)`` (or luminance ``(H, W)``) image."""
    image = np.asarray(linear, dtype=np.float64)
    luminance = image @ np.array([0.2126, 0.7152, 0.0722]) if image.ndim == 3 else image
    return np.round(255.0 * srgb_from_linear(np.clip(luminance, 0.0, 1.0))).astype(np.uint8)


def same_rows(pair: StereoPair) -> tuple[np.ndarray, np.ndarray, float]:
    """Both panoramas as 8-bit luminance with camera 1's rows; the row scale ``H2 / H1``."""
    first, second = display8(pair.images[0]), display8(pair.images[1])
    h1, h2 = first.shape[0], second.shape[0]
    if h2 != h1:
        interpolation = cv2.INTER_AREA if h2 > h1 else cv2.INTER_LINEAR
        second = cv2.resize(second, (second.shape[1], h1), interpolation=interpolation)
    return first, second, h2 / h1


def _rows_back(v: np.ndarray, scale: float) -> np.ndarray:
    return (v + 0.5) * scale - 0.5 if scale != 1.0 else v


# --- the depth range and what it allows -------------------------------------------------

_RANGES: dict[str, tuple[float, float]] = {}


def default_depth_range(pair: StereoPair) -> tuple[float, float]:
    """The curve matcher's default depth range of ``pair``, metres (sparse matches, never the truth), cached."""
    key = str(pair.folder.resolve())
    if key not in _RANGES:
        _RANGES[key] = tuple(float(z) for z in labels.depth_range(pair))
    return _RANGES[key]


def _checked_range(pair: StereoPair, depth_range) -> tuple[float, float]:
    z_min, z_max = default_depth_range(pair) if depth_range is None else (float(x) for x in depth_range)
    if not (0 < z_min < z_max and math.isfinite(z_max)):
        raise StereoError(f"depth_range: expected 0 < z_min < z_max (metres), got ({z_min}, {z_max})")
    return z_min, z_max


def _observe(camera, points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` ``(u, v)`` of each world point in ``camera``: its first visible observation, else
    the first in front and inside the time range; NaN where there is none (Eq. 6, Eq. 2)."""
    obs = camera.project(points, samples_per_column=4)
    out = np.full((len(points), 2), np.nan)
    usable = obs.in_front & obs.in_time
    for rank in (usable & ~obs.visible, obs.visible):  # the later assignment wins: visible first
        index = np.flatnonzero(rank)[::-1]  # reversed, so the first one in time is written last
        out[obs.point[index]] = np.stack([obs.u[index], obs.v[index]], axis=-1)
    return out


def _rays_at_depths(camera, u: np.ndarray, v: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """World points ``(N, D, 3)`` at depth ``z_k`` = each of ``depths`` on the rays of pixels ``(u, v)`` ``(N,)``."""
    origin, direction = camera.ray(u, v)
    return origin[:, None, :] + depths[None, :, None] * direction[:, None, :]


def offset_range(pair: StereoPair, depth_range=None, grid: int = 12, depths: int = 8) -> tuple[float, float]:
    """Columns ``(lo, hi)``: the range of ``u2 - u1`` over camera 1's pixels and the depth range.

    Sampled on a ``grid x grid`` lattice of pixels (corners included) at ``depths`` depths,
    spaced evenly in inverse depth (disparity is near-linear in it), projected into camera 2.
    """
    z_min, z_max = _checked_range(pair, depth_range)
    h, w = pair.shape
    u, v = np.meshgrid(np.linspace(0, w - 1, grid), np.linspace(0, h - 1, grid))
    z = 1.0 / np.linspace(1.0 / z_min, 1.0 / z_max, depths)
    points = _rays_at_depths(pair.cameras[0], u.ravel(), v.ravel(), z)
    seen = _observe(pair.cameras[1], points.reshape(-1, 3)).reshape(len(u.ravel()), depths, 2)
    du = seen[..., 0] - u.ravel()[:, None]
    if not np.isfinite(du).any():
        raise StereoError(
            f"{pair.folder}: depth_range: no point of camera 1 at {z_min:g}-{z_max:g} m is seen by camera 2"
        )
    return float(np.nanmin(du)), float(np.nanmax(du))


def _sgbm(min_disparity: int, num_disparities: int, mode: int = cv2.STEREO_SGBM_MODE_SGBM):
    b = SGBM_BLOCK
    return cv2.StereoSGBM_create(
        mode=mode,
        minDisparity=min_disparity,
        numDisparities=num_disparities,
        blockSize=b,
        P1=8 * b * b,
        P2=32 * b * b,
        disp12MaxDiff=SGBM_DISP12_MAX_DIFF,
        uniquenessRatio=SGBM_UNIQUENESS,
        speckleWindowSize=SGBM_SPECKLE_WINDOW,
        speckleRange=SGBM_SPECKLE_RANGE,
    )


def disparity_settings(d_lo: float, d_hi: float) -> tuple[int, int]:
    """``(minDisparity, numDisparities)`` covering disparities ``[d_lo, d_hi]`` with the margin (a multiple of 16)."""
    low = math.floor(d_lo) - DISPARITY_MARGIN
    count = math.ceil(d_hi) + DISPARITY_MARGIN + 1 - low
    return low, 16 * math.ceil(count / 16)


def sgbm_labels(pair: StereoPair, depth_range=None) -> tuple[int, int]:
    """``(minDisparity, numDisparities)`` of :func:`sgbm_rectified` on ``pair`` (``d = u1 - u2``).

    Disparities beyond what a panorama of ``W`` columns can hold (OpenCV needs
    ``W - (minDisparity + numDisparities) > block / 2``: a turning camera's offsets span the
    whole panorama) are left out of the range.
    """
    lo, hi = offset_range(pair, depth_range)
    width = pair.shape[1]
    limit = width - SGBM_BLOCK // 2 - 1
    low, count = disparity_settings(max(-hi, -limit), min(-lo, limit - 16))
    while low + count > limit and count > 16:
        count -= 16
    return low, count


def run_sgbm(
    left: np.ndarray, right: np.ndarray, min_disparity: int, num_disparities: int, paths: int = 5
) -> np.ndarray:
    """``(H, W)`` float64 disparity ``d = x_left - x_right`` of OpenCV's StereoSGBM; NaN where it finds none.

    ``paths``: 5 (OpenCV's default ``MODE_SGBM``, the baseline) or 8 (``MODE_HH``, the full
    8-path aggregation the curve matcher does; the speed benchmark times both).
    :class:`StereoError` when OpenCV refuses the images or the range (its message on one line).
    """
    if paths not in (5, 8):
        raise ValueError(f"paths: expected 5 (MODE_SGBM) or 8 (MODE_HH), got {paths}")
    mode = cv2.STEREO_SGBM_MODE_SGBM if paths == 5 else cv2.STEREO_SGBM_MODE_HH
    try:
        raw = _sgbm(min_disparity, num_disparities, mode).compute(left, right)
    except cv2.error as error:
        message = " ".join(str(error).split())
        raise StereoError(
            f"StereoSGBM: minDisparity {min_disparity}, numDisparities {num_disparities} on "
            f"{left.shape[1]} x {left.shape[0]}: {message}"
        ) from None
    disparity = raw.astype(np.float64) / 16.0
    disparity[raw < 16 * min_disparity] = np.nan
    return disparity


def sgbm_rectified(pair: StereoPair, *, depth_range=None):
    """Baseline 1: StereoSGBM as if the pair were rectified (``v2 = v1``, ``u2 = u1 - d``); ``(u2, v2, valid)``."""
    first, second, scale = same_rows(pair)
    low, count = sgbm_labels(pair, depth_range)
    logger.info(f"{pair.name}: sgbm: disparities {low} .. {low + count - 1} ({count} labels)")
    disparity = run_sgbm(first, second, low, count)
    h, w = pair.shape
    v1, u1 = np.mgrid[0:h, 0:w].astype(np.float64)
    u2, v2 = u1 - disparity, _rows_back(v1, scale)
    valid = np.isfinite(disparity) & (u2 >= -0.5) & (u2 <= w - 0.5)
    return np.where(valid, u2, np.nan), np.where(valid, v2, np.nan), valid


def dis_flow(pair: StereoPair, *, depth_range=None):
    """Baseline 2: OpenCV DIS optical flow (medium preset) from camera 1 to camera 2; ``(u2, v2, valid)``."""
    del depth_range  # unconstrained: the flow searches everywhere
    first, second, scale = same_rows(pair)
    flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(first, second, None)
    h, w = pair.shape
    v1, u1 = np.mgrid[0:h, 0:w].astype(np.float64)
    u2 = u1 + flow[..., 0]
    v2 = _rows_back(v1 + flow[..., 1], scale)
    h2 = pair.images[1].shape[0]
    valid = np.isfinite(u2) & np.isfinite(v2) & (u2 >= -0.5) & (u2 <= w - 0.5) & (v2 >= -0.5) & (v2 <= h2 - 0.5)
    return np.where(valid, u2, np.nan), np.where(valid, v2, np.nan), valid


# --- 3: S2P-style affine tiles -------------------------------------------------------------


@dataclass(frozen=True)
class AffineTile:
    """The affine epipolar rectification of one tile of camera 1.

    Attributes
    ----------
    rect1, rect2 : (2, 3) float64     image ``(u, v)`` -> rectified ``(x, y)`` of camera 1 / 2:
                                      a point of the tile's depth range has the same ``y`` in both
    disparity : (float, float)        range of ``x1 - x2`` over the fitted points
    residual_px : float               RMS of the affine cameras' fit to the pushbroom cameras
    """

    rect1: np.ndarray
    rect2: np.ndarray
    disparity: tuple[float, float]
    residual_px: float


def _affine_camera(points: np.ndarray, image: np.ndarray) -> tuple[np.ndarray, float]:
    """``(P (4, 2), rms)``: least squares ``image (N, 2) ~ [points, 1] (N, 4) @ P``."""
    design = np.hstack([points, np.ones((len(points), 1))])
    solution, *_ = np.linalg.lstsq(design, image, rcond=None)
    rms = float(np.sqrt(np.mean(np.sum((design @ solution - image) ** 2, axis=1))))
    return solution, rms


def fit_tile(pair: StereoPair, columns: range, rows: range, depth_range) -> AffineTile | None:
    """The affine rectification of the tile ``rows x columns`` of camera 1 over ``depth_range``; None when
    camera 2 sees too little of it or the affine epipolar geometry is degenerate (no baseline)."""
    cam1, cam2 = pair.cameras
    z_min, z_max = depth_range
    u, v = np.meshgrid(
        np.linspace(columns.start, columns.stop - 1, FIT_GRID), np.linspace(rows.start, rows.stop - 1, FIT_GRID)
    )
    u, v = u.ravel(), v.ravel()
    depths = 1.0 / np.linspace(1.0 / z_min, 1.0 / z_max, FIT_DEPTHS)
    points = _rays_at_depths(cam1, u, v, depths)  # (N, D, 3)
    x1 = np.broadcast_to(np.stack([u, v], axis=-1)[:, None, :], points.shape[:2] + (2,))
    x2 = _observe(cam2, points.reshape(-1, 3)).reshape(points.shape[:2] + (2,))
    keep = np.isfinite(x2).all(axis=-1)
    if keep.sum() < 12:
        return None
    world, x1, x2 = points[keep], x1[keep], x2[keep]
    p1, rms1 = _affine_camera(world, x1)
    p2, rms2 = _affine_camera(world, x2)
    m1, m2 = p1[:3].T, p2[:3].T  # (2, 3): x = M X + m
    n1, n2 = np.cross(m1[0], m1[1]), np.cross(m2[0], m2[1])  # the affine cameras' projection directions
    e1 = m1 @ n2  # epipolar direction in image 1 (camera 2's rays seen by camera 1)
    if np.linalg.norm(e1) < 1e-9 * np.linalg.norm(m1) * np.linalg.norm(n2) or np.linalg.norm(m2 @ n1) == 0:
        return None
    e1 = e1 / np.linalg.norm(e1)
    rect1 = np.array([[e1[0], e1[1], 0.0], [-e1[1], e1[0], 0.0]])
    r1 = x1 @ rect1[:, :2].T  # rectified (x, y) of camera 1's samples
    design2 = np.hstack([x2, np.ones((len(x2), 1))])
    y_row, *_ = np.linalg.lstsq(design2, r1[:, 1], rcond=None)
    # x: camera 2's samples of the middle depth onto camera 1's x (a shear / scale / shift),
    # so that disparities stay small; the middle depth's samples span the tile in 2D.
    middle_rows = np.flatnonzero(np.nonzero(keep)[1] == FIT_DEPTHS // 2)
    if len(middle_rows) < 3:
        return None
    x_row, *_ = np.linalg.lstsq(design2[middle_rows], r1[middle_rows, 0], rcond=None)
    rect2 = np.vstack([x_row, y_row])
    if abs(np.linalg.det(rect2[:, :2])) < 1e-9:
        return None
    r2 = design2 @ rect2.T
    d = r1[:, 0] - r2[:, 0]
    return AffineTile(rect1, rect2, (float(d.min()), float(d.max())), float(math.hypot(rms1, rms2)))


def _apply(affine: np.ndarray, u, v):
    return affine[0, 0] * u + affine[0, 1] * v + affine[0, 2], affine[1, 0] * u + affine[1, 1] * v + affine[1, 2]


def _invert(affine: np.ndarray) -> np.ndarray:
    return cv2.invertAffineTransform(affine.astype(np.float64))


def match_tile(first: np.ndarray, second: np.ndarray, tile: AffineTile, columns: range, rows: range):
    """``(u2, v2)`` ``(len(rows), len(columns))`` of the tile's pixels by SGBM on the rectified tile pair; NaN: none."""
    low, count = disparity_settings(*tile.disparity)
    c = TILE_CONTEXT
    corners_u = np.array([columns.start - c, columns.stop - 1 + c] * 2, dtype=np.float64)
    corners_v = np.array([rows.start - c] * 2 + [rows.stop - 1 + c] * 2, dtype=np.float64)
    x, y = _apply(tile.rect1, corners_u, corners_v)
    x0, y0 = math.floor(x.min()), math.floor(y.min())
    left = max(low + count, 0) + SGBM_BLOCK  # the left image's first column SGBM can match
    width = int(math.ceil(x.max()) - x0 + 1 + left + max(-low, 0) + SGBM_BLOCK)
    height = int(math.ceil(y.max()) - y0 + 1)
    shift = np.array([[1.0, 0.0, left - x0], [0.0, 1.0, -y0]])
    to_canvas = lambda affine: shift @ np.vstack([affine, [0.0, 0.0, 1.0]])  # noqa: E731
    warp = lambda image, affine: cv2.warpAffine(  # noqa: E731
        image, to_canvas(affine), (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )
    disparity = run_sgbm(warp(first, tile.rect1), warp(second, tile.rect2), low, count)
    v1, u1 = np.mgrid[rows.start : rows.stop, columns.start : columns.stop].astype(np.float64)
    x1, y1 = _apply(tile.rect1, u1, v1)
    col = np.clip(np.round(x1 - x0 + left).astype(int), 0, width - 1)
    row = np.clip(np.round(y1 - y0).astype(int), 0, height - 1)
    d = disparity[row, col]
    u2, v2 = _apply(_invert(tile.rect2), x1 - d, y1)
    return u2, v2


def affine_tiles(pair: StereoPair, *, depth_range=None):
    """Baseline 3: S2P-style affine rectification per tile of :data:`TILE` pixels, StereoSGBM; ``(u2, v2, valid)``."""
    z_range = _checked_range(pair, depth_range)
    first, second = display8(pair.images[0]), display8(pair.images[1])
    h, w = pair.shape
    h2 = second.shape[0]
    u2 = np.full((h, w), np.nan)
    v2 = np.full((h, w), np.nan)
    skipped = 0
    residuals = []
    for r0 in range(0, h, TILE):
        for c0 in range(0, w, TILE):
            rows, columns = range(r0, min(r0 + TILE, h)), range(c0, min(c0 + TILE, w))
            tile = fit_tile(pair, columns, rows, z_range)
            if tile is None:
                skipped += 1
                continue
            residuals.append(tile.residual_px)
            tu, tv = match_tile(first, second, tile, columns, rows)
            u2[rows.start : rows.stop, columns.start : columns.stop] = tu
            v2[rows.start : rows.stop, columns.start : columns.stop] = tv
    logger.info(
        f"{pair.name}: affine: {len(residuals)} tiles of {TILE} px matched, {skipped} skipped; "
        f"affine fit RMS {np.median(residuals) if residuals else float('nan'):.2f} px (median over tiles)"
    )
    valid = np.isfinite(u2) & np.isfinite(v2) & (u2 >= -0.5) & (u2 <= w - 0.5) & (v2 >= -0.5) & (v2 <= h2 - 0.5)
    return np.where(valid, u2, np.nan), np.where(valid, v2, np.nan), valid
