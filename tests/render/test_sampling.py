"""Adaptive antialiasing (render/adaptive.py) and slit batches (render/slit_batches.py).

Adaptive: the quality against uniform 3 x 3 supersampling, asserted as properties on a
real POV-Ray render; the inversion of POV-Ray's method-1 average on synthetic samples; the
scenario keys. Slit batches: a batch's frame is the slit ``slits.pov`` renders alone, and
the helpers on synthetic input.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from core import colour
from render import adaptive, images, pipeline, povray, slit_batches, slits
from render.adapters import Quality
from render.single_pass import box_average
from scenes import SCENARIOS_DIR, ScenarioError, load_scenario
from tests.fixtures_render import marker_centroid

FIG4A = SCENARIOS_DIR / "fig4a.toml"
TINY = SCENARIOS_DIR / "tiny.toml"


# --- the inversion of POV-Ray's method 1, synthetic ----------------------------------------


def _encode(linear):
    return np.round(colour.srgb_from_linear(linear) * 65535.0).astype(np.uint16)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_box_from_am1_inverts_the_doubled_centre(n):
    """POV-Ray stores (c + sum of the n x n grid) / (n^2 + 1); the box mean comes back to 16-bit rounding."""
    rng = np.random.default_rng(n)
    samples = rng.uniform(0.0, 1.0, (5, 7, n, n, 3))  # linear sub-samples of a 5 x 7 image
    centre = samples[:, :, n // 2, n // 2] if n % 2 else rng.uniform(0.0, 1.0, (5, 7, 3))
    supersampled = rng.uniform(size=(5, 7)) < 0.6
    am1 = np.where(supersampled[..., None], (centre + samples.sum(axis=(2, 3))) / (n * n + 1), centre)
    box = adaptive.box_from_am1(_encode(centre), _encode(am1), n)
    expected = np.where(supersampled[..., None], samples.mean(axis=(2, 3)), centre)
    # (n^2 + 1) / n^2 times the 16-bit rounding of the AM1 value, in sRGB steps of 1/65535
    assert np.max(np.abs(box.astype(float) - _encode(expected))) <= 4
    assert np.array_equal(
        adaptive.supersampled(_encode(centre), _encode(am1)),
        supersampled & np.any(_encode(am1) != _encode(centre), axis=-1),
    )


def test_box_from_am1_refuses_mismatched_images():
    with pytest.raises(ValueError, match="differ in shape"):
        adaptive.box_from_am1(np.zeros((2, 3, 3), np.uint16), np.zeros((3, 2, 3), np.uint16), 3)


# --- scenario keys ---------------------------------------------------------------------------


def _tiny(tmp_path, render_block):
    text = TINY.read_text().replace("antialias = false\n", render_block, 1)
    path = tmp_path / "t.toml"
    path.write_text(text)
    return path


def test_sampling_keys_load(tmp_path):
    settings = load_scenario(
        _tiny(tmp_path, 'antialias = true\nsampling = "adaptive"\nadaptive_threshold = 0.05\n')
    ).render
    assert (settings.sampling, settings.adaptive_threshold) == ("adaptive", 0.05)
    assert load_scenario(FIG4A).render.sampling == "uniform"  # the shipped default is unchanged


@pytest.mark.parametrize(
    "block, message",
    [
        ('antialias = true\nsampling = "adaptiv"\n', r"t\.toml: render\.sampling: expected one of .*'adaptive'"),
        (
            'antialias = false\nsampling = "adaptive"\n',
            r't\.toml: render\.sampling: expected "uniform" when antialias = false',
        ),
        (
            "antialias = true\nadaptive_threshold = 0.05\n",
            r't\.toml: render\.adaptive_threshold: only applies with sampling = "adaptive"',
        ),
        (
            'antialias = true\nsampling = "adaptive"\nadaptive_threshold = 0\n',
            r"t\.toml: render\.adaptive_threshold: expected a value > 0\.0, got 0",
        ),
        (
            'antialias = true\nsampling = "adaptive"\nadaptive_threshold = 2.0\n',
            r"t\.toml: render\.adaptive_threshold: expected a value <= 1\.0, got 2\.0",
        ),
    ],
)
def test_bad_sampling_keys(tmp_path, block, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_tiny(tmp_path, block))


# --- adaptive against uniform 3 x 3, real POV-Ray ------------------------------------------


@pytest.fixture(scope="module")
def fig4a_small(tmp_path_factory, povray_executable):
    """cam1 of fig4a at 240 x 90: uniform 3 x 3 and adaptive 3 x 3 (single pass), and slits 3 x 3 adaptive."""
    import scenes

    scenario = load_scenario(FIG4A, width=240, height=90)
    text, camera = scenes.scene_text(scenario.scene), scenario.cameras[0]
    work = tmp_path_factory.mktemp("sampling")
    rendered = {}
    for name, mode, sampling in (
        ("uniform", "single-pass", "uniform"),
        ("adaptive", "single-pass", "adaptive"),
        ("slits", "slits", "adaptive"),
    ):
        rendered[name] = pipeline.render_camera(
            text,
            camera,
            work / name,
            mode=mode,
            quality=Quality(True, 3, sampling),
            executable=povray_executable,
            probe_cache=work / "probe.json",
        )
    return scenario, camera, rendered


pytest_povray = pytest.mark.povray


@pytest_povray
def test_adaptive_matches_uniform_3x3(fig4a_small):
    """The issue's quality bar: >= 99.5% of pixels within 2/255, marker centroids within 0.02 px."""
    from core.sidecar import observe

    scenario, camera, rendered = fig4a_small
    uniform, adaptive_image = rendered["uniform"].image, rendered["adaptive"].image
    difference = np.abs(uniform.astype(float) - adaptive_image).max(-1) / 257.0
    assert np.mean(difference <= 2.0) >= 0.995
    assert np.std(uniform) > 1000
    checked = 0
    for observed in observe(camera, scenario.scene.features):
        feature = observed.feature
        for obs in (o.as_dict() for o in observed.observations):
            if obs["visible"]:
                a = marker_centroid(uniform, feature.marker.rgb, obs["u"], obs["v"])
                b = marker_centroid(adaptive_image, feature.marker.rgb, obs["u"], obs["v"])
                assert a is not None and b is not None, feature.id
                assert np.hypot(a[0] - b[0], a[1] - b[1]) <= 0.02, (feature.id, a, b)
                checked += 1
    assert checked >= 5


@pytest_povray
def test_adaptive_traces_fewer_rays_and_says_so(fig4a_small):
    _, _, rendered = fig4a_small
    settings = rendered["adaptive"].settings
    assert settings["antialias_method"] == "adaptive" and settings["sampling"] == "adaptive"
    assert settings["am1_povray_options"] == ["+A0.02", "+AM1", "+R3"]
    assert 0.05 < settings["supersampled_fraction"] < 0.95  # contrast somewhere, flat somewhere
    assert rendered["uniform"].settings["antialias_method"] == "supersample"


@pytest_povray
def test_adaptive_supersampled_pixels_are_the_uniform_ones(fig4a_small):
    """Where POV-Ray supersampled, the pixel is the uniform 3 x 3 value (the same rays), to 16-bit rounding."""
    _, _, rendered = fig4a_small
    uniform, adaptive_image = rendered["uniform"].image.astype(int), rendered["adaptive"].image.astype(int)
    same = np.abs(uniform - adaptive_image).max(-1) <= 4  # in 1/65535 steps of sRGB
    # every supersampled pixel (and the flat ones, whose centre ray is their mean) agrees to rounding
    assert np.mean(same) >= rendered["adaptive"].settings["supersampled_fraction"]
    assert np.mean(same) < 1.0  # the others keep their centre ray


@pytest_povray
def test_slits_trace_every_subpixel_when_adaptive(fig4a_small):
    """A slit has no neighbours in the panorama to decide from: adaptive slits are uniform 3 x 3 (>= 99.8% as today)."""
    _, _, rendered = fig4a_small
    slit_image, settings = rendered["slits"].image, rendered["slits"].settings
    assert "supersampled_fraction" not in settings
    difference = np.abs(slit_image.astype(float) - rendered["uniform"].image).max(-1) / 257.0
    assert np.mean(difference <= 2.0) >= 0.998


# --- slit batches ----------------------------------------------------------------------------


def test_split_batches_contiguous_and_complete():
    batches = slit_batches.split_batches([3, 4, 5, 9, 10, 11, 12], 3)
    assert batches == [[3, 4, 5], [9, 10], [11, 12]]
    assert slit_batches.split_batches([7], 32) == [[7]]
    assert sum(map(len, slit_batches.split_batches(range(100), 32))) == 100


def test_default_slit_jobs_follow_the_usable_cores(monkeypatch):
    """8 batches per core the process may run on (not 64 on any machine: docs/render.md, "Slit batches")."""
    assert slits.DEFAULT_JOBS == slits.JOBS_PER_CORE * len(os.sched_getaffinity(0))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2})
    assert slits.default_jobs() == 3 * slits.JOBS_PER_CORE
    from render.adapters import SlitsAdapter

    assert SlitsAdapter.default_jobs == slits.DEFAULT_JOBS


def test_png_whole(tmp_path):
    path = tmp_path / "a.png"
    pixels = np.full((4, 3, 3), 1000, np.uint16)
    images.write_image(path, pixels, {}, bits=16)
    assert slit_batches.png_whole(path)
    data = path.read_bytes()
    (tmp_path / "cut.png").write_bytes(data[:-5])
    assert not slit_batches.png_whole(tmp_path / "cut.png")
    (tmp_path / "empty.png").write_bytes(b"")
    assert not slit_batches.png_whole(tmp_path / "empty.png")
    assert not slit_batches.png_whole(tmp_path / "missing.png")


@pytest_povray
def test_batch_frames_are_the_slits_rendered_alone(tmp_path, povray_executable):
    """Frame m of a batch is column k's slit exactly as ``slits.pov`` with ``Declare=K=k`` renders it."""
    import scenes

    scenario = load_scenario(TINY, width=40, height=24)
    text, camera = scenes.scene_text(scenario.scene), scenario.cameras[0]
    run = slits.render_slits(text, camera, tmp_path, povray.QUALITY_OPTIONS, povray_executable, jobs=3, supersample=2)
    assert sorted(run.rendered) == list(range(40)) and run.image.shape == (24, 40, 3)
    assert not list(tmp_path.glob("batch*")) and not list(tmp_path.glob(".batch*"))
    for k in (0, 13, 39):
        options = (*povray.QUALITY_OPTIONS, f"Declare=K={k}", "+WT1")
        povray.run(povray_executable, tmp_path, "slits.pov", f"alone{k}.png", 2, 48, options)
        alone = povray.read_png16(tmp_path / f"alone{k}.png")
        assert np.array_equal(alone, povray.read_png16(tmp_path / slits.slit_name(k)))
        assert np.array_equal(box_average(alone, 2)[:, 0], run.image[:, k])
