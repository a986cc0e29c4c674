"""How to render: one frozen :class:`RenderOptions`, from the command line (or a caller) down to the adapters.

The options are checked when the object is made (a ``ValueError`` naming the field), so
every function below the public edge takes them as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from core.modes import NAMES
from pushbroom.checks import whole

#: Columns per single-pass POV-Ray run (``--band``).
DEFAULT_BAND = 256


@dataclass(frozen=True)
class RenderOptions:
    """How a run renders, the same for every scenario and camera of it.

    Attributes
    ----------
    mode : str or None     a render mode (:data:`core.modes.NAMES`); None: a finished render in
                           either mode is kept, and missing cameras render in the mode of a kept one
                           (else the scenario's ``[render] mode``)
    force : bool           render again even when up to date (slits: every slit again)
    jobs : int or None     concurrent POV-Ray processes; None: the mode's default
    band : int             columns per single-pass POV-Ray run
    threads : int or None  render threads of each POV-Ray run (``+WT<n>``); None: every core
    dense : bool           also trace the dense ground truth and correspondences (``render.dense``)
    unsafe_no_sandbox : bool   render a scene file the project did not write without the sandbox
    """

    mode: str | None = None
    force: bool = False
    jobs: int | None = None
    band: int = DEFAULT_BAND
    threads: int | None = None
    dense: bool = True
    unsafe_no_sandbox: bool = False

    def __post_init__(self):
        if self.mode is not None and self.mode not in NAMES:
            raise ValueError(f"mode: expected one of {NAMES} or None, got {self.mode!r}")
        object.__setattr__(self, "jobs", whole(self.jobs, "jobs", 1, optional=True))
        object.__setattr__(self, "band", whole(self.band, "band", 1))
        object.__setattr__(self, "threads", whole(self.threads, "threads", 1, optional=True))

    @classmethod
    def of(cls, options: RenderOptions | None = None, **overrides) -> RenderOptions:
        """``options`` (default: the defaults) with ``overrides`` (fields by name; TypeError naming another)."""
        return replace(options or cls(), **overrides)
