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
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushbroom import POSE_FIELDS, PushbroomCamera

from . import images, tempfiles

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


def _finite_or_none(value) -> float | None:
    """``value`` as a float, or None (JSON null) when it is NaN or infinite (sidecars are strict JSON)."""
    value = float(value)
    return value if math.isfinite(value) else None


def observations_of(camera: PushbroomCamera, positions: np.ndarray) -> list[list[dict]]:
    """Every observation of each point (``camera.project``), as plain data per point."""
    obs = camera.project(np.asarray(positions, dtype=np.float64).reshape(-1, 3), samples_per_column=SAMPLES_PER_COLUMN)
    per_point: list[list[dict]] = [[] for _ in range(len(positions))]
    for m in range(len(obs)):
        per_point[int(obs.point[m])].append({
            "u": _finite_or_none(obs.u[m]), "v": _finite_or_none(obs.v[m]), "depth": _finite_or_none(obs.depth[m]),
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


def features_block(camera: PushbroomCamera, features) -> list[dict]:
    """The sidecar's ``features``: each feature with every observation of ``camera`` (plain data)."""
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
    return feature_list


def build_sidecar(*, scenario: dict, camera_name: str, camera: PushbroomCamera, camera_spec: dict | None,
                  features, image: dict, render: dict, povray: dict, scene_text: str,
                  scene_file: str, not_seen=()) -> dict:
    """The sidecar as plain data (see docs/render.md for every field)."""
    feature_list = features_block(camera, features)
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
    """Write ``data`` as strict JSON (no NaN or Infinity) atomically (same-folder temporary, ``os.replace``)."""
    return tempfiles.write_text(path, json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n")


# --- loading: the one strict reader (render's up-to-date check and validate both use it)

def _get(data, key: str, kind, source: str, where: str):
    if not isinstance(data, dict) or key not in data:
        raise SidecarError(f"{source}: {where}{key}: missing")
    value = data[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        expected = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise SidecarError(f"{source}: {where}{key}: expected {expected}, got {type(value).__name__}")
    if kind is float and not math.isfinite(value):
        raise SidecarError(f"{source}: {where}{key}: expected a finite number, got {value!r}")
    return value


def _array(data, key: str, shape: tuple, source: str, where: str) -> np.ndarray:
    """``data[key]``: nested lists of finite numbers of ``shape`` (``-1``: any length), as float64."""
    value = _get(data, key, list, source, where)
    try:
        array = np.array(value, dtype=np.float64)
    except (ValueError, TypeError):
        array = None
    flat = value
    for _ in range(len(shape) - 1):
        flat = [item for row in flat if isinstance(row, list) for item in row]
    if array is None or array.ndim != len(shape) or any(n not in (-1, m) for n, m in zip(shape, array.shape)) \
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in flat):
        wanted = " x ".join("N" if n == -1 else str(n) for n in shape)
        found = "not a regular array of numbers" if array is None else f"shape {array.shape}"
        raise SidecarError(f"{source}: {where}{key}: expected a {wanted} array of numbers, got {found}")
    bad = ~np.isfinite(array)
    if bad.any():
        raise SidecarError(f"{source}: {where}{key}: expected finite numbers, got {int(bad.sum())} "
                           f"non-finite of {array.size}")
    return array


def _rebuild_trajectory(trajectory: dict, width: int, source: str):
    """The camera's trajectory: from ``spec`` (checked against ``column_poses``), or the poses."""
    where = "camera.trajectory."
    if "spec" not in trajectory:
        raise SidecarError(f"{source}: {where}spec: missing (null for a trajectory given only by its column poses)")
    poses = _array(trajectory, "column_poses", (width, 6), source, where)
    _array(trajectory, "cam_from_world_rows", (width, 3, 3), source, where)
    spec = trajectory["spec"]
    if spec is None:
        from pushbroom import SampledTrajectory

        return SampledTrajectory(poses)
    if not isinstance(spec, dict):
        raise SidecarError(f"{source}: {where}spec: expected a table or null, got {type(spec).__name__}")
    import scenes  # the spec is a scenes/ trajectory table

    try:
        rebuilt = scenes.trajectory_from_spec(spec, width)
        rebuilt_poses = rebuilt.poses(np.arange(width, dtype=np.float64))
    except (ValueError, TypeError, KeyError) as error:
        raise SidecarError(f"{source}: {where}spec: {error}") from None
    # Both come from the same trajectory when render wrote them (JSON floats round-trip).
    worst = float(np.max(np.abs(rebuilt_poses - poses))) if width else 0.0
    if not worst <= POSE_AGREEMENT:
        raise SidecarError(f"{source}: {where}column_poses: differ from the poses {where}spec gives by up "
                           f"to {worst:.3g} (the sidecar is inconsistent)")
    return rebuilt


#: How far ``column_poses`` may differ from the poses the trajectory spec rebuilds (rad, m).
POSE_AGREEMENT = 1e-9


def _observation(obs, source: str, where: str) -> dict:
    for key in OBSERVATION_FIELDS[3:]:
        _get(obs, key, bool, source, where)
    for key in OBSERVATION_FIELDS[:3]:  # null: not defined (NaN or infinite), only where not visible
        if isinstance(obs, dict) and obs.get(key, 0) is None and not obs["visible"]:
            continue
        _get(obs, key, float, source, where)
    return obs


def _loads_strict(text: str):
    def refuse(token):
        raise ValueError(f"{token} is not JSON (the sidecar must be strict JSON)")

    return json.loads(text, parse_constant=refuse)


def load_sidecar(path) -> GroundTruth:
    """Read a sidecar, check every field the pipeline uses, and rebuild its camera.

    Strict: JSON without NaN / Infinity, every number finite, arrays of the right shape
    (``column_poses`` ``(W, 6)``, ``cam_from_world_rows`` ``(W, 3, 3)``), the column poses
    agreeing with the trajectory spec, the fields render's up-to-date check reads present.

    Raises
    ------
    SidecarError
        (a ValueError) naming the file and the field when the file is missing, is not
        JSON, is another format or version, or lacks / mistypes a field.
    """
    path = Path(path)
    source = str(path)
    try:
        data = _loads_strict(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SidecarError(f"{source}: <file>: missing (render the scenario first: python -m render)") from None
    except IsADirectoryError:
        raise SidecarError(f"{source}: <file>: is a folder, not a sidecar file") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
        raise SidecarError(f"{source}: <json>: not a JSON sidecar ({error})") from None
    if _get(data, "format", str, source, "") != FORMAT:
        raise SidecarError(f"{source}: format: expected {FORMAT!r}, got {data['format']!r}")
    if _get(data, "version", int, source, "") != VERSION:
        raise SidecarError(f"{source}: version: expected {VERSION}, got {data['version']!r}")
    scenario = _get(data, "scenario", dict, source, "")
    _get(scenario, "name", str, source, "scenario.")
    _get(scenario, "sha256", str, source, "scenario.")
    _get(_get(data, "scene", dict, source, ""), "sha256", str, source, "scene.")
    settings = _get(data, "render", dict, source, "")
    _get(settings, "mode", str, source, "render.")
    _get(settings, "antialias", bool, source, "render.")
    if "supersample" in settings:
        _get(settings, "supersample", int, source, "render.")
    camera_data = _get(data, "camera", dict, source, "")
    name = _get(camera_data, "name", str, source, "camera.")
    intrinsics = _get(camera_data, "intrinsics", dict, source, "camera.")
    f = _get(intrinsics, "f", float, source, "camera.intrinsics.")
    p_v = _get(intrinsics, "p_v", float, source, "camera.intrinsics.")
    height = _get(intrinsics, "height", int, source, "camera.intrinsics.")
    width = _get(intrinsics, "width", int, source, "camera.intrinsics.")
    if width < 1:
        raise SidecarError(f"{source}: camera.intrinsics.width: expected a whole number >= 1, got {width}")
    if "spec" not in camera_data:
        raise SidecarError(f"{source}: camera.spec: missing")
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
        if not isinstance(item, dict):
            raise SidecarError(f"{source}: features[{index}]: expected a table, got {type(item).__name__}")
        try:
            position = _array(item, "position", (3,), source, where)
        except SidecarError as error:
            if isinstance(item.get("position"), list) and len(item["position"]) != 3:
                raise SidecarError(f"{source}: {where}position: expected 3 numbers, got "
                                   f"{len(item['position'])}") from None
            raise
        marker = _get(item, "marker", dict, source, where)
        _array(marker, "rgb", (3,), source, f"{where}marker.")
        observations = _get(item, "observations", list, source, where)
        for m, obs in enumerate(observations):
            _observation(obs, source, f"{where}observations[{m}].")
        features.append(FeatureTruth(
            id=_get(item, "id", int, source, where), name=_get(item, "name", str, source, where),
            position=position, marker=marker, observations=tuple(observations)))
    ids = [feature.id for feature in features]
    if len(set(ids)) != len(ids):
        raise SidecarError(f"{source}: features: duplicate ids in {ids}")
    not_seen = _get(data, "not_seen", list, source, "") if "not_seen" in data else []
    if any(isinstance(i, bool) or not isinstance(i, int) for i in not_seen):
        raise SidecarError(f"{source}: not_seen: expected a list of feature ids, got {not_seen!r}")
    image = _get(data, "image", dict, source, "")
    file_name = _get(image, "file", str, source, "image.")
    if file_name in ("", ".", "..") or "/" in file_name or "\\" in file_name or "\0" in file_name:
        raise SidecarError(f"{source}: image.file: expected a file name in the sidecar's folder, got {file_name!r}")
    if _get(image, "format", str, source, "image.") not in images.FORMATS:
        raise SidecarError(f"{source}: image.format: expected one of {images.FORMATS}, got {image['format']!r}")
    found = _get(image, "width", int, source, "image."), _get(image, "height", int, source, "image.")
    if found != (width, height):
        raise SidecarError(f"{source}: image: {found[0]} x {found[1]}, the intrinsics say {width} x {height}")
    return GroundTruth(path=path, camera_name=name, camera=camera, features=tuple(features),
                       image=path.parent / file_name, data=data)


@dataclass(frozen=True)
class ImageProblem:
    """Why a sidecar's panorama is not the one it describes: ``field`` and ``text``.

    ``text`` follows "the image <path>", e.g. ``is 7 x 5 with 3 channels, the sidecar records ...``.
    """

    image: Path
    field: str
    text: str

    def __str__(self) -> str:
        return f"the image {self.image} {self.text}"


def image_problem(truth: GroundTruth) -> ImageProblem | None:
    """What is wrong with the panorama of a loaded sidecar, or None when it is the one described.

    Checks, in this order: the file exists and is a regular file; its bytes are a whole,
    undamaged image (PNG: every chunk's CRC, the pixel data inflating to exactly the size
    the header gives; EXR: every pixel decodes); its size is the sidecar's with 3
    channels; its ``pushbroom:`` metadata names the sidecar's camera and scenario with the
    same intrinsics and column poses (so ``cam2.png`` copied over ``cam1.png`` is caught).
    """
    import OpenImageIO as oiio

    image = Path(truth.image)
    if not image.exists():
        return ImageProblem(image, "<file>", "is missing")
    if not image.is_file():
        return ImageProblem(image, "<file>", "is not a regular file")
    kind = image.suffix.lower().lstrip(".")
    if kind == "png":
        problem = images.png_problem(image.read_bytes())
        if problem:
            return ImageProblem(image, "<png>", f"cannot be read ({problem})")
    reader = oiio.ImageInput.open(str(image))
    if reader is None:
        return ImageProblem(image, "<file>", f"cannot be read ({oiio.geterror().strip() or 'unknown format'})")
    try:
        spec = reader.spec()
        found = (spec.width, spec.height, spec.nchannels)
        metadata = {a.name.split(":", 1)[1]: a.value for a in spec.extra_attribs if a.name.startswith("pushbroom:")}
        pixels = reader.read_image(format="float") if kind == "exr" and found[:2] == (truth.camera.width, truth.camera.height) else 0
        decode_error = reader.geterror() if pixels is None else ""
    finally:
        reader.close()
    expected = truth.camera.width, truth.camera.height, 3
    if found != expected:
        return ImageProblem(image, "size", f"is {found[0]} x {found[1]} with {found[2]} channels, "
                                          f"the sidecar records {expected[0]} x {expected[1]} with 3")
    if pixels is None:
        return ImageProblem(image, "<exr>", f"cannot be read ({decode_error.strip() or 'the pixels do not decode'})")
    return _metadata_problem(image, metadata, truth)


def _metadata_problem(image: Path, metadata: dict, truth: GroundTruth) -> ImageProblem | None:
    """The image's ``pushbroom:`` metadata against the sidecar (render writes both from one camera)."""
    try:
        values = {key: json.loads(value) for key, value in metadata.items()}
    except (TypeError, ValueError):
        return ImageProblem(image, "metadata", "has pushbroom: metadata that is not JSON")
    camera_data = truth.data["camera"]
    wanted = {"camera": truth.camera_name, "scenario": truth.data["scenario"]["name"],
              "intrinsics": camera_data["intrinsics"]}
    for key, value in wanted.items():
        if key not in values:
            return ImageProblem(image, f"metadata.{key}", f"has no pushbroom:{key} metadata (render writes it); "
                                                          "it is not a panorama render wrote")
        if values[key] != value:
            return ImageProblem(image, f"metadata.{key}", f"is {key} {values[key]!r}'s panorama (its metadata), "
                                                          f"the sidecar {truth.path.name} describes {value!r}")
    poses = values.get("column_poses")
    try:
        same = np.array_equal(np.asarray(poses, dtype=np.float64), np.asarray(camera_data["trajectory"]["column_poses"]))
    except (TypeError, ValueError):
        same = False
    if not same:
        return ImageProblem(image, "metadata.column_poses",
                            f"was rendered with other column poses than the sidecar {truth.path.name} records")
    return None
