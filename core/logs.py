"""One way to log: one logger per package, every message on stderr.

Each module logs through its package's logger, named by the package::

    import logging
    logger = logging.getLogger(__package__)   # "render", "validate", "scenes", ...

and each command line (``python -m render``, ``python -m validate``, ...) calls
:func:`setup` once at the start of its ``main(argv) -> int``. Library calls (tests,
notebooks) get no handler from this project: Python prints warnings and errors by its "last
resort", and ``logging.basicConfig`` or pytest's ``caplog`` see every message.

Messages are plain text (the message only: the stage names itself in it, as in
``validate: fig4a: pass``). Progress bars (``render.progress``) are not log records: they
draw on the terminal, stderr, and print a line per tenth elsewhere.

>>> import io, logging
>>> setup()
>>> [type(h).__name__ for h in logging.getLogger("render").handlers]
['StderrHandler']
>>> setup()  # again: still one handler
>>> len(logging.getLogger("render").handlers)
1
>>> reset()  # and gone (tests)
>>> logging.getLogger("render").handlers
[]

A worker that makes many pairs keeps each pair's messages with the pair (:func:`capture`):

>>> with capture() as text:
...     logging.getLogger("render").info("render: tiny/cam1: rendered")
>>> text.getvalue()
'render: tiny/cam1: rendered\\n'
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys
import threading

#: The project's packages; each has one logger of its name.
PACKAGES = ("core", "scenes", "render", "validate", "dataset", "stereo", "export", "benchmarks")


class StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a record is emitted.

    A handler made once keeps writing where the process's stderr is now (pytest's ``capsys``
    and ``contextlib.redirect_stderr`` swap ``sys.stderr``), like Python's own last resort.
    """

    def __init__(self, level: int = logging.NOTSET):
        super().__init__(sys.stderr)
        self.setLevel(level)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value) -> None:  # StreamHandler.__init__ sets it; the property ignores it
        pass


def setup(level: int = logging.INFO) -> None:
    """Send the project's messages at ``level`` and above to stderr, as plain text.

    Idempotent: a second call replaces the handler it added, it does not add another.
    """
    for name in PACKAGES:
        logger = logging.getLogger(name)
        for handler in [h for h in logger.handlers if isinstance(h, StderrHandler)]:
            logger.removeHandler(handler)
        handler = StderrHandler()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
        logger.setLevel(level)


def reset() -> None:
    """Undo :func:`setup`: remove its handlers, give the loggers back their default level."""
    for name in PACKAGES:
        logger = logging.getLogger(name)
        for handler in [h for h in logger.handlers if isinstance(h, StderrHandler)]:
            logger.removeHandler(handler)
        logger.setLevel(logging.NOTSET)


_capturing = 0
_capture_lock = threading.Lock()
_saved_levels: dict[str, int] = {}


@contextlib.contextmanager
def capture(text: io.StringIO | None = None, level: int = logging.INFO):
    """Collect the project's messages of this thread at ``level`` and above in ``text``.

    ``text``: where to write (a new ``StringIO`` when None); the context yields it.

    For work that keeps its own log (a dataset pair keeps its render messages for its error
    record). Only records logged by the calling thread are collected, so concurrent pairs in
    one worker process do not mix. While any capture is active, the packages' loggers pass
    ``level``; their levels are restored when the last capture ends.
    """
    text = io.StringIO() if text is None else text
    handler = logging.StreamHandler(text)
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(message)s"))
    caller = threading.get_ident()
    handler.addFilter(lambda record: record.thread == caller)
    global _capturing
    with _capture_lock:
        if _capturing == 0:
            for name in PACKAGES:
                logger = logging.getLogger(name)
                _saved_levels[name] = logger.level
                if logger.getEffectiveLevel() > level:
                    logger.setLevel(level)
        _capturing += 1
        for name in PACKAGES:
            logging.getLogger(name).addHandler(handler)
    try:
        yield text
    finally:
        with _capture_lock:
            for name in PACKAGES:
                logging.getLogger(name).removeHandler(handler)
            _capturing -= 1
            if _capturing == 0:
                for name, saved in _saved_levels.items():
                    logging.getLogger(name).setLevel(saved)
                _saved_levels.clear()
