"""Dense .npz files: the barely deflating float members stored, the rest deflated; read back bitwise.

``render.dense._save_npz`` writes a member of ``render.dense.NPZ_STORED`` stored when a sample
of it barely deflates (``render.dense._stored``) and every other member deflated; ``numpy.load``
reads both, and the zip CRC still catches a flipped byte in a stored member.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from render import dense


def _arrays(rng):
    return {
        "z_k": rng.uniform(1, 12, (60, 200)),
        "ray_range": np.full((60, 200), 2.5),  # deflates to nothing: stays deflated
        "point": rng.normal(size=(60, 200, 3)),
        "hit": rng.random((60, 200)) < 0.9,
        "format": np.array(dense.FORMAT),
        "version": np.array(dense.VERSION),
    }


def test_stored_and_deflated_members_read_back_bitwise(tmp_path):
    arrays = _arrays(np.random.default_rng(5))
    path = dense._save_npz(tmp_path / "t.npz", arrays)
    with zipfile.ZipFile(path) as archive:
        kinds = {info.filename: info.compress_type for info in archive.infolist()}
    assert kinds["z_k.npy"] == zipfile.ZIP_STORED
    assert kinds["point.npy"] == kinds["hit.npy"] == kinds["ray_range.npy"] == zipfile.ZIP_DEFLATED
    read = dense._open_npz(path, dense.FORMAT)
    assert set(read) == set(arrays)
    for name, value in arrays.items():
        assert read[name].dtype == value.dtype and read[name].shape == value.shape
        assert read[name].tobytes() == value.tobytes(), name


def test_a_flipped_byte_in_a_stored_member_is_refused_naming_the_file(tmp_path):
    path = dense._save_npz(tmp_path / "t.npz", _arrays(np.random.default_rng(6)))
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("z_k.npy")
    data = bytearray(path.read_bytes())
    at = info.header_offset + 30 + len(info.filename) + 20 + 200 + 4000  # inside the member's float data
    data[at] ^= 0x10
    path.write_bytes(bytes(data))
    with pytest.raises(dense.DenseError, match=r"t\.npz: <npz>: cannot be read \(BadZipFile"):
        dense._open_npz(path, dense.FORMAT)
