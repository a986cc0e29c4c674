"""A slit file that a folder stands in for: named as the slit, with the real POV-Ray (exit 3)."""

from __future__ import annotations

import pytest

from tests.reliability_helpers import TINY, cli_render, error_lines

pytestmark = pytest.mark.povray


def test_a_slit_file_that_is_a_folder_is_named_not_its_temporary(tmp_path, capsys):
    """``slits/cam1/col00003.png`` a folder: exit 3, the message names the slit, no frame left behind."""
    out = tmp_path / "out"
    blocker = out / "tiny" / "slits" / "cam1" / "col00003.png"
    blocker.mkdir(parents=True)
    assert cli_render([TINY, "--out", out, "--mode", "slits", "--no-dense"]) == 3
    lines = error_lines(capsys.readouterr().err)
    assert lines == [
        f"error: {blocker}: is a folder (or not a regular file), where a slit is written; remove it, "
        "or choose another --out"
    ], lines
    assert not [p for p in (out / "tiny").rglob("*.part-*")]
    assert blocker.is_dir()
