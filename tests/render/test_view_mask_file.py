"""The kept view-dependence mask (render/view_mask.py): its key, and a damaged file read as missing; the
scratch folder in which it and the id image render a camera again (render.tempfiles.scratch_run_folder)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from render import tempfiles, view_mask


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


def _read_only(monkeypatch, folder):
    """``os.access`` says ``folder`` cannot be written (the tests run as root, for whom chmod does not)."""
    real = os.access

    def access(path, mode, *args, **kwargs):
        if Path(path) == Path(folder) and mode & os.W_OK:
            return False
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)


def test_a_scratch_folder_beside_renders_leaves_nothing_and_below_a_read_only_folder_no_temporary_root(
    tmp_path, monkeypatch
):
    renders = tmp_path / "renders"
    renders.mkdir()
    with tempfiles.scratch_run_folder(renders, "view_mask", "cam1") as workdir:
        assert workdir == renders / "view_mask" / "cam1" / f"run-{os.getpid()}"
        workdir.mkdir(parents=True)
        (workdir / "band000.pov").write_text("// a run's file")
    assert list(renders.iterdir()) == []
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    _read_only(monkeypatch, renders)
    with tempfiles.scratch_run_folder(renders, "view_mask", "cam1") as workdir:
        assert workdir.is_relative_to(scratch) and workdir.parts[-3:] == ("view_mask", "cam1", f"run-{os.getpid()}")
        workdir.mkdir(parents=True)
        (workdir / "band000.pov").write_text("// a run's file")
    assert list(scratch.iterdir()) == [] and list(renders.iterdir()) == []  # the mkdtemp root went too


@pytest.mark.povray
def test_an_id_image_of_a_read_only_folder_renders_in_a_temporary_folder_it_removes(
    rendered_tiny, tmp_path, monkeypatch
):
    from core.sidecar import Sidecar
    from render import id_render

    folder = tmp_path / "tiny"  # a copy: the session's folder is read by other tests meanwhile
    shutil.copytree(rendered_tiny.folder, folder)
    sidecar = Sidecar.load(folder / "cam1.json")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    writable = id_render.render_ids(sidecar, rendered_tiny.scenario.scene)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    _read_only(monkeypatch, folder)
    again = id_render.render_ids(sidecar, rendered_tiny.scenario.scene)
    assert np.array_equal(again.object_id, writable.object_id) and again.undecoded == writable.undecoded
    assert list(scratch.iterdir()) == []
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before
