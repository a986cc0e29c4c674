"""Arguments of ``python -m dataset generate`` that could never finish are refused before any work."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import time

import pytest

import dataset
from dataset.distribution import Config
from dataset.generate import MAX_COUNT, MAX_WORKERS_PER_CORE, check_run, scan


def _cli(argv):
    log = io.StringIO()
    with contextlib.redirect_stderr(log):
        code = dataset.main(argv)
    return code, log.getvalue()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--count", "99999999999"], rf"count: expected at most {MAX_COUNT} pairs .* got 99999999999"),
        (
            ["--count", "2", "--workers", "100000"],
            r"workers: expected at most \d+ local .* got 100000",
        ),
        (["--count", "2", "--size", "1000000000x96"], r"size: 1000000000x96 per pair: .*"),
    ],
)
def test_unbounded_arguments_are_refused_up_front(tmp_path, extra, message):
    out = tmp_path / "ds"
    start = time.monotonic()
    code, log = _cli(["generate", "--out", str(out), *extra])
    assert code == 2, log
    assert __import__("re").search(message, log), log
    assert len(log.strip().splitlines()) == 1
    assert not out.exists()  # nothing pinned in dataset.json, no cluster started
    assert time.monotonic() - start < 60  # it did not spin (a correctness bound, far above the ~0 s it takes)


def test_the_worker_limit_is_per_core():
    cores = len(os.sched_getaffinity(0))
    check_run(2, MAX_WORKERS_PER_CORE * cores, Config(width=160, height=96))
    with pytest.raises(ValueError, match=rf"at most {MAX_WORKERS_PER_CORE * cores} "):
        check_run(2, MAX_WORKERS_PER_CORE * cores + 1, Config(width=160, height=96))


def test_scan_reads_the_folder_not_every_index(tmp_path):
    """A huge count over an empty or small dataset folder is scanned at once (no stat() per index)."""
    (tmp_path / "pairs" / "pair-000003").mkdir(parents=True)
    (tmp_path / "pairs" / "not-a-pair").mkdir()
    start = time.monotonic()
    assert scan(tmp_path, 0, MAX_COUNT, Config(width=160, height=96)) == {}  # the broken pair is removed
    assert not (tmp_path / "pairs" / "pair-000003").exists() and (tmp_path / "pairs" / "not-a-pair").exists()
    assert time.monotonic() - start < 60


@pytest.mark.povray
def test_dask_scratch_stays_inside_the_dataset(tmp_path, monkeypatch):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.setenv("TMPDIR", str(scratch))
    out = tmp_path / "ds"
    code, log = _cli(
        ["generate", "--count", "1", "--out", str(out), "--size", "160x96", "--no-dense", "--workers", "1"]
    )
    assert code in (0, 1), log
    assert not (scratch / "dask-scratch-space").exists(), sorted(p.name for p in scratch.iterdir())
    assert not (out / ".staging" / "dask").exists()  # removed with the cluster
