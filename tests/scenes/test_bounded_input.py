"""Scenario files are read with bounds: no unbounded read, no traceback, no megabyte message line."""

from __future__ import annotations

import pytest

from core.fields import MAX_QUOTED, MAX_TOML_BYTES
from scenes import ScenarioError, load_scenario


def test_a_device_is_refused_without_reading_it():
    with pytest.raises(ScenarioError, match=r"^/dev/zero: cannot read: expected a TOML file, got not a regular file"):
        load_scenario("/dev/zero")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    import os

    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    writer = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)  # so that open() for reading does not block
    try:
        with pytest.raises(ScenarioError, match=r"pipe\.toml: cannot read: expected a TOML file, got not a regular"):
            load_scenario(fifo)
    finally:
        os.close(writer)


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text("# " + "x" * MAX_TOML_BYTES + "\n")
    with pytest.raises(ScenarioError, match=r"big\.toml: cannot read: larger than 4 MiB"):
        load_scenario(path)


@pytest.mark.parametrize("text", ["x = " + "[" * 5000 + "]" * 5000, "x = " + "{a = " * 5000 + "1" + "}" * 5000])
def test_deep_nesting_is_a_one_line_error(tmp_path, text):
    path = tmp_path / "deep.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"deep\.toml: <toml syntax>: arrays or tables nested too deeply"):
        load_scenario(path)


def test_a_huge_quoted_value_is_cut_in_the_message(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(f'name = "{"a" * 3_000_000}"\nwidth = 160\n[scene]\n[cameras]\n')
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: name: ") and "(3000002 characters)" in message
    assert len(message) < 400 and "a" * (MAX_QUOTED + 1) not in message
