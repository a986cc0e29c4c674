"""A plain progress bar on stderr (tqdm is not a dependency)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``label [#####.....] 12/40 3.1 s`` on stderr (or ``stream``).

    On a terminal the bar is redrawn in place (``\\r``, the rest of the line cleared), at most
    every ``interval`` seconds and always at the end; elsewhere (CI logs, files) one line is
    printed at the start and each time another tenth of the work is done, at most 11 lines.
    """

    def __init__(self, total: int, label: str, stream=None, width: int = 30, interval: float = 0.1):
        self.total, self.label, self.width, self.interval = int(total), label, width, interval
        self.stream = stream or sys.stderr
        self.count = 0
        self.start = time.monotonic()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self._last_draw = -float("inf")
        if self.total:
            self._draw()

    def step(self, n: int = 1) -> None:
        self.count += n
        self._draw()

    def _draw(self) -> None:
        fraction = min(self.count / self.total, 1.0) if self.total else 1.0
        now = time.monotonic()
        done = self.count >= self.total
        if self.tty:
            if not done and now - self._last_draw < self.interval:
                return
        else:
            decile = int(fraction * 10)
            if decile == self._last_decile and not (done and self._last_decile < 10):
                return
            self._last_decile = 10 if done else decile
        self._last_draw = now
        filled = int(round(fraction * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        text = f"{self.label} [{bar}] {self.count}/{self.total} {now - self.start:.1f} s"
        self.stream.write(f"\r{text}\x1b[K" if self.tty else text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line on a terminal (the last redraw stays visible)."""
        if self.total and self.tty:
            self.stream.write("\n")
            self.stream.flush()
