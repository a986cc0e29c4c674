"""The progress bar: in place on a terminal, a line per tenth elsewhere."""

from __future__ import annotations

import io

from render.progress import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_log_gets_a_line_per_tenth():
    stream = io.StringIO()
    bar = Progress(1000, "cam1 slits", stream=stream)
    for _ in range(1000):
        bar.step()
    bar.close()
    lines = stream.getvalue().splitlines()
    assert 2 <= len(lines) <= 11
    assert "\r" not in stream.getvalue()
    assert lines[0].startswith("cam1 slits [") and " 0/1000 " in lines[0]
    assert " 1000/1000 " in lines[-1]


def test_terminal_redraws_in_place():
    stream = Terminal()
    bar = Progress(50, "bands", stream=stream, interval=0.0)
    for _ in range(50):
        bar.step()
    bar.close()
    text = stream.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")
    assert text.count("\r") == 51  # every update redraws the same line
    assert " 50/50 " in text.rsplit("\r", 1)[1]


def test_terminal_redraws_are_throttled_but_the_end_is_drawn():
    stream = Terminal()
    bar = Progress(10000, "slits", stream=stream, interval=3600.0)
    for _ in range(10000):
        bar.step()
    bar.close()
    redraws = stream.getvalue().split("\r")[1:]
    assert len(redraws) == 2  # the start, and the end
    assert " 10000/10000 " in redraws[-1]
