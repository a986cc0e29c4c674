"""Where a scenario's renders are and what is there: :func:`scenario_folder`, :func:`outputs`.

``out/<name>/`` at the scenario file's own size, ``out/<name>@<W>x<H>/`` at an overridden one;
:class:`RenderedScenario` (its :class:`RenderedCamera` panoramas and sidecars, the dense files)
is what a render hands to the next stage.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import scenes
from scenes.scenario import name_problem

from . import dense as dense_truth


def image_suffix(scenario) -> str:
    """The panoramas' file suffix: ``exr`` or ``png`` (``[render] image_format``)."""
    return "exr" if scenario.render.image_format == "exr" else "png"


def scenario_folder(out: str | Path, scenario: scenes.Scenario) -> Path:
    """Where ``scenario``'s renders go: ``out/<name>/`` at the file's own size, else ``out/<name>@<W>x<H>/``.

    ``W`` is the panorama width and ``H`` cam1's detector height of ``scenario`` (as
    ``scenes.load_scenario(path, width=W, height=H)`` made it; cam2 scales with cam1). A size
    override (validate's CI size, a quick look) therefore never replaces the full-size render.
    The file's own size is ``scenario.own_size``, which the loader records.
    """
    problem = name_problem(str(scenario.name))
    if problem:  # the loader refuses such names; a Scenario built in code is checked here
        raise ValueError(f"scenario name: {problem}")
    size = int(scenario.width), int(scenario.cameras[0].height)
    own = scenario.own_size or size
    name = scenario.name if tuple(own) == size else f"{scenario.name}@{size[0]}x{size[1]}"
    return Path(out) / name


# --- what a render hands on -------------------------------------------------------------


@dataclass(frozen=True)
class RenderedCamera:
    """One camera's files in its scenario folder.

    Attributes
    ----------
    name : str        ``cam1`` or ``cam2``
    image : Path      the panorama (``<name>.png`` or ``.exr``)
    sidecar : Path    the ground-truth sidecar ``<name>.json`` (:meth:`core.sidecar.Sidecar.load`)
    rendered : bool   whether this call rendered it (False: it was up to date, or :func:`outputs`)
    """

    name: str
    image: Path
    sidecar: Path
    rendered: bool = False

    def exists(self) -> bool:
        """Whether both files are on disk (finished; :func:`stale_cameras` says whether up to date)."""
        return self.image.is_file() and self.sidecar.is_file()


@dataclass(frozen=True)
class RenderedScenario:
    """What :func:`render_scenario` produced, or :func:`outputs` finds on disk: the paths the next stage reads.

    Attributes
    ----------
    name : str                           the scenario's name
    folder : Path                        :func:`scenario_folder` (``out/<name>`` or ``out/<name>@WxH``)
    cameras : tuple of RenderedCamera    ``cam1``, ``cam2``, in order
    dense : tuple of Path                the dense ground-truth files on disk (``render.dense``:
                                         ``<cam>.dense.npz``, ``.dense.exr``, ``<cam>_to_<other>.npz``)
    stale : mapping                      camera -> why its render on disk is not up to date (only
                                         from :func:`session` without rendering; empty otherwise)
    """

    name: str
    folder: Path
    cameras: tuple[RenderedCamera, ...]
    dense: tuple[Path, ...] = ()
    stale: Mapping[str, str] = field(default_factory=dict)

    def camera(self, name: str) -> RenderedCamera:
        """The camera called ``name``; KeyError naming the cameras when there is none."""
        for camera in self.cameras:
            if camera.name == name:
                return camera
        raise KeyError(f"{self.folder}: no camera {name!r}; the cameras are {[c.name for c in self.cameras]}")

    @property
    def sidecars(self) -> tuple[Path, ...]:
        """The sidecars of :attr:`cameras`, in order (what ``validate.load_pair`` reads)."""
        return tuple(camera.sidecar for camera in self.cameras)


def outputs(out: str | Path, scenario: scenes.Scenario, *, rendered: Iterable[str] = ()) -> RenderedScenario:
    """The :class:`RenderedScenario` of ``scenario`` in ``out`` as it is on disk, without rendering.

    Every camera is listed with the paths it has (:meth:`RenderedCamera.exists` says whether
    they are there); ``dense`` holds the dense files that exist. ``rendered``: names of the
    cameras to mark as rendered by this call (:func:`render_scenario` uses it).
    """
    folder = scenario_folder(out, scenario)
    suffix = image_suffix(scenario)
    names = tuple(scenario.CAMERA_NAMES)
    cameras = tuple(
        RenderedCamera(name, folder / f"{name}.{suffix}", folder / f"{name}.json", name in rendered) for name in names
    )
    others = {names[0]: names[1], names[1]: names[0]}
    found = [folder / file for name in names for file in dense_truth.file_names(name, others[name]).values()]
    return RenderedScenario(str(scenario.name), folder, cameras, tuple(p for p in found if p.is_file()))
