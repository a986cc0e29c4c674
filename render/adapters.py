"""Render modes as adapters: one interface, one result type (docs/INTERFACES.md, "Render adapters").

A :class:`RenderAdapter` turns a scene's text (``scenes.scene_text``) and a pushbroom camera
into the panorama ``(H, W, 3) uint16`` (sRGB) and a :class:`CameraRender` that says how: the
sidecar's ``render`` block, an example POV-Ray command line and the counts of what was done.
The modes are registered by name in :mod:`render.modes` (the one list the command lines and
the scenario loader read); :func:`render.pipeline.render_scenario` picks the adapter by name
and never asks which mode it has.

- :class:`SlitsAdapter` (``slits``): column ``k`` is a 1 x H ``perspective`` render
  (render/slits.py), the slits of a camera are the frames of a few POV-Ray animations (slit
  batches, render/slit_batches.py) and stay on disk in ``out/<name>/slits/<camera>/``, so an
  interrupted render resumes.
- :class:`SinglePassAdapter` (``single-pass``): ``mesh_camera`` distribution type 3 in bands
  of columns (render/single_pass.py), in a scratch folder of this run that is removed after
  the sidecar is written. Adaptive sampling (render/adaptive.py) is its variant of
  antialiasing: :attr:`Quality.adaptive`.

Every POV-Ray process of either goes through one :class:`render.povray.Runner`: plain for the
project's scenes, a :class:`render.sandbox.Sandbox` for a scene the project did not write;
crash retries and slit batches are the same for both.

Adapters take their arguments as checked: the checks are at the public edge
(:func:`render.pipeline.render_scenario`, :func:`render.pipeline.render_camera`,
:func:`render.pipeline.main`, ``python -m render``).
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from pushbroom import PushbroomCamera

from . import adaptive, povray, single_pass, slits, tempfiles
from .options import DEFAULT_BAND


@dataclass(frozen=True)
class Quality:
    """How a panorama is sampled, the same for every mode (docs/render.md, "Antialiasing").

    Attributes
    ----------
    antialias : bool                 ``n x n`` sub-pixels per pixel, averaged in linear light
    supersample : int                ``n`` when antialiasing (the scenario's ``[render] supersample``)
    sampling : str                   ``"uniform"`` or ``"adaptive"`` (:data:`render.modes.SAMPLINGS`)
    adaptive_threshold : float       contrast threshold of adaptive sampling (POV-Ray's ``+A``)
    threads : int or None            render threads of each POV-Ray run (``+WT<n>``; None: every core)
    povray_quality : int or None     POV-Ray's ``+Q<n>`` (None: its default, 9); only the
                                     view-dependence mask's second render sets it (render/view_mask.py)
    """

    antialias: bool
    supersample: int = 3
    sampling: str = "uniform"
    adaptive_threshold: float = adaptive.DEFAULT_THRESHOLD
    threads: int | None = None
    povray_quality: int | None = None

    @property
    def n(self) -> int:
        """Sub-pixels per pixel side: ``supersample`` when antialiasing, else 1."""
        return int(self.supersample) if self.antialias else 1

    @property
    def adaptive(self) -> bool:
        """Whether sub-pixels are traced only where POV-Ray's method-1 test finds contrast."""
        return self.antialias and self.sampling == "adaptive" and self.n > 1

    @property
    def options(self) -> tuple[str, ...]:
        """POV-Ray's quality options of every run (POV-Ray's own antialiasing off, ``+WT<n>``)."""
        threads = (f"+WT{int(self.threads)}",) if self.threads is not None else ()
        level = (f"+Q{int(self.povray_quality)}",) if self.povray_quality is not None else ()
        return povray.QUALITY_OPTIONS + threads + level

    def settings(self, mode: str) -> dict:
        """The mode-independent part of the sidecar's ``render`` block (docs/render.md)."""
        n = self.n
        settings = {
            "mode": mode,
            "antialias": bool(self.antialias),
            "supersample": n,
            "samples_per_pixel": n * n,
            "povray_options": list(self.options),
        }
        if self.antialias:
            settings.update(antialias_method="supersample", sampling=self.sampling)
        if self.adaptive:
            settings.update(adaptive_threshold=float(self.adaptive_threshold))
        return settings


@dataclass(frozen=True)
class CameraRender:
    """What rendering one camera gave, whatever the mode.

    Attributes
    ----------
    image : (H, W, 3) uint16     the panorama, sRGB; column ``k`` is time ``u = k``
    settings : dict              the sidecar's ``render`` block (mode, quality, the mode's own fields)
    argv : list of str           an example POV-Ray command line (the sidecar's ``povray.command_line``)
    runs : int                   POV-Ray processes started (slit batches, or bands; retries not counted)
    columns_rendered : int       columns traced by this call
    columns_reused : int         columns kept from an earlier, interrupted run (slits only)
    """

    image: np.ndarray
    settings: dict
    argv: list[str]
    runs: int
    columns_rendered: int
    columns_reused: int = 0


class RenderAdapter(ABC):
    """A render mode: where a camera's work goes, how it renders, what is removed after.

    Parameters
    ----------
    executable : str             POV-Ray (:func:`render.povray.find_povray`)
    jobs : int or None           concurrent POV-Ray processes; None: the mode's default
    band : int                   columns per single-pass run (ignored by slits)
    probe_cache : Path or None   where the mesh_camera probe is cached (single pass)
    runner : Runner or None      how POV-Ray runs (:class:`render.sandbox.Sandbox` for a
                                 scene the project did not write; None: plainly)
    """

    #: The mode's name in :data:`render.modes.REGISTRY` and in the sidecar.
    name: ClassVar[str]
    #: Concurrent POV-Ray processes when ``jobs`` is None.
    default_jobs: ClassVar[int]

    def __init__(
        self,
        executable: str,
        *,
        jobs: int | None = None,
        band: int = DEFAULT_BAND,
        probe_cache: Path | None = None,
        runner: povray.Runner | None = None,
    ):
        self.executable = executable
        self.jobs = int(jobs) if jobs is not None else self.default_jobs
        self.band = int(band)
        self.probe_cache = probe_cache
        self.runner = runner

    @abstractmethod
    def workdir(self, out_dir: Path, camera_name: str) -> Path:
        """The folder of one camera's POV-Ray runs inside the scenario folder ``out_dir``."""

    @abstractmethod
    def render(
        self,
        scene_text: str,
        camera: PushbroomCamera,
        workdir: Path,
        quality: Quality,
        *,
        label: str = "",
        rerender: bool = False,
    ) -> CameraRender:
        """Render ``camera``'s panorama of ``scene_text`` in ``workdir``.

        ``rerender``: render everything again (``--force``) even where an earlier run left work.
        """

    def finish(self, workdir: Path) -> None:
        """Called once the camera's image and sidecar are written: remove what is not kept (nothing, by default)."""
        return None


class SlitsAdapter(RenderAdapter):
    """``slits``: one 1 x H ``perspective`` slit per column, in batches; finished slits are kept."""

    name = "slits"
    default_jobs = slits.DEFAULT_JOBS

    def workdir(self, out_dir: Path, camera_name: str) -> Path:
        return Path(out_dir) / "slits" / camera_name  # kept between runs, for resuming

    def render(
        self,
        scene_text: str,
        camera: PushbroomCamera,
        workdir: Path,
        quality: Quality,
        *,
        label: str = "",
        rerender: bool = False,
    ) -> CameraRender:
        run = slits.render_slits(
            scene_text,
            camera,
            workdir,
            quality.options,
            self.executable,
            jobs=self.jobs,
            label=f"{label} slits",
            supersample=quality.n,
            sandbox=self.runner,
            rerender=rerender,
        )
        settings = quality.settings(self.name)
        settings.update(
            jobs=self.jobs, slits_rendered=len(run.rendered), slits_reused=run.reused, slit_folder=str(workdir)
        )
        return CameraRender(
            run.image,
            settings,
            run.argv_example,
            runs=run.batches,
            columns_rendered=len(run.rendered),
            columns_reused=run.reused,
        )


class SinglePassAdapter(RenderAdapter):
    """``single-pass``: mesh_camera bands in this run's own scratch folder; adaptive sampling is its variant."""

    name = "single-pass"
    default_jobs = single_pass.DEFAULT_JOBS

    def workdir(self, out_dir: Path, camera_name: str) -> Path:
        return tempfiles.run_folder(Path(out_dir) / "bands" / camera_name)  # this run's own scratch

    def render(
        self,
        scene_text: str,
        camera: PushbroomCamera,
        workdir: Path,
        quality: Quality,
        *,
        label: str = "",
        rerender: bool = False,
    ) -> CameraRender:
        behaviour = single_pass.probe(self.executable, Path(workdir) / "probe", self.probe_cache)
        threshold = quality.adaptive_threshold if quality.adaptive else None
        run = single_pass.render_single_pass(
            scene_text,
            camera,
            workdir,
            quality.options,
            self.executable,
            behaviour,
            band=self.band,
            jobs=self.jobs,
            label=f"{label} single-pass",
            supersample=quality.n,
            sandbox=self.runner,
            adaptive_threshold=threshold,
        )
        settings = quality.settings(self.name)
        settings.update(
            distribution_type=3, band_columns=self.band, bands=run.bands, mesh_camera_behaviour=dict(vars(behaviour))
        )
        if quality.adaptive:
            settings.update(
                antialias_method="adaptive",
                supersampled_fraction=round(run.supersampled, 5),
                am1_povray_options=list(adaptive.am1_options(quality.adaptive_threshold, quality.n)),
            )
        runs = run.bands * (2 if quality.adaptive else 1)  # adaptive: a centre and an AM1 run per band
        return CameraRender(run.image, settings, run.argv_example, runs=runs, columns_rendered=camera.width)

    def finish(self, workdir: Path) -> None:
        """Remove this run's scratch files, then the folders above them when they are empty."""
        tempfiles.remove_run_folder(workdir)
        for folder in (workdir.parent, workdir.parent.parent):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty


__all__ = ["CameraRender", "Quality", "RenderAdapter", "SinglePassAdapter", "SlitsAdapter"]
