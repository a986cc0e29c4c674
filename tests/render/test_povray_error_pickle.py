"""A POV-Ray error crosses processes whole (#22): pickled and raised in a spawned worker, with the real POV-Ray."""

from __future__ import annotations

import multiprocessing
import pickle
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from render import povray, sandbox

pytestmark = pytest.mark.povray

BROKEN = "#version 3.7;\ncamera { location <0, 0, -5> look_at 0 }\nsphere { 0, 1 pigment { rgb 1 } \nbox { 0 }\n"


def _fail_in(folder: str) -> None:
    """Render :data:`BROKEN` in ``folder`` (POV-Ray stops at its parse), then remove the folder (a scratch run)."""
    work = Path(folder)
    work.mkdir(parents=True, exist_ok=True)
    (work / "broken.pov").write_text(BROKEN)
    try:
        povray.run(povray.find_povray(), work, "broken.pov", "broken.png", 16, 12, ("-A",))
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _same(a: povray.PovrayError, b: povray.PovrayError) -> None:
    assert type(b) is type(a)
    assert (str(b), b.one_line(), b.args) == (str(a), a.one_line(), a.args)
    assert vars(b) == vars(a)


def _raised(folder: Path) -> povray.PovrayError:
    with pytest.raises(povray.PovrayError) as caught:
        _fail_in(str(folder))
    return caught.value


def test_a_povray_error_survives_pickling_with_its_quoted_lines(tmp_path):
    """The error of a scratch run whose folder is gone: unpickled, it still quotes the failing line it
    read while the folder was there (it is not made again from its files), with every attribute."""
    error = _raised(tmp_path / "run")
    assert not (tmp_path / "run").exists() and error.quoted and error.messages, vars(error)
    _same(error, pickle.loads(pickle.dumps(error)))
    scene, args = error.scene, (error.returncode, error.messages, error.argv)
    limit = sandbox.SandboxLimitError("wall_seconds", "the run took over 60 s", scene, *args)
    failure = sandbox.SandboxFailure("bwrap", "bwrap: Creating new namespace failed", scene, 1, error.argv)
    for other in (limit, failure, povray.PovrayStartupError(scene, 2, [], error.argv)):
        _same(other, pickle.loads(pickle.dumps(other)))
    assert pickle.loads(pickle.dumps(limit)).limit == "wall_seconds"
    assert pickle.loads(pickle.dumps(failure)).tool == "bwrap"


def test_a_povray_error_raised_in_a_spawned_worker_reaches_the_parent(tmp_path):
    """Raised in a ``ProcessPoolExecutor`` worker (``spawn``), the parent gets the same error, not a
    pickling failure of the pool."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        future = pool.submit(_fail_in, str(tmp_path / "worker"))
        with pytest.raises(povray.PovrayError) as caught:
            future.result(timeout=120)
    error = caught.value
    _same(error, _raised(tmp_path / "worker"))  # the same run in this process: the same error
    assert "Parse Error" in str(error) and error.quoted
