"""A full disk, whichever stage hits it: one line "no space left on the device", exit 3, nothing half written.

The output folder is a small tmpfs (``bwrap --size ... --tmpfs``, the sandbox's own tool) under
a bind of the whole machine, so the real render runs and runs out of space: at its first
write, in the middle of the dense trace's output, or while writing the dense EXR.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.reliability_helpers import TINY

pytestmark = pytest.mark.povray

ROOT = Path(__file__).resolve().parents[2]


def _bwrap() -> str:
    path = shutil.which("bwrap")
    if path is None:
        pytest.skip("bubblewrap is not installed (make setup installs it)")
    return path


@pytest.mark.parametrize("size_bytes", [100_000, 600_000, 3_000_000], ids=["first write", "dense trace", "dense exr"])
def test_a_full_disk_is_named_in_one_line_with_exit_3(tmp_path, size_bytes):
    small = tmp_path / "small"
    small.mkdir()
    out = small / "out"
    script = (
        f"{sys.executable} -m render {TINY} --out {out}; echo status=$?; "
        f"find {out} -name '*.tmp-*' -o -name '*.part-*' | sed 's/^/left: /'"
    )
    result = subprocess.run(
        [_bwrap(), "--dev-bind", "/", "/", "--size", str(size_bytes), "--tmpfs", str(small), "sh", "-c", script],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert "status=3" in result.stdout, result.stdout + result.stderr
    assert len(errors) == 1 and errors[0].startswith("error: no space left on the device"), errors
    assert "choose another --out" in errors[0]
    assert str(out) in errors[0] or "writing" in errors[0]
    assert "left: " not in result.stdout, result.stdout  # no temporary or partial file behind


def test_a_dataset_on_a_full_disk_says_so(tmp_path):
    """``python -m dataset generate`` whose --out fills up: exit 3 and the same one line."""
    small = tmp_path / "small"
    small.mkdir()
    out = small / "ds"
    script = (
        f"{sys.executable} -m dataset generate --count 1 --out {out} --size 160x96 --no-dense --workers 1; "
        "echo status=$?"
    )
    result = subprocess.run(
        [_bwrap(), "--dev-bind", "/", "/", "--size", "8192", "--tmpfs", str(small), "sh", "-c", script],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert "status=3" in result.stdout, result.stdout + result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert errors == [f"error: no space left on the device of {out}; free some space, or choose another --out"], errors


def test_a_read_only_device_with_little_space_is_not_called_full(tmp_path, monkeypatch):
    """A read-only mount reports almost no free space: its own error is said, not 'no space left'."""
    import errno
    from collections import namedtuple

    from core import cli

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(cli.shutil, "disk_usage", lambda path: usage(2**20, 2**20, 2**19))  # 0.5 MiB free
    read_only = OSError(errno.EROFS, "Read-only file system", str(tmp_path / "out"))
    assert cli.full_disk(read_only, [tmp_path]) is None
    wrapped = RuntimeError("the render failed")
    wrapped.__cause__ = OSError(errno.EACCES, "Permission denied", str(tmp_path))
    assert cli.full_disk(wrapped, [tmp_path]) is None
    # anything else while the device is that low is still reported as a full disk, and an ENOSPC always
    assert cli.full_disk(RuntimeError("a truncated file"), [tmp_path]).startswith("no space left on the device of")
    both = OSError(errno.EACCES, "Permission denied")
    both.__cause__ = OSError(errno.ENOSPC, "No space left on device", "x.png")
    assert (
        cli.full_disk(both, [tmp_path])
        == "no space left on the device writing x.png; free some space, or choose another --out"
    )
