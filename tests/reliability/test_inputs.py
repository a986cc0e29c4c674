"""Damaged or stale inputs are refused, by one reader.

Runs without POV-Ray, on a synthetic render (tests/synthetic_render.py) that ``render`` finds
up to date and ``validate --no-render`` passes. ``POVRAY`` points at a missing file, so a
camera that render decides to render again stops with exit 1 and the log says why.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import render
import scenes
from core.observations import finite_or_none
from core.sidecar import Sidecar, SidecarError, write_json
from render import pipeline
from tests.reliability_helpers import TINY, cli_render, cli_validate, error_lines, tiny_variant
from tests.synthetic_render import write_synthetic_render
from validate.images import ImageError, read_panorama
from validate.pipeline import load_pair


@pytest.fixture(autouse=True)
def no_povray(monkeypatch, tmp_path):
    monkeypatch.setenv("POVRAY", str(tmp_path / "no-such-povray"))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    out = tmp_path_factory.mktemp("synthetic") / "out"
    write_synthetic_render(TINY, out)
    return out


@pytest.fixture
def out(synthetic, tmp_path):
    """A fresh copy of the synthetic render of tiny.toml: ``out/tiny/cam{1,2}.{png,json}``."""
    copy = tmp_path / "out"
    shutil.copytree(synthetic, copy)
    return copy


def _render_verdict(out):
    planned = pipeline.planned_sidecars(scenes.load_scenario(TINY))["cam1"]
    return pipeline.rendered_mode(planned, out / "tiny" / "cam1.json")


def _validate_verdict(out):
    try:
        load_pair([out / "tiny" / "cam1.json", out / "tiny" / "cam2.json"])
    except ValueError as error:
        return str(error)
    return None


def test_the_synthetic_render_is_up_to_date_and_passes(out, capsys):
    assert _render_verdict(out) == ("single-pass", "")
    assert cli_render([TINY, "--out", out]) == 0
    assert "up to date" in capsys.readouterr().err
    assert cli_validate([TINY, "--out", out, "--no-render"]) == 0


def _edit(key_path, value=None, delete=False):
    def apply(data):
        node = data
        for key in key_path[:-1]:
            node = node[key]
        if delete:
            del node[key_path[-1]]
        else:
            node[key_path[-1]] = value

    return apply


SIDECAR_DAMAGE = {  # name: (change to cam1.json's data, what validate's message says)
    "wrong format": (_edit(["format"], "pushbroom-something"), r"format: expected 'pushbroom-groundtruth'"),
    "no features": (_edit(["features"], delete=True), r"cam1\.json: features: missing"),
    "NaN in column_poses": (_edit(["camera", "trajectory", "column_poses", 3, 1], float("nan")), r"<json>: .*NaN"),
    "five column_poses": (
        lambda d: d["camera"]["trajectory"].update(column_poses=d["camera"]["trajectory"]["column_poses"][:5]),
        r"camera\.trajectory\.column_poses: expected a 160 x 6 array of numbers, got shape \(5, 6\)",
    ),
    "poses disagree with the spec": (
        _edit(["camera", "trajectory", "column_poses", 7, 3], 12.5),
        r"column_poses: differ from the poses camera\.trajectory\.spec gives",
    ),
    "no trajectory spec": (_edit(["camera", "trajectory", "spec"], delete=True), r"camera\.trajectory\.spec: missing"),
    "string position": (
        _edit(["features", 0, "position"], ["a", 1, 2]),
        r"features\[0\]\.position: expected a 3 array of numbers",
    ),
    "mode unknown": (_edit(["render", "mode"], "magic"), None),
    "a feature moved": (_edit(["features", 0, "position", 0], 0.125), None),  # cam2 disagrees: validate refuses
    "image outside the folder": (_edit(["image", "file"], "../cam1.png"), r"image\.file: expected a file name"),
}


@pytest.mark.parametrize("damage", sorted(SIDECAR_DAMAGE))
def test_a_sidecar_validate_refuses_is_not_up_to_date_for_render(out, capsys, damage):
    change, message = SIDECAR_DAMAGE[damage]
    sidecar = out / "tiny" / "cam1.json"
    data = json.loads(sidecar.read_text())
    change(data)
    sidecar.write_text(json.dumps(data))  # json.dumps writes NaN as the non-JSON token NaN
    mode, why = _render_verdict(out)
    assert mode is None and why
    if message is not None:
        assert _validate_verdict(out) is not None
        with pytest.raises(SidecarError, match=message):
            Sidecar.load(sidecar)
    assert cli_validate([TINY, "--out", out, "--no-render"]) == 2
    assert len(error_lines(capsys.readouterr().err)) == 1
    assert cli_render([TINY, "--out", out]) == 1  # renders again, and finds no POV-Ray
    log = capsys.readouterr()
    assert "tiny/cam1: rendering again: " in log.err
    assert error_lines(log.err) == [
        f"error: POV-Ray: POVRAY={out.parent / 'no-such-povray'} does not exist; point "
        f"POVRAY at the povray executable, or install POV-Ray with:  "
        f"apt-get install -y povray povray-includes"
    ]


def _flip(offset_from_end: int):
    def apply(path):
        data = bytearray(path.read_bytes())
        data[len(data) - offset_from_end] ^= 0x55
        path.write_bytes(bytes(data))

    return apply


IMAGE_DAMAGE = {
    "tail cut": (lambda p: p.write_bytes(p.read_bytes()[:-7]), r"the PNG is truncated"),
    "end chunk damaged": (_flip(2), r"chunk b'IEND' at byte \d+: CRC mismatch"),
    "pixel data damaged": (_flip(400), r"chunk b'IDAT' at byte \d+: CRC mismatch"),
    "empty": (lambda p: p.write_bytes(b""), r"the file is empty"),
    "cam2.png copied over cam1.png": (
        lambda p: shutil.copyfile(p.parent / "cam2.png", p),
        r"metadata\.camera: the image is the panorama of camera 'cam2'",
    ),
}


@pytest.mark.parametrize("damage", sorted(IMAGE_DAMAGE))
def test_a_damaged_or_foreign_image_is_refused_by_both(out, capfd, damage):
    change, message = IMAGE_DAMAGE[damage]
    change(out / "tiny" / "cam1.png")
    mode, why = _render_verdict(out)
    assert mode is None and f"the image {out / 'tiny' / 'cam1.png'} " in why
    with pytest.raises(ImageError, match=message):
        load_pair([out / "tiny" / "cam1.json", out / "tiny" / "cam2.json"])
    assert cli_validate([TINY, "--out", out, "--no-render"]) == 2
    err = capfd.readouterr().err
    assert len(error_lines(err)) == 1 and "libpng" not in err


def test_damaged_pixel_data_with_a_good_crc_is_caught(out):
    """A PNG whose IDAT was rewritten with a correct CRC but a deflate stream cut short."""
    import zlib

    path = out / "tiny" / "cam1.png"
    data = path.read_bytes()
    start = data.index(b"IDAT") - 4
    length = int.from_bytes(data[start : start + 4], "big")
    body = data[start + 8 : start + 8 + length][: length // 2]
    chunk = len(body).to_bytes(4, "big") + b"IDAT" + body + zlib.crc32(b"IDAT" + body).to_bytes(4, "big")
    path.write_bytes(data[:start] + chunk + data[start + 12 + length :])
    assert "the PNG is corrupt (its pixel data " in _render_verdict(out)[1]
    assert _validate_verdict(out) is not None


def test_non_finite_ground_truth_is_refused_naming_file_and_field(out):
    sidecar = out / "tiny" / "cam1.json"
    text = sidecar.read_text()
    data = json.loads(text)
    data["features"][0]["observations"][0]["depth"] = 1e999  # JSON's way of writing infinity
    sidecar.write_text(json.dumps(data).replace("Infinity", "1e999"))
    with pytest.raises(
        SidecarError,
        match=r"cam1\.json: features\[0\]\.observations\[0\]\.depth: expected a finite number, got inf",
    ):
        Sidecar.load(sidecar)
    data = json.loads(text)
    data["features"][1]["position"][0] = float("nan")
    sidecar.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"cam1\.json: <json>: not a JSON sidecar \(NaN is not JSON"):
        Sidecar.load(sidecar)


def test_sidecars_are_written_as_strict_json(tmp_path):
    with pytest.raises(ValueError, match="not JSON compliant"):
        write_json(tmp_path / "x.json", {"depth": float("inf")})
    assert not list(tmp_path.iterdir())
    assert finite_or_none(np.nan) is None and finite_or_none(2.5) == 2.5


def test_a_null_observation_value_is_accepted_only_where_not_visible(out):
    sidecar = out / "tiny" / "cam1.json"
    data = json.loads(sidecar.read_text())
    observation = data["features"][0]["observations"][0]
    observation["v"] = None
    sidecar.write_text(json.dumps(data))
    if observation["visible"]:
        with pytest.raises(SidecarError, match=r"observations\[0\]\.v: expected float, got NoneType"):
            Sidecar.load(sidecar)
    observation["visible"] = False
    sidecar.write_text(json.dumps(data))
    Sidecar.load(sidecar)


# --- 11. a stale render -----------------------------------------------------------------


def test_validate_no_render_refuses_a_render_of_an_edited_scenario(tmp_path, capsys):
    scenario = tiny_variant(tmp_path, "tiny.toml")
    out = tmp_path / "out"
    write_synthetic_render(scenario, out)
    assert cli_validate([scenario, "--out", out, "--no-render"]) == 0
    capsys.readouterr()
    report = (out / "report.json").read_bytes()
    scenario.write_text(scenario.read_text().replace("props = 6", "props = 5"))
    assert cli_validate([scenario, "--out", out, "--no-render"]) == 2
    (line,) = error_lines(capsys.readouterr().err)
    assert line.startswith(
        f"validate: error: {out / 'tiny' / 'cam1.json'}: the render is not up to date with "
        f"{scenario}: the scenario, scene changed since"
    )
    assert "without --no-render" in line
    assert (out / "report.json").read_bytes() == report  # no report of a pass for the new file
    # Allowed to render, validate renders it again (and here finds no POV-Ray: exit 1, one line).
    assert cli_validate([scenario, "--out", out]) == 1
    log = capsys.readouterr().err
    assert "tiny/cam1: rendering again: the scenario, scene changed" in log
    assert len(error_lines(log)) == 1 and "Traceback" not in log


# --- Also: libpng noise, an explicit POVRAY path -----------------------------------------


def test_reading_a_damaged_png_prints_nothing_of_libpng(out, capfd):
    path = out / "tiny" / "cam1.png"
    _flip(400)(path)
    with pytest.raises(ImageError, match="CRC mismatch"):
        read_panorama(path)
    assert capfd.readouterr().err == ""


def test_an_explicit_povray_path_is_reported_as_a_path(tmp_path, monkeypatch):
    monkeypatch.setenv("POVRAY", "/nonexistent")
    with pytest.raises(render.PovrayMissingError, match=r"^POV-Ray: POVRAY=/nonexistent does not exist; point POVRAY"):
        render.find_povray()
    not_executable = tmp_path / "povray"
    not_executable.write_text("")
    with pytest.raises(render.PovrayMissingError, match=r"is not an executable file"):
        render.find_povray(str(not_executable))
    monkeypatch.setenv("POVRAY", "no-such-povray-name")
    with pytest.raises(render.PovrayMissingError, match=r"POVRAY='no-such-povray-name'\) was not found on PATH"):
        render.find_povray()
