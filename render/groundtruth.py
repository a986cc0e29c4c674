"""The ground-truth sidecar: ``out/<scenario>/cam1.json`` beside ``cam1.png``.

The sidecar itself is :class:`core.sidecar.Sidecar` (build, save, the one strict reader
``Sidecar.load``; docs/render.md field by field, docs/INTERFACES.md). This module keeps
render's entry points to it as thin wrappers (:func:`build_sidecar`, :func:`write_json`,
:func:`camera_block`, :func:`load_sidecar`) and the image checks, which need OpenImageIO and stay in render:
:func:`image_problem`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import sidecar as _sidecar
from core.observations import OBSERVATION_FIELDS, ObservedFeature, finite_or_none, per_point
from core.sidecar import (
    FORMAT,
    POSE_AGREEMENT,
    SAMPLES_PER_COLUMN,
    VERSION,
    Sidecar,
    SidecarError,
    camera_block,
    sha256_text,
    write_json,
)
from pushbroom import PushbroomCamera

from . import images

#: A loaded sidecar (:class:`core.sidecar.Sidecar`: ``camera``, ``camera_name``, ``features``,
#: ``image``, ``data``, ``path``); the name render, validate and dataset used.
GroundTruth = Sidecar
#: A feature and its observations in one camera (:class:`core.observations.ObservedFeature`).
FeatureTruth = ObservedFeature
_finite_or_none = finite_or_none

__all__ = [
    "FORMAT",
    "OBSERVATION_FIELDS",
    "POSE_AGREEMENT",
    "SAMPLES_PER_COLUMN",
    "VERSION",
    "FeatureTruth",
    "GroundTruth",
    "ImageProblem",
    "SidecarError",
    "build_sidecar",
    "camera_block",
    "features_block",
    "image_problem",
    "load_sidecar",
    "observations_of",
    "sha256_text",
    "write_json",
]


def observations_of(camera: PushbroomCamera, positions: np.ndarray) -> list[list[dict]]:
    """Every observation of each point ``(N, 3)`` world metres (``camera.project``), as sidecar tables per point."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    obs = camera.project(positions, samples_per_column=SAMPLES_PER_COLUMN)
    return [[o.as_dict() for o in point] for point in per_point(obs, len(positions))]


def features_block(camera: PushbroomCamera, features) -> list[dict]:
    """The sidecar's ``features``: each feature with every observation of ``camera`` (plain data)."""
    return [f.as_dict() for f in _sidecar.observe(camera, features)]


def build_sidecar(
    *,
    scenario: dict,
    camera_name: str,
    camera: PushbroomCamera,
    camera_spec: dict | None,
    features,
    image: dict,
    render: dict,
    povray: dict,
    scene_text: str,
    scene_file: str,
    not_seen=(),
) -> dict:
    """The sidecar as plain data (see docs/render.md for every field): :meth:`core.sidecar.Sidecar.build`."""
    return Sidecar.build(
        scenario=scenario,
        camera_name=camera_name,
        camera=camera,
        camera_spec=camera_spec,
        features=features,
        image=image,
        render=render,
        povray=povray,
        scene_text=scene_text,
        scene_file=scene_file,
        not_seen=not_seen,
    ).as_dict()


def load_sidecar(path) -> Sidecar:
    """:meth:`core.sidecar.Sidecar.load`, the strict reader.

    Raises
    ------
    SidecarError
        (a ValueError) naming the file and the field when the file is missing, is not
        JSON, is another format or version, or lacks / mistypes a field.
    """
    return Sidecar.load(path)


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
        pixels = (
            reader.read_image(format="float")
            if kind == "exr" and found[:2] == (truth.camera.width, truth.camera.height)
            else 0
        )
        decode_error = reader.geterror() if pixels is None else ""
    finally:
        reader.close()
    expected = truth.camera.width, truth.camera.height, 3
    if found != expected:
        return ImageProblem(
            image,
            "size",
            f"is {found[0]} x {found[1]} with {found[2]} channels, "
            f"the sidecar records {expected[0]} x {expected[1]} with 3",
        )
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
    wanted = {
        "camera": truth.camera_name,
        "scenario": truth.data["scenario"]["name"],
        "intrinsics": camera_data["intrinsics"],
    }
    for key, value in wanted.items():
        if key not in values:
            return ImageProblem(
                image,
                f"metadata.{key}",
                f"has no pushbroom:{key} metadata (render writes it); it is not a panorama render wrote",
            )
        if values[key] != value:
            return ImageProblem(
                image,
                f"metadata.{key}",
                f"is {key} {values[key]!r}'s panorama (its metadata), "
                f"the sidecar {truth.path.name} describes {value!r}",
            )
    poses = values.get("column_poses")
    try:
        same = np.array_equal(
            np.asarray(poses, dtype=np.float64), np.asarray(camera_data["trajectory"]["column_poses"])
        )
    except (TypeError, ValueError):
        same = False
    if not same:
        return ImageProblem(
            image,
            "metadata.column_poses",
            f"was rendered with other column poses than the sidecar {truth.path.name} records",
        )
    return None
