"""What the stages share and no stage owns (Kubric's ``kubric/core`` is the model).

``core`` knows nothing of POV-Ray, of images on disk or of the checks: it is the typed data
that flows between ``scenes/``, ``render/`` and ``validate/`` (docs/INTERFACES.md), and the
one way the project logs (:mod:`core.logs`).
"""

#: The two cameras of a stereo pair, in order: the scenario's tables, the sidecars
#: (``cam1.json``), the panoramas (``cam1.png``) and the report's per-camera records.
CAMERA_NAMES: tuple[str, str] = ("cam1", "cam2")
