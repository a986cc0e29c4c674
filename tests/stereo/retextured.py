"""A rendered pair re-textured analytically: its exact geometry, a texture with detail at every scale.

The dense ground truth gives the world point every pixel of each camera sees (``render.dense``,
``point``); shading every point with one solid texture (a sum of 3D plane waves, wavelengths
from 3 px at the nearest depth up to 1 m, each faded out where it is shorter than 3 px) gives two images with
the pair's exact geometry, occlusions and ground truth, but texture everywhere. It separates
what the matcher cannot do from what the images do not show: the curve matcher on fig4a's
geometry with this texture, against fig4a's own renders (docs/stereo-matcher.md).

``python -m tests.stereo.retextured out/fig4a`` prints both scores.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from stereo import StereoPair, load_pair


def solid_texture(
    points: np.ndarray, footprint: np.ndarray, shortest: float, seed: int = 11, count: int = 96
) -> np.ndarray:
    """Grey values in about [0.05, 0.95] of world points ``(..., 3)`` (NaN points give 0.5).

    ``footprint`` ``(...)`` metres per pixel at each point (``z_k / f``): a wave shorter than
    3 footprints is faded out there (band-limited, as an antialiased render would).
    """
    rng = np.random.default_rng(seed)
    wavelength = np.exp(rng.uniform(np.log(shortest), np.log(1.0), count))
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    phase = rng.uniform(0, 2 * np.pi, count)
    amplitude = wavelength**0.5  # more energy at the coarse scales, detail at every scale
    finite = np.nan_to_num(points)
    value = np.zeros(points.shape[:-1])
    footprint = np.nan_to_num(footprint, nan=1.0)
    for w, d, p, a in zip(wavelength, direction, phase, amplitude, strict=True):
        fade = np.clip((w / footprint - 3.0) / 3.0, 0.0, 1.0)
        value += a * fade * np.cos(2 * np.pi * (finite @ d) / w + p)
    value = 0.5 + 0.45 * value / np.sqrt(0.5 * np.sum(amplitude**2)) / 2.5
    return np.where(np.isfinite(points).all(axis=-1), np.clip(value, 0.02, 0.98), 0.5)


def retextured(pair: StereoPair) -> StereoPair:
    """``pair`` with both images replaced by :func:`solid_texture` of their dense ground-truth points."""
    from render.dense import load

    truths = [load(pair.folder / f"{name}.dense.npz") for name in ("cam1", "cam2")]
    nearest = min(np.nanmin(t.z_k) / camera.f for t, camera in zip(truths, pair.cameras, strict=True))
    images = []
    for truth, camera in zip(truths, pair.cameras, strict=True):
        gray = solid_texture(truth.point, truth.z_k / camera.f, 3 * nearest).astype(np.float32)
        images.append(np.repeat(gray[..., None], 3, axis=-1))
    return dataclasses.replace(pair, images=tuple(images))


def scores(pair: StereoPair, estimate) -> dict:
    """Completeness, bad-1, median EPE, median depth error on the visible pixels (percent, px)."""
    from render.dense import VISIBLE, load, load_correspondence
    from stereo import structure

    corr = load_correspondence(pair.folder / "cam1_to_cam2.npz")
    truth = load(pair.folder / "cam1.dense.npz")
    visible = corr.status == VISIBLE
    matched = visible & estimate.valid
    end_point = np.hypot(estimate.u2 - corr.u, estimate.v2 - corr.v)[matched]
    z_k, _ = structure(pair, estimate)
    depth = np.abs(z_k / truth.z_k - 1)[matched]
    return {
        "completeness %": round(100 * matched.sum() / visible.sum(), 1),
        "bad-1 % of matched": round(100 * np.mean(end_point > 1), 2),
        "median EPE px": round(float(np.median(end_point)), 3),
        "median depth error %": round(100 * float(np.nanmedian(depth)), 3),
    }


def main(argv=None) -> int:
    import time

    from stereo.matcher import match

    folder = Path((sys.argv[1:] if argv is None else argv)[0])
    pair = load_pair(folder)
    for name, candidate in (("rendered", pair), ("re-textured", retextured(pair))):
        start = time.perf_counter()
        estimate = match(candidate)
        print(name, scores(candidate, estimate), f"{time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
