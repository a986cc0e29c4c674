"""Check 5 (``validate.absolute``): each camera's own rays against the traced object ids, real POV-Ray renders.

Right renders pass on every shipped pair at the CI size (the session's ``ci_run``); a render
bug common to both cameras (``validate.render_bugs``: a column delta, a row offset, a focal
error, per-column jitter, 0.02 column or px) fails it at 480 x 180 in single-pass mode, and a
column delta fails it in slit mode (on tiny, which CI can afford in slits) and end to end,
where every other dense check still passes or is blind to it.
"""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

import render
import scenes
from core.sidecar import Sidecar
from render import dense as render_dense
from render.id_render import UNDECODED, render_ids
from validate import dense
from validate.absolute import check_absolute, compare_ids
from validate.render_bugs import render_bug
from validate.thresholds import DENSE

pytestmark = pytest.mark.povray


def _scenario(report, name):
    (scenario,) = [s for s in report["scenarios"] if s["name"] == name]
    return scenario


def _inputs(out, record):
    sidecars = [Sidecar.load(out / path) for path in record["sidecars"]]
    size = record["size"]
    scene = scenes.load_scenario(record["scenario_file"], width=size["width"], height=size["heights"][0]).scene
    truths = [render_dense.load(s.path.parent / s.dense.file) for s in sidecars]
    return sidecars, scene, truths


def _absolute(sidecars, scene, truths, scratch, mode=None, probe=None):
    """Check 5 with id images rendered in ``scratch`` (never in the session's shared folders, which
    other workers copy meanwhile); ``probe``: a probe cache to start from."""
    cache = scratch / "povray-probe.json"
    if probe is not None and probe.is_file() and not cache.is_file():
        shutil.copyfile(probe, cache)
    sidecars = [
        dataclasses.replace(
            s,
            path=scratch / "pair" / s.path.name,
            render=s.render if mode is None else dataclasses.replace(s.render, mode=mode),
        )
        for s in sidecars
    ]
    (scratch / "pair").mkdir(exist_ok=True)
    ids = [render_ids(s, scene, probe_cache=cache) for s in sidecars]
    return check_absolute(ids, truths)[0]


def test_compare_ids_counts_flips_along_each_axis():
    truth = np.zeros((6, 8), np.int32)
    truth[:, 4:] = 1  # one vertical boundary: 6 crossings along u, none along v
    image = truth.copy()
    image[0, 4] = 0  # the left id reaches one pixel right: +1 flip
    image[5, 3] = 1  # the right id one pixel left: -1 flip
    found = compare_ids(image, truth)
    assert (found["crossings_u"], found["crossings_v"], found["flips_u"], found["flips_v"]) == (6, 0, 2, 0)
    assert found["displacement_u_px"] == pytest.approx(2 / 6) and found["shift_u_px"] == 0.0
    assert found["other"] == 0 and found["mask"].sum() == 2
    image[2, 1] = UNDECODED  # nowhere near a boundary: not a flip
    assert compare_ids(image, truth)["other"] == 1


def test_the_id_scene_codes_every_object_once():
    scene = scenes.load_scenario(scenes.SCENARIOS_DIR / "fig4a.toml").scene
    text = scenes.id_scene_text(scene)
    table = scenes.scene_objects(scene)
    assert text.count("// id image: object id") == len(table)
    codes, off = scenes.id_codes(np.array([[scenes.id_colour(n + 1) for n in range(len(table))]]))
    assert codes.tolist() == [list(range(1, len(table) + 1))] and off.max() < 1e-12


def test_right_renders_pass_on_every_shipped_pair(ci_run):
    out, report = ci_run
    for record in report["scenarios"]:
        check = record["checks"]["dense_absolute"]
        assert check["passed"] and check["worst"] <= DENSE.absolute_px, (record["name"], check)
        for camera in check["cameras"]:
            assert camera["undecoded"] == 0 and camera["other"] == 0, (record["name"], camera)
            assert camera["disagreeing"] <= DENSE.absolute_min_pixels, (record["name"], camera)
            assert camera["crossings_u"] > 300 and camera["crossings_v"] > 300


@pytest.mark.parametrize(("kind", "delta"), [("column", 0.02), ("row", 0.02), ("focal", 0.02), ("jitter", 0.02)])
def test_a_common_render_bug_of_a_fiftieth_fails_at_the_ci_size(ci_run, kind, delta, tmp_path):
    out, report = ci_run
    sidecars, scene, truths = _inputs(out, _scenario(report, "fig4a"))
    with render_bug(kind, delta):
        check = _absolute(sidecars, scene, truths, tmp_path, probe=out / "povray-probe.json")
    assert not check.passed, check
    assert all(not c["passed"] for c in check.extra["cameras"]), check  # each camera on its own
    if kind == "column":  # content at column k is the truth's at k + delta: boundaries move by -delta
        for camera in check.extra["cameras"]:
            assert camera["shift_u_px"] == pytest.approx(-delta, abs=0.01)
    if kind == "row":
        for camera in check.extra["cameras"]:
            assert camera["shift_v_px"] == pytest.approx(delta, abs=0.01)


def test_slit_mode_has_the_same_check(rendered_tiny, tmp_path):
    sidecars = [Sidecar.load(rendered_tiny.sidecar(c)) for c in ("cam1", "cam2")]
    truths = [render_dense.load(s.path.parent / s.dense.file) for s in sidecars]
    scene, probe = rendered_tiny.scenario.scene, rendered_tiny.out / "povray-probe.json"
    right = _absolute(sidecars, scene, truths, tmp_path, mode="slits", probe=probe)
    assert right.passed and all(c["mode"] == "slits" for c in right.extra["cameras"]), right
    assert all(c["disagreeing"] == 0 for c in right.extra["cameras"]), right
    with render_bug("column", 0.1):
        wrong = _absolute(sidecars, scene, truths, tmp_path, mode="slits", probe=probe)
    assert not wrong.passed, wrong


def test_end_to_end_a_column_delta_fails_only_the_absolute_check(tmp_path, tiny_scenario):
    with render_bug("column", 0.1):
        rendered = render.render_scenario(tiny_scenario, tmp_path)
        from validate.pipeline import load_pair

        pair, images = load_pair(list(rendered.sidecars), name="tiny")
        outcome = dense.validate_dense(pair, tiny_scenario.scene, images, tmp_path / "dense.png")
    checks = outcome.checks
    assert not checks["dense_absolute"].passed, checks["dense_absolute"]
    for name in ("dense_reprojection", "dense_epipolar", "dense_consistency", "dense_markers"):
        assert checks[name].passed, (name, checks[name])  # blind to it: the truth agrees with itself
    assert (tmp_path / "dense.png").is_file()


def test_validate_keeps_the_id_images_and_a_rerun_renders_none(request, tmp_path, caplog):
    """A second ``validate`` of the same renders renders no id image (issue #18): check 5 / 6 read
    ``tiny/ids/<camera>.npz``. A changed camera or scene, a damaged file, or a renderer replaced
    in-process (``render_bug``) renders again; the kept file is replaced only by a right render."""
    from validate.pipeline import main

    shutil.copytree(request.getfixturevalue("rendered_tiny").out, tmp_path, dirs_exist_ok=True)
    folder, tiny = tmp_path / "tiny", scenes.SCENARIOS_DIR / "tiny.toml"
    first = main([tiny], tmp_path, min_width=160)["scenarios"][0]["checks"]
    kept = {c: folder / "ids" / f"{c}.npz" for c in ("cam1", "cam2")}
    assert all(path.is_file() for path in kept.values()) and sorted(p.name for p in (folder / "ids").iterdir()) == [
        "cam1.npz",
        "cam2.npz",
    ]  # the scratch folders of the renders are gone
    stamps = {path: path.stat().st_mtime_ns for path in (*kept.values(), folder / "ids")}
    second = main([tiny], tmp_path, min_width=160)["scenarios"][0]["checks"]
    # No render: no scratch folder came and went in ids/ (its mtime), no kept file was rewritten.
    assert {path: path.stat().st_mtime_ns for path in stamps} == stamps
    assert second["dense_absolute"] == first["dense_absolute"] and second["dense_pose"] == first["dense_pose"]

    sidecar = Sidecar.load(folder / "cam2.json")
    scene, probe = scenes.load_scenario(tiny).scene, tmp_path / "povray-probe.json"
    right = render_ids(sidecar, scene, probe_cache=probe, cache=True)
    assert right.reused and kept["cam2"].stat().st_mtime_ns == stamps[kept["cam2"]]
    assert not render_ids(sidecar, scene, probe_cache=probe).reused  # cache=False (the default): rendered

    with render_bug("column", 0.5):  # a renderer replaced in-process: rendered, the kept file untouched
        buggy = render_ids(sidecar, scene, probe_cache=probe, cache=True)
    assert not buggy.reused and (buggy.object_id != right.object_id).any()
    assert kept["cam2"].stat().st_mtime_ns == stamps[kept["cam2"]]

    camera = dataclasses.replace(sidecar.camera, f=sidecar.camera.f * 1.05)
    moved = dataclasses.replace(sidecar, camera_record=dataclasses.replace(sidecar.camera_record, camera=camera))
    other = render_ids(moved, scene, probe_cache=probe, cache=True)  # another camera: rendered, replaces it
    assert not other.reused and (other.object_id != right.object_id).any()
    assert kept["cam2"].stat().st_mtime_ns != stamps[kept["cam2"]]
    assert render_ids(moved, scene, probe_cache=probe, cache=True).reused

    changed = scenes.load_scenario(tiny).scene
    changed = dataclasses.replace(changed, params={**changed.params, "props": 3})  # another room
    assert scenes.id_scene_text(changed) != scenes.id_scene_text(scene)
    assert not render_ids(moved, changed, probe_cache=probe, cache=True).reused

    kept["cam2"].write_bytes(kept["cam2"].read_bytes()[:100])  # damaged: rendered again, the same image
    with caplog.at_level("WARNING", logger="render"):
        again = render_ids(sidecar, scene, probe_cache=probe, cache=True)
    assert f"{kept['cam2']}: the kept id image is damaged" in caplog.text
    assert not again.reused and np.array_equal(again.object_id, right.object_id)
    assert render_ids(sidecar, scene, probe_cache=probe, cache=True).reused
