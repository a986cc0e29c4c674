"""``dataset.load(DIR)``: iterate a dataset's pairs as NumPy arrays with their cameras::

import dataset
for pair in dataset.load("out/dataset"):
    left, right, (cam1, cam2) = pair.images[0], pair.images[1], pair.cameras
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import render
from core import CAMERA_NAMES
from core.sidecar import Sidecar
from render import dense

from . import manifest
from .pair import verify_pair

STATUSES = ("passed", "failed", "all")


@dataclass(frozen=True)
class StereoPair:
    """One pair of the dataset.

    Attributes
    ----------
    name : str                      ``pair-000042``
    index : int                     its index in the dataset (``seed`` and index reproduce it)
    folder : Path                   the pair's folder (``DIR/pairs/<name>`` or ``DIR/failed/<name>``)
    images : (ndarray, ndarray)     ``cam1``, ``cam2`` panoramas, ``(H, W, 3)`` float32 sRGB in 0 .. 1
                                    (``H`` rows = detector pixels ``v``, ``W`` columns = times ``u``)
    cameras : (PushbroomCamera, PushbroomCamera)   rebuilt from the sidecars (``core.sidecar.Sidecar.load``)
    sidecars : (Sidecar, Sidecar)                  the sidecars (``core.sidecar.Sidecar``): features and
                                                   their observations (``core.observations``)
    record : dict                   the manifest record (fields: docs/dataset.md)
    """

    name: str
    index: int
    folder: Path
    images: tuple[np.ndarray, np.ndarray]
    cameras: tuple
    sidecars: tuple
    record: dict

    def dense(self):
        """``(DenseTruth, DenseTruth)`` of ``cam1``, ``cam2`` (``render.dense.load``): per-pixel
        world point, hit mask, depth ``z_k``, ray range, normal and object id; None for a
        dataset made without dense ground truth."""

        paths = [self.folder / f"{cam}.dense.npz" for cam in CAMERA_NAMES]
        return tuple(dense.load(path) for path in paths) if all(p.is_file() for p in paths) else None

    def dense_correspondence(self):
        """``(cam1 -> cam2, cam2 -> cam1)`` ``render.dense.Correspondence``: for every pixel, where
        its point is seen in the other image and whether visible; None without dense ground truth."""

        paths = [self.folder / name for name in ("cam1_to_cam2.npz", "cam2_to_cam1.npz")]
        return tuple(dense.load_correspondence(path) for path in paths) if all(p.is_file() for p in paths) else None

    @property
    def correspondences(self) -> np.ndarray:
        """``(N, 4)`` float64 ``u1, v1, u2, v2`` (pixels) of the features both cameras see."""
        rows = [[c["u1"], c["v1"], c["u2"], c["v2"]] for c in self.record.get("correspondences", ())]
        return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _image(path: Path) -> np.ndarray:

    pixels, _ = render.read_image(path)
    if pixels.dtype == np.uint16:
        return pixels.astype(np.float32) / 65535.0
    if pixels.dtype == np.uint8:
        return pixels.astype(np.float32) / 255.0
    return pixels.astype(np.float32)


def load_pair(folder, record: dict | None = None) -> StereoPair:
    """One pair folder as a :class:`StereoPair` (``record``: its ``pair.json`` unless given)."""

    folder = Path(folder)
    record = record or json.loads((folder / "pair.json").read_text(encoding="utf-8"))
    sidecars = tuple(Sidecar.load(folder / f"{cam}.json") for cam in CAMERA_NAMES)
    images = tuple(_image(sidecar.image) for sidecar in sidecars)
    return StereoPair(
        name=record["name"],
        index=int(record["index"]),
        folder=folder,
        images=images,
        cameras=tuple(sidecar.camera for sidecar in sidecars),
        sidecars=sidecars,
        record=record,
    )


def load(out, *, status: str = "passed", verify: bool = False):
    """Iterate the pairs of the dataset in ``out`` (by index) as :class:`StereoPair`.

    Parameters
    ----------
    out : path
        The dataset folder (``python -m dataset generate --out DIR``).
    status : "passed" | "failed" | "all"
        Which pairs: those that passed every check (default), the failed ones, or both.
    verify : bool
        Check each pair's files against the checksums of its record first (ValueError if not).
    """
    if status not in STATUSES:
        raise ValueError(f"status: expected one of {STATUSES}, got {status!r}")
    out = Path(out)
    if not (out / manifest.MANIFEST).is_file():
        raise ValueError(
            f"{out}: not a dataset folder ({manifest.MANIFEST} is missing; make one with python -m dataset generate)"
        )
    for record in manifest.read(out):
        if status != "all" and record["status"] != status:
            continue
        folder = out / record["folder"]
        if verify:
            found, why = verify_pair(folder)
            if found is None:
                raise ValueError(f"{folder}: {why}")
        yield load_pair(folder, record)
