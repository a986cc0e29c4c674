"""The ground-truth sidecar as an object: ``out/<scenario>/cam1.json`` beside ``cam1.png``.

One JSON file per camera, ``format = "pushbroom-groundtruth"``, ``version = 1``, documented
field by field in ``docs/render.md`` (and the types in ``docs/INTERFACES.md``). It holds
everything needed to check the panorama without the scenario file: the camera record
(intrinsics, the scenario's camera table, per-column poses and rotations, the trajectory
spec that rebuilds the exact continuous trajectory), the features with every observation
``pushbroom`` computes, how the panorama was rendered, and the scene file itself.

``render`` builds one with :meth:`Sidecar.build` and writes it with :meth:`Sidecar.save`;
``render``'s up-to-date check, ``validate`` and ``dataset`` read it with the one strict
reader :meth:`Sidecar.load`, which rebuilds the trajectory from its table with
:func:`core.trajectories.trajectory_from_spec` (the same parser the scenario loader uses).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from pushbroom import POSE_FIELDS, PushbroomCamera, SampledTrajectory, Trajectory

from . import files
from .features import Feature, Marker
from .observations import OBSERVATION_FIELDS, Observation, ObservedFeature, per_point
from .trajectories import trajectory_from_spec

FORMAT = "pushbroom-groundtruth"
VERSION = 1
#: Roots of the view-plane equation are bracketed this many times per column (as scenes/).
SAMPLES_PER_COLUMN = 4
#: How far ``column_poses`` may differ from the poses the trajectory spec rebuilds (rad, m).
POSE_AGREEMENT = 1e-9
#: The panorama formats a sidecar may name (``image.format``; ``render.images.FORMATS``).
IMAGE_FORMATS = ("png", "exr")


class SidecarError(ValueError):
    """A missing or malformed sidecar: ``"<file>: <field>: <problem>"``."""


def sha256_text(text: str) -> str:
    """Hex SHA-256 of ``text`` as UTF-8 (the sidecar's ``scene.sha256``)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def camera_block(camera: PushbroomCamera, spec: dict | None) -> dict:
    """Intrinsics, the camera's scenario table, trajectory spec, per-column poses / rotations (plain data).

    ``spec`` is the camera's table from ``Scenario.camera_specs`` (plain data; its
    ``trajectory`` entry rebuilds the trajectory with ``scenes.trajectory_from_spec``), or
    None for a camera built in code (the loader then interpolates the column poses).
    ``column_poses`` is ``(W, 6)`` in :data:`pushbroom.POSE_FIELDS` order (rad, m);
    ``cam_from_world_rows`` ``(W, 3, 3)``, the rows ``i, j, k`` of ``R^t`` per column.
    """
    columns = np.arange(camera.width, dtype=np.float64)
    poses = camera.trajectory.poses(columns)
    cam_from_world, _ = camera.frames(columns)
    return {
        "intrinsics": {
            "f": float(camera.f),
            "p_v": float(camera.p_v),
            "height": int(camera.height),
            "width": int(camera.width),
        },
        "spec": spec,
        "trajectory": {
            "spec": None if spec is None else spec.get("trajectory"),
            "class": type(camera.trajectory).__name__,
            "pose_fields": list(POSE_FIELDS),
            "column_poses": poses.tolist(),
            "cam_from_world_rows": cam_from_world.tolist(),
        },
    }


def as_feature(feature) -> Feature:
    """A :class:`core.features.Feature` from any object with ``id, name, position, marker``."""
    if isinstance(feature, Feature) and isinstance(feature.marker, Marker):
        return feature
    marker = feature.marker
    return Feature(
        id=int(feature.id),
        name=str(feature.name),
        position=np.asarray(feature.position, dtype=np.float64),
        marker=Marker(
            radius=float(marker.radius),
            rgb=tuple(float(x) for x in marker.rgb),
            srgb8=tuple(int(x) for x in marker.srgb8),
            hue=getattr(marker, "hue", None),
        ),
    )


def observe(camera: PushbroomCamera, features: Iterable) -> tuple[ObservedFeature, ...]:
    """Each feature with every observation of it by ``camera`` (``camera.project``, every root)."""
    features = [as_feature(f) for f in features]
    if not features:
        return ()
    positions = np.array([np.asarray(f.position, dtype=np.float64) for f in features]).reshape(-1, 3)
    found = per_point(camera.project(positions, samples_per_column=SAMPLES_PER_COLUMN), len(features))
    return tuple(ObservedFeature(f, tuple(obs)) for f, obs in zip(features, found, strict=True))


@dataclass(frozen=True)
class CameraRecord:
    """One camera of the pair as its sidecar records it.

    Attributes
    ----------
    name : str                 ``"cam1"`` or ``"cam2"`` (:data:`core.CAMERA_NAMES`)
    camera : PushbroomCamera   rebuilt (loaded) or the one rendered (built)
    spec : dict or None        the scenario's camera table (plain data), None for a camera built in code
    block : dict               the sidecar's ``camera`` table without ``name``: ``intrinsics``,
                               ``spec``, ``trajectory`` (:func:`camera_block`), as written / read
    """

    name: str
    camera: PushbroomCamera
    spec: dict | None
    block: dict

    @classmethod
    def of(cls, name: str, camera: PushbroomCamera, spec: dict | None) -> CameraRecord:
        return cls(name=name, camera=camera, spec=spec, block=camera_block(camera, spec))

    def as_dict(self) -> dict:
        return {"name": self.name, **self.block}


def _without_none(record) -> dict:
    """A record's fields as plain data, leaving out the optional ones it does not have (None)."""
    return {f.name: getattr(record, f.name) for f in fields(record) if getattr(record, f.name) is not None}


@dataclass(frozen=True)
class ScenarioRef:
    """The scenario a sidecar was rendered from (the sidecar's ``scenario``).

    ``name`` the scenario's name; ``file`` the scenario file as given; ``sha256`` of its bytes
    (part of :meth:`Sidecar.content`); ``width`` the panorama width (columns).
    """

    name: str
    sha256: str
    file: str | None = None
    width: int | None = None

    def as_dict(self) -> dict:
        return _without_none(self)


@dataclass(frozen=True)
class ImageRecord:
    """The panorama a sidecar describes (the sidecar's ``image``).

    ``file`` a name in the sidecar's folder; ``format`` ``png`` / ``exr`` (:data:`IMAGE_FORMATS`);
    ``bits`` per channel; ``encoding`` ``sRGB`` or ``linear half float``; ``width``, ``height`` px.
    """

    file: str
    format: str
    width: int
    height: int
    bits: int | None = None
    encoding: str | None = None

    def as_dict(self) -> dict:
        return _without_none(self)


@dataclass(frozen=True)
class RenderRecord:
    """How the panorama was rendered (the sidecar's ``render``; docs/render.md).

    ``mode`` the render mode; ``antialias``; ``supersample`` sub-pixels per side (None in a
    sidecar written before supersampling); ``sampling`` ``uniform`` / ``adaptive`` and
    ``adaptive_threshold`` when antialiased; ``details`` the rest as plain data (the mode's
    own fields, ``seconds``, ``sandbox``, ...).
    """

    mode: str
    antialias: bool
    supersample: int | None = None
    sampling: str | None = None
    adaptive_threshold: float | None = None
    details: dict = field(default_factory=dict)

    @classmethod
    def of(cls, settings: dict) -> RenderRecord:
        """The record of a ``render`` block (plain data, e.g. ``CameraRender.settings``)."""
        own = {f.name for f in fields(cls)} - {"details"}
        return cls(
            **{k: v for k, v in settings.items() if k in own},
            details={k: v for k, v in settings.items() if k not in own},
        )

    def quality(self) -> dict:
        """The part of :meth:`Sidecar.content` that says how it was sampled.

        A sidecar without ``supersample`` (written before supersampling, POV-Ray's own
        antialiasing) is stale when antialiased (None) and equivalent when not (1).
        """
        supersample = self.supersample if self.supersample is not None else (None if self.antialias else 1)
        quality = {"antialias": bool(self.antialias), "supersample": supersample}
        if self.antialias and self.sampling == "adaptive":
            quality.update(sampling="adaptive", adaptive_threshold=self.adaptive_threshold)
        return quality

    def as_dict(self) -> dict:
        own = {k: v for k, v in _without_none(self).items() if k != "details"}
        return {**own, **self.details}


@dataclass(frozen=True)
class PovrayRecord:
    """The POV-Ray that rendered the panorama (the sidecar's ``povray``).

    ``version`` as POV-Ray reports it; ``executable`` its path; ``command_line`` an example run's
    argv; ``working_directory`` where that run ran.
    """

    version: str | None = None
    executable: str | None = None
    command_line: list | None = None
    working_directory: str | None = None

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class SceneRecord:
    """The scene file rendered (the sidecar's ``scene``): ``file`` (``scene.pov``), ``sha256``, ``text``."""

    sha256: str
    file: str | None = None
    text: str | None = None

    @classmethod
    def of(cls, text: str, file: str) -> SceneRecord:
        return cls(sha256=sha256_text(text), file=file, text=text)

    def as_dict(self) -> dict:
        return _without_none(self)


@dataclass(frozen=True)
class DenseRef:
    """The dense ground truth of the camera (the sidecar's optional ``dense``; render.dense).

    ``file`` the ``.dense.npz``, ``exr`` the ``.dense.exr``, ``correspondence`` the
    ``<cam>_to_<other>.npz`` (names in the sidecar's folder); ``format``, ``version`` of the
    dense files; ``key`` the hash the dense file carries (scene text, camera record);
    ``seconds`` and ``correspondence_seconds`` of the run that traced them.
    """

    file: str
    correspondence: str
    key: str
    exr: str | None = None
    format: str | None = None
    version: int | None = None
    seconds: float | None = None
    correspondence_seconds: float | None = None
    #: The files' SHA-256 as written, ``{"file": ..., "exr": ..., "correspondence": ...}``:
    #: their reader checks it (a damaged or swapped file is traced again by render, refused by validate).
    sha256: dict | None = None

    def as_dict(self) -> dict:
        return _without_none(self)


def canonical(value):
    """``value`` as it reads back from JSON (tuples become lists, numpy scalars plain)."""
    return json.loads(json.dumps(value, sort_keys=True, default=float))


@dataclass(frozen=True)
class Sidecar:
    """One camera's ground truth, as :meth:`save` writes it and :meth:`load` reads it.

    Attributes
    ----------
    camera_record : CameraRecord
    features : tuple of ObservedFeature   every feature with all of this camera's observations
    scenario : ScenarioRef     the scenario file it was rendered from
    image_record : ImageRecord the panorama (``image_record.file`` in the sidecar's folder)
    render : RenderRecord      how the panorama was rendered
    povray : PovrayRecord or None   the POV-Ray that rendered it
    scene : SceneRecord        the scene file rendered
    not_seen : tuple of int    feature ids the scenario declares this camera does not see
    samples_per_column : int   root brackets per column of the observations
    dense : DenseRef or None   the dense ground truth, once traced (:meth:`with_dense`)
    path : Path or None        where it was loaded from

    ``camera``, ``camera_name`` and ``image`` (the panorama's path) are shortcuts.
    """

    camera_record: CameraRecord
    features: tuple[ObservedFeature, ...]
    scenario: ScenarioRef
    image_record: ImageRecord
    render: RenderRecord
    povray: PovrayRecord | None
    scene: SceneRecord
    not_seen: tuple[int, ...] = ()
    samples_per_column: int | None = SAMPLES_PER_COLUMN
    dense: DenseRef | None = None
    path: Path | None = None

    @property
    def camera(self) -> PushbroomCamera:
        return self.camera_record.camera

    @property
    def camera_name(self) -> str:
        return self.camera_record.name

    @property
    def image(self) -> Path:
        """The panorama's path: ``image.file`` in the sidecar's folder (relative without ``path``)."""
        folder = Path(".") if self.path is None else Path(self.path).parent
        return folder / self.image_record.file

    def content(self) -> dict:
        """What makes this camera's render what it is (mode aside): the up-to-date key.

        The scenario file's and the scene's hashes, the ground truth (features with their
        observations, ``not_seen``), the intrinsics with the size, the camera's scenario
        table (its trajectory) and the quality (:meth:`RenderRecord.quality`), as plain data
        that reads back from JSON the same: a render on disk is up to date when its loaded
        sidecar's content equals the content of the sidecar a render would write now.
        """
        return canonical(
            {
                "scenario": self.scenario.sha256,
                "scene": self.scene.sha256,
                "features": [f.as_dict() for f in self.features],
                "not_seen": [int(i) for i in self.not_seen],
                "intrinsics": self.camera_record.block["intrinsics"],
                "camera": self.camera_record.spec,
                "quality": self.render.quality(),
            }
        )

    def with_dense(self, ref: DenseRef | None) -> Sidecar:
        """This sidecar with its ``dense`` field set to ``ref`` (the one way to add it)."""
        return replace(self, dense=ref)

    # --- writing

    @classmethod
    def build(
        cls,
        *,
        scenario: ScenarioRef,
        camera_name: str,
        camera: PushbroomCamera,
        camera_spec: dict | None,
        features: Iterable,
        image: ImageRecord,
        render: RenderRecord,
        povray: PovrayRecord | None,
        scene: SceneRecord,
        not_seen: Iterable[int] = (),
    ) -> Sidecar:
        """The sidecar of one camera; the observations are computed here (``camera.project``)."""
        return cls(
            camera_record=CameraRecord.of(camera_name, camera, camera_spec),
            features=observe(camera, features),
            scenario=scenario,
            image_record=image,
            render=render,
            povray=povray,
            scene=scene,
            not_seen=tuple(int(i) for i in not_seen),
        )

    def as_dict(self) -> dict:
        """Plain data, every field of docs/render.md (strict-JSON-able: undefined numbers are None)."""
        data = {
            "format": FORMAT,
            "version": VERSION,
            "scenario": self.scenario.as_dict(),
            "camera": self.camera_record.as_dict(),
            "image": self.image_record.as_dict(),
            "features": [f.as_dict() for f in self.features],
            "not_seen": [int(i) for i in self.not_seen],
            "samples_per_column": self.samples_per_column,
            "render": self.render.as_dict(),
            "povray": None if self.povray is None else self.povray.as_dict(),
            "scene": self.scene.as_dict(),
        }
        if self.dense is not None:
            data["dense"] = self.dense.as_dict()
        return data

    def save(self, path: str | Path) -> Path:
        """Write the sidecar to ``path`` as strict JSON, atomically (:func:`write_json`)."""
        return write_json(Path(path), self.as_dict())

    # --- reading: the one strict reader

    @classmethod
    def load(cls, path: str | Path) -> Sidecar:
        """Read a sidecar, check every field the pipeline uses, and rebuild its camera.

        Strict: JSON without NaN / Infinity, every number finite, arrays of the right shape
        (``column_poses`` ``(W, 6)``, ``cam_from_world_rows`` ``(W, 3, 3)``), the column poses
        agreeing with the trajectory spec (rebuilt by :func:`core.trajectories.trajectory_from_spec`),
        the fields render's up-to-date check reads present.

        Raises
        ------
        SidecarError
            (a ValueError) naming the file and the field when the file is missing, is not
            JSON, is another format or version, or lacks / mistypes a field.
        """
        return _load(Path(path))


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` as strict JSON (no NaN or Infinity) atomically (:func:`core.files.write_json`)."""
    return files.write_json(path, data)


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
    if (
        array is None
        or array.ndim != len(shape)
        or any(n not in (-1, m) for n, m in zip(shape, array.shape, strict=True))
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in flat)
    ):
        wanted = " x ".join("N" if n == -1 else str(n) for n in shape)
        found = "not a regular array of numbers" if array is None else f"shape {array.shape}"
        raise SidecarError(f"{source}: {where}{key}: expected a {wanted} array of numbers, got {found}")
    bad = ~np.isfinite(array)
    if bad.any():
        raise SidecarError(
            f"{source}: {where}{key}: expected finite numbers, got {int(bad.sum())} non-finite of {array.size}"
        )
    return array


def _rebuild_trajectory(trajectory: dict, width: int, source: str) -> Trajectory:
    """The camera's trajectory: from ``spec`` (checked against ``column_poses``), or the poses."""
    where = "camera.trajectory."
    if "spec" not in trajectory:
        raise SidecarError(f"{source}: {where}spec: missing (null for a trajectory given only by its column poses)")
    poses = _array(trajectory, "column_poses", (width, 6), source, where)
    _array(trajectory, "cam_from_world_rows", (width, 3, 3), source, where)
    spec = trajectory["spec"]
    if spec is None:
        return SampledTrajectory(poses)
    if not isinstance(spec, dict):
        raise SidecarError(f"{source}: {where}spec: expected a table or null, got {type(spec).__name__}")
    try:
        rebuilt = trajectory_from_spec(spec, width)
        rebuilt_poses = rebuilt.poses(np.arange(width, dtype=np.float64))
    except (ValueError, TypeError, KeyError) as error:
        raise SidecarError(f"{source}: {where}spec: {error}") from None
    # Both come from the same trajectory when render wrote them (JSON floats round-trip).
    worst = float(np.max(np.abs(rebuilt_poses - poses))) if width else 0.0
    if not worst <= POSE_AGREEMENT:
        raise SidecarError(
            f"{source}: {where}column_poses: differ from the poses {where}spec gives by up "
            f"to {worst:.3g} (the sidecar is inconsistent)"
        )
    return rebuilt


def _observation(obs, source: str, where: str) -> Observation:
    for key in OBSERVATION_FIELDS[3:]:
        _get(obs, key, bool, source, where)
    for key in OBSERVATION_FIELDS[:3]:  # null: not defined (NaN or infinite), only where not visible
        if isinstance(obs, dict) and obs.get(key, 0) is None and not obs["visible"]:
            continue
        _get(obs, key, float, source, where)
    return Observation.from_dict(obs)


def _marker(item: dict, source: str, where: str) -> Marker:
    marker = _get(item, "marker", dict, source, where)
    where = f"{where}marker."
    rgb = _array(marker, "rgb", (3,), source, where)
    radius = _get(marker, "radius", float, source, where)
    srgb8 = _array(marker, "srgb8", (3,), source, where)
    hue = _get(marker, "hue", float, source, where) if "hue" in marker else None
    return Marker(radius=radius, rgb=tuple(float(x) for x in rgb), srgb8=tuple(int(x) for x in srgb8), hue=hue)


def _loads_strict(text: str):
    def refuse(token):
        raise ValueError(f"{token} is not JSON (the sidecar must be strict JSON)")

    return json.loads(text, parse_constant=refuse)


def _load(path: Path) -> Sidecar:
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
    scene = _get(data, "scene", dict, source, "")
    _get(scene, "sha256", str, source, "scene.")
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
        except SidecarError:
            if isinstance(item.get("position"), list) and len(item["position"]) != 3:
                raise SidecarError(
                    f"{source}: {where}position: expected 3 numbers, got {len(item['position'])}"
                ) from None
            raise
        marker = _marker(item, source, where)
        observations = tuple(
            _observation(obs, source, f"{where}observations[{m}].")
            for m, obs in enumerate(_get(item, "observations", list, source, where))
        )
        position.flags.writeable = False
        feature = Feature(
            id=_get(item, "id", int, source, where),
            name=_get(item, "name", str, source, where),
            position=position,
            marker=marker,
        )
        features.append(ObservedFeature(feature, observations))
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
    if _get(image, "format", str, source, "image.") not in IMAGE_FORMATS:
        raise SidecarError(f"{source}: image.format: expected one of {IMAGE_FORMATS}, got {image['format']!r}")
    found = _get(image, "width", int, source, "image."), _get(image, "height", int, source, "image.")
    if found != (width, height):
        raise SidecarError(f"{source}: image: {found[0]} x {found[1]}, the intrinsics say {width} x {height}")
    block = {key: value for key, value in camera_data.items() if key != "name"}
    povray = data.get("povray")
    if povray is not None and not isinstance(povray, dict):
        raise SidecarError(f"{source}: povray: expected a table or null, got {type(povray).__name__}")
    return Sidecar(
        camera_record=CameraRecord(name=name, camera=camera, spec=camera_data["spec"], block=block),
        features=tuple(features),
        scenario=ScenarioRef(
            name=scenario["name"], sha256=scenario["sha256"], file=scenario.get("file"), width=scenario.get("width")
        ),
        image_record=ImageRecord(
            file=file_name,
            format=image["format"],
            width=width,
            height=height,
            bits=image.get("bits"),
            encoding=image.get("encoding"),
        ),
        render=RenderRecord.of(settings),
        povray=None if povray is None else PovrayRecord(**{f.name: povray.get(f.name) for f in fields(PovrayRecord)}),
        scene=SceneRecord(sha256=scene["sha256"], file=scene.get("file"), text=scene.get("text")),
        not_seen=tuple(not_seen),
        samples_per_column=data.get("samples_per_column"),
        dense=_dense(data["dense"], source) if data.get("dense") is not None else None,
        path=path,
    )


def _dense(block, source: str) -> DenseRef:
    """The optional ``dense`` field (render.dense writes it after tracing)."""
    where = "dense."
    if not isinstance(block, dict):
        raise SidecarError(f"{source}: dense: expected a table, got {type(block).__name__}")
    values = {key: _get(block, key, str, source, where) for key in ("file", "correspondence", "key")}
    optional = (("exr", str), ("format", str), ("version", int), ("seconds", float), ("correspondence_seconds", float))
    for key, kind in optional:
        if block.get(key) is not None:
            values[key] = _get(block, key, kind, source, where)
    sums = block.get("sha256")
    if sums is not None:
        if not isinstance(sums, dict) or not set(sums) <= {"file", "exr", "correspondence"}:
            raise SidecarError(f"{source}: dense.sha256: expected a table of file, exr, correspondence, got {sums!r}")
        for key, value in sums.items():
            if not (isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value)):
                raise SidecarError(f"{source}: dense.sha256.{key}: expected 64 hex digits, got {value!r}")
        values["sha256"] = dict(sorted(sums.items()))
    return DenseRef(**values)
