r"""``out/figures/<name>-dense.png``: the dense ground truth and the dense checks of a pair at a glance.

Layout: a title, then four rows of two panels, camera 1 left and camera 2 right, each row
with its key below it:

1. **depth** ``z_k`` (along each column's optical axis), one colour scale (OpenCV TURBO, near
   = blue, far = red) for both cameras, with a scale bar in metres; black: nothing hit;
2. **correspondence field**: for each pixel with a visible correspondence, the displacement
   ``(u' - u, v' - v)`` to its observation in the other image as a colour wheel (hue =
   direction, saturation = length up to the longest displacement, printed in the key);
   grey: no visible correspondence;
3. **occlusion mask**: the status of each pixel's point in the other camera: visible
   (light grey), occluded (red), outside (blue), behind (violet), no point (black);
4. **photometric residual** of check 3: the other image sampled at the correspondence minus
   this image, luminance in linear light, on a diverging scale of +-``residual_range``
   (blue negative, red positive, white zero); dark grey: not judged (boundary, marker,
   highlight, not visible);
5. **absolute check** (check 5, :mod:`validate.absolute`): the traced object boundaries
   (grey) and every pixel whose id, as the camera's own adapter renders it, is not the traced
   one (red, drawn 3 x 3 so that one pixel shows); all grey: check 5 did not run.

A reader sees where the pair agrees (white residual over the judged surfaces) and where not.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


FONT = cv2.FONT_HERSHEY_SIMPLEX
#: Linear luminance at the ends of the residual scale.
RESIDUAL_RANGE = 0.05
#: BGR of the statuses (render.dense codes 0..4).
STATUS_BGR = {0: (0, 0, 0), 1: (200, 200, 200), 2: (40, 40, 220), 3: (220, 120, 30), 4: (200, 60, 160)}
STATUS_LABELS = {0: "no point", 1: "visible", 2: "occluded", 3: "outside", 4: "behind"}
_BACKGROUND = (255, 255, 255)
_NOT_JUDGED = (60, 60, 60)


def draw_text(canvas, text, origin, scale=0.42, colour=(0, 0, 0), thickness=1):
    """``text`` in black Hershey simplex at ``origin`` (the dense and stereo figures' labels)."""
    cv2.putText(canvas, text, (int(origin[0]), int(origin[1])), FONT, scale, colour, thickness, cv2.LINE_AA)


def depth_colours(z: ArrayLike, lo: float, hi: float) -> np.ndarray:
    """``(H, W, 3)`` BGR of depth ``z`` on the TURBO scale ``[lo, hi]``; NaN black."""
    scaled = np.clip((np.nan_to_num(z, nan=lo) - lo) / max(hi - lo, 1e-12), 0, 1)
    image = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    image[~np.isfinite(z)] = 0
    return image


def flow_colours(du: ArrayLike, dv: ArrayLike, longest: float) -> np.ndarray:
    """``(H, W, 3)`` BGR colour wheel: hue = direction of ``(du, dv)``, saturation = length / ``longest``."""
    angle = (np.degrees(np.arctan2(np.nan_to_num(dv), np.nan_to_num(du))) % 360) / 2  # OpenCV hue 0..180
    saturation = np.clip(np.hypot(np.nan_to_num(du), np.nan_to_num(dv)) / max(longest, 1e-12), 0, 1)
    hsv = np.stack([angle, saturation * 255, np.full_like(angle, 255)], axis=-1).astype(np.uint8)
    image = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    image[~(np.isfinite(du) & np.isfinite(dv))] = (128, 128, 128)
    return image


def status_colours(status: np.ndarray) -> np.ndarray:
    image = np.zeros(status.shape + (3,), dtype=np.uint8)
    for code, bgr in STATUS_BGR.items():
        image[status == code] = bgr
    return image


def residual_colours(residual: np.ndarray, limit: float = RESIDUAL_RANGE) -> np.ndarray:
    """Diverging blue-white-red BGR of ``residual`` in ``[-limit, limit]``; NaN dark grey."""
    t = np.clip(np.nan_to_num(residual) / limit, -1, 1)
    white = np.ones_like(t)
    red = np.where(t > 0, white, 1 + t)
    blue = np.where(t < 0, white, 1 - t)
    green = 1 - np.abs(t)
    image = (np.stack([blue, green, red], axis=-1) * 255).astype(np.uint8)
    image[~np.isfinite(residual)] = _NOT_JUDGED
    return image


def scale_bar(width: int, colours: np.ndarray, labels, height: int = 10) -> np.ndarray:
    """A strip: a horizontal colour bar ``colours (N, 3)`` with ``labels`` ``[(fraction, text)]`` under it."""
    strip = np.full((height + 18, width, 3), 255, np.uint8)
    bar = cv2.resize(colours[None].astype(np.uint8), (width - 40, height), interpolation=cv2.INTER_LINEAR)
    strip[2 : 2 + height, 20 : width - 20] = bar
    for fraction, text in labels:
        x = 20 + fraction * (width - 41)
        size = cv2.getTextSize(text, FONT, 0.38, 1)[0][0]
        draw_text(strip, text, (min(max(x - size / 2, 0), width - size), height + 15), 0.38)
    return strip


def _wheel(size: int, longest: float) -> np.ndarray:
    y, x = np.mgrid[-1 : 1 : size * 1j, -1 : 1 : size * 1j]
    wheel = flow_colours(x * longest, y * longest, longest)
    wheel[np.hypot(x, y) > 1] = 255
    return wheel


def swatches(width: int, entries) -> np.ndarray:
    """A ``(22, width, 3)`` key strip: one outlined colour square and its label per ``(bgr, label)``."""
    strip = np.full((22, width, 3), 255, np.uint8)
    x = 10
    for bgr, label in entries:
        cv2.rectangle(strip, (x, 5), (x + 12, 17), tuple(int(c) for c in bgr), -1)
        cv2.rectangle(strip, (x, 5), (x + 12, 17), (0, 0, 0), 1)
        draw_text(strip, label, (x + 16, 16), 0.38)
        x += 22 + cv2.getTextSize(label, FONT, 0.38, 1)[0][0]
    return strip


def wrapped_lines(text: str, width: int, scale: float = 0.42, thickness: int = 1, margin: int = 2) -> list[str]:
    """``text`` in lines that each fit ``width`` pixels at ``scale`` (broken at spaces; a word too long alone stays)."""
    lines, current = [], ""
    for word in text.split(" "):
        candidate = f"{current} {word}" if current else word
        if current and cv2.getTextSize(candidate, FONT, scale, thickness)[0][0] > width - 2 * margin:
            lines.append(current)
            candidate = word
        current = candidate
    return [*lines, current]


def text_block(text: str, width: int, scale: float = 0.42, thickness: int = 1, line_height: int = 16) -> np.ndarray:
    """A white ``(n * line_height + 2, width, 3)`` strip with ``text`` wrapped to fit: a title is never cut (#22)."""
    lines = wrapped_lines(text, width, scale, thickness)
    block = np.full((line_height * len(lines) + 2, width, 3), 255, np.uint8)
    for n, line in enumerate(lines):
        draw_text(block, line, (2, line_height * (n + 1) - 3), scale, thickness=thickness)
    return block


def _panel(image: np.ndarray, title: str, scale: int) -> np.ndarray:
    image = cv2.resize(image, (image.shape[1] * scale, image.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    return np.vstack([text_block(title, image.shape[1]), image])


def _row(left, right, gap: int = 8) -> np.ndarray:
    h = max(left.shape[0], right.shape[0])
    pad = lambda im: np.vstack([im, np.full((h - im.shape[0], im.shape[1], 3), 255, np.uint8)])
    return np.hstack([pad(left), np.full((h, gap, 3), 255, np.uint8), pad(right)])


def id_mask_colours(object_id: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """Check 5's panel: light grey, the traced boundaries darker, disagreeing pixels red (3 x 3)."""
    out = np.full(object_id.shape + (3,), 235, np.uint8)
    if mask is None:
        out[:] = 150
        return out
    edge = np.zeros(object_id.shape, bool)
    edge[:, 1:] |= object_id[:, 1:] != object_id[:, :-1]
    edge[1:] |= object_id[1:] != object_id[:-1]
    out[edge] = 150
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    out[grown] = (0, 0, 230)
    return out


def draw_dense_figure(
    truths, maps, residual_maps, *, title: str, summary_lines=(), min_width: int = 480, id_masks=()
) -> np.ndarray:
    """The dense figure (BGR ``uint8``) of a pair: ``truths``, ``maps`` (a -> b), residuals, check 5's masks."""
    scale = max(1, math.ceil(min_width / max(t.width for t in truths)))
    depth = np.concatenate([t.z_k[t.hit] for t in truths])
    lo, hi = (float(np.percentile(depth, 1)), float(np.percentile(depth, 99))) if len(depth) else (0.0, 1.0)
    rows_out = []
    panels = [_panel(depth_colours(t.z_k, lo, hi), f"{t.camera}: depth z_k (m)", scale) for t in truths]
    row = _row(*panels)
    ramp = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_TURBO)[:, 0]
    ticks = [(f, f"{lo + f * (hi - lo):.1f} m") for f in (0, 0.25, 0.5, 0.75, 1)]
    rows_out += [row, scale_bar(row.shape[1], ramp, ticks)]
    flows, longest = [], 0.0
    for t, m in zip(truths, maps, strict=True):
        v, u = np.mgrid[0 : t.height, 0 : t.width]
        visible = m.status == 1
        du, dv = np.where(visible, m.u - u, np.nan), np.where(visible, m.v - v, np.nan)
        flows.append((du, dv))
        if visible.any():
            longest = max(longest, float(np.nanpercentile(np.hypot(du, dv), 99)))
    panels = [
        _panel(flow_colours(du, dv, longest), f"{t.camera} -> {m.target}: correspondence (u'-u, v'-v)", scale)
        for (du, dv), t, m in zip(flows, truths, maps, strict=True)
    ]
    row = _row(*panels)
    key = np.full((46, row.shape[1], 3), 255, np.uint8)
    key[3:43, 10:50] = _wheel(40, longest)
    draw_text(
        key,
        f"hue: direction (right = +u, down = +v); saturation: length, full at {longest:.0f} px; grey: not visible",
        (58, 27),
        0.38,
    )
    rows_out += [row, key]
    panels = [
        _panel(status_colours(m.status), f"{t.camera}: its points in {m.target}", scale)
        for t, m in zip(truths, maps, strict=True)
    ]
    row = _row(*panels)
    rows_out += [row, swatches(row.shape[1], [(STATUS_BGR[c], STATUS_LABELS[c]) for c in (1, 2, 3, 4, 0)])]
    panels = [
        _panel(residual_colours(r), f"{t.camera}: photometric residual ({m.target} - {t.camera})", scale)
        for r, t, m in zip(residual_maps, truths, maps, strict=True)
    ]
    row = _row(*panels)
    ramp = residual_colours(np.linspace(-RESIDUAL_RANGE, RESIDUAL_RANGE, 256)[:, None])[:, 0]
    ticks = [
        (0, f"-{RESIDUAL_RANGE:g}"),
        (0.5, "0 (linear luminance; dark grey: not judged)"),
        (1, f"+{RESIDUAL_RANGE:g}"),
    ]
    rows_out += [row, scale_bar(row.shape[1], ramp, ticks)]
    masks = tuple(id_masks) or (None,) * len(truths)
    panels = [
        _panel(id_mask_colours(t.object_id, k), f"{t.camera}: its adapter's ids vs the traced ids", scale)
        for t, k in zip(truths, masks, strict=True)
    ]
    row = _row(*panels)
    rows_out += [row, swatches(row.shape[1], [((150, 150, 150), "traced boundary"), ((0, 0, 230), "id differs")])]
    width = max(r.shape[1] for r in rows_out)
    title_lines = wrapped_lines(title, width - 2, 0.5)
    summary = [part for line in summary_lines for part in wrapped_lines(line, width - 2, 0.38)]
    head = np.full((24 + 16 * (len(title_lines) - 1) + 16 * len(summary), width, 3), 255, np.uint8)
    for n, line in enumerate(title_lines):  # wrapped, never cut (#22); one line each as before
        draw_text(head, line, (4, 17 + 16 * n), 0.5, thickness=1)
    for n, line in enumerate(summary):
        draw_text(head, line, (4, 35 + 16 * (len(title_lines) - 1) + 16 * n), 0.38)
    body = [np.hstack([r, np.full((r.shape[0], width - r.shape[1], 3), 255, np.uint8)]) for r in rows_out]
    return np.vstack([head] + body + [np.full((6, width, 3), 255, np.uint8)])
