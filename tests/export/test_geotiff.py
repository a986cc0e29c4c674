"""The satellite pair rendered with the real POV-Ray, exported, and read back by GDAL (rasterio).

One render of ``scenes/scenarios/satellite.toml`` at its own CI size (192 x 128 px a camera,
slits) and one export per test run, shared by the tests of this file. The render's height
field is sampled on 100 x 100 points (:data:`RESOLUTION`) instead of the shipped 300 x 300:
each of the 384 slits (one POV-Ray frame each) parses the height field's function again,
so this is 118 -> 23 s of CPU; the fits, the GDAL checks and the orthorectified agreement
came out the same to 1e-5 px (0.038 against 0.041 px misalignment, threshold 0.06), and
every assertion reads the same files as with the shipped resolution.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from export import __main__ as export_cli
from export.rpc import DEFAULT_GOAL
from export.tangent import TangentPlane
from render import dense
from scenes import SCENARIOS_DIR
from tests.fixtures_render import shared_folder
from validate.thresholds import DENSE

SATELLITE = SCENARIOS_DIR / "satellite.toml"
#: The height field's grid in the test's copy of satellite.toml (``[scene.params] resolution``).
RESOLUTION = 100
pytestmark = [pytest.mark.povray, pytest.mark.slow]


def _render_and_export(folder):
    import render

    text = SATELLITE.read_text()
    assert text.count("[scene.params]\n") == 1 and "resolution" not in text
    scenario = folder / SATELLITE.name  # the same name, so the same pair folder (render/satellite)
    scenario.write_text(text.replace("[scene.params]\n", f"[scene.params]\nresolution = {RESOLUTION}\n"))
    render.main([scenario], folder / "render")
    status = export_cli.main(["geotiff", str(folder / "render" / "satellite"), "--out", str(folder / "export")])
    assert status == 0


@pytest.fixture(scope="module")
def exported(tmp_path_factory, povray_executable):
    folder = shared_folder(tmp_path_factory, "export-satellite", _render_and_export)
    summary = json.loads((folder / "export" / "export.json").read_text())
    return folder / "render" / "satellite", folder / "export", summary


def test_files_are_what_gdal_reads(exported):
    import rasterio

    _, out, summary = exported
    for name in ("cam1", "cam2"):
        with rasterio.open(out / f"{name}.tif") as image:
            assert image.count == 3 and image.shape == (128, 192) and image.rpcs is not None
            assert image.crs is None  # an RPC image, not a map
            assert image.tags()["PUSHBROOM_CAMERA"] == name
        fit = summary["cameras"][name]
        assert fit["check_rms_px"] <= DEFAULT_GOAL.rms and fit["check_worst_px"] <= DEFAULT_GOAL.worst
        assert fit["pixel_worst_px"] <= DEFAULT_GOAL.worst and fit["pixels"] == 128 * 192
    with rasterio.open(out / "dsm.tif") as dsm:
        heights = dsm.read(1)
        assert dsm.crs.to_epsg() == 4326 and heights.dtype == np.float32
        assert 190 < np.nanmin(heights) and np.nanmax(heights) < 240  # base 200 m +- 12 m, buildings up to 15 m
        assert np.isfinite(heights).mean() > 0.95
    assert (out / "figures" / "satellite-export.png").stat().st_size > 10_000
    # the origin is the one the sidecar's scene text states (satellite.toml's scene.params.origin)
    assert (summary["origin"]["lon"], summary["origin"]["lat"]) == (5.7167, 45.1667)
    assert summary["origin"]["frame"].startswith("ENU")


@pytest.mark.parametrize("name", ["cam1", "cam2"])
def test_gdal_rpc_transformer_puts_every_traced_point_on_its_pixel(exported, name):
    """Independent of export.checks: GDAL's RowCol of every pixel's traced point, minus GDAL's 0.5."""
    import rasterio
    from rasterio.transform import RPCTransformer

    pair, out, summary = exported
    truth = dense.load(pair / f"{name}.dense.npz")
    assert truth.hit.all()  # every pixel sees the ground
    o = summary["origin"]
    lon, lat, h = TangentPlane(o["lon"], o["lat"], o["height"]).geodetic_from_world(truth.point.reshape(-1, 3))
    rows, cols = np.indices(truth.hit.shape).reshape(2, -1)
    with rasterio.open(out / f"{name}.tif") as image, RPCTransformer(image.rpcs) as gdal:
        r, c = gdal.rowcol(lon, lat, h, op=np.asarray)
    error = np.hypot(c - 0.5 - cols, r - 0.5 - rows)
    assert error.max() <= DEFAULT_GOAL.worst
    assert error.max() == pytest.approx(summary["cameras"][name]["pixel_worst_px"], abs=1e-6)
    g = summary["gdal"][name]  # with the DSM (export.checks), and GDAL against our own RPC evaluation
    assert g["gdal_vs_own_rpc_worst_px"] < 1e-6
    assert g["dem_worst_px"] <= DEFAULT_GOAL.worst and g["dem_pixels"] > 0.95 * g["pixels"]
    assert g["inverse_ground_median_m"] < 0.07  # a tenth of the 0.7 m ground sampling, image -> DSM -> ground


def test_orthorectified_images_agree(exported):
    import rasterio

    _, out, summary = exported
    agreement = summary["orthorectified"]
    assert agreement["tiles"] >= 12 and agreement["cells"] > 20_000
    assert agreement["misalignment_px"] <= DENSE.misalignment_px  # dense check 3's measure and threshold
    with rasterio.open(out / "ortho_cam1.tif") as a, rasterio.open(out / "ortho_cam2.tif") as b:
        assert a.transform == b.transform and a.shape == b.shape


def test_rpcm_projects_like_the_exact_model(exported):
    """S2P's RPC library on the exported GeoTIFF (optional: skipped where rpcm does not install)."""
    try:
        import rpcm
    except ImportError:
        pytest.skip("rpcm is not installed (pip install rpcm; its srtm4 needs Debian's libtiff-dev to build)")
    pair, out, summary = exported
    truth = dense.load(pair / "cam2.dense.npz")
    o = summary["origin"]
    lon, lat, h = TangentPlane(o["lon"], o["lat"], o["height"]).geodetic_from_world(truth.point.reshape(-1, 3))
    model = rpcm.rpc_from_geotiff(str(out / "cam2.tif"))
    col, row = model.projection(lon, lat, h)
    rows, cols = np.indices(truth.hit.shape).reshape(2, -1)
    # rpcm evaluates the RPC as written: CONVENTIONS.md's pixel centres, no GDAL offset
    assert np.hypot(np.asarray(col) - cols, np.asarray(row) - rows).max() <= DEFAULT_GOAL.worst


def test_bad_pair_is_one_line_exit_2(tmp_path, capsys):
    assert export_cli.main(["geotiff", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cam1.json" in err[0]
    # a pair twice, or two pairs whose folders share a name (one output folder): refused before any work
    (tmp_path / "a" / "sat").mkdir(parents=True)
    (tmp_path / "b" / "sat").mkdir(parents=True)
    for pairs in ([tmp_path, tmp_path], [tmp_path / "a" / "sat", tmp_path / "b" / "sat"]):
        assert export_cli.main(["geotiff", *map(str, pairs), "--out", str(tmp_path / "out")]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert f"{pairs[1]}: PAIR_DIR: named twice, or two pairs of one folder name" in line
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit) as stop:
        export_cli.main(["geotiff", str(tmp_path), "--out", str(tmp_path), "--origin", "1,2"])
    assert stop.value.code == 2 and "expected LON,LAT,HEIGHT" in capsys.readouterr().err


def test_a_pair_whose_dense_file_is_missing_is_one_line_exit_2(exported, tmp_path, capsys):
    import shutil

    pair = tmp_path / "satellite"
    shutil.copytree(exported[0], pair)
    (pair / "cam1.dense.npz").unlink()
    assert export_cli.main(["geotiff", str(pair), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{pair / 'cam1.dense.npz'}" in err[0] and "missing" in err[0], err
