"""``python -m dataset generate``: draw, render and validate N pairs on a Dask cluster.

:func:`main` mirrors the command line. The client (this process) owns the dataset folder's
bookkeeping: the lock, ``dataset.json``, the scan of finished pairs, the manifest and the
card; the workers run :func:`dataset.pair.make_pair`, one task per missing pair, each
writing its own pair folder. Default cluster: a ``distributed.LocalCluster`` with one
worker process per core, one thread each (every POV-Ray run single-threaded, ``+WT1``);
``--scheduler tcp://host:8786`` uses an existing cluster whose workers see ``DIR`` at the
same path (shared filesystem). Exit codes: 0 every pair finished (passed or failed
validation; failed ones are in ``DIR/failed/``), 1 some pairs could not be made (errors
listed; rerun to retry them), 2 bad input, no POV-Ray on a worker, or the folder is busy,
128 + signal when interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import importlib.util
import json
import logging
import os
import re
import shutil
import signal
import socket
import sys
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from distributed import Client, WorkerPlugin

import core.logs
import render
import scenes.room
from core import files, machine
from core.cli import EXIT_ENVIRONMENT, full_disk, signal_of, sigterm_interrupts
from core.files import describe
from render.argtypes import whole_number
from scenes import limits

from . import card, manifest
from .distribution import CLASSES, DEFAULT_CLASSES, Config, pair_name
from .pair import FAILED, PASSED, STAGING, make_pair, pair_folders, verify_pair

logger = logging.getLogger(__package__)

FORMAT = "pushbroom-dataset"
VERSION = 1
#: What a ``dataset.json`` written before a config field existed meant by it.
OLDER_DEFAULTS = {"surfaces": "patterns"}
#: Dask retries a task that raised this many times (worker loss is counted separately,
#: by the scheduler's ``distributed.scheduler.allowed-failures``, which a local cluster raises to
#: :data:`ALLOWED_FAILURES`).
RETRIES = 2
ALLOWED_FAILURES = 6
#: The manifest is rewritten at most this often during a run (seconds), and at the end.
MANIFEST_INTERVAL = 30.0


class DatasetError(ValueError):
    """Bad input or a busy / foreign dataset folder: the message names the file or option."""


class PovrayCheck(WorkerPlugin):
    """Worker plugin: at worker start, find POV-Ray and run it once (``povray --version``).

    A worker without POV-Ray fails its set-up with a message naming the worker and host;
    ``Client.register_plugin`` raises it in the client.
    """

    name = "pushbroom-povray-check"

    def setup(self, worker) -> None:

        try:
            executable = render.find_povray()
            version = render.povray_version(executable)
        except Exception as error:  # PovrayMissingError, or a POV-Ray that does not run
            raise RuntimeError(
                f"worker {worker.address} on host {socket.gethostname()}: POV-Ray is not usable: {error}"
            ) from None
        worker.pushbroom_povray = (executable, version)


class QuietInterrupt(WorkerPlugin):
    """Worker plugin of the local cluster only: Ctrl-C ends the worker process at once and in silence.

    A terminal's Ctrl-C reaches the whole process group, the local cluster's worker processes
    too; each would print a traceback of its ``KeyboardInterrupt`` beside this command's one
    line. The command closes the cluster itself. (A worker of the user's own cluster keeps its
    own handling of its own terminal's Ctrl-C.)
    """

    name = "pushbroom-quiet-interrupt"

    def setup(self, worker) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, _exit_quietly)


def _exit_quietly(signum, frame) -> None:  # pragma: no cover - runs in a worker process
    os._exit(128 + signum)


def _check_povray(dask_worker=None) -> str:

    executable = render.find_povray()
    return f"{socket.gethostname()}: {executable} ({render.povray_version(executable).splitlines()[0]})"


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels (e.g. 320x192), got {text!r}") from None
    if w < 32 or h < 32:
        raise argparse.ArgumentTypeError(f"expected a size of at least 32x32 pixels, got {text!r}")
    return w, h


def parse_classes(text: str) -> tuple[str, ...]:
    names = tuple(name for name in text.replace(",", " ").split() if name)
    unknown = [name for name in names if name not in CLASSES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown motion class {', '.join(unknown) or repr(text)}; expected some of {', '.join(CLASSES)}"
        )
    return names


def _whole(least: int):

    return whole_number(least)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m dataset", description=("Datasets of validated pushbroom stereo pairs (docs/dataset.md).")
    )
    commands = parser.add_subparsers(dest="command", required=True)
    gen = commands.add_parser(
        "generate",
        help="draw, render and validate pairs into a dataset folder",
        description=(
            "Draw COUNT scenarios from the distribution of docs/dataset.md, render and validate each pair "
            "into DIR/pairs/ (or DIR/failed/ when a check fails), write DIR/manifest.jsonl and DIR/README.md. "
            "A rerun skips finished pairs whose checksums verify."
        ),
    )
    gen.add_argument("--count", type=_whole(1), required=True, help="number of pairs (indices 0 .. COUNT-1)")
    gen.add_argument("--out", required=True, help="dataset folder (shared by every worker)")
    gen.add_argument("--seed", type=_whole(0), default=0, help="dataset seed, default: %(default)s")
    gen.add_argument(
        "--classes",
        type=parse_classes,
        default=DEFAULT_CLASSES,
        help=f"motion classes, comma-separated, of {','.join(CLASSES)}; default: {','.join(DEFAULT_CLASSES)}",
    )
    gen.add_argument(
        "--size",
        type=parse_size,
        default=(Config.width, Config.height),
        help=f"panorama WIDTHxHEIGHT, default: {Config.width}x{Config.height}",
    )
    gen.add_argument(
        "--supersample",
        type=_whole(2),
        default=Config.supersample,
        help="antialiasing sub-pixels per pixel side, default: %(default)s",
    )
    gen.add_argument("--no-antialias", action="store_true", help="one ray per pixel")
    gen.add_argument(
        "--no-dense",
        action="store_true",
        help="no dense per-pixel ground truth or dense checks (render and validate are much faster)",
    )
    gen.add_argument(
        "--surfaces",
        choices=scenes.room.SURFACES,
        default=Config.surfaces,
        help="the room's floor, ceiling and walls: Fig. 4's patterns, or multiscale texture for stereo "
        "(docs/scenes.md), default: %(default)s",
    )
    gen.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler (tcp://host:8786); default: a local cluster",
    )
    gen.add_argument(
        "--workers", type=_whole(1), default=None, help="local cluster: worker processes, default: one per core"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """``python -m dataset ...``; returns the exit code (see the module docstring)."""
    import dask  # Dask loads only for a dataset run

    core.logs.setup()
    args = build_parser().parse_args(argv)
    # No --scheduler: Dask's own configuration may name one (DASK_SCHEDULER_ADDRESS, or
    # `scheduler-address:` in ~/.config/dask/*.yaml), else a local cluster.
    scheduler = args.scheduler or dask.config.get("scheduler-address", None)
    try:
        config = Config(
            width=args.size[0],
            height=args.size[1],
            classes=tuple(args.classes),
            antialias=not args.no_antialias,
            supersample=args.supersample,
            dense=not args.no_dense,
            surfaces=args.surfaces,
        )
        with sigterm_interrupts():
            result = generate(
                args.count, args.out, seed=args.seed, config=config, scheduler=scheduler, workers=args.workers
            )
    except (DatasetError, ValueError, OSError) as error:
        disk = full_disk(error, (args.out,))
        if disk is not None:
            logger.error(f"error: {disk}")
            return EXIT_ENVIRONMENT
        if isinstance(error, OSError):  # a folder that cannot be written, ...
            logger.error(f"error: {describe(error)}")
            return EXIT_ENVIRONMENT
        logger.error(f"error: {error}")
        return 2
    except KeyboardInterrupt as interrupt:  # Ctrl-C, or SIGTERM
        logger.error(
            "interrupted: finished pairs are kept (the manifest lists them); run the same command again "
            "to make the rest"
        )
        return 128 + int(signal_of(interrupt))
    return 1 if result["errors"] else 0


@contextlib.contextmanager
def _locked(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    path = out / ".lock"
    handle = open(path, "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise DatasetError(f"{path}: another `python -m dataset generate` is writing {out}; wait for it") from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"{socket.gethostname()} {os.getpid()}\n")
        handle.flush()
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()


def _dataset_file(out: Path, seed: int, config: Config) -> dict:
    path = out / "dataset.json"
    wanted = {"format": FORMAT, "version": VERSION, "seed": int(seed), "config": config.to_json()}
    if path.is_file() and not _holds_pairs(out):  # a run that made no pair (it stopped, or failed to start)
        logger.info(f"dataset: {out} holds no pair yet: its options are this run's ({path})")
    elif path.is_file():
        try:
            found = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise DatasetError(f"{path}: cannot be read ({error}); remove it or use another --out") from None
        for key in ("format", "version", "seed"):
            if found.get(key) != wanted[key]:
                raise DatasetError(
                    f"{path}: {key}: this folder holds a dataset with {key} {found.get(key)!r}, "
                    f"this run asks {wanted[key]!r}; use another --out"
                )
        theirs = found.get("config") if isinstance(found.get("config"), dict) else {}
        for key, value in wanted["config"].items():
            if theirs.get(key, OLDER_DEFAULTS.get(key)) != value:
                raise DatasetError(
                    f"{path}: config.{key}: this folder holds a dataset with {key} {theirs.get(key)!r}, "
                    f"this run asks {value!r}; use another --out"
                )
        return found
    files.write_json(path, wanted)
    return wanted


def _holds_pairs(out: Path) -> bool:
    """Whether ``out`` holds a finished pair, passed or failed (a pair in flight in the scratch folder is none)."""
    return any(folder.is_dir() and any(folder.iterdir()) for folder in (out / PASSED, out / FAILED))


def _clean_staging(out: Path, quiet: bool = False) -> None:
    staging = out / STAGING
    if staging.is_dir():
        leftovers = list(staging.iterdir())
        for entry in leftovers:
            shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink(missing_ok=True)
        if leftovers and not quiet:
            logger.info(
                f"dataset: removed {len(leftovers)} scratch folder(s) of pairs in flight when a run stopped ({staging})"
            )


#: A pair's folder name (``dataset.distribution.pair_name``), its index in group 1.
_PAIR_NAME = re.compile(r"pair-(\d{6})")


def scan(out: Path, seed: int, count: int, config: Config, threads: int = 8) -> dict[int, dict]:
    """Finished, verified pairs ``{index: record}`` among ``0 .. count-1``; broken folders removed.

    The checksums are computed by ``threads`` threads (hashlib releases the GIL), since a
    rerun of a large dataset reads every finished file once.
    """

    # The folders on disk, not one stat() per index: a large --count costs nothing here.
    on_disk = set()
    for kind in (PASSED, FAILED):
        if (out / kind).is_dir():
            on_disk |= {m[1] for e in os.scandir(out / kind) if (m := _PAIR_NAME.fullmatch(e.name))}
    indices = sorted(i for i in map(int, on_disk) if i < count)
    folders = [(index, folder) for index in indices for folder in pair_folders(out, index) if folder.exists()]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        checked = list(pool.map(lambda item: verify_pair(item[1], seed, item[0], config), folders))
    finished = {}
    for (index, folder), (record, why) in zip(folders, checked, strict=True):
        if record is not None and index not in finished:
            finished[index] = record
            continue
        logger.info(f"dataset: {folder}: {why or 'a second copy'}; removing it, the pair is made again")
        trash = out / STAGING / f"broken.{folder.name}.{uuid.uuid4().hex[:8]}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        os.rename(folder, trash)
        shutil.rmtree(trash, ignore_errors=True)
    return finished


class _Progress:
    """``dataset: 12/100 done (11 passed, 1 failed), 2 in flight, 95 pairs/h, 55 min left``.

    A progress line on stderr (redrawn in place on a terminal), like ``render.progress``: not a
    log record.
    """

    def __init__(self, total: int, stream=None):
        self.total, self.stream = total, stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self.made = 0

    def line(self, counts: dict, in_flight: int) -> str:
        done = counts["passed"] + counts["failed"]
        elapsed = time.monotonic() - self.start
        rate = self.made / elapsed * 3600 if elapsed > 0 and self.made else 0.0
        left = self.total - done - counts["errors"]
        eta = f"{_duration(left / rate * 3600)} left" if rate > 0 else "time left: not known yet"
        errors = f", {counts['errors']} errors" if counts["errors"] else ""
        return (
            f"dataset: {done}/{self.total} done ({counts['passed']} passed, {counts['failed']} failed{errors}), "
            f"{in_flight} in flight, {rate:.0f} pairs/h, {eta}"
        )

    def show(self, counts: dict, in_flight: int, event: str | None = None) -> None:
        text = self.line(counts, in_flight)
        if self.tty:
            if event:
                self.stream.write(f"\r\x1b[K{event}\n")
            self.stream.write(f"\r{text}\x1b[K")
        elif event:
            self.stream.write(f"{event}; {text}\n")
        self.stream.flush()

    def close(self, counts: dict) -> None:
        if self.tty:
            self.stream.write("\n")
        self.stream.write(self.line(counts, 0) + f"; {_duration(time.monotonic() - self.start)} in all\n")
        self.stream.flush()


def _duration(seconds: float) -> str:
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _local_cluster(workers: int | None, scratch: Path):
    import dask  # Dask loads only for a dataset run
    from distributed import LocalCluster  # Dask's scheduler loads only for a dataset run

    n = workers or machine.usable_cores()
    dashboard = importlib.util.find_spec("bokeh") is not None
    settings = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES, "temporary-directory": str(scratch)}
    with dask.config.set(settings):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0" if dashboard else None,
            silence_logs=logging.CRITICAL,
            local_directory=str(scratch),  # Dask's scratch inside the dataset, not $TMPDIR
        )
    return cluster


def _scheduler_has_bokeh() -> bool:
    return importlib.util.find_spec("bokeh") is not None


def _dashboard(client) -> str | None:
    """The dashboard link when the scheduler serves one (it needs bokeh), else None."""
    try:
        serving = client.run_on_scheduler(_scheduler_has_bokeh)
    except Exception:  # an old or locked-down scheduler: no link, no harm
        return None
    return client.dashboard_link if serving else None


#: At most this many pairs: their folder names have six digits (``pair-000042``).
MAX_COUNT = 999_999
#: At most this many local worker processes per core of the machine.
MAX_WORKERS_PER_CORE = 8


def check_run(count: int, workers: int | None, config: Config) -> None:
    """Refuse, before any work, a run that could never finish: a ``ValueError`` naming the field and its limit.

    ``count`` at most :data:`MAX_COUNT`; ``workers`` at most :data:`MAX_WORKERS_PER_CORE`
    per core; each pair's render and validation within the size limits of one scenario
    (``scenes.limits``, docs/scenes.md "Size limits"), as the scenario loader would refuse
    every pair later.
    """

    if count > MAX_COUNT:
        raise ValueError(f"count: expected at most {MAX_COUNT} pairs (pair names have six digits), got {count}")
    cores = machine.usable_cores()
    if workers is not None and workers > MAX_WORKERS_PER_CORE * cores:
        raise ValueError(
            f"workers: expected at most {MAX_WORKERS_PER_CORE * cores} local worker processes "
            f"({MAX_WORKERS_PER_CORE} per core, {cores} cores here), got {workers}"
        )
    supersample = config.supersample if config.antialias else 1
    found = limits.estimate(config.width, (config.height, config.height), supersample, "single-pass")
    problem = limits.over_limit(found, *limits.limits())
    if problem:
        raise ValueError(f"size: {config.width}x{config.height} per pair: {problem}")


def generate(
    count: int,
    out: str | Path,
    *,
    seed: int = 0,
    config: Config = Config(),
    scheduler: str | None = None,
    workers: int | None = None,
    client: Client | None = None,
) -> dict:
    """Make pairs ``0 .. count-1`` of ``seed`` in ``out``; returns ``{"records", "errors", "skipped", "made"}``.

    ``client``: an existing ``distributed.Client`` to use instead of ``scheduler`` / a new
    local cluster (tests pass one to kill its workers). Writes ``out/manifest.jsonl`` and
    ``out/README.md`` at the end (and the manifest every :data:`MANIFEST_INTERVAL` seconds).
    """
    out = Path(out)
    check_run(count, workers, config)
    files.writable_folder(out)  # a file where it goes, or no write: the file system's error, exit 3, as render's
    with _locked(out):
        _dataset_file(out, seed, config)
        _clean_staging(out)
        finished = scan(out, seed, count, config)
        todo = [index for index in range(count) if index not in finished]
        counts = {
            "passed": sum(r["status"] == "passed" for r in finished.values()),
            "failed": sum(r["status"] == "failed" for r in finished.values()),
            "errors": 0,
        }
        logger.info(
            f"dataset: {out}: {count} pair{'' if count == 1 else 's'} of seed {seed} "
            f"at {config.width}x{config.height}; "
            f"{len(finished)} already finished (checksums verified), {len(todo)} to make"
        )
        errors: dict[int, str] = {}
        if todo:
            try:
                _run(todo, out, seed, config, scheduler, workers, client, finished, counts, errors, count)
            except KeyboardInterrupt:
                manifest.write(out, seed, config)  # what finished stays listed
                raise
        records = manifest.write(out, seed, config)
        card.write(out, seed, config, records, errors)
        _clean_staging(out, quiet=True)
        with contextlib.suppress(OSError):  # the scratch folder itself too, once empty (docs/dataset.md)
            (out / STAGING).rmdir()
        logger.info(
            f"dataset: wrote {out / manifest.MANIFEST} ({len(records)} pair{'' if len(records) == 1 else 's'}) "
            f"and {out / 'README.md'}"
        )
        if errors:
            logger.warning(f"dataset: {len(errors)} pair(s) could not be made (run again to retry):")
            for index, why in sorted(errors.items()):
                logger.warning(f"  {pair_name(index)}: {why}")
    return {"records": records, "errors": errors, "skipped": count - len(todo), "made": len(todo) - len(errors)}


def _run(todo, out, seed, config, scheduler, workers, client, finished, counts, errors, count):
    from distributed import as_completed  # Dask's scheduler loads only for a dataset run

    with contextlib.ExitStack() as stack:
        if client is None:
            if scheduler:
                try:
                    client = stack.enter_context(Client(scheduler, timeout="30s"))
                except (OSError, TimeoutError, ValueError) as error:  # ValueError: not an address at all
                    raise DatasetError(f"--scheduler {scheduler}: cannot connect ({error})") from None
            else:
                scratch = out / STAGING / "dask"
                stack.callback(shutil.rmtree, scratch, ignore_errors=True)
                cluster = stack.enter_context(_local_cluster(workers, scratch))
                client = stack.enter_context(Client(cluster))
                client.register_plugin(QuietInterrupt())
        try:
            client.register_plugin(PovrayCheck())
        except Exception as error:
            raise DatasetError(str(error)) from None
        n_workers = len(client.scheduler_info().get("workers", {}))
        link = _dashboard(client)
        logger.info(
            f"dataset: {n_workers} worker(s) at {client.scheduler.address}; "
            + (f"dashboard {link}" if link else "no dashboard (the scheduler has no bokeh)")
            + ("; waiting for workers to connect" if not n_workers else "")
        )
        futures = {
            client.submit(
                make_pair,
                seed,
                index,
                config,
                str(out.resolve()),
                key=f"{pair_name(index)}-s{seed}",
                retries=RETRIES,
                pure=False,
            ): index
            for index in todo
        }
        progress = _Progress(count)
        pending = as_completed(list(futures))
        last_manifest = time.monotonic()
        try:
            while not pending.is_empty():
                batch = pending.next_batch(block=False) if pending.has_ready() else []
                for future in batch:
                    index = futures[future]
                    if future.status == "finished":
                        record = future.result()
                        finished[index] = record
                        counts[record["status"]] += 1
                        progress.made += 1
                        checks = record["validation"]["failed_checks"]
                        event = f"{record['name']} ({record['motion_class']}): {record['status']}" + (
                            f" ({', '.join(checks)}) -> {record['folder']}" if checks else ""
                        )
                    else:
                        error = future.exception()
                        errors[index] = f"{type(error).__name__}: {error}".splitlines()[0]
                        counts["errors"] += 1
                        event = f"{pair_name(index)}: ERROR {errors[index]}"
                    future.release()
                    progress.show(counts, _in_flight(client), event)
                if not batch:
                    progress.show(counts, _in_flight(client))
                    time.sleep(0.5)
                if time.monotonic() - last_manifest > MANIFEST_INTERVAL:
                    manifest.write(out, seed, config)
                    last_manifest = time.monotonic()
        except BaseException:
            client.cancel(list(futures))
            raise
        finally:
            progress.close(counts)


def _in_flight(client) -> int:
    """Pairs running on workers: tasks assigned to a worker, at most its threads each."""
    try:
        threads = {address: w["nthreads"] for address, w in client.scheduler_info()["workers"].items()}
        return sum(min(len(keys), threads.get(address, len(keys))) for address, keys in client.processing().items())
    except Exception:  # a scheduler going away at the end of a run
        return 0
