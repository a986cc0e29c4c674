"""The dense files read as strictly as the sidecar: a damaged, edited or swapped file is named and traced again.

The tiny scenario is rendered once (the session's ``rendered_tiny``, with dense ground truth);
each test copies it and damages one file. ``validate --no-render`` then refuses the pair in
one line naming the file and the field (exit 2), and ``render`` traces the damaged file again,
after which validate gives the undamaged pair's verdict again: render accepts exactly what
validate accepts. (Tiny, at 160 x 96, fails the dense photometric check on its own: its
thresholds are measured at 320 x 192 and above, docs/dataset.md.)
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from core.sidecar import Sidecar
from render import dense
from tests.reliability_helpers import TINY, cli_render, cli_validate, error_lines, scenario_loads_shared

pytestmark = pytest.mark.povray


def _rewrite(path: Path, **changes) -> None:
    """Write the npz ``path`` again with some arrays changed (a function of the old array, or a value)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    for name, change in changes.items():
        arrays[name] = change(arrays[name]) if callable(change) else change
    with open(path, "wb") as stream:
        np.savez_compressed(stream, **arrays)


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _swap(a: Path, b: Path) -> None:
    temporary = a.with_suffix(".swap")
    a.rename(temporary)
    b.rename(a)
    temporary.rename(b)


#: name -> (what to do to the copied folder, the file the message must name)
DAMAGE = {
    "truncated npz": (lambda f: _truncate(f / "cam1.dense.npz"), "cam1.dense.npz"),
    "empty npz": (lambda f: (f / "cam1.dense.npz").write_bytes(b""), "cam1.dense.npz"),
    "garbage npz": (lambda f: (f / "cam2.dense.npz").write_bytes(b"PK\x03\x04" + b"x" * 999), "cam2.dense.npz"),
    "truncated correspondence": (lambda f: _truncate(f / "cam1_to_cam2.npz"), "cam1_to_cam2.npz"),
    "z_k scaled": (lambda f: _rewrite(f / "cam1.dense.npz", z_k=lambda a: a * 1.02), "cam1.dense.npz"),
    "z_k all NaN": (lambda f: _rewrite(f / "cam1.dense.npz", z_k=lambda a: a * np.nan), "cam1.dense.npz"),
    "normals flipped": (lambda f: _rewrite(f / "cam2.dense.npz", normal=lambda a: -a), "cam2.dense.npz"),
    "object names reversed": (
        lambda f: _rewrite(f / "cam1.dense.npz", object_names=lambda a: a[::-1]),
        "cam1.dense.npz",
    ),
    "camera names the other": (lambda f: _rewrite(f / "cam1.dense.npz", camera=np.array("cam2")), "cam1.dense.npz"),
    "visible flipped to occluded": (
        lambda f: _rewrite(f / "cam1_to_cam2.npz", status=lambda a: np.where(a == 1, 2, a).astype(a.dtype)),
        "cam1_to_cam2.npz",
    ),
    "all_depth negated": (lambda f: _rewrite(f / "cam2_to_cam1.npz", all_depth=lambda a: -a), "cam2_to_cam1.npz"),
    "correspondences swapped": (lambda f: _swap(f / "cam1_to_cam2.npz", f / "cam2_to_cam1.npz"), "cam1_to_cam2.npz"),
    "garbage exr": (lambda f: (f / "cam1.dense.exr").write_bytes(b"v/1\x01" + b"\0" * 200), "cam1.dense.exr"),
}


@pytest.fixture(scope="module", autouse=True)
def _tiny_loaded_once():
    """tiny.toml is never edited here: the module's 56 commands load it once (reliability_helpers)."""
    with scenario_loads_shared():
        yield


@pytest.fixture
def copy(rendered_tiny, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(rendered_tiny.out, out)
    return out


@pytest.fixture(scope="module")
def undamaged(rendered_tiny, tmp_path_factory) -> int:
    """Tiny's own verdict (exit 0 or 1) from ``validate --no-render`` on an undamaged copy: once per module.

    Every test's copy is this same render; the verdict after a repair must be this one.
    """
    out = tmp_path_factory.mktemp("undamaged") / "out"
    shutil.copytree(rendered_tiny.out, out)
    return cli_validate([TINY, "--out", out, "--no-render"], dense=True)


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_damaged_dense_file_is_refused_by_validate_and_traced_again_by_render(copy, capsys, damage, undamaged):
    folder = copy / "tiny"
    assert Sidecar.load(folder / "cam1.json").dense.sha256  # the files' checksums are recorded
    assert undamaged in (0, 1)
    act, named = DAMAGE[damage]
    act(folder)
    capsys.readouterr()
    assert cli_validate([TINY, "--out", copy, "--no-render"], dense=True) == 2
    lines = error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and str(folder / named) in lines[0], lines
    assert "Traceback" not in lines[0]
    assert cli_render([TINY, "--out", copy], dense=True) == 0
    err = capsys.readouterr().err
    assert "again" in err, err  # render said what it traces again
    for name, other in (("cam1", "cam2"), ("cam2", "cam1")):  # what render wrote passes the strict reader
        sidecar = Sidecar.load(folder / f"{name}.json")
        dense.read_verified(folder, sidecar.dense, sidecar.camera, name, other)
    assert cli_validate([TINY, "--out", copy, "--no-render"], dense=True) == undamaged, capsys.readouterr().err


def test_the_consistency_checks_catch_edits_a_checksum_would_not_see(rendered_tiny):
    """Without recorded checksums (an older sidecar), the reader still refuses geometric edits."""
    folder = rendered_tiny.folder
    sidecar = Sidecar.load(folder / "cam1.json")
    truth = dense.load(folder / "cam1.dense.npz")
    camera = sidecar.camera
    dense.check_truth(truth, camera, "cam1", "cam1.dense.npz")  # the real one passes
    edits = {
        "z_k": {"z_k": truth.z_k * 1.02},
        "ray_range": {"ray_range": truth.ray_range * 1.001},
        "normal": {"normal": truth.normal * 0.5},
        "point": {"hit": np.zeros_like(truth.hit)},
        "camera": {"camera": "cam2"},
    }
    from dataclasses import replace

    for field, change in edits.items():
        with pytest.raises(dense.DenseError, match=rf"^cam1\.dense\.npz: {field}: "):
            dense.check_truth(replace(truth, **change), camera, "cam1", "cam1.dense.npz")
    corr = dense.load_correspondence(folder / "cam1_to_cam2.npz")
    dense.check_correspondence(corr, truth, "cam1", "cam2", "c.npz")
    with pytest.raises(dense.DenseError, match=r"^c\.npz: source, target: "):
        dense.check_correspondence(corr, truth, "cam2", "cam1", "c.npz")
    with pytest.raises(dense.DenseError, match=r"^c\.npz: all_depth: "):
        dense.check_correspondence(replace(corr, all_depth=-corr.all_depth), truth, "cam1", "cam2", "c.npz")


#: Seeds of the byte-level fuzz of the dense files (each: one file damaged, refused, repaired).
FUZZ_SEEDS = range(8)
DENSE_FILES = (
    "cam1.dense.npz",
    "cam2.dense.npz",
    "cam1.dense.exr",
    "cam2.dense.exr",
    "cam1_to_cam2.npz",
    "cam2_to_cam1.npz",
)


@pytest.mark.parametrize("seed", FUZZ_SEEDS)
def test_seeded_byte_damage_of_a_dense_file_is_refused_then_repaired(copy, capsys, seed):
    """The sidecar fuzz's byte mutator (tests/reliability/test_fuzz.py) on one dense file of a real render."""
    import random

    from tests.reliability.test_fuzz import _mutate_bytes

    rng = random.Random(seed)
    folder = copy / "tiny"
    victim = folder / rng.choice(DENSE_FILES)
    before = victim.read_bytes()
    damaged = _mutate_bytes(rng, before)
    if damaged == before:
        damaged = before[:-1]
    victim.write_bytes(damaged)
    capsys.readouterr()
    assert cli_validate([TINY, "--out", copy, "--no-render"], dense=True) == 2, f"seed {seed}: {victim.name}"
    lines = error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and victim.name in lines[0], (seed, lines)
    assert cli_render([TINY, "--out", copy], dense=True) == 0, (seed, capsys.readouterr().err)
    for name, other in (("cam1", "cam2"), ("cam2", "cam1")):
        sidecar = Sidecar.load(folder / f"{name}.json")
        dense.read_verified(folder, sidecar.dense, sidecar.camera, name, other)
