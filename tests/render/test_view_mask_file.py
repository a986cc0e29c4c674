"""The kept view-dependence mask (render/view_mask.py): its key, and a damaged file read as missing."""

from __future__ import annotations

import numpy as np

from render import view_mask


def _save(path, key):
    mask = np.zeros((4, 6), dtype=bool)
    mask[1, 2] = True
    image = np.ones((4, 6, 3), np.uint16)
    np.savez_compressed(path, format=view_mask.FORMAT, version=view_mask.VERSION, key=key, mask=mask, image=image)
    return mask


def test_a_kept_mask_is_read_only_with_its_key_and_whole(tmp_path):
    path = tmp_path / "cam1.view_mask.npz"
    key = view_mask.mask_key("panorama-sha", "scene-sha", "3.7.0.10")
    mask = _save(path, key)
    kept = view_mask._read(path, key)
    assert kept is not None and np.array_equal(kept[0], mask)
    # another scene text, another POV-Ray: another key, so the file is not used
    assert view_mask.mask_key("panorama-sha", "other-scene", "3.7.0.10") != key
    assert view_mask.mask_key("panorama-sha", "scene-sha", "3.8.0") != key
    assert view_mask._read(path, view_mask.mask_key("panorama-sha", "other-scene", "3.7.0.10")) is None
    # truncated, or not a zip at all: read as missing (rendered again), never a traceback
    whole = path.read_bytes()
    path.write_bytes(whole[: len(whole) // 2])
    assert view_mask._read(path, key) is None
    path.write_bytes(b"PK\x03\x04 not a zip")
    assert view_mask._read(path, key) is None
    assert view_mask._read(tmp_path / "missing.npz", key) is None
