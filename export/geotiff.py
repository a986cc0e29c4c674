"""``python -m export geotiff PAIR_DIR --out DIR``: a rendered pair as the satellite tools read it.

Writes into ``DIR`` (docs/export.md):

- ``cam1.tif``, ``cam2.tif``: each panorama as a GeoTIFF, RGB, the PNG's stored (sRGB) values
  at its bit depth, with its RPC00B in GDAL's ``RPC`` metadata (the GeoTIFF RPC tag), fitted to
  the exact model (:func:`export.rpc.fit_rpc`); no geotransform (an RPC image is not map-aligned);
- ``dsm.tif``: the DSM from the dense ground truth of both cameras, float32, WGS84 longitude /
  latitude (EPSG:4326, north up), ellipsoidal heights in metres, NaN where nothing was seen;
- ``export.json``: the tangent plane's origin, the height range of the fit, per camera the fit
  errors (:meth:`export.rpc.RPCFit.as_dict`) and the fit error at every pixel's ground point;
- ``figures/<pair>-export.png``: both images, the DSM, the fit error over each footprint.

The pair is read through the public loaders only: :meth:`core.sidecar.Sidecar.load`,
:func:`validate.images.read_panorama`, :func:`render.dense.load`.

GDAL's pixel convention: GDAL's RPC transformer takes an RPC's line / sample as pixel
*centres* at integers (CONVENTIONS.md's) and returns corner-based coordinates, ours + 0.5
(measured: 1e-13 px), so the RPC is written in our coordinates unchanged.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import CAMERA_NAMES
from core.files import atomic, write_json
from core.sidecar import Sidecar
from render import dense
from validate.images import read_panorama

from .rpc import DEFAULT_GOAL, FitGoal, RPCFit, RPCRefused, fit_rpc
from .tangent import TangentPlane

logger = logging.getLogger(__package__)

#: The origin of the tangent plane where the sidecar states none: lon, lat (degrees), ellipsoidal height (m) of world 0.
DEFAULT_ORIGIN = (5.72, 45.19, 0.0)
#: The terrain's statement of its origin in the scene text (scenes/terrain.py, ``origin_text``).
_ORIGIN = re.compile(r"^#declare Terrain_origin = <([^,>]+), ([^,>]+), ([^,>]+)>;", re.MULTILINE)


def stated_origin(sidecar: Sidecar) -> tuple[float, float, float] | None:
    """The tangent plane's origin the sidecar's scene text states (``#declare Terrain_origin``), or None."""
    text = sidecar.scene.text or ""
    found = _ORIGIN.search(text)
    if found is None:
        return None
    try:
        return tuple(float(x) for x in found.groups())
    except ValueError:
        raise ExportError(
            f"{sidecar.path}: scene.text: Terrain_origin: expected three numbers, got {found.group(0)!r}"
        ) from None


#: The fit's height range: the dense points' heights, widened by this fraction each side (at least 1 m).
HEIGHT_MARGIN = 0.05


class ExportError(ValueError):
    """Bad input to the export (the message names the file and the field)."""


@dataclass(frozen=True)
class ExportedCamera:
    name: str
    sidecar: Sidecar
    image: np.ndarray  # (H, W, 3) stored values, uint8 / uint16
    truth: dense.DenseTruth
    fit: RPCFit
    ground: tuple[np.ndarray, np.ndarray, np.ndarray]  # lon, lat, h (H, W); NaN where no hit
    pixel_error: np.ndarray  # (H, W) px, |rpc(ground) - (c, r)|; NaN where no hit


def read_camera(folder: Path, name: str) -> tuple[Sidecar, np.ndarray, dense.DenseTruth]:
    """One camera of a pair: its sidecar, its stored image values, its dense ground truth."""
    sidecar = Sidecar.load(folder / f"{name}.json")
    encoded, _ = read_panorama(sidecar.image)
    bits = sidecar.image_record.bits
    if sidecar.image_record.format != "png":
        raise ExportError(f"{sidecar.image}: format: expected a PNG panorama (sRGB), got {sidecar.image_record.format}")
    dtype = np.uint16 if bits > 8 else np.uint8
    image = np.round(encoded * np.iinfo(dtype).max).astype(dtype)
    if sidecar.dense is None:
        raise ExportError(f"{folder / name}.json: dense: no dense ground truth (render without --no-dense)")
    try:
        truth = dense.load(folder / sidecar.dense.file)
    except dense.DenseError as error:  # a missing or damaged dense file is bad input here, exit 2 (docs/export.md)
        raise ExportError(str(error)) from None
    if truth.hit.shape != image.shape[:2]:
        raise ExportError(f"{folder / sidecar.dense.file}: point: expected {image.shape[:2]}, got {truth.hit.shape}")
    return sidecar, image, truth


def height_range(truths, plane: TangentPlane) -> tuple[float, float]:
    """The ellipsoidal heights of every traced point of the pair, widened by :data:`HEIGHT_MARGIN`."""
    heights = np.concatenate([plane.geodetic_from_world(t.point[t.hit])[2] for t in truths])
    if len(heights) == 0:
        raise ExportError("the pair's dense ground truth hits nothing: no ground to fit an RPC over")
    lo, hi = float(heights.min()), float(heights.max())
    pad = max(1.0, HEIGHT_MARGIN * (hi - lo))
    return lo - pad, hi + pad


def _ground(truth: dense.DenseTruth, plane: TangentPlane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = [np.full(truth.hit.shape, np.nan) for _ in range(3)]
    for array, values in zip(out, plane.geodetic_from_world(truth.point[truth.hit]), strict=True):
        array[truth.hit] = values
    return tuple(out)


def export_camera(folder: Path, name: str, plane: TangentPlane, heights, goal: FitGoal) -> ExportedCamera:
    sidecar, image, truth = read_camera(folder, name)
    try:
        fit = fit_rpc(sidecar.camera, plane.geodetic_from_world, plane.world_from_geodetic, heights, goal=goal)
    except RPCRefused as error:
        raise RPCRefused(f"{folder / name}.json: camera: no RPC: {error}") from None
    lon, lat, h = _ground(truth, plane)
    u, v = fit.rpc.project(lon, lat, h)
    rows, cols = np.indices(truth.hit.shape)
    return ExportedCamera(name, sidecar, image, truth, fit, (lon, lat, h), np.hypot(u - cols, v - rows))


def write_image(path: Path, camera: ExportedCamera, plane: TangentPlane) -> Path:
    """``camera``'s panorama as a GeoTIFF with its RPC (GDAL's ``RPC`` domain) and the origin in its tags."""
    import rasterio
    from rasterio.rpc import RPC

    rpc = camera.fit.rpc
    rpcs = RPC(
        height_off=rpc.height_off, height_scale=rpc.height_scale,
        lat_off=rpc.lat_off, lat_scale=rpc.lat_scale, long_off=rpc.lon_off, long_scale=rpc.lon_scale,
        line_off=rpc.line_off, line_scale=rpc.line_scale, samp_off=rpc.samp_off, samp_scale=rpc.samp_scale,
        line_num_coeff=rpc.line_num.tolist(), line_den_coeff=rpc.line_den.tolist(),
        samp_num_coeff=rpc.samp_num.tolist(), samp_den_coeff=rpc.samp_den.tolist(),
        err_bias=camera.fit.check_rms, err_rand=camera.fit.check_rms,
    )  # fmt: skip
    h, w, _ = camera.image.shape
    with atomic(path) as temporary:
        with rasterio.open(
            temporary, "w", driver="GTiff", width=w, height=h, count=3, dtype=camera.image.dtype.name,
            photometric="RGB", rpcs=rpcs,
        ) as out:  # fmt: skip
            out.write(np.moveaxis(camera.image, 2, 0))
            out.update_tags(
                PUSHBROOM_CAMERA=camera.name,
                PUSHBROOM_SCENARIO=camera.sidecar.scenario.name,
                PUSHBROOM_ORIGIN=f"lon {plane.lon!r} lat {plane.lat!r} height {plane.height!r}"
                " (WGS84; world ENU: X east, Z north, -Y up)",
                PUSHBROOM_RPC_CHECK=f"{camera.fit.check_rms:.3g} px RMS, {camera.fit.check_worst:.3g} px worst",
            )
    return path


@dataclass(frozen=True)
class DSM:
    """A north-up lon / lat grid of ellipsoidal heights (float32, NaN: unseen); ``transform`` (affine)."""

    heights: np.ndarray
    lon0: float  # west edge, degrees
    lat1: float  # north edge, degrees
    dlon: float
    dlat: float

    @property
    def transform(self):
        from affine import Affine

        return Affine(self.dlon, 0.0, self.lon0, 0.0, -self.dlat, self.lat1)


def rasterise_dsm(cameras, cell_m: float | None = None, fill: int = 2) -> DSM:
    """The top surface of both cameras' traced points: per cell the highest point in it.

    Cells ``cell_m`` metres (default: the median spacing of neighbouring traced points along a
    row of camera 1, the ground sampling) on a side, north-up in degrees. An empty cell
    surrounded by seen ones (up to ``fill`` cells away, a point pattern finer than a cell
    leaves gaps) takes the mean of its seen 3 x 3 neighbours, ``fill`` passes; the rest stay NaN.
    """
    if cell_m is None:
        p = cameras[0].truth.point
        step = np.linalg.norm(p[:, 1:] - p[:, :-1], axis=-1)
        cell_m = float(np.nanmedian(step))
    lon = np.concatenate([c.ground[0][c.truth.hit] for c in cameras])
    lat = np.concatenate([c.ground[1][c.truth.hit] for c in cameras])
    h = np.concatenate([c.ground[2][c.truth.hit] for c in cameras])
    mid = np.radians(np.mean(lat))
    dlat = cell_m / 111_132.954  # metres per degree of latitude at mid-latitudes (WGS84, +-0.5 %)
    dlon = cell_m / (111_319.491 * np.cos(mid))
    lon0, lat1 = float(lon.min()) - dlon, float(lat.max()) + dlat
    cols = np.floor((lon - lon0) / dlon).astype(np.int64)
    rows = np.floor((lat1 - lat) / dlat).astype(np.int64)
    grid = np.full((rows.max() + 2, cols.max() + 2), -np.inf)
    np.maximum.at(grid, (rows, cols), h)
    grid[np.isinf(grid)] = np.nan
    for _ in range(fill):
        padded = np.pad(grid, 1, constant_values=np.nan)
        stack = np.stack([padded[r : r + grid.shape[0], c : c + grid.shape[1]] for r in range(3) for c in range(3)])
        seen = np.isfinite(stack)
        count = seen.sum(axis=0)
        mean = np.where(count > 0, np.nansum(np.where(seen, stack, 0), axis=0) / np.maximum(count, 1), np.nan)
        grid = np.where(np.isnan(grid) & (count >= 5), mean, grid)
    return DSM(grid.astype(np.float32), lon0, lat1, dlon, dlat)


def write_dsm(path: Path, dsm: DSM) -> Path:
    import rasterio

    with atomic(path) as temporary:
        with rasterio.open(
            temporary, "w", driver="GTiff", width=dsm.heights.shape[1], height=dsm.heights.shape[0], count=1,
            dtype="float32", crs="EPSG:4326", transform=dsm.transform, nodata=float("nan"),
        ) as out:  # fmt: skip
            out.write(dsm.heights, 1)
            out.update_tags(PUSHBROOM_HEIGHTS="ellipsoidal metres above WGS84 (no geoid)")
    return path


def figure(path: Path, cameras, dsm: DSM, goal: FitGoal) -> Path:
    """Both images, the DSM and each camera's fit error over its footprint, side by side (OpenCV)."""
    import cv2

    def coloured(values, lo, hi):
        scaled = np.clip((values - lo) / max(hi - lo, 1e-12), 0, 1)
        image = cv2.applyColorMap(np.nan_to_num(scaled * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)
        image[~np.isfinite(values)] = 0
        return image

    height = 2 * max(c.image.shape[0] for c in cameras)

    def panel(image, title):
        scale = height / image.shape[0]
        image = cv2.resize(image, (round(image.shape[1] * scale), height), interpolation=cv2.INTER_NEAREST)
        top = np.full((22, image.shape[1], 3), 255, np.uint8)
        cv2.putText(top, title, (3, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        return np.vstack([top, image])

    panels = []
    for c in cameras:
        rgb = (c.image.astype(np.float64) / np.iinfo(c.image.dtype).max * 255).astype(np.uint8)
        panels.append(panel(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), f"{c.name}.tif"))
    finite = dsm.heights[np.isfinite(dsm.heights)]
    panels.append(
        panel(coloured(dsm.heights, finite.min(), finite.max()), f"dsm {finite.min():.0f}-{finite.max():.0f} m")
    )
    for c in cameras:
        worst = float(np.nanmax(c.pixel_error))
        panels.append(
            panel(coloured(c.pixel_error, 0.0, goal.worst), f"{c.name} fit err 0-{goal.worst:g} px (max {worst:.3f})")
        )
    gap = np.full((height + 22, 6, 3), 255, np.uint8)
    row = np.hstack([x for p in panels for x in (p, gap)][:-1])
    with atomic(path) as temporary:
        if not cv2.imwrite(str(temporary), row):
            raise OSError(f"{path}: cannot write the figure")
    return path


def write_ortho(path: Path, ortho: np.ndarray, dsm: DSM) -> Path:
    """An orthoimage (``(3, rows, cols)`` sRGB values in [0, 1], NaN outside) as float32 on the DSM's grid."""
    import rasterio

    with atomic(path) as temporary:
        with rasterio.open(
            temporary, "w", driver="GTiff", width=ortho.shape[2], height=ortho.shape[1], count=3,
            dtype="float32", crs="EPSG:4326", transform=dsm.transform, nodata=float("nan"), photometric="RGB",
        ) as out:  # fmt: skip
            out.write(ortho.astype(np.float32))
    return path


def export_geotiff(
    folder, out, origin=None, goal: FitGoal = DEFAULT_GOAL, figures: bool = True, check: bool = True
) -> dict:
    """Export the pair in ``folder`` into ``out`` (the module's doc); returns what ``export.json`` holds.

    ``origin``: ``(lon, lat, height)`` of the world origin; None: the one the sidecar's scene text
    states (``#declare Terrain_origin``, the terrain generator), else :data:`DEFAULT_ORIGIN`.
    ``check``: run GDAL on the written files (:mod:`export.checks`): its RPC transformer with and
    without the DSM at every traced pixel (``gdal``), and both images orthorectified onto the
    DSM's grid (``ortho_cam1.tif``, ``ortho_cam2.tif``) with their agreement (``orthorectified``).
    """
    folder, out = Path(folder), Path(out)
    if origin is None:  # the sidecar's statement (scenes/terrain.py), else the default
        origin = stated_origin(Sidecar.load(folder / f"{CAMERA_NAMES[0]}.json")) or DEFAULT_ORIGIN
    plane = TangentPlane(*origin)
    truths = [read_camera(folder, name)[2] for name in CAMERA_NAMES]
    heights = height_range(truths, plane)
    cameras = [export_camera(folder, name, plane, heights, goal) for name in CAMERA_NAMES]
    files = {}
    for camera in cameras:
        files[camera.name] = write_image(out / f"{camera.name}.tif", camera, plane).name
        logger.info(
            f"{camera.name}: RPC {camera.fit.check_rms:.2g} px RMS, {camera.fit.check_worst:.2g} px worst over"
            f" {camera.fit.check_points} check points; {np.nanmax(camera.pixel_error):.2g} px worst at its pixels"
            f" -> {out / files[camera.name]}"
        )
    dsm = rasterise_dsm(cameras)
    files["dsm"] = write_dsm(out / "dsm.tif", dsm).name
    name = cameras[0].sidecar.scenario.name
    summary = {
        "format": "pushbroom-export",
        "version": 1,
        "pair": str(folder),
        "scenario": name,
        "origin": plane.as_dict(),
        "heights_m": list(heights),
        "files": files,
        "dsm": {
            "shape": list(dsm.heights.shape),
            "cell_deg": [dsm.dlon, dsm.dlat],
            "seen_fraction": float(np.isfinite(dsm.heights).mean()),
        },
        "cameras": {
            c.name: {
                **c.fit.as_dict(),
                "pixels": int(c.truth.hit.sum()),
                "pixel_rms_px": float(np.sqrt(np.nanmean(c.pixel_error**2))),
                "pixel_worst_px": float(np.nanmax(c.pixel_error)),
            }
            for c in cameras
        },
    }
    if check:
        from . import checks

        summary["gdal"] = {c.name: checks.gdal_projection(out, c, plane) for c in cameras}
        agreement = checks.orthorectified_agreement(out)
        for camera, ortho in zip(cameras, agreement.pop("orthos"), strict=True):
            files[f"ortho_{camera.name}"] = write_ortho(out / f"ortho_{camera.name}.tif", ortho, dsm).name
        summary["orthorectified"] = agreement
        for c in cameras:
            g = summary["gdal"][c.name]
            logger.info(
                f"{c.name}: GDAL's RPC transformer vs the exact model at {g['pixels']} pixels:"
                f" {g['no_dem_worst_px']:.2g} px worst, with the DSM {g['dem_worst_px']:.2g} px"
            )
        logger.info(
            f"{name}: orthorectified on the DSM, the two images' tile misalignment"
            f" {agreement['misalignment_px']:.3g} px (dense check 3's measure, threshold {agreement['threshold_px']:g})"
        )
    if figures:
        files["figure"] = str(figure(out / "figures" / f"{name}-export.png", cameras, dsm, goal).relative_to(out))
    write_json(out / "export.json", summary)
    logger.info(
        f"{name}: DSM {dsm.heights.shape[1]} x {dsm.heights.shape[0]} -> {out / 'dsm.tif'}; {out / 'export.json'}"
    )
    return summary
