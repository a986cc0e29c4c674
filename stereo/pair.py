"""A rendered stereo pair as the matchers see it: two panoramas, their cameras, their sidecars.

Frames and units are CONVENTIONS.md's: images are ``(row, col, channel)`` = ``(v, u, c)``,
pixel centres at integers, ``u`` the column (time), ``v`` the detector row; channels RGB,
**linear** (proportional to radiance) float32 in ``[0, 1]``. A pair folder is what
``python -m render`` writes (``out/<scenario>/``): ``cam1.json`` / ``cam2.json`` (the
ground-truth sidecars, read by :meth:`core.sidecar.Sidecar.load`) and the panoramas they name
(PNG sRGB 8/16 bit or EXR linear, read by :func:`validate.images.read_panorama`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import render
import scenes
from core import CAMERA_NAMES
from core.sidecar import Sidecar, SidecarError
from pushbroom import PushbroomCamera
from validate.images import ImageError, read_panorama

#: Rec. 709 / sRGB luminance weights of linear RGB.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


class StereoError(ValueError):
    """Bad input to the stereo stage; the message is ``"<file>: <field>: <problem>"`` where there is a file."""


@dataclass(frozen=True)
class StereoPair:
    """One rendered pair.

    Attributes
    ----------
    name : str                       the scenario's name (the sidecar's ``scenario.name``)
    folder : Path                    the pair's folder (``out/<scenario>/``)
    images : (2,) tuple of (H_k, W, 3) float32   linear RGB in ``[0, 1]``, camera 1 then 2
    cameras : (2,) tuple of PushbroomCamera      rebuilt from the sidecars
    sidecars : (2,) tuple of Sidecar             ``cam1.json``, ``cam2.json``
    """

    name: str
    folder: Path
    images: tuple[np.ndarray, np.ndarray]
    cameras: tuple[PushbroomCamera, PushbroomCamera]
    sidecars: tuple[Sidecar, Sidecar]

    @property
    def shape(self) -> tuple[int, int]:
        """``(H1, W)`` of camera 1: the shape of every per-pixel result."""
        return tuple(self.images[0].shape[:2])

    def gray(self, k: int) -> np.ndarray:
        """Linear luminance ``(H_k, W)`` float32 of camera ``k`` (0 or 1)."""
        return np.ascontiguousarray(self.images[k] @ LUMINANCE, dtype=np.float32)


def read_linear(path: Path) -> np.ndarray:
    """A panorama as ``(H, W, 3)`` float32 linear RGB; :class:`StereoError` naming the file."""
    try:
        _, linear = read_panorama(path)
    except ImageError as error:
        raise StereoError(str(error)) from None
    return linear.astype(np.float32)


def load_pair(folder: str | Path) -> StereoPair:
    """Read the pair in ``folder``: ``cam1.json``, ``cam2.json`` and the panoramas they name.

    Raises
    ------
    StereoError
        naming the file and the field: a missing or malformed sidecar, a missing or unreadable
        panorama, a panorama whose size is not its camera's, two cameras of different widths.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise StereoError(f"{folder}: <folder>: not found (render the scenario: python -m render SCENARIO --out DIR)")
    sidecars, images = [], []
    for name in CAMERA_NAMES:
        path = folder / f"{name}.json"
        if not path.is_file():
            raise StereoError(f"{path}: <file>: missing (render the scenario: python -m render SCENARIO --out DIR)")
        try:
            sidecar = Sidecar.load(path)
        except SidecarError as error:
            raise StereoError(str(error)) from None
        image = read_linear(sidecar.image)
        camera = sidecar.camera
        if image.shape[:2] != (camera.height, camera.width):
            raise StereoError(
                f"{sidecar.image}: <image>: expected {camera.height} x {camera.width} (the sidecar's camera), "
                f"got {image.shape[0]} x {image.shape[1]}"
            )
        sidecars.append(sidecar)
        images.append(image)
    if sidecars[0].camera.width != sidecars[1].camera.width:
        raise StereoError(
            f"{folder / 'cam2.json'}: camera.intrinsics.width: expected camera 1's width "
            f"{sidecars[0].camera.width}, got {sidecars[1].camera.width}"
        )
    name = str(sidecars[0].scenario.name or folder.name)
    cameras = (sidecars[0].camera, sidecars[1].camera)
    return StereoPair(name, folder, (images[0], images[1]), cameras, (sidecars[0], sidecars[1]))


def load_scenario_pair(scenario: str | Path, out: str | Path) -> StereoPair:
    """The rendered pair of the scenario file ``scenario`` in ``out`` (``render.outputs``), without rendering."""
    try:
        loaded = scenes.load_scenario(Path(scenario))
    except scenes.ScenarioError as error:
        raise StereoError(str(error)) from None
    return load_pair(render.outputs(Path(out), loaded).folder)
