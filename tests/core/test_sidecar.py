"""core: the sidecar as an object (build, save, the strict reader), the typed features and
observations it holds, and core's independence of the stages."""

import json
import subprocess
import sys

import numpy as np
import pytest

import scenes
from core import CAMERA_NAMES
from core.features import Feature, Marker
from core.observations import Observation, ObservedFeature
from core.sidecar import (
    DenseRef,
    ImageRecord,
    PovrayRecord,
    RenderRecord,
    ScenarioRef,
    SceneRecord,
    Sidecar,
    SidecarError,
    write_json,
)


def _sidecars(name="fig4a", width=64, height=32):
    scenario = scenes.load_scenario(scenes.SCENARIOS_DIR / f"{name}.toml", width=width, height=height)
    text = scenes.scene_text(scenario.scene)
    for cam, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True):
        yield Sidecar.build(
            scenario=ScenarioRef(name=scenario.name, file="x.toml", sha256="0" * 64, width=scenario.width),
            camera_name=cam,
            camera=camera,
            camera_spec=spec,
            features=scenario.scene.features,
            image=ImageRecord(
                file=f"{cam}.png", format="png", bits=16, encoding="sRGB", width=camera.width, height=camera.height
            ),
            render=RenderRecord.of({"mode": "single-pass", "antialias": True, "supersample": 3, "bands": 1}),
            povray=PovrayRecord(version="none"),
            scene=SceneRecord.of(text, "scene.pov"),
            not_seen=scenario.not_seen.get(cam, ()),
        )


def test_a_saved_sidecar_loads_typed_and_saves_back_byte_for_byte(tmp_path):
    for sidecar in _sidecars():
        path = sidecar.save(tmp_path / f"{sidecar.camera_name}.json")
        loaded = Sidecar.load(path)
        assert loaded.camera_name in CAMERA_NAMES and loaded.image == tmp_path / f"{sidecar.camera_name}.png"
        assert all(
            isinstance(f, ObservedFeature) and isinstance(f.feature, Feature) and isinstance(f.marker, Marker)
            for f in loaded.features
        )
        assert all(isinstance(o, Observation) for f in loaded.features for o in f.observations)
        assert sum(len(f.visible) for f in loaded.features) >= 3
        for a, b in zip(sidecar.features, loaded.features, strict=True):
            assert a.feature.marker == b.feature.marker and a.id == b.id
            np.testing.assert_array_equal(a.position, b.position)
        again = loaded.save(tmp_path / "again.json")
        assert again.read_bytes() == path.read_bytes()
        np.testing.assert_array_equal(loaded.camera.trajectory.column_poses(), sidecar.camera.trajectory.column_poses())


def test_the_dense_reference_round_trips_and_the_content_is_the_truth(tmp_path):
    sidecar = next(_sidecars("polycentric"))
    assert sidecar.render.details == {"bands": 1} and sidecar.render.as_dict()["bands"] == 1
    ref = DenseRef(file="cam1.dense.npz", correspondence="cam1_to_cam2.npz", key="k", exr="cam1.dense.exr", seconds=1.5)
    path = sidecar.with_dense(ref).save(tmp_path / "cam1.json")
    assert json.loads(path.read_text())["dense"] == ref.as_dict()
    loaded = Sidecar.load(path)
    assert loaded.dense == ref and loaded.with_dense(None).content() == sidecar.content()
    assert loaded.save(tmp_path / "again.json").read_bytes() == path.read_bytes()
    data = json.loads(path.read_text())
    data["features"][0]["observations"][0]["u"] += 0.5  # the truth edited after rendering
    data["render"]["seconds"] = 99.0  # how long it took is not part of the content
    path.write_text(json.dumps(data))
    changed = Sidecar.load(path).content()
    assert changed != sidecar.content()
    assert [k for k in changed if changed[k] != sidecar.content()[k]] == ["features"]
    data["dense"]["seconds"] = "slow"
    path.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"cam1\.json: dense\.seconds: expected float, got str"):
        Sidecar.load(path)


def test_a_bad_trajectory_table_or_marker_names_its_field(tmp_path):
    sidecar = next(_sidecars())
    path = sidecar.save(tmp_path / "cam1.json")
    assert Sidecar.load(path).camera.trajectory.poses(np.arange(3.0)).shape == (3, 6)  # the table, rebuilt
    data = json.loads(path.read_text())
    data["camera"]["trajectory"]["spec"]["class"] = "Spiral"
    path.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"cam1\.json: camera\.trajectory\.spec: .*Spiral"):
        Sidecar.load(path)
    data = json.loads(sidecar.save(tmp_path / "cam1.json").read_text())
    del data["features"][0]["marker"]["srgb8"]
    path.write_text(json.dumps(data))
    with pytest.raises(SidecarError, match=r"cam1\.json: features\[0\]\.marker\.srgb8: missing"):
        Sidecar.load(path)


def test_column_poses_alone_rebuild_a_sampled_trajectory(tmp_path):
    data = next(_sidecars()).as_dict()
    data["camera"]["trajectory"]["spec"] = None
    path = write_json(tmp_path / "cam1.json", data)
    loaded = Sidecar.load(path)  # no scenes needed
    assert type(loaded.camera.trajectory).__name__ == "SampledTrajectory"
    np.testing.assert_allclose(
        loaded.camera.trajectory.column_poses(), np.array(data["camera"]["trajectory"]["column_poses"]), atol=1e-12
    )


def test_core_imports_no_stage():
    code = (
        "import sys, core, core.colour, core.features, core.observations, core.sidecar, core.files; "
        "print(sorted(m for m in ('scenes', 'render', 'validate', 'dataset') if m in sys.modules))"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert found.strip() == "[]"


def test_layers_look_down_only():
    """core knows no stage; scenes (loading and writing a scenario) imports nothing of render, validate, dataset."""
    stages = "('scenes', 'render', 'validate', 'dataset')"
    code = (
        "import sys, core, core.cli, core.modes, core.colour, core.features, core.observations, core.sidecar; "
        f"print(sorted(m for m in {stages} if m in sys.modules)); "
        "import scenes; scenario = scenes.load_scenario(scenes.SCENARIOS_DIR / 'fig4a.toml', width=64, height=32); "
        "scenes.scene_text(scenario.scene); scenes.scene_objects(scenario.scene); "
        f"print(sorted(m for m in {stages} if m in sys.modules))"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert found.split("\n")[:2] == ["[]", "['scenes']"]
