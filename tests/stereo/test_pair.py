"""stereo.pair and stereo.estimate: reading a rendered pair, checking a matcher's answer, Eq. 11, files."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from stereo import Estimate, StereoError, load_estimate, load_pair, load_scenario_pair, save_estimate, structure
from tests.fixtures_render import TINY

pytestmark = pytest.mark.povray


@pytest.fixture(scope="module")
def tiny_pair(rendered_tiny):
    return load_pair(rendered_tiny.folder)


def _truth(pair):
    from render.dense import VISIBLE, load_correspondence

    corr = load_correspondence(pair.folder / "cam1_to_cam2.npz")
    return corr, corr.status == VISIBLE


def test_load_pair_reads_both_cameras_linear(tiny_pair, rendered_tiny):
    pair = tiny_pair
    assert pair.name == "tiny"
    assert pair.shape == (96, 160)
    for k in (0, 1):
        image, camera = pair.images[k], pair.cameras[k]
        assert image.shape == (camera.height, camera.width, 3) and image.dtype == np.float32
        assert 0.0 <= image.min() and image.max() <= 1.0
        assert pair.gray(k).shape == image.shape[:2] and pair.gray(k).dtype == np.float32
    from validate.images import read_panorama

    encoded, _ = read_panorama(rendered_tiny.folder / "cam1.png")
    # linear, not the stored sRGB: mid-greys are darker than they are stored
    middle = (encoded > 0.2) & (encoded < 0.8)
    assert np.all(pair.images[0][middle] < encoded[middle])
    assert load_scenario_pair(TINY, rendered_tiny.out).folder == pair.folder


def test_load_pair_refuses_missing_and_wrong_files(rendered_tiny, tmp_path):
    with pytest.raises(StereoError, match="not found"):
        load_pair(tmp_path / "nothing")
    folder = tmp_path / "pair"
    shutil.copytree(rendered_tiny.folder, folder)
    (folder / "cam2.json").unlink()
    with pytest.raises(StereoError, match=r"cam2\.json: <file>: missing"):
        load_pair(folder)
    shutil.copy(rendered_tiny.folder / "cam2.json", folder / "cam2.json")
    import cv2

    cv2.imwrite(str(folder / "cam1.png"), np.zeros((10, 20, 3), np.uint8))
    with pytest.raises(StereoError, match=r"cam1\.png: <image>: expected 96 x 160"):
        load_pair(folder)
    (folder / "cam1.json").write_text("{")
    with pytest.raises(StereoError, match=r"cam1\.json"):
        load_pair(folder)


def test_from_result_accepts_the_three_forms_and_names_the_matcher():
    shape = (3, 4)
    u2, v2 = np.arange(12.0).reshape(shape), np.ones(shape)
    u2[0, 0] = np.nan
    two = Estimate.from_result((u2, v2), shape, "m")
    assert not two.valid[0, 0] and two.valid.sum() == 11
    valid = np.ones(shape, bool)
    valid[1, 1] = False
    three = Estimate.from_result((np.ones(shape), v2, valid), shape, "m")
    assert np.isnan(three.u2[1, 1]) and three.valid.sum() == 11
    assert Estimate.from_result(three, shape, "m").valid.sum() == 11
    with pytest.raises(StereoError, match=r"matcher 'x': u2: expected shape \(H, W\) = \(3, 4\), got \(3, 3\)"):
        Estimate.from_result((np.ones((3, 3)), v2), shape, "x")
    with pytest.raises(StereoError, match=r"matcher 'x': u2, v2: 1 valid pixels are not finite"):
        Estimate.from_result((u2, v2, np.ones(shape, bool)), shape, "x")
    with pytest.raises(StereoError, match=r"matcher 'x': <result>: expected an Estimate"):
        Estimate.from_result(np.ones(shape), shape, "x")
    with pytest.raises(StereoError, match=r"matcher 'x': valid: expected a bool mask"):
        Estimate.from_result((u2, v2, np.ones(shape)), shape, "x")
    with pytest.raises(StereoError, match=r"matcher 'x': confidence"):
        Estimate.from_result(Estimate(v2, v2, valid, 2 * v2), shape, "x")


def test_structure_of_the_true_correspondence_is_the_true_depth(tiny_pair):
    from render.dense import load

    corr, visible = _truth(tiny_pair)
    estimate = Estimate.from_result((corr.u, corr.v, visible), tiny_pair.shape, "truth")
    z_k, points = structure(tiny_pair, estimate)
    truth = load(tiny_pair.folder / "cam1.dense.npz")
    real = visible & np.isfinite(z_k)
    assert real.sum() > 0.9 * visible.sum()
    assert np.nanmax(np.abs(z_k[real] / truth.z_k[real] - 1)) < 1e-6
    assert np.nanmax(np.abs(points[real] - truth.point[real])) < 1e-5
    assert np.isnan(z_k[~visible]).all() and np.isnan(points[~visible]).all()


def test_save_and_load_round_trip(tiny_pair, tmp_path):
    import OpenImageIO as oiio

    corr, visible = _truth(tiny_pair)
    confidence = np.where(visible, 0.5, 0.0).astype(np.float32)
    estimate = Estimate.from_result(Estimate(corr.u, corr.v, visible, confidence), tiny_pair.shape, "truth")
    npz, exr = save_estimate(tiny_pair, estimate, "my.module:func", tmp_path)
    assert npz.name == "my.module_func.npz" and exr.name == "my.module_func.exr"
    back = load_estimate(npz)
    assert np.array_equal(back.valid, estimate.valid)
    assert np.array_equal(back.u2, estimate.u2, equal_nan=True)
    assert np.array_equal(back.confidence, estimate.confidence)
    image = oiio.ImageInput.open(str(exr))
    try:
        names = list(image.spec().channelnames)  # OpenEXR stores channels sorted by name
        assert sorted(names) == sorted(["u2", "v2", "z_k", "valid", "confidence"])
        pixels = image.read_image(format="float")
    finally:
        image.close()
    assert np.allclose(pixels[..., names.index("u2")][visible], corr.u[visible], atol=1e-3)
    assert np.array_equal(pixels[..., names.index("valid")] > 0.5, visible)
    assert not list(tmp_path.glob(".*tmp*"))
    with pytest.raises(StereoError, match="format"):
        np.savez(tmp_path / "bad.npz", u2=np.zeros(1))
        load_estimate(tmp_path / "bad.npz")
