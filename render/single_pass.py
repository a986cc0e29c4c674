r"""Single-pass mode: POV-Ray 3.7's ``mesh_camera`` renders every column's pose in one run.

Distribution type 3 maps each image pixel to the camera mesh's UV coordinates; the ray
starts at the mesh point with that UV and, with ``smooth``, follows the interpolated vertex
normal. Each column ``k`` is one quad (two triangles) at the camera centre ``t(k)``, 1e-4 m
across, spanning the column in UV, with vertex normals

.. math::  n = f k + (v_e - p_v) j \mp 0.5 i,   \qquad v_e \in \{v_{top}, v_{bottom}\},

(``-`` on the left edge, ``+`` on the right), where ``k, j, i`` are the rows of
``cam_from_world(k)``. POV-Ray normalises vertex normals before interpolating them, so the
ray of a row is exactly ``f k + (r - p_v) j`` only when the quad's edges are symmetric about
the optical axis: ``v_top + v_bottom = 2 p_v``. The quad therefore spans the detector rows
extended symmetrically about ``p_v`` (a taller image, cropped), which needs ``2 p_v`` to be an
integer; any other ``p_v`` must use slit mode. The ``-+0.5 i`` offsets make antialiasing sweep
the slit's width as the 1 x H ``perspective`` camera does.

The renderer's behaviour is measured, not assumed, by :func:`probe` (a 12 x 8 render whose
colours encode where each pixel's ray started): the pixel -> UV map (this POV-Ray build
samples pixel ``(x, y)`` at ``u = x / W, v = 1 - y / H``, half a pixel off the centre,
FS#261) and the sign of the smooth normal. Every band image has a one-pixel margin on each
side so that every sample (antialiasing included) falls strictly inside the UV square, which
POV-Ray's face lookup requires. Wide panoramas render in column bands, because the cost of
a ray grows with the number of faces.
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from core import cli, colour, files
from pushbroom import PushbroomCamera

from . import adaptive, povray
from .options import DEFAULT_BAND
from .progress import Progress

#: Columns per POV-Ray run (the cost per ray grows with the number of faces).
#: Bands rendered at once. A POV-Ray run waits ~0.64 s while it starts and stops, almost
#: without CPU, so all bands of a panorama up to this many go together (make bench: 800 x 300
#: without antialiasing took 1.61 s with 2 at once, 1.20 s with 4, against 1.16 s for one
#: plain POV-Ray run of the same rays; docs/render.md).
DEFAULT_JOBS = 16
#: Half the side of a column's quad, metres (mesh vertices are single precision).
QUAD_HALF = 0.5e-4


class SinglePassUnsupported(ValueError):
    """Single-pass mode cannot render this camera (``p_v``); render it with ``--mode slits``."""


class ProbeError(cli.ToolError):
    """The mesh_camera probe found a behaviour single-pass mode does not handle: use slits."""


@dataclass(frozen=True)
class MeshCameraBehaviour:
    """How this POV-Ray maps image pixels to mesh UVs (type 3), as measured by :func:`probe`.

    Pixel ``(x, y)`` (column, row; centre of pixel = integer) is sampled at
    ``u = (x + u_offset) / W`` and ``v = v_origin + v_sign (y + v_offset) / H``.
    ``normal_sign`` is +1 when rays follow the given smooth normals, -1 when reversed.
    """

    u_offset: float
    v_offset: float
    v_origin: float
    v_sign: int
    normal_sign: int
    povray_version: str

    def uv(self, x, y, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """UV sampled by pixel coordinates ``(x, y)`` of a ``width`` x ``height`` image."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        return (x + self.u_offset) / width, self.v_origin + self.v_sign * (y + self.v_offset) / height


# --- the probe ---------------------------------------------------------------------------

_PROBE_W, _PROBE_H = 12, 8
_PROBE_SCENE = """#version 3.7;
global_settings { assumed_gamma 1.0 }
// The plane z = 1 shows (x, y) as (red, green); the plane z = -1 is blue.
plane { z, 1 pigment { average pigment_map {
   [1 function { min(max(x, 0), 1) } color_map { [0 rgb 0] [1 rgb <2, 0, 0>] }]
   [1 function { min(max(y, 0), 1) } color_map { [0 rgb 0] [1 rgb <0, 2, 0>] }] } }
  finish { emission 1 diffuse 0 ambient 0 specular 0 } }
plane { z, -1 pigment { rgb <0, 0, 1> } finish { emission 1 diffuse 0 ambient 0 specular 0 } }
// Camera mesh: the unit square at z = 0 with position = UV, normals ~ +z.
#declare Probe_mesh = mesh2 {
  vertex_vectors { 4, <0, 0, 0>, <1, 0, 0>, <1, 1, 0>, <0, 1, 0> }
  normal_vectors { 4, <0, -1e-5, 1>, <0, -1e-5, 1>, <0, 1e-5, 1>, <0, 1e-5, 1> }
  uv_vectors { 4, <0, 0>, <1, 0>, <1, 1>, <0, 1> }
  face_indices { 2, <0, 1, 2>, <0, 2, 3> }
}
camera { mesh_camera { 1 3 mesh { Probe_mesh } smooth } }
"""


def probe(executable: str, workdir: Path, cache: Path | None = None) -> MeshCameraBehaviour:
    """Measure the mesh_camera pixel -> UV map and normal sign with a tiny render.

    The result is cached as JSON in ``cache`` (keyed by POV-Ray's path, version and
    modification time), so one probe serves every later render.
    """
    version = povray.povray_version(executable)
    key = {"executable": executable, "version": version, "mtime": os.stat(executable).st_mtime}
    if cache is not None and Path(cache).is_file():
        try:
            stored = json.loads(Path(cache).read_text())
            if stored.get("key") == key:
                return MeshCameraBehaviour(**stored["behaviour"])
        except (OSError, ValueError, TypeError, KeyError):
            pass
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "probe.pov").write_text(_PROBE_SCENE)
    povray.run(executable, workdir, "probe.pov", "probe.png", _PROBE_W, _PROBE_H, ("-A",), file_gamma="1.0")
    pixels = povray.read_png16(workdir / "probe.png").astype(np.float64) / 65535.0
    behaviour = _behaviour_from_probe(pixels, version)
    if cache is not None:
        files.write_text(Path(cache), json.dumps({"key": key, "behaviour": asdict(behaviour)}, indent=1) + "\n")
    return behaviour


def _behaviour_from_probe(pixels: np.ndarray, version: str) -> MeshCameraBehaviour:
    """Fit the affine pixel -> UV map to the probe image's interior pixels."""
    h, w = pixels.shape[:2]
    inner = pixels[1:-1, 1:-1]
    red, green, blue = inner[..., 0], inner[..., 1], inner[..., 2]
    if np.all(blue > 0.5) and np.all(red + green < 1e-3):
        raise ProbeError(
            "mesh_camera probe: rays ran against the smooth normals; this POV-Ray build is "
            "not supported in single-pass mode (use --mode slits)"
        )
    if not (np.all(blue < 1e-3) and np.all(red > 0) and np.all(green > 0)):
        raise ProbeError(
            "mesh_camera probe: expected the z = 1 plane's (red, green) = UV in every inner pixel, "
            f"got blue up to {blue.max():.3g} and red, green down to {red.min():.3g}, {green.min():.3g}; "
            "use --mode slits"
        )
    normal_sign = 1
    y, x = np.mgrid[1 : h - 1, 1 : w - 1].astype(np.float64)
    u_offset = float(np.median(red * w - x))
    slope = np.polyfit(y[:, 0], green[:, 0], 1)[0]
    v_sign = 1 if slope > 0 else -1
    v_origin = 0.0 if v_sign > 0 else 1.0
    v_offset = float(np.median((green - v_origin) * v_sign * h - y))
    fitted_u = (x + u_offset) / w
    fitted_v = v_origin + v_sign * (y + v_offset) / h
    error = max(np.max(np.abs(fitted_u - red)) * w, np.max(np.abs(fitted_v - green)) * h)
    if error > 0.01:
        raise ProbeError(f"mesh_camera probe: pixel -> UV is not affine (error {error:.3g} px); use --mode slits")
    # Offsets are whole multiples of half a pixel in every build seen; round off the
    # 16-bit quantisation so that the cached numbers are exact.
    return MeshCameraBehaviour(round(u_offset * 2) / 2, round(v_offset * 2) / 2, v_origin, v_sign, normal_sign, version)


# --- the camera mesh ---------------------------------------------------------------------


def detector_extent(height: int, p_v: float) -> tuple[float, float]:
    """Detector coordinates ``(v_top, v_bottom)`` of the quad edges, symmetric about ``p_v``."""
    if abs(2 * p_v - round(2 * p_v)) > 1e-9:
        raise SinglePassUnsupported(
            f"p_v: single-pass mode needs 2 p_v to be a whole number (the camera quad must be "
            f"symmetric about p_v), got p_v = {p_v!r}; render this camera with --mode slits"
        )
    v_top = min(-0.5, 2 * p_v - (height - 0.5))
    v_bottom = max(height - 0.5, 2 * p_v + 0.5)
    return float(v_top), float(v_bottom)


def mesh_camera_text(
    camera: PushbroomCamera, columns: range, behaviour: MeshCameraBehaviour, supersample: int = 1
) -> tuple[str, int, int, int]:
    """The ``camera { mesh_camera { ... } }`` of a band of columns.

    Returns the SDL text, the band image's width and height (margins included) and the
    image row of detector row 0.
    """
    v_top, v_bottom = detector_extent(camera.height, camera.p_v)
    n = int(supersample)
    rows = int(round(v_bottom - v_top))
    image_w, image_h = n * len(columns) + 2, n * rows + 2  # a one-pixel margin on each side
    row0 = n * int(round(-0.5 - v_top)) + 1  # image row of detector row 0's first sub-row
    cam_from_world, centre = camera.frames(np.asarray(columns, dtype=np.float64))
    i, j, k = cam_from_world[:, 0], cam_from_world[:, 1], cam_from_world[:, 2]
    f, p_v = camera.f, camera.p_v
    # Corners in the order top-left, top-right, bottom-right, bottom-left of each column.
    sx = np.array([-0.5, 0.5, 0.5, -0.5])
    sy = np.array([-0.5, -0.5, 0.5, 0.5])
    v_edge = np.where(sy < 0, v_top, v_bottom)
    # Image x, y of the corners: column c covers image pixels 1 + n c .. n c + n (sub-pixel
    # centres at integers), i.e. [n c + 0.5, n c + n + 0.5]; the detector edge v_top is y = 0.5.
    x_edge = n * (np.arange(len(columns))[:, None] + 0.5 + sx[None, :]) + 0.5
    y_edge = (n * (v_edge - v_top) + 0.5)[None, :].repeat(len(columns), 0)
    u_tex, v_tex = behaviour.uv(x_edge, y_edge, image_w, image_h)
    positions = centre[:, None, :] + QUAD_HALF * 2 * (
        sx[None, :, None] * i[:, None, :] + sy[None, :, None] * j[:, None, :]
    )
    normals = (
        f * k[:, None, :] + (v_edge - p_v)[None, :, None] * j[:, None, :] + sx[None, :, None] * i[:, None, :]
    ) * behaviour.normal_sign
    count = len(columns)
    base = 4 * np.arange(count)
    faces = np.concatenate(
        [np.stack([base, base + 1, base + 2], 1), np.stack([base, base + 2, base + 3], 1)], 1
    ).reshape(-1, 3)
    vertex_lines = ",\n".join(povray.vecs(positions))
    normal_lines = ",\n".join(povray.vecs(normals))
    uv_lines = ",\n".join(
        f"<{a!r}, {b!r}>" for a, b in zip(u_tex.ravel().tolist(), v_tex.ravel().tolist(), strict=True)
    )
    face_lines = ",\n".join(f"<{a}, {b}, {c}>" for a, b, c in faces.tolist())
    text = (
        f"// mesh_camera type 3 for columns {columns.start}..{columns.stop - 1}: one quad per column\n"
        # (declared first: this POV-Ray does not parse a mesh2 written inside mesh_camera)
        "#declare Pushbroom_camera_mesh = mesh2 {\n"
        f"  vertex_vectors {{ {4 * count},\n{vertex_lines} }}\n"
        f"  normal_vectors {{ {4 * count},\n{normal_lines} }}\n"
        f"  uv_vectors {{ {4 * count},\n{uv_lines} }}\n"
        f"  face_indices {{ {2 * count},\n{face_lines} }}\n"
        "}\n"
        f"camera {{ mesh_camera {{ 1 3 mesh {{ Pushbroom_camera_mesh {povray.SCENE_FRAME_SDL} }} smooth }} }}\n"
    )
    return text, image_w, image_h, row0


def band_ranges(width: int, band: int = DEFAULT_BAND) -> list[range]:
    """Split ``0 .. width - 1`` into near-equal bands of at most ``band`` columns."""
    count = max(1, math.ceil(width / band))
    edges = np.linspace(0, width, count + 1).round().astype(int)
    return [range(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def box_average(pixels16: np.ndarray, n: int) -> np.ndarray:
    """Average ``n x n`` blocks of an sRGB ``(n H, n W, 3) uint16`` image in linear light.

    Returns ``(H, W, 3) uint16``, sRGB-encoded (the mean of the decoded values, re-encoded):
    POV-Ray's own antialiasing also averages its samples in linear light.
    """
    height, width = pixels16.shape[0] // n, pixels16.shape[1] // n
    linear = colour.linear_from_srgb16(pixels16[: n * height, : n * width])
    mean = linear.reshape(height, n, width, n, 3).mean(axis=(1, 3))
    return np.round(colour.srgb_from_linear(mean) * 65535.0).astype(np.uint16)


@dataclass(frozen=True)
class SinglePassRun:
    image: np.ndarray  # (H, W, 3) uint16
    argv_example: list[str]
    bands: int
    behaviour: MeshCameraBehaviour
    supersampled: float | None = None  # adaptive: fraction of pixels supersampled (render/adaptive.py)


def render_single_pass(
    scene_text: str,
    camera: PushbroomCamera,
    workdir: Path,
    options: tuple[str, ...],
    executable: str,
    behaviour: MeshCameraBehaviour,
    band: int = DEFAULT_BAND,
    jobs: int = DEFAULT_JOBS,
    label: str = "single-pass",
    supersample: int = 1,
    sandbox: povray.Runner | None = None,
    adaptive_threshold: float | None = None,
) -> SinglePassRun:
    """Render the panorama of ``camera`` with mesh_camera runs, one per band of columns.

    ``supersample`` ``n > 1`` renders every pixel as ``n x n`` sub-pixels (no POV-Ray
    antialiasing: ``options`` should hold ``-A``) at the centres of an ``n x n`` grid over the
    slit's pixel, all from the column's own quad, and averages them in linear light (a box
    filter over the pixel, like antialiasing of the 1 x H slit; see docs/render.md).
    ``sandbox``: the :class:`render.povray.Runner` of every run (a :class:`render.sandbox.Sandbox`
    for a scene the project did not write; None: plain).
    ``adaptive_threshold``: trace the ``n x n`` grid only where POV-Ray's method-1 decision
    finds contrast at that threshold (:mod:`render.adaptive`); ``run.supersampled`` is then
    the fraction of pixels it supersampled.
    """
    n, band, jobs = int(supersample), int(band), int(jobs)  # checked at the public edge (render.pipeline)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "scene.inc").write_text(scene_text)
    bands = band_ranges(camera.width, band)
    image = np.empty((camera.height, camera.width, 3), dtype=np.uint16)
    argvs = []

    children = povray.Children()
    flagged = []

    def one(index: int):
        columns = bands[index]
        if adaptive_threshold is not None and n > 1:  # render/adaptive.py: centre and AM1 runs at once
            return _adaptive_band(index, columns)
        text, image_w, image_h, row0 = mesh_camera_text(camera, columns, behaviour, n)
        name = f"band{index:03d}"
        (workdir / f"{name}.pov").write_text('#version 3.7;\n#include "scene.inc"\n' + text)
        partial = f"{name}.part-{os.getpid()}.png"
        povray.run(
            executable, workdir, f"{name}.pov", partial, image_w, image_h, options, children=children, sandbox=sandbox
        )
        pixels = povray.read_png16(workdir / partial)
        (workdir / partial).unlink()
        # Recorded with the band's own name, not the run's temporary one (which holds our pid).
        argv = povray.render_argv(executable, f"{name}.pov", f"{name}.png", image_w, image_h, options)
        pixels = pixels[row0 : row0 + n * camera.height, 1 : 1 + n * len(columns)]
        image[:, columns.start : columns.stop] = pixels if n == 1 else box_average(pixels, n)
        return argv

    def _adaptive_band(index: int, columns: range):
        text, image_w, image_h, row0 = mesh_camera_text(camera, columns, behaviour, 1)
        name = f"band{index:03d}"
        (workdir / f"{name}.pov").write_text('#version 3.7;\n#include "scene.inc"\n' + text)
        box, sampled, argv = adaptive.render_band(
            executable,
            workdir,
            f"{name}.pov",
            name,
            image_w,
            image_h,
            options,
            adaptive_threshold,
            n,
            children=children,
            sandbox=sandbox,
        )
        image[:, columns.start : columns.stop] = box[row0 : row0 + camera.height, 1 : 1 + len(columns)]
        flagged.append(sampled[row0 : row0 + camera.height, 1 : 1 + len(columns)].sum())
        return argv

    progress = Progress(len(bands), label)
    pool = ThreadPoolExecutor(max_workers=jobs)
    try:
        with cli.sigterm_interrupts():
            for argv in pool.map(one, range(len(bands))):
                argvs.append(argv)
                progress.step()
    except BaseException as error:  # stop the running bands now rather than wait for them
        children.abandon(pool, workdir, "band")
        if not isinstance(error, KeyboardInterrupt):
            raise
        raise cli.Interrupted(
            f"{label}: interrupted: single-pass bands are not kept; run the same command again to render this camera",
            cli.signal_of(error),
        ) from None
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        progress.close()
    fraction = float(sum(flagged)) / image[..., 0].size if flagged else None
    return SinglePassRun(image, argvs[0], len(bands), behaviour, fraction)
