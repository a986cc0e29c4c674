r"""Adaptive antialiasing of a single-pass band: ``n x n`` sub-pixels only where the image shows contrast.

Two POV-Ray runs of the same band scene (:func:`render.single_pass.mesh_camera_text` at one
image pixel per panorama pixel) go at once:

- the **centre** run, ``-A``: one ray per pixel, at the pixel centre, giving ``c``;
- the **AM1** run, ``+A<threshold> +AM1 +R<n>``: POV-Ray's method 1 traces the same centre
  ray and, where the pixel differs from its left or top neighbour by at least the threshold
  (sum of the channel differences, antialias-gamma encoded), the ``n x n`` grid at offsets
  ``(s + 0.5)/n - 0.5`` px around the centre, *inside the pixel* (``TraceTask::
  SupersampleOnePixel``), and stores ``p = (c + sum of the n^2 grid samples)/(n^2 + 1)``:
  the centre sample counts twice.

The box mean of the ``n x n`` grid, which is what uniform supersampling gives
(:func:`render.single_pass.box_average`), is therefore

.. math::  \bar s = \frac{(n^2 + 1)\, p - c}{n^2}

in linear light, and for a pixel that was not supersampled ``p = c`` and the formula gives
``c``. The grid rays are exactly the rays of uniform ``n x n`` supersampling (the same pixel
-> UV map, all inside the column's own quad), so a supersampled pixel matches the uniform
render to 16-bit rounding and an unsupersampled one holds its centre ray.

POV-Ray's method 2 is not used: it traces pixel *corners* and shares them between the
columns on either side, which biased markers by 0.3-0.4 px (docs/render.md, Antialiasing).
Method 1's decision compares a pixel with its neighbours in the panorama, which is image
contrast whatever pose those columns had.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from core import colour

from . import povray

#: Default contrast threshold of the AM1 decision (``+A<threshold>``): measured on fig4a cam1
#: at 800 x 300 (docs/render.md, "Adaptive antialiasing"): 0.01 / 0.02 / 0.03 gave 99.95 /
#: 99.89 / 99.70 % of pixels within 2/255 of uniform 3 x 3, every marker centroid within 0.001 px.
DEFAULT_THRESHOLD = 0.02


def am1_options(threshold: float, n: int) -> tuple[str, ...]:
    """POV-Ray's options of the AM1 run: method 1, ``n x n`` grid, no jitter (``-J`` is in BASE_OPTIONS)."""
    return (f"+A{float(threshold)!r}", "+AM1", f"+R{int(n)}")


def box_from_am1(centre16: np.ndarray, am1_16: np.ndarray, n: int) -> np.ndarray:
    """The ``n x n`` box mean from POV-Ray's AM1 pixel and the centre ray, both sRGB ``uint16``.

    Parameters
    ----------
    centre16 : (H, W, 3) uint16   sRGB, the centre ray of each pixel (``-A``)
    am1_16 : (H, W, 3) uint16     sRGB, the ``+AM1 +R<n>`` render of the same pixels
    n : int                       grid side (``+R<n>``)

    Returns
    -------
    (H, W, 3) uint16, sRGB: ``((n^2 + 1) p - c) / n^2`` in linear light, clipped to 0..1.
    """
    centre16, am1_16 = np.asarray(centre16), np.asarray(am1_16)
    if centre16.shape != am1_16.shape:
        raise ValueError(f"centre and AM1 images differ in shape: {centre16.shape} vs {am1_16.shape}")
    centre = colour.linear_from_srgb16(centre16)
    am1 = colour.linear_from_srgb16(am1_16)
    box = ((n * n + 1) * am1 - centre) / (n * n)
    return np.round(colour.srgb_from_linear(box) * 65535.0).astype(np.uint16)


def supersampled(centre16: np.ndarray, am1_16: np.ndarray) -> np.ndarray:
    """``(H, W) bool``: pixels whose AM1 value differs from the centre ray (so were supersampled).

    A supersampled pixel whose grid samples all equal its centre also reads equal, so this
    is a lower bound of what POV-Ray supersampled (its statistics give the count).
    """
    return np.any(np.asarray(centre16) != np.asarray(am1_16), axis=-1)


def render_band(
    executable: str,
    workdir: Path,
    scene: str,
    output_stem: str,
    width: int,
    height: int,
    options: tuple[str, ...],
    threshold: float,
    n: int,
    children: povray.Children | None = None,
    sandbox: povray.Runner | None = None,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Render band scene ``workdir/scene`` twice at once (centre, AM1); returns ``(box16, supersampled, argv)``.

    The outputs are written as ``<stem>.part-<pid>.png`` (centre) and ``<stem>-am1.part-<pid>.png``
    (read, then deleted; render/tempfiles.py knows both names). ``options`` are the quality
    options of the uniform render (``-A``); the AM1 run replaces ``-A`` by :func:`am1_options`.
    ``argv`` is the AM1 run's command line, with the band's own output name. ``sandbox``: as
    for :func:`render.povray.run` (a scene the project did not write).
    """
    workdir = Path(workdir)
    pid = os.getpid()
    names = {"centre": f"{output_stem}.part-{pid}.png", "am1": f"{output_stem}-am1.part-{pid}.png"}
    am1 = (*(o for o in options if o != "-A"), *am1_options(threshold, n))
    runs = {"centre": tuple(options), "am1": am1}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            kind: pool.submit(
                povray.run,
                executable,
                workdir,
                scene,
                names[kind],
                width,
                height,
                runs[kind],
                children=children,
                sandbox=sandbox,
            )
            for kind in names
        }
        for future in futures.values():
            future.result()
    pixels = {}
    for kind, name in names.items():
        pixels[kind] = povray.read_png16(workdir / name)
        (workdir / name).unlink()
    argv = povray.render_argv(executable, scene, f"{output_stem}.png", width, height, am1)
    return box_from_am1(pixels["centre"], pixels["am1"], n), supersampled(pixels["centre"], pixels["am1"]), argv
