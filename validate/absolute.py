r"""The absolute check: each camera's rays, as its render adapter traces them, against the dense ground truth.

The dense checks 1-4 compare the ground truth with itself or image 2 with image 1, so a render
error common to both cameras (every column rendered at pose ``u + delta``, a principal point
``p_v + delta``, a wrong focal length, per-column jitter) cancels in them. This check looks at
each camera alone: :func:`render.id_render.render_ids` renders the object-id image
(:func:`scenes.id_scene_text`: every named object flat, emissive, coded by its index; markers
included) through the adapter of the panorama's mode with one sample per pixel, the
pixel-centre ray, and compares it at every pixel with the ``object_id`` the dense trace found
along the pixel-centre ray of the renderer's camera (``render.dense_trace``, POV-Ray's
``trace()`` in double precision).

Right rays disagree only where a pixel centre lies within their rounding (single-precision
mesh vertices and normals: ~1e-4 px) of an object boundary: measured 0-2 pixels of a camera
over the shipped pairs. Wrong rays move every boundary: a boundary crossing between two
neighbouring pixel centres flips one of them with probability ``|shift|``. Per camera and axis:

- ``crossings_u``: pairs ``(r, c), (r, c + 1)`` of different traced ids (``crossings_v``: rows);
- a crossing *flips* when one side of it shows the other side's traced id; ``+`` when the id
  image's boundary lies further along the axis than the traced one (the left or upper id
  reaches into the right or lower pixel), ``-`` the other way;
- ``displacement_u_px = flips_u / crossings_u``: the mean ``|shift|`` of the boundaries along
  ``u`` (``v`` likewise); ``shift_u_px = (flips+ - flips-) / crossings_u`` its signed mean (a
  common column shift ``delta`` gives ``-delta``: what column ``k`` shows is at ``k + delta``);
- ``other``: disagreeing pixels that no flip explains (a missing marker, a texture showing
  through, an object where there is none).

The check's value per camera is ``max(displacement_u_px, displacement_v_px)``; it passes when
that is at most ``absolute_px``, or the flips of that axis are at most ``absolute_min_pixels``
(a few pixels whose centre lies on a boundary to rounding, which a small image's few
crossings would otherwise turn into a large mean), and ``other`` is at most
``absolute_min_pixels``.

What it does not see (docs/validate.md): the sub-pixel layout of antialiasing (one sample
per pixel here), and a panorama file not rendered by the current adapter code (it renders
the rays now, it does not read the panorama's pixels).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .rules import RULES, CheckResult
from .thresholds import DENSE, DenseThresholds

if TYPE_CHECKING:
    from collections.abc import Sequence

    from render.id_render import IdImage


def compare_ids(image: np.ndarray, truth: np.ndarray) -> dict:
    """Per-axis flips of the boundary crossings of ``truth`` in ``image`` (both ``(H, W)`` ids); the mask."""
    image, truth = np.asarray(image), np.asarray(truth)
    wrong = image != truth
    explained = np.zeros_like(wrong)
    out = {"pixels": int(truth.size), "disagreeing": int(wrong.sum())}
    for axis, name in ((1, "u"), (0, "v")):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        crossing = truth[a] != truth[b]
        plus = crossing & (image[b] == truth[a])  # the first side's id reaches into the second pixel
        minus = crossing & (image[a] == truth[b])
        explained[b] |= plus
        explained[a] |= minus
        count = int(crossing.sum())
        flips = int(plus.sum() + minus.sum())
        out[f"crossings_{name}"] = count
        out[f"flips_{name}"] = flips
        out[f"displacement_{name}_px"] = flips / count if count else 0.0
        out[f"shift_{name}_px"] = float(plus.sum() - minus.sum()) / count if count else 0.0
    out["other"] = int((wrong & ~explained).sum())
    return {**out, "mask": wrong}


def check_absolute(
    ids: Sequence[IdImage | None] | None,
    truths: Sequence,
    limits: DenseThresholds = DENSE,
    *,
    skipped: str | None = None,
) -> tuple[CheckResult, tuple]:
    """The absolute check of both cameras; returns the result and the disagreement masks ``(H, W)`` bool (or None)."""
    rule = RULES["dense_absolute"]
    threshold = rule.threshold(limits)
    if ids is None or any(i is None for i in ids):
        why = skipped or "no id image: the scene's text has no single instance of each named object"
        result = CheckResult(True, None, threshold, rule.unit, 0, {"skipped": why, "cameras": []})
        return result, (None,) * len(truths)
    cameras, masks, passed, worst = [], [], True, 0.0
    floor = limits.absolute_min_pixels
    for image, truth in zip(ids, truths, strict=True):
        found = compare_ids(image.object_id, truth.object_id)
        masks.append(found.pop("mask"))
        value = max(found["displacement_u_px"], found["displacement_v_px"])
        ok = found["other"] <= floor and all(
            found[f"displacement_{a}_px"] <= threshold or found[f"flips_{a}"] <= floor for a in ("u", "v")
        )
        passed &= ok
        worst = max(worst, value)
        cameras.append(
            {
                "camera": truth.camera,
                "passed": bool(ok),
                "worst": value,
                "mode": image.mode,
                "band": image.band,
                "undecoded": image.undecoded,
                **found,
            }
        )
    result = CheckResult(
        passed=bool(passed),
        worst=float(worst),
        threshold=threshold,
        unit=rule.unit,
        count=int(sum(c["crossings_u"] + c["crossings_v"] for c in cameras)),
        extra={"min_pixels": floor, "cameras": cameras},
    )
    return result, tuple(masks)


__all__ = ["check_absolute", "compare_ids"]
