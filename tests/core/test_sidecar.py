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
from core.sidecar import Sidecar, SidecarError
from render import groundtruth


def _sidecars(name="fig4a", width=64, height=32):
    scenario = scenes.load_scenario(scenes.SCENARIOS_DIR / f"{name}.toml", width=width, height=height)
    text = scenes.scene_text(scenario.scene)
    for cam, camera, spec in zip(scenario.CAMERA_NAMES, scenario.cameras, scenario.camera_specs, strict=True):
        yield Sidecar.build(
            scenario={"name": scenario.name, "file": "x.toml", "sha256": "0" * 64, "width": scenario.width},
            camera_name=cam,
            camera=camera,
            camera_spec=spec,
            features=scenario.scene.features,
            image={
                "file": f"{cam}.png",
                "format": "png",
                "bits": 16,
                "encoding": "sRGB",
                "width": camera.width,
                "height": camera.height,
            },
            render={"mode": "single-pass", "antialias": True, "supersample": 3},
            povray={"version": "none"},
            scene_text=text,
            scene_file="scene.pov",
            not_seen=scenario.not_seen.get(cam, ()),
        )


def test_a_saved_sidecar_loads_typed_and_saves_back_byte_for_byte(tmp_path):
    for sidecar in _sidecars():
        path = sidecar.save(tmp_path / f"{sidecar.camera_name}.json")
        loaded = groundtruth.load_sidecar(path)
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


def test_the_wrapper_writes_what_the_object_writes(tmp_path):
    sidecar = next(_sidecars("polycentric"))
    data = groundtruth.build_sidecar(
        scenario=sidecar.scenario,
        camera_name=sidecar.camera_name,
        camera=sidecar.camera,
        camera_spec=sidecar.camera_record.spec,
        features=[f.feature for f in sidecar.features],
        image=sidecar.image_record,
        render=sidecar.render,
        povray=sidecar.povray,
        scene_text=sidecar.scene["text"],
        scene_file="scene.pov",
        not_seen=sidecar.not_seen,
    )
    groundtruth.write_json(tmp_path / "a.json", data)
    assert (tmp_path / "a.json").read_bytes() == sidecar.save(tmp_path / "b.json").read_bytes()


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
        groundtruth.load_sidecar(path)


def test_column_poses_alone_rebuild_a_sampled_trajectory(tmp_path):
    data = next(_sidecars()).as_dict()
    data["camera"]["trajectory"]["spec"] = None
    path = groundtruth.write_json(tmp_path / "cam1.json", data)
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
