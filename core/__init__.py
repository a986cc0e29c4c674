"""What the stages share and no stage owns (Kubric's ``kubric/core`` is the model).

``core`` knows nothing of POV-Ray, of images on disk or of the checks: it is the typed data
that flows between ``scenes/``, ``render/`` and ``validate/`` (docs/INTERFACES.md), and the
one way the project logs (:mod:`core.logs`).
"""
