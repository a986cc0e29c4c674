r"""Figure 4 of the paper, reproduced from a rendered pair.

Layout, as in the paper: a title; the **top image** is camera 1's panorama with a small
rectangle and the id at every feature point camera 1 sees (those camera 2 does not see get
no curve, and the legend says so); the **bottom image** is camera 2's panorama
with each feature's epipolar curve across it, passing through the matching point, which is
marked with a ring. Below, a legend.

- Colours: each feature's curve, rectangle, ring, ids and legend entry are drawn in its
  marker's colour (:func:`marker_colour`, the sidecar's marker ``rgb`` as stored in the PNG;
  ``scenes.markers.PALETTE`` gives neighbouring ids far-apart hues), over a dark outline
  (light for blue and violet) so that they read on any background.
- Curves are :func:`validate.curves.sample_curve` pieces of the image-1 *detected* position
  (the truth where a marker was not found), drawn sub-pixel accurate and antialiased
  (OpenCV ``shift`` = :data:`SHIFT` fractional bits, ``LINE_AA``). Real structure: solid.
  Fake structure (behind camera 1 or 2, footnote 3) is drawn only where it continues a real
  piece, through a pole or at a real/fake transition, faint and dashed, at most
  :data:`FAKE_LENGTH` display pixels; the rest is left out. Parts off the detector are
  clipped. A pole (``z_k2 = 0``) into which a real piece runs (the paper's singularity,
  footnote 3) is marked by a triangle on the image's top and bottom edge in the curve's
  colour, with the id once below the top one (moved down while it would overlap another),
  and a legend line names those features.
- Small panoramas are upscaled (nearest neighbour, whole pixels) to at least ``min_width``
  display pixels; pixel centre ``(u, v)`` maps to ``(s (u + 0.5) - 0.5, s (v + 0.5) - 0.5)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from core.colour import linear_from_srgb, srgb8_from_linear

from .checks import nearest_detection
from .curves import poles, sample_curve
from .images import to_display8

if TYPE_CHECKING:
    from collections.abc import Sequence

    from validate.checks import Pair


#: Fractional bits of the coordinates passed to OpenCV (1/16 px).
SHIFT = 4
_ONE = 1 << SHIFT
#: Display pixels of a dash and of the gap between dashes (fake structure).
DASH_ON, DASH_OFF = 7.0, 6.0
#: Opacity of the fake-structure dashes.
FAKE_ALPHA = 0.45
FONT = cv2.FONT_HERSHEY_SIMPLEX
WHITE, BLACK, GREY = (255, 255, 255), (0, 0, 0), (90, 90, 90)


#: Display pixels: a fake-structure continuation is drawn at most this long (then it stops:
#: it only shows where a real curve goes on through a pole or a real/fake transition).
FAKE_LENGTH = 90.0
#: Linear luminance below which a colour gets a light outline instead of a black one
#: (pure blue 0.07, violet 0.12; every other palette colour is 0.2 or more).
DARK_LUMINANCE = 0.15


def marker_colour(feature) -> tuple[int, int, int]:
    """BGR display colour of a feature: its marker's stored 8-bit colour (``Marker.srgb8``).

    ``feature.rgb`` is the marker's linear pigment colour (from the sidecar); the PNG stores
    ``round(255 * srgb(rgb))``, which is what the marker looks like in the panorama.
    """
    r, g, b = srgb8_from_linear(feature.rgb)
    return (b, g, r)


def outline_colour(bgr: tuple[int, int, int]) -> tuple[int, int, int]:
    """Black behind a bright colour, light grey behind a dark one (blue, violet)."""
    linear = linear_from_srgb(np.array(bgr[::-1], dtype=np.float64) / 255.0)
    return (235, 235, 235) if float(linear @ [0.2126, 0.7152, 0.0722]) < DARK_LUMINANCE else BLACK


def _fixed(points) -> np.ndarray:
    return np.round(np.asarray(points) * _ONE).astype(np.int32)


def _to_display(points, scale: int, offset) -> np.ndarray:
    """Image ``(u, v)`` to canvas coordinates (float), for an image upscaled by ``scale``."""
    points = np.asarray(points, dtype=np.float64)
    return scale * (points + 0.5) - 0.5 + np.asarray(offset, dtype=np.float64)


def _dashes(points: np.ndarray):
    """Split a canvas polyline into dash polylines of DASH_ON px with DASH_OFF px gaps."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    length = np.concatenate([[0.0], np.cumsum(steps)])
    period = DASH_ON + DASH_OFF
    out = []
    for start in np.arange(0.0, length[-1], period):
        stop = min(start + DASH_ON, length[-1])
        inner = (length > start) & (length < stop)
        ends = [
            np.array([np.interp(start, length, points[:, k]) for k in range(2)]),
            np.array([np.interp(stop, length, points[:, k]) for k in range(2)]),
        ]
        out.append(np.vstack([ends[0], points[inner], ends[1]]))
    return out


def _text(canvas, text, origin, scale, colour, thickness=1, outline=True):
    origin = (int(origin[0]), int(origin[1]))
    if outline:
        cv2.putText(canvas, text, origin, FONT, scale, outline_colour(colour), thickness + 2, cv2.LINE_AA)
    cv2.putText(canvas, text, origin, FONT, scale, colour, thickness, cv2.LINE_AA)


def _label(canvas, text, centre, half, font, colour, clip):
    """The id above-right of a mark of half-size ``half``, kept inside ``clip``."""
    bold = 1 + (font > 0.5)
    (tw, th), _ = cv2.getTextSize(text, FONT, font, bold)
    tx = centre[0] + half + 3
    if tx + tw > clip[2]:
        tx = centre[0] - half - 3 - tw
    ty = centre[1] - half - 2
    if ty - th < clip[1]:
        ty = centre[1] + half + th + 2
    _text(canvas, text, (tx, ty), font, colour, bold)


#: ``sample_curve``'s default margin: pieces end this far beyond the detector's rows.
CURVE_MARGIN_PX = 4.0
#: Columns: two pieces whose ends are this close in ``u2`` (and 1 px in ``v2``) meet at a
#: real/fake transition (``sample_curve`` locates transitions to 1e-9 columns).
_MEET_U = 1e-6


def _fake_continuations(pieces, pole_us, low, high):
    """Where a fake piece continues a real one, and the poles real pieces run into.

    Returns ``(runs_into, parts)``: ``runs_into`` the ``u2`` of each pole between a real
    piece and the next drawn piece on the other side (the real curve leaves the band towards
    the pole, footnote 3); ``parts`` a list of ``(points (K, 2), from_end)``: fake pieces that
    go on from a real piece, through such a pole or at a finite real/fake transition, with
    ``from_end`` True when the junction is the piece's last point. Other fake structure is
    not drawn.
    """
    at_edge = lambda v: v <= low + 1e-6 or v >= high - 1e-6  # noqa: E731
    runs_into, parts = [], []
    for u_pole in pole_us:
        before = [p for p in pieces if p.points[-1, 0] <= u_pole]
        after = [p for p in pieces if p.points[0, 0] >= u_pole]
        left = before[-1] if before and at_edge(before[-1].points[-1, 1]) else None
        right = after[0] if after and at_edge(after[0].points[0, 1]) else None
        kinds = {None if q is None else q.kind for q in (left, right)}
        if "real" not in kinds:
            continue
        runs_into.append(float(u_pole))
        if left is not None and left.kind == "fake":
            parts.append((left.points, True))
        if right is not None and right.kind == "fake":
            parts.append((right.points, False))
    for a, b in zip(pieces, pieces[1:], strict=False):
        if (
            a.kind == b.kind
            or abs(b.points[0, 0] - a.points[-1, 0]) > _MEET_U
            or abs(b.points[0, 1] - a.points[-1, 1]) > 1.0
        ):
            continue
        parts.append((a.points, True) if a.kind == "fake" else (b.points, False))
    return runs_into, parts


def _truncate(points: np.ndarray, length: float, *, from_end: bool) -> np.ndarray:
    """The first (or, ``from_end``, last) ``length`` display pixels of a polyline."""
    if from_end:
        points = points[::-1]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = np.concatenate([[0.0], np.cumsum(steps)])
    if total[-1] <= length:
        return points
    keep = int(np.searchsorted(total, length))
    end = np.array([np.interp(length, total, points[:, k]) for k in range(2)])
    return np.vstack([points[:keep], end])


def _wrap(text: str, font: float, thickness: int, width: float) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels (one word may exceed)."""
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if line and cv2.getTextSize(trial, FONT, font, thickness)[0][0] > width:
            lines.append(line)
            line = word
        else:
            line = trial
    return lines + [line]


def _polyline(canvas, points, colour, thickness, clip):
    """Antialiased sub-pixel polyline, clipped to the rectangle ``clip = (x0, y0, x1, y1)``."""
    x0, y0, x1, y1 = clip
    view = canvas[y0:y1, x0:x1]  # drawing into the view clips to the panorama
    local = points - np.array([x0, y0])
    cv2.polylines(view, [_fixed(local)], False, colour, thickness, cv2.LINE_AA, SHIFT)


#: Display pixels: the canvas margin left and right of the panoramas.
MARGIN = 10
#: Display pixels: the legend's step from one feature swatch to the next.
SWATCH_STEP = 80
#: Display pixels: the legend's sample line, and where its text starts.
LEGEND_LINE, LEGEND_TEXT = 40, 48


@dataclass(frozen=True)
class _Style:
    """Sizes that follow from the canvas width and the upscale factor (display pixels)."""

    scale: int  # whole upscale factor of the panoramas
    font: float  # OpenCV font scale
    line_h: int  # text line height
    thick: int  # line thickness of curves and marks
    bold: int  # text thickness of ids and emphasised legend lines
    ring: int  # radius of a match ring, half size of a feature rectangle
    pole: int  # half width of a pole triangle

    @classmethod
    def for_canvas(cls, canvas_width: int, scale: int) -> _Style:
        font = max(0.4, min(0.7, canvas_width / 1600))
        thick = 1 if scale == 1 else 2
        return cls(
            scale=scale,
            font=font,
            line_h=int(round(30 * font / 0.5)),
            thick=thick,
            bold=1 + (font > 0.5),
            ring=4 + 2 * thick,
            pole=5 + 2 * thick,
        )


@dataclass
class _Curves:
    """What the bottom image shows, computed before any drawing (the legend depends on it)."""

    drawn: list  # features with a curve (camera 2 sees them)
    colours: dict  # feature id -> BGR, for every feature camera 1 marks
    pieces: dict  # feature id -> sample_curve pieces
    continuations: dict  # feature id -> [(fake points (K, 2), from_end)] drawn
    footnote: dict  # feature id -> u2 of the poles its real curve runs into
    fake_text: str
    pole_text: str


@dataclass(frozen=True)
class _Layout:
    """Rows of the figure (baselines and image tops, display pixels) and the canvas size."""

    width: int
    height: int
    title_y: int
    label1_y: int
    top_y: int
    label2_y: int
    bottom_y: int
    legend_y: int
    fake_lines: list
    pole_lines: list

    def clip(self, image_y: int, image: np.ndarray) -> tuple[int, int, int, int]:
        """The rectangle ``(x0, y0, x1, y1)`` an image placed at row ``image_y`` covers."""
        return (MARGIN, image_y, MARGIN + image.shape[1], image_y + image.shape[0])


def draw_figure4(
    pair: Pair, encoded_images: Sequence[np.ndarray], *, title: str, min_width: int = 960, curve_points=None
) -> np.ndarray:
    """Figure 4 of one pair, as an 8-bit BGR image.

    Parameters
    ----------
    pair : validate.checks.Pair
        Cameras, features, truth and detections.
    encoded_images : ((H1, W1, 3), (H2, W2, 3)) float RGB in [0, 1], sRGB-encoded
        Camera 1's and camera 2's panoramas.
    title : str
        The figure's title line.
    min_width : int
        Small panoramas are upscaled by a whole factor to at least this many pixels.
    curve_points : dict, optional
        Feature id -> ``(u1, v1)`` of the image-1 point whose curve is drawn; default the
        detection nearest to the truth (the truth where no marker was found).

    Returns
    -------
    (Hf, Wf, 3) uint8, BGR
    """
    top, bottom = (to_display8(image) for image in encoded_images)
    scale = max(1, math.ceil(min_width / max(top.shape[1], bottom.shape[1])))
    top = cv2.resize(top, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    bottom = cv2.resize(bottom, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    style = _Style.for_canvas(max(top.shape[1], bottom.shape[1]) + 2 * MARGIN, scale)
    points1 = curve_points or _curve_points(pair)
    marks1 = _top_marks(pair, points1)  # every feature camera 1 sees; curves only for points1's
    curves = _curves(pair, points1, marks1)
    layout = _layout(
        style, curves, top, bottom, n_features=len(marks1) + 4 if len(marks1) > len(points1) else len(points1)
    )

    canvas = np.full((layout.height, layout.width, 3), 255, np.uint8)
    canvas[layout.top_y : layout.top_y + top.shape[0], MARGIN : MARGIN + top.shape[1]] = top
    canvas[layout.bottom_y : layout.bottom_y + bottom.shape[0], MARGIN : MARGIN + bottom.shape[1]] = bottom
    font = style.font
    _text(canvas, title, (MARGIN, layout.title_y), font * 1.15, BLACK, style.bold, outline=False)
    _text(
        canvas,
        "Camera 1 (top image): feature points, with their ids",
        (MARGIN, layout.label1_y),
        font,
        GREY,
        outline=False,
    )
    _text(
        canvas,
        "Camera 2 (bottom image): epipolar curves through the matching points (rings)",
        (MARGIN, layout.label2_y),
        font,
        GREY,
        outline=False,
    )
    clip_bottom = layout.clip(layout.bottom_y, bottom)
    _draw_curves(canvas, style, curves, layout.bottom_y, clip_bottom)
    _draw_poles(canvas, style, curves, layout.bottom_y, bottom.shape[0], clip_bottom)
    _draw_matches(canvas, style, pair, curves, layout.bottom_y, clip_bottom)
    _draw_feature_marks(canvas, style, pair, marks1, curves.colours, layout.top_y, layout.clip(layout.top_y, top))
    _draw_legend(canvas, style, layout, pair, curves, marks1, points1)
    return canvas


def _curves(pair, points1: dict, marks1: dict) -> _Curves:
    """Pieces, fake continuations, poles and the legend's texts of every drawn curve."""
    cam1, cam2 = pair.cameras
    drawn = [f for f in pair.features if f.id in points1]
    colours = {f.id: marker_colour(f) for f in pair.features if f.id in marks1}
    pieces = {f.id: sample_curve(cam1, cam2, *points1[f.id]) for f in drawn}
    low, high = -0.5 - CURVE_MARGIN_PX, cam2.height - 0.5 + CURVE_MARGIN_PX
    footnote, continuations = {}, {}
    for feature in drawn:
        found = poles(cam1, cam2, *points1[feature.id])
        runs_into, parts = _fake_continuations(pieces[feature.id], found, low, high)
        continuations[feature.id] = parts
        if runs_into:
            footnote[feature.id] = runs_into
    fake_text = "fake structure (behind a camera), shown only where it continues a real curve" + (
        "" if any(continuations.values()) else " - none in view"
    )
    if footnote:
        ids = sorted(footnote)
        names = ("feature " if len(ids) == 1 else "features ") + ", ".join(str(i) for i in ids)
        pole_text = (
            f"footnote 3: the real curve of {names} runs into a pole (z_k2 = 0, triangles, id "
            "below) and on into fake structure"
        )
    else:
        pole_text = "pole (z_k2 = 0) where a real curve runs to infinity - none in view"
    return _Curves(drawn, colours, pieces, continuations, footnote, fake_text, pole_text)


def _layout(style: _Style, curves: _Curves, top, bottom, n_features: int) -> _Layout:
    """Title, label, top image, label, bottom image, legend: rows and canvas size."""
    width = max(top.shape[1], bottom.shape[1]) + 2 * MARGIN
    font, line_h = style.font, style.line_h
    real_width = LEGEND_TEXT + cv2.getTextSize("real structure", FONT, font, 1)[0][0] + 24 + LEGEND_TEXT
    fake_lines = _wrap(curves.fake_text, font, 1, width - 2 * MARGIN - real_width)
    pole_lines = _wrap(curves.pole_text, font, style.bold if curves.footnote else 1, width - 2 * MARGIN - LEGEND_TEXT)
    title_y = 8 + line_h
    label1_y = title_y + line_h // 2 + line_h
    top_y = label1_y + line_h // 3
    label2_y = top_y + top.shape[0] + line_h
    bottom_y = label2_y + line_h // 3
    legend_y = bottom_y + bottom.shape[0] + line_h
    per_row = max(1, (width - 2 * MARGIN) // SWATCH_STEP)
    legend_rows = 1 + len(fake_lines) + len(pole_lines) + math.ceil(n_features / per_row)
    return _Layout(
        width=width,
        height=legend_y + legend_rows * line_h + 8,
        title_y=title_y,
        label1_y=label1_y,
        top_y=top_y,
        label2_y=label2_y,
        bottom_y=bottom_y,
        legend_y=legend_y,
        fake_lines=fake_lines,
        pole_lines=pole_lines,
    )


def _draw_curves(canvas, style: _Style, curves: _Curves, image_y: int, clip) -> None:
    """Fake continuations first (faint, dashed), so that the real curves stay on top."""
    fake_layer = canvas.copy()
    for feature in curves.drawn:
        colour = curves.colours[feature.id]
        for part, end in curves.continuations[feature.id]:
            points = _truncate(_to_display(part, style.scale, (MARGIN, image_y)), FAKE_LENGTH, from_end=end)
            for dash in _dashes(points):
                _polyline(fake_layer, dash, colour, 2, clip)
    canvas[:] = cv2.addWeighted(fake_layer, FAKE_ALPHA, canvas, 1 - FAKE_ALPHA, 0)
    for feature in curves.drawn:
        colour = curves.colours[feature.id]
        for piece in curves.pieces[feature.id]:
            if piece.kind == "real":
                points = _to_display(piece.points, style.scale, (MARGIN, image_y))
                dark = outline_colour(colour) != BLACK  # blue, violet: a thicker core in a light rim
                _polyline(canvas, points, outline_colour(colour), style.thick + 2, clip)
                _polyline(canvas, points, colour, style.thick + dark, clip)


def _draw_poles(canvas, style: _Style, curves: _Curves, image_y: int, image_h: int, clip) -> None:
    """Poles a real curve runs into (footnote 3): triangles on both edges, the id once, below
    the top triangle, moved down while it would overlap another pole's id."""
    placed = []
    size, font = style.pole, style.font
    for feature in curves.drawn:
        colour = curves.colours[feature.id]
        for u_pole in curves.footnote.get(feature.id, ()):
            x = _to_display(np.array([[u_pole, 0.0]]), style.scale, (MARGIN, 0))[0, 0]
            for edge, direction in ((image_y, 1), (image_y + image_h - 1, -1)):
                tri = np.array([[x - size, edge], [x + size, edge], [x, edge + direction * 1.6 * size]])
                cv2.fillPoly(canvas, [_fixed(tri)], colour, cv2.LINE_AA, SHIFT)
                cv2.polylines(canvas, [_fixed(tri)], True, outline_colour(colour), 1, cv2.LINE_AA, SHIFT)
            label = str(feature.id)
            (tw, th), _ = cv2.getTextSize(label, FONT, font, style.bold)
            tx = int(round(x - tw / 2))
            tx = min(max(tx, clip[0] + 2), clip[2] - tw - 2)
            ty = int(image_y + 1.6 * size + th + 4)
            while any(
                tx < px + pw + 3 and px < tx + tw + 3 and ty - th - 3 < py and py - ph - 3 < ty
                for px, py, pw, ph in placed
            ):
                ty += th + 5
            placed.append((tx, ty, tw, th))
            _text(canvas, label, (tx, ty), font, colour, style.bold)


def _draw_matches(canvas, style: _Style, pair, curves: _Curves, image_y: int, clip) -> None:
    """A ring and the id at each feature's matching point in image 2."""
    ring, thick = style.ring, style.thick
    for feature in curves.drawn:
        colour = curves.colours[feature.id]
        match = _marked_point(pair, 1, feature.id)
        if match is not None:
            centre = _to_display(np.array([match]), style.scale, (MARGIN, image_y))[0]
            cv2.circle(
                canvas, tuple(_fixed(centre)), ring * _ONE, outline_colour(colour), thick + 2, cv2.LINE_AA, SHIFT
            )
            cv2.circle(canvas, tuple(_fixed(centre)), ring * _ONE, colour, thick, cv2.LINE_AA, SHIFT)
            _label(canvas, str(feature.id), centre, ring, style.font, colour, clip)


def _draw_feature_marks(canvas, style: _Style, pair, marks1: dict, colours: dict, image_y: int, clip) -> None:
    """A rectangle and the id at each feature point camera 1 sees (top image)."""
    half, thick = style.ring, style.thick
    for feature in pair.features:
        if feature.id not in marks1:
            continue
        colour = colours[feature.id]
        centre = _to_display(np.array([marks1[feature.id]]), style.scale, (MARGIN, image_y))[0]
        corner_a, corner_b = _fixed(centre - half), _fixed(centre + half)
        cv2.rectangle(canvas, tuple(corner_a), tuple(corner_b), outline_colour(colour), thick + 2, cv2.LINE_AA, SHIFT)
        cv2.rectangle(canvas, tuple(corner_a), tuple(corner_b), colour, thick, cv2.LINE_AA, SHIFT)
        _label(canvas, str(feature.id), centre, half, style.font, colour, clip)


def _draw_legend(canvas, style: _Style, layout: _Layout, pair, curves: _Curves, marks1: dict, points1: dict):
    """Feature swatches, the real / fake line samples and the pole line, then the footer."""
    font, line_h, thick = style.font, style.line_h, style.thick
    x0 = MARGIN

    def swatches(features, x, y):  # a colour swatch and the id per feature, wrapping lines
        for feature in features:
            if x + SWATCH_STEP > layout.width:
                x, y = x0, y + line_h
            cv2.rectangle(canvas, (x, y - line_h // 2), (x + 14, y), curves.colours[feature.id], -1)
            cv2.rectangle(canvas, (x, y - line_h // 2), (x + 14, y), BLACK, 1)
            _text(canvas, str(feature.id), (x + 18, y), font, BLACK, outline=False)
            x += SWATCH_STEP
        return x, y

    y, x = layout.legend_y, x0
    heading = "Features seen by both cameras:"
    _text(canvas, heading, (x, y), font, BLACK, outline=False)
    x += cv2.getTextSize(heading, FONT, font, 1)[0][0] + 12
    x, y = swatches(curves.drawn, x, y)
    only1 = [f for f in pair.features if f.id in marks1 and f.id not in points1]
    if only1:  # marked in the top image, not seen by camera 2: no curve
        text = "camera 1 only (no curve):"
        if x + cv2.getTextSize(text, FONT, font, 1)[0][0] + 100 > layout.width:
            x, y = x0, y + line_h
        _text(canvas, text, (x + 12, y), font, GREY, outline=False)
        x += cv2.getTextSize(text, FONT, font, 1)[0][0] + 24
        x, y = swatches(only1, x, y)
    y += line_h
    x = x0
    demo = np.array([[x, y - line_h / 4], [x + LEGEND_LINE, y - line_h / 4]], dtype=np.float64)
    cv2.polylines(canvas, [_fixed(demo)], False, BLACK, thick + 2, cv2.LINE_AA, SHIFT)
    cv2.polylines(canvas, [_fixed(demo)], False, (200, 200, 200), thick, cv2.LINE_AA, SHIFT)
    _text(canvas, "real structure", (x + LEGEND_TEXT, y), font, BLACK, outline=False)
    x += LEGEND_TEXT + cv2.getTextSize("real structure", FONT, font, 1)[0][0] + 24
    layer = canvas.copy()
    for dash in _dashes(np.array([[x, y - line_h / 4], [x + LEGEND_LINE, y - line_h / 4]])):
        cv2.polylines(layer, [_fixed(dash)], False, BLACK, 2, cv2.LINE_AA, SHIFT)
    canvas[:] = cv2.addWeighted(layer, FAKE_ALPHA, canvas, 1 - FAKE_ALPHA, 0)
    for line in layout.fake_lines:
        _text(canvas, line, (x + LEGEND_TEXT, y), font, BLACK, outline=False)
        y += line_h
    x = x0
    tri = np.array([[x + 12, y - line_h / 2], [x + 28, y - line_h / 2], [x + 20, y - 2]])
    cv2.fillPoly(canvas, [_fixed(tri)], (200, 200, 200), cv2.LINE_AA, SHIFT)
    cv2.polylines(canvas, [_fixed(tri)], True, BLACK, 1, cv2.LINE_AA, SHIFT)
    for line in layout.pole_lines:
        _text(canvas, line, (x + LEGEND_TEXT, y), font, BLACK, style.bold if curves.footnote else 1, outline=False)
        y += line_h
    _text(
        canvas,
        "Curves from the detected points of camera 1; rings: detected matches.",
        (x0, y),
        font,
        GREY,
        outline=False,
    )


def _marked_point(pair, camera: int, feature_id: int):
    """Where a feature is marked in image ``camera`` (0, 1): the detection associated with its
    first truth observation (``validate.checks.nearest_detection``), else that truth; None
    when the camera does not see the feature."""
    truth = pair.truth[camera].get(feature_id, ())
    if not truth:
        return None
    blobs = [d for d in pair.detections[camera] if d.feature_id == feature_id]
    best = nearest_detection(truth[0], blobs)
    return (best.u, best.v) if best is not None else (truth[0].u, truth[0].v)


def _top_marks(pair, points1: dict) -> dict:
    """Feature id -> image-1 point to mark, for every feature camera 1 sees (the curve's
    point where it has a curve)."""
    marks = {}
    for feature in pair.features:
        point = points1.get(feature.id) or _marked_point(pair, 0, feature.id)
        if point is not None:
            marks[feature.id] = point
    return marks


def _curve_points(pair) -> dict:
    """Feature id -> image-1 point of its curve: the detection, else the truth."""
    points = {}
    for feature in pair.features:
        if not pair.truth[1].get(feature.id):
            continue  # not seen by camera 2: no matching point to pass through
        point = _marked_point(pair, 0, feature.id)
        if point is not None:
            points[feature.id] = point
    return points
