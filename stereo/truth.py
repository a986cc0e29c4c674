"""The dense ground truth of a pair as the evaluation reads it: where each pixel of camera 1 is seen in camera 2.

Every array is ``(H1, W)``, row ``v1``, column ``u1`` of camera 1 (pixel centres at
integers). The truth is ``render.dense``'s (docs/render.md, "Dense ground truth"): the
correspondence ``cam1_to_cam2.npz`` (every observation of the point each pixel-centre ray
hits, with its status) and camera 1's ``cam1.dense.npz`` (its depth ``z_k``).

Textureless pixels are found from camera 1's image alone (:func:`textureless_mask`): where
the root mean square of the horizontal luminance gradient over the matcher's window is below
:data:`TEXTURELESS_GRADIENT`. The search runs along the epipolar curves, which are close to
rows (``u2 = u1 + d``), so a window without variation along ``u`` has no cost minimum to
find, whatever matcher runs there.

The visible pixels are also split into **regions** by what makes a pixel hard for any window
matcher, from the truth alone (:func:`region_map`, the names in :data:`REGIONS`), as
Middlebury's evaluation reports its pixels near depth discontinuities apart:

- ``edges``: within :data:`EDGE_RADIUS` px (the matcher's window half-width) of an edge of
  the correspondence, a pixel where it does not continue its neighbours' (the second
  difference of ``u2`` or ``v2`` along a row or a column above :data:`EDGE_JUMP_PX`: a depth
  edge, or a crease where two surfaces meet at an angle, such as the wall and the ceiling)
  or whose neighbour camera 2 does not see; a window there sees two surfaces;
- elsewhere by the **scale change** between the two cameras along the search,
  ``max(|du2/du1|, 1 / |du2/du1|)`` (central differences along the row): ``interior`` at most
  :data:`SCALE_BINS` [0] (both cameras see the surface at about the same size),
  ``scale_1.5_2.5`` up to :data:`SCALE_BINS` [1], ``scale_over_2.5`` above (one camera sees
  the surface compressed: one of its pixels spans several of the other's).

Every visible pixel is in exactly one region.

>>> u2 = np.array([[0.0, 1.0, 2.0, 3.0, 4.0, 20.0, 23.0, 26.0, 29.0, 32.0]])
>>> names = [REGIONS[i] for i in region_map(u2, np.zeros_like(u2), np.ones(u2.shape, bool), radius=1)[0]]
>>> [(name, names.count(name)) for name in REGIONS]  # the jump between 4 and 20, then 3x stretched
[('interior', 3), ('edges', 4), ('scale_1.5_2.5', 0), ('scale_over_2.5', 3)]
>>> names.index("edges"), names.index("scale_over_2.5")
(3, 7)
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.colour import srgb_from_linear
from render import dense

from .pair import StereoError, StereoPair
from .tolerances import MATCHER

#: Correspondence status codes (render.dense): the evaluation's three groups of pixels.
NO_POINT, VISIBLE, OCCLUDED, OUTSIDE, BEHIND = (
    dense.NO_POINT,
    dense.VISIBLE,
    dense.OCCLUDED,
    dense.OUTSIDE,
    dense.BEHIND,
)

#: Pixels: side of the square window over which texture is measured (the curve matcher's
#: cost window).
TEXTURE_WINDOW = MATCHER.window
#: Display (sRGB-encoded) luminance per pixel, 0..1: a window whose RMS horizontal gradient
#: is below this (a quarter of one 8-bit level per pixel) is textureless.
TEXTURELESS_GRADIENT = 0.25 / 255
#: Regions of the visible pixels (module docstring), in the order of :func:`region_map`'s codes.
REGIONS = ("interior", "edges", "scale_1.5_2.5", "scale_over_2.5")
#: Pixels: a correspondence whose second difference along a row or column exceeds this is a
#: edge, a jump or a crease (a plane's correspondence is close to linear: its second difference is ~0).
EDGE_JUMP_PX = 1.0
#: Pixels: how far from an edge a pixel is counted in ``edges`` (the window's half-width).
EDGE_RADIUS = TEXTURE_WINDOW // 2
#: The scale change bounds of ``interior`` and ``scale_1.5_2.5``.
SCALE_BINS = (1.5, 2.5)


@dataclass(frozen=True)
class PairTruth:
    """The ground truth of camera 1's pixels in camera 2, ``(H1, W)``.

    Attributes
    ----------
    u2, v2 : float64        the primary observation in camera 2 (column = time, row), pixels;
                            NaN where there is none (render.dense: the first visible
                            observation, else the first occluded, else outside, else behind)
    status : uint8          its status: 0 no point, 1 visible, 2 occluded, 3 outside, 4 behind
    z_k : float64           depth of the pixel's point in camera 1 along ``k(u1)``, metres; NaN: no hit
    textureless : bool      camera 1's image has no texture along ``u`` here (:func:`textureless_mask`)
    all_u, all_v : (H1, W, K) float64   every *visible* observation of the point in camera 2
                            (a turning camera can see a point twice); NaN padding
    surface : (H1, W) int16 index into ``surfaces`` of the object the pixel sees (-1: none)
    surfaces : tuple of str the scene's objects grouped by name without a trailing number
                            (``Room_floor``, ``Room_prop``, ``Feature``, ...; docs/scenes.md)
    region : (H1, W) int8   index into :data:`REGIONS` of each visible pixel (-1 elsewhere;
                            :func:`region_map`); None when not computed
    """

    u2: np.ndarray
    v2: np.ndarray
    status: np.ndarray
    z_k: np.ndarray
    textureless: np.ndarray
    all_u: np.ndarray
    all_v: np.ndarray
    surface: np.ndarray | None = None
    surfaces: tuple = ()
    region: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.status.shape)

    @property
    def visible(self) -> np.ndarray:
        return self.status == VISIBLE


def textureless_mask(
    linear_rgb: np.ndarray, window: int = TEXTURE_WINDOW, threshold: float = TEXTURELESS_GRADIENT
) -> np.ndarray:
    """``(H, W)`` bool: where the window's RMS horizontal gradient of display luminance is below ``threshold``.

    ``linear_rgb`` ``(H, W, 3)`` linear RGB in ``[0, 1]`` (or ``(H, W)`` linear luminance).
    The luminance is sRGB-encoded first, so the threshold is in the display levels the image
    was quantised to; the gradient is the central difference along ``u`` (columns), its square
    averaged over a ``window x window`` box (edges replicated).
    """
    image = np.asarray(linear_rgb, dtype=np.float64)
    luminance = image @ np.array([0.2126, 0.7152, 0.0722]) if image.ndim == 3 else image
    encoded = srgb_from_linear(np.clip(luminance, 0.0, 1.0))
    padded = np.pad(encoded, ((0, 0), (1, 1)), mode="edge")
    gradient = 0.5 * (padded[:, 2:] - padded[:, :-2])
    energy = _box_mean(gradient**2, window)
    return np.sqrt(np.maximum(energy, 0.0)) < threshold  # a summed-area table can round a flat box below 0


def region_map(
    u2: np.ndarray, v2: np.ndarray, visible: np.ndarray, radius: int = EDGE_RADIUS, jump: float = EDGE_JUMP_PX
) -> np.ndarray:
    """``(H, W)`` int8: each visible pixel's index into :data:`REGIONS`, -1 where not visible.

    ``u2, v2`` ``(H, W)`` float: the correspondence in camera 2 (pixels, NaN where none) and
    ``visible`` ``(H, W)`` bool its visible pixels (module docstring: edges within
    ``radius`` px, else the scale change along the row).
    """
    u2, v2 = np.asarray(u2, dtype=np.float64), np.asarray(v2, dtype=np.float64)
    visible = np.asarray(visible, dtype=bool)
    for name, array in (("v2", v2), ("visible", visible)):
        if array.shape != u2.shape:
            raise ValueError(f"{name}: expected the shape of u2 {u2.shape}, got {array.shape}")
    height, width = u2.shape
    u, v = np.where(visible, u2, np.nan), np.where(visible, v2, np.nan)
    edge = ~visible
    with np.errstate(invalid="ignore"):
        for axis in (0, 1):
            if u.shape[axis] < 3:
                continue
            broken = (np.abs(np.diff(u, 2, axis=axis)) > jump) | (np.abs(np.diff(v, 2, axis=axis)) > jump)
            broken |= ~np.isfinite(np.diff(u, 2, axis=axis) + np.diff(v, 2, axis=axis))
            pad = [(0, 0), (0, 0)]
            pad[axis] = (1, 1)
            edge |= np.pad(broken, pad, constant_values=False)
        near = _within(edge, radius)
        slope = np.abs(np.gradient(u, axis=1)) if width > 1 else np.full(u.shape, np.nan)
        scale = np.maximum(slope, 1.0 / slope)
    region = np.full((height, width), -1, dtype=np.int8)
    region[visible] = REGIONS.index("edges")
    far = visible & ~near & np.isfinite(scale)
    region[far & (scale <= SCALE_BINS[0])] = REGIONS.index("interior")
    region[far & (scale > SCALE_BINS[0]) & (scale <= SCALE_BINS[1])] = REGIONS.index("scale_1.5_2.5")
    region[far & (scale > SCALE_BINS[1])] = REGIONS.index("scale_over_2.5")
    return region


def _within(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` grown by ``radius`` pixels (a square; Chebyshev distance at most ``radius``).

    The box of :func:`_box_mean` over the mask's 0 / 1 (exact integers in float64): a replicated
    edge value lies no farther from a pixel than the edge pixel it copies, so the box holds a
    mask pixel exactly where one lies within ``radius``.
    """
    if radius <= 0:
        return mask.copy()
    return _box_mean(mask.astype(np.float64), 2 * radius + 1) > 0


def _box_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean over a ``window x window`` box centred on each pixel, edges replicated (summed-area table)."""
    r = window // 2
    padded = np.pad(values, r, mode="edge")
    table = np.zeros((padded.shape[0] + 1, padded.shape[1] + 1))
    table[1:, 1:] = padded.cumsum(0).cumsum(1)
    h, w = values.shape
    n = 2 * r + 1
    total = table[n : n + h, n : n + w] - table[:h, n : n + w] - table[n : n + h, :w] + table[:h, :w]
    return total / (n * n)


def truth_files(folder: Path) -> tuple[Path, Path]:
    """``(cam1.dense.npz, cam1_to_cam2.npz)`` in a pair's folder."""
    return Path(folder) / "cam1.dense.npz", Path(folder) / "cam1_to_cam2.npz"


def require_truth(folder: Path) -> tuple[Path, Path]:
    """The two files of :func:`truth_files`; :class:`StereoError` ``<folder>: no dense ground truth`` if missing."""
    paths = truth_files(folder)
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise StereoError(
            f"{folder}: no dense ground truth ({', '.join(missing)} missing; "
            "render without --no-dense: python -m render SCENARIO --out DIR)"
        )
    return paths


def load_truth(pair: StereoPair) -> PairTruth:
    """The dense ground truth of ``pair`` (camera 1 -> camera 2).

    Raises
    ------
    StereoError
        ``"<folder>: no dense ground truth (...)"`` when the files are missing, the
        render.dense message (file and field) when they cannot be read, and a shape that is
        not camera 1's.
    """
    depth_path, corr_path = require_truth(pair.folder)
    try:
        corr = dense.load_correspondence(corr_path)
        depth = dense.load(depth_path)
    except dense.DenseError as error:
        raise StereoError(str(error)) from None
    if corr.source != "cam1" or corr.target != "cam2":
        raise StereoError(f"{corr_path}: source, target: expected cam1 -> cam2, got {corr.source} -> {corr.target}")
    for path, name, array in ((corr_path, "status", corr.status), (depth_path, "z_k", depth.z_k)):
        if array.shape != pair.shape:
            raise StereoError(f"{path}: {name}: expected camera 1's shape {pair.shape}, got {array.shape}")
    visible_all = corr.all_status == VISIBLE
    surface, surfaces = surface_groups(depth.object_id, depth.object_ids, depth.object_names)
    return PairTruth(
        u2=np.asarray(corr.u, dtype=np.float64),
        v2=np.asarray(corr.v, dtype=np.float64),
        status=np.asarray(corr.status, dtype=np.uint8),
        z_k=np.asarray(depth.z_k, dtype=np.float64),
        textureless=textureless_mask(pair.images[0]),
        all_u=np.where(visible_all, corr.all_u, np.nan),
        all_v=np.where(visible_all, corr.all_v, np.nan),
        surface=surface,
        surfaces=surfaces,
        region=region_map(corr.u, corr.v, corr.status == VISIBLE),
    )


def surface_groups(object_id: np.ndarray, ids: np.ndarray, names: np.ndarray) -> tuple[np.ndarray, tuple]:
    """``(surface (H, W) int16, surfaces)``: each pixel's object grouped by its name without a trailing ``_<n>``."""
    group_of = {int(i): re.sub(r"_\d+$", "", str(n)) for i, n in zip(ids.tolist(), names.tolist(), strict=True)}
    surfaces = tuple(sorted(set(group_of.values())))
    lookup = {i: surfaces.index(g) for i, g in group_of.items()}
    surface = np.full(object_id.shape, -1, np.int16)
    for i, index in lookup.items():
        surface[object_id == i] = index
    return surface, surfaces


def as_matcher(truth: PairTruth):
    """``(u2, v2, valid)`` of the truth itself on its visible pixels (what a perfect matcher returns)."""
    visible = truth.visible
    return np.where(visible, truth.u2, np.nan), np.where(visible, truth.v2, np.nan), visible.copy()
