"""The validate command line and input errors that need no POV-Ray: numbers, corrupt panoramas."""

import numpy as np
import pytest

import validate
from validate.__main__ import main, parse_args
from validate.images import ImageError, read_panorama, write_png


@pytest.mark.parametrize(
    "flag, value, expected",
    [
        ("--min-width", "-3", "whole number >= 1, got -3"),
        ("--min-width", "0", "whole number >= 1, got 0"),
        ("--width", "1", "whole number >= 2, got 1"),
        ("--height", "12.5", "whole number >= 2, got '12.5'"),
        ("--width", "wide", "whole number >= 2, got 'wide'"),
    ],
)
def test_bad_numbers_are_refused_naming_the_flag(flag, value, expected, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["scenes/scenarios/fig4a.toml", flag, value, "--no-render"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: expected a {expected}" in err


def test_good_numbers_are_parsed():
    args = parse_args(["a.toml", "--width", "480", "--height", "180", "--min-width", "1"])
    assert (args.width, args.height, args.min_width) == (480, 180, 1)


def test_main_refuses_a_bad_min_width(tmp_path):
    with pytest.raises(ValueError, match=r"min_width: expected a whole number of pixels >= 1, got -3"):
        validate.main(["scenes/scenarios/fig4a.toml"], tmp_path, min_width=-3, render_missing=False)


@pytest.fixture
def panorama(tmp_path):
    path = tmp_path / "cam1.png"
    write_png(path, np.full((12, 20, 3), 128, np.uint8))
    return path


def test_a_truncated_panorama_says_so_and_how_to_re_render(panorama):
    data = panorama.read_bytes()
    panorama.write_bytes(data[: len(data) // 2])
    with pytest.raises(ImageError, match=r"cam1\.png: cannot be read as an image: the PNG is truncated.*--force"):
        read_panorama(panorama)


def test_a_file_that_is_not_a_png_says_so(panorama):
    panorama.write_bytes(b"<html>a web page saved as cam1.png</html>")
    with pytest.raises(ImageError, match=r"cam1\.png: cannot be read as an image: not a PNG .*--force"):
        read_panorama(panorama)
    panorama.write_bytes(b"")
    with pytest.raises(ImageError, match=r"the file is empty"):
        read_panorama(panorama)


@pytest.mark.povray
def test_interrupted_validate_exits_with_the_signal_and_no_traceback(tmp_path):
    """Ctrl-C while validate renders: render's message, exit 130, finished slits kept."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from tests.reliability_helpers import default_sigint

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "out"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "validate",
            str(root / "scenes" / "scenarios" / "tiny.toml"),
            "--out",
            str(out),
            "--mode",
            "slits",
        ],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    slits = out / "tiny" / "slits" / "cam1"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(slits.glob("col[0-9][0-9][0-9][0-9][0-9].png"))) < 8:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "resume" in stderr
    assert len(list(slits.glob("col[0-9][0-9][0-9][0-9][0-9].png"))) >= 8
    assert not list(slits.glob("*.part-*")), "partial slits (images, POV-Ray .pov-state) must be removed"


def test_the_command_line_logs_each_stage_on_stderr(tmp_path, capsys):
    """validate logs through its package's logger (core.logs): the CLI sets it up, on stderr."""
    import logging

    from tests.reliability_helpers import tiny_variant
    from tests.synthetic_render import write_synthetic_render

    scenario = tiny_variant(tmp_path, "tiny.toml")
    out = tmp_path / "out"
    write_synthetic_render(scenario, out)
    assert main([str(scenario), "--out", str(out), "--no-render", "--no-dense"]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert f"validate: tiny: checking {out / 'tiny'}" in lines
    assert any(line.startswith("validate: tiny: pass; figure ") for line in lines)
    assert lines[-1] == f"validate: wrote {out / 'report.json'} and {out / 'report.md'}"
    for name in ("validate", "render"):  # one handler per package logger, however often set up
        main([str(scenario), "--out", str(out), "--no-render", "--no-dense"])
        assert len(logging.getLogger(name).handlers) == 1
