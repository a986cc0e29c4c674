"""The ground-truth sidecar: ``out/<scenario>/cam1.json`` beside ``cam1.png``.

One JSON file per camera, versioned (``format``, ``version``), documented field by field in
``docs/render.md``. It holds everything needed to check the panorama without the scenario
file: intrinsics, per-column poses and rotations, the trajectory spec that rebuilds the
exact continuous trajectory (``scenes.trajectory_from_spec``), the features with every
observation ``pushbroom`` computes, how POV-Ray rendered it, and the scene file itself.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushbroom import POSE_FIELDS, PushbroomCamera

from . import tempfiles

FORMAT = "pushbroom-groundtruth"
VERSION = 1
#: Roots of the view-plane equation are bracketed this many times per column (as scenes/).
SAMPLES_PER_COLUMN = 4
#: Observation fields, in the order of ``pushbroom.Observations``.
OBSERVATION_FIELDS = ("u", "v", "depth", "in_front", "on_detector", "in_time", "visible")


class SidecarError(ValueError):
    """A missing or malformed sidecar: ``"<file>: <field>: <problem>"``."""


@dataclass(frozen=True)
class FeatureTruth:
    """A feature and its observations: ``observations`` holds one dict per root of Eq. 6."""

    id: int
    name: str
    position: np.ndarray
    marker: dict
    observations: tuple[dict, ...]

    @property
    def visible(self) -> tuple[dict, ...]:
        """The observations on the detector, in front and inside the panorama."""
        return tuple(o for o in self.observations if o["visible"])


@dataclass(frozen=True)
class GroundTruth:
    """A loaded sidecar: the rebuilt ``camera``, ``features``, the ``image`` path, raw ``data``."""

    path: Path
    camera_name: str
    camera: PushbroomCamera
    features: tuple[FeatureTruth, ...]
    image: Path
    data: dict

    @property
    def cameras(self) -> tuple[PushbroomCamera]:
        """``(camera,)``: a sidecar describes one camera of the pair."""
        return (self.camera,)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def observations_of(camera: PushbroomCamera, positions: np.ndarray) -> list[list[dict]]:
    """Every observation of each point (``camera.project``), as plain data per point."""
    obs = camera.project(np.asarray(positions, dtype=np.float64).reshape(-1, 3), samples_per_column=SAMPLES_PER_COLUMN)
    per_point: list[list[dict]] = [[] for _ in range(len(positions))]
    for m in range(len(obs)):
        per_point[int(obs.point[m])].append({
            "u": float(obs.u[m]), "v": float(obs.v[m]), "depth": float(obs.depth[m]),
            "in_front": bool(obs.in_front[m]), "on_detector": bool(obs.on_detector[m]),
            "in_time": bool(obs.in_time[m]), "visible": bool(obs.visible[m]),
        })
    return per_point


def camera_block(camera: PushbroomCamera, spec: dict | None) -> dict:
    """Intrinsics, the camera's scenario table, trajectory spec, per-column poses / rotations.

    ``spec`` is the camera's table from ``Scenario.camera_specs`` (plain data; its
    ``trajectory`` entry rebuilds the trajectory with ``scenes.trajectory_from_spec``), or
    None for a camera built in code (the loader then interpolates the column poses).
    """
    columns = np.arange(camera.width, dtype=np.float64)
    poses = camera.trajectory.poses(columns)
    cam_from_world, _ = camera.frames(columns)
    return {
        "intrinsics": {"f": float(camera.f), "p_v": float(camera.p_v), "height": int(camera.height),
                       "width": int(camera.width)},
        "spec": spec,
        "trajectory": {
            "spec": None if spec is None else spec.get("trajectory"),
            "class": type(camera.trajectory).__name__,
            "pose_fields": list(POSE_FIELDS),
            "column_poses": poses.tolist(),
            "cam_from_world_rows": cam_from_world.tolist(),
        },
    }


def build_sidecar(*, scenario: dict, camera_name: str, camera: PushbroomCamera, camera_spec: dict | None,
                  features, image: dict, render: dict, povray: dict, scene_text: str,
                  scene_file: str, not_seen=()) -> dict:
    """The sidecar as plain data (see docs/render.md for every field)."""
    positions = np.array([np.asarray(f.position, dtype=np.float64) for f in features]).reshape(-1, 3)
    per_point = observations_of(camera, positions) if len(positions) else []
    feature_list = []
    for feature, observations in zip(features, per_point):
        marker = feature.marker
        feature_list.append({
            "id": int(feature.id), "name": str(feature.name),
            "position": [float(x) for x in feature.position],
            "marker": {"radius": float(marker.radius), "rgb": [float(x) for x in marker.rgb],
                       "srgb8": [int(x) for x in marker.srgb8],
                       **({"hue": float(marker.hue)} if getattr(marker, "hue", None) is not None else {})},
            "observations": observations,
        })
    return {
        "format": FORMAT, "version": VERSION,
        "scenario": scenario,
        "camera": {"name": camera_name, **camera_block(camera, camera_spec)},
        "image": image,
        "features": feature_list,
        "not_seen": [int(i) for i in not_seen],
        "samples_per_column": SAMPLES_PER_COLUMN,
        "render": render,
        "povray": povray,
        "scene": {"file": scene_file, "sha256": sha256_text(scene_text), "text": scene_text},
    }


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` as JSON atomically (same-folder temporary file, then ``os.replace``)."""
    return tempfiles.write_text(path, json.dumps(data, indent=1, sort_keys=True) + "\n")


# --- loading -----------------------------------------------------------------------------

def _get(data, key: str, kind, source: str, where: str):
    if not isinstance(data, dict) or key not in data:
        raise SidecarError(f"{source}: {where}{key}: missing")
    value = data[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        expected = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise SidecarError(f"{source}: {where}{key}: expected {expected}, got {type(value).__name__}")
    return value


def _rebuild_trajectory(trajectory: dict, width: int, source: str):
    spec = trajectory.get("spec")
    if spec is not None:
        import scenes  # the spec is a scenes/ trajectory table

        try:
            return scenes.trajectory_from_spec(spec, width)
        except ValueError as error:
            raise SidecarError(f"{source}: camera.trajectory.spec: {error}") from None
    from pushbroom import SampledTrajectory

    poses = np.asarray(_get(trajectory, "column_poses", list, source, "camera.trajectory."), dtype=np.float64)
    if poses.shape != (width, 6):
        raise SidecarError(f"{source}: camera.trajectory.column_poses: expected ({width}, 6), got {poses.shape}")
    return SampledTrajectory(poses)


def load_sidecar(path) -> GroundTruth:
    """Read a sidecar and rebuild its camera.

    Raises
    ------
    SidecarError
        (a ValueError) naming the file and the field when the file is missing, is not
        JSON, is another format or version, or lacks / mistypes a field.
    """
    path = Path(path)
    source = str(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SidecarError(f"{source}: <file>: missing (render the scenario first: python -m render)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SidecarError(f"{source}: <json>: not a JSON sidecar ({error})") from None
    if _get(data, "format", str, source, "") != FORMAT:
        raise SidecarError(f"{source}: format: expected {FORMAT!r}, got {data['format']!r}")
    if _get(data, "version", int, source, "") != VERSION:
        raise SidecarError(f"{source}: version: expected {VERSION}, got {data['version']!r}")
    camera_data = _get(data, "camera", dict, source, "")
    name = _get(camera_data, "name", str, source, "camera.")
    intrinsics = _get(camera_data, "intrinsics", dict, source, "camera.")
    f = _get(intrinsics, "f", float, source, "camera.intrinsics.")
    p_v = _get(intrinsics, "p_v", float, source, "camera.intrinsics.")
    height = _get(intrinsics, "height", int, source, "camera.intrinsics.")
    width = _get(intrinsics, "width", int, source, "camera.intrinsics.")
    trajectory = _rebuild_trajectory(_get(camera_data, "trajectory", dict, source, "camera."), width, source)
    try:
        camera = PushbroomCamera(f=f, height=height, trajectory=trajectory, p_v=p_v)
    except ValueError as error:
        raise SidecarError(f"{source}: camera.intrinsics: {error}") from None
    if camera.width != width:
        raise SidecarError(f"{source}: camera.trajectory.spec: rebuilds {camera.width} columns, intrinsics say {width}")
    features = []
    for index, item in enumerate(_get(data, "features", list, source, "")):
        where = f"features[{index}]."
        position = np.asarray(_get(item, "position", list, source, where), dtype=np.float64)
        if position.shape != (3,):
            raise SidecarError(f"{source}: {where}position: expected 3 numbers, got {position.shape}")
        observations = _get(item, "observations", list, source, where)
        for m, obs in enumerate(observations):
            for key in OBSERVATION_FIELDS:
                _get(obs, key, bool if key in OBSERVATION_FIELDS[3:] else float, source, f"{where}observations[{m}].")
        features.append(FeatureTruth(
            id=_get(item, "id", int, source, where), name=_get(item, "name", str, source, where),
            position=position, marker=_get(item, "marker", dict, source, where),
            observations=tuple(observations)))
    image = _get(data, "image", dict, source, "")
    image_path = path.parent / _get(image, "file", str, source, "image.")
    return GroundTruth(path=path, camera_name=name, camera=camera, features=tuple(features),
                       image=image_path, data=data)
