"""A plain progress bar on stderr (tqdm is not a dependency)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``label [#####.....] 12/40 3.1 s``, redrawn in place on a terminal, else every 10%."""

    def __init__(self, total: int, label: str, stream=None, width: int = 30):
        self.total, self.label, self.width = int(total), label, width
        self.stream = stream or sys.stderr
        self.count = 0
        self.start = time.monotonic()
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self._last_decile = -1
        if self.total:
            self._draw()

    def step(self, n: int = 1) -> None:
        self.count += n
        self._draw()

    def _draw(self) -> None:
        fraction = self.count / self.total if self.total else 1.0
        decile = int(fraction * 10)
        if not self.tty and decile == self._last_decile and self.count < self.total:
            return
        self._last_decile = decile
        filled = int(round(fraction * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        text = f"{self.label} [{bar}] {self.count}/{self.total} {time.monotonic() - self.start:.1f} s"
        self.stream.write(("\r" + text) if self.tty else text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.total and self.tty:
            self.stream.write("\n")
            self.stream.flush()
