"""``python -m dataset generate`` end to end: real POV-Ray renders on a local 2-worker Dask cluster.

One 6-pair dataset at 160 x 96 with dense ground truth (one pair per motion class) is generated
once for the module and checked: manifest against the folder, loader, card, rerun. The worker-kill test makes
its own dataset while a worker process is killed mid-run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import core.logs
import dataset
import render
from dataset import manifest
from dataset.distribution import DEFAULT_CLASSES, Config
from dataset.pair import DENSE_FILES, FILES, make_pair, sha256_file, verify_pair
from pushbroom import PushbroomCamera

pytestmark = [pytest.mark.povray, pytest.mark.slow]

#: The module's dataset has the dense ground truth and its checks, at 160 x 96 (a quarter of the
#: default 320 x 192's pixels): check 3's threshold follows each pair's own precision since
#: issue 21 (docs/validate.md), so the fixed 0.06 px that failed right cameras at this size
#: (0.074 px) no longer applies; the 6 pairs of seed 11 pass every check here (2026-12-21:
#: dense photometric 0.040-0.074 px against thresholds of 0.112-0.299 px; docs/bench.md, CI
#: time, fifth round).
WIDTH, HEIGHT = 160, 96
SIZE = ["--size", f"{WIDTH}x{HEIGHT}"]
SMALL = Config(width=WIDTH, height=HEIGHT)
#: Tests of the machinery (kill, interrupt, cluster, routing) skip the dense pass, which is
#: most of a pair's render time; the module's dataset has it.
FAST = ["--size", "160x96", "--no-dense"]
SMALL_FAST = Config(width=160, height=96, dense=False)


def _cli(argv: list[str], log: io.StringIO) -> int:
    """``python -m dataset`` in this process; its messages (stderr, ``core.logs``) go to ``log``."""
    with contextlib.redirect_stderr(log):
        return dataset.main(argv)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A 6-pair dataset made through the command line on 2 local workers, and its log."""
    out = tmp_path_factory.mktemp("dataset") / "ds"
    log = io.StringIO()
    code = _cli(["generate", "--count", "6", "--out", str(out), "--seed", "11", *SIZE, "--workers", "2"], log)
    return out, code, log.getvalue()


def test_generate_makes_every_pair_and_a_manifest_matching_the_folder(made):
    out, code, log = made
    assert code == 0, log
    assert "2 worker(s)" in log and "6/6 done" in log and "pairs/h" in log
    assert "; dashboard http://" in log, log  # bokeh is a dependency: the local cluster serves its dashboard
    assert not (out / ".staging").exists()  # the scratch of the pairs in flight, removed at the end
    records = manifest.read(out)
    assert [r["index"] for r in records] == list(range(6))
    assert sorted(r["motion_class"] for r in records) == sorted(DEFAULT_CLASSES)
    folders = sorted(p.name for sub in ("pairs", "failed") if (out / sub).is_dir() for p in (out / sub).iterdir())
    assert folders == [f"pair-{i:06d}" for i in range(6)]
    for record in records:
        folder = out / record["folder"]
        assert record["folder"].startswith("pairs/" if record["status"] == "passed" else "failed/")
        assert set(FILES) | set(DENSE_FILES) <= set(record["files"])
        assert record["histograms"]["depth_m"]["source"] == "dense"
        assert 0 < record["dense"]["visible_fraction_1_to_2"] <= 1
        assert sorted(p.name for p in folder.iterdir()) == sorted([*record["files"], "pair.json"])
        for name, entry in record["files"].items():
            assert sha256_file(folder / name) == entry["sha256"]
        assert json.loads((folder / "pair.json").read_text()) == record
        assert record["size"] == {"width": WIDTH, "heights": [HEIGHT, HEIGHT]}
        assert 0 < record["depth_m"]["min"] <= record["depth_m"]["max"]
        assert len(record["correspondences"]) == record["features"]
        depth, du = record["histograms"]["depth_m"], record["histograms"]["du_px"]  # every pixel, both cameras
        assert sum(depth["counts"]) + depth["below"] + depth["above"] == round(
            sum(record["dense"]["hit_fraction"]) * WIDTH * HEIGHT
        )
        assert sum(du["counts"]) + du["below"] + du["above"] == round(
            record["dense"]["visible_fraction_1_to_2"] * WIDTH * HEIGHT
        )
        assert record["validation"]["passed"] == (record["status"] == "passed")
        assert (record["validation"]["failed_checks"] == []) == (record["status"] == "passed")
    # the drawn pairs pass their checks (the distribution is meant to give valid pairs)
    assert all(r["status"] == "passed" for r in records), [r["validation"]["failed_checks"] for r in records]
    assert not (out / ".staging").exists()


def test_the_scenario_in_the_pair_folder_reproduces_the_pair(made, tmp_path):
    out, _, _ = made
    record = manifest.read(out)[3]
    scenario = out / record["folder"] / "scenario.toml"
    sidecars = render.render_scenario(scenario, tmp_path, jobs=1, dense=False)
    for camera in ("cam1", "cam2"):
        again, _ = render.read_image(sidecars.camera(camera).image)
        original, _ = render.read_image(out / record["folder"] / f"{camera}.png")
        assert np.array_equal(again, original)


def test_load_gives_arrays_and_pushbroom_cameras(made):
    out, _, _ = made
    pairs = list(dataset.load(out, verify=True))
    assert [p.index for p in pairs] == list(range(6))
    for pair in pairs:
        assert [image.shape for image in pair.images] == [(HEIGHT, WIDTH, 3)] * 2
        assert all(image.dtype == np.float32 and 0 <= image.min() and image.max() <= 1 for image in pair.images)
        cam1, cam2 = pair.cameras
        assert isinstance(cam1, PushbroomCamera) and isinstance(cam2, PushbroomCamera)
        assert cam1.width == WIDTH and cam2.height == HEIGHT
        # the cameras project each feature where the record's correspondences say
        positions = {f.id: f.position for f in pair.sidecars[0].features}
        for c in pair.record["correspondences"]:
            for camera, u, v in ((cam1, c["u1"], c["v1"]), (cam2, c["u2"], c["v2"])):
                obs = camera.project(np.asarray(positions[c["id"]])[None])
                assert np.min(np.hypot(obs.u[obs.visible] - u, obs.v[obs.visible] - v)) < 1e-6
        truths, (forward, backward) = pair.dense(), pair.dense_correspondence()
        assert [t.z_k.shape for t in truths] == [(HEIGHT, WIDTH)] * 2
        assert forward.u.shape == backward.u.shape == (HEIGHT, WIDTH)
        # a pixel's dense correspondence lands where cam2 projects the point it hits
        rows, cols = np.nonzero(forward.status == 1)
        r, c = rows[len(rows) // 2], cols[len(cols) // 2]
        obs = cam2.project(truths[0].point[r, c][None])
        assert np.min(np.hypot(obs.u - forward.u[r, c], obs.v - forward.v[r, c])) < 1e-6
    assert list(dataset.load(out, status="failed")) == []


def test_the_card_has_counts_histograms_and_the_loading_example(made):
    out, _, _ = made
    card = (out / "README.md").read_text()
    for name in DEFAULT_CLASSES:  # the classes the dataset has (crossed_slits is opt-in)
        assert f"| `{name}` |" in card
    assert f"6 pairs at {WIDTH} x {HEIGHT} pixels: 6 passed" in card
    assert "dataset.load(" in card
    import cv2

    for picture in ("depth", "offset_u", "offset_v"):
        assert f"card/{picture}.png" in card
        image = cv2.imread(str(out / "card" / f"{picture}.png"))
        assert image is not None and image.shape[2] == 3
        assert (image != 255).any()  # something is drawn


def test_a_rerun_redoes_nothing_and_remakes_a_damaged_pair(made):
    out, _, _ = made
    before = {p: p.stat().st_mtime_ns for p in (out / "pairs").rglob("*")}
    log = io.StringIO()
    assert _cli(["generate", "--count", "6", "--out", str(out), "--seed", "11", *SIZE], log) == 0
    assert "6 already finished (checksums verified), 0 to make" in log.getvalue()
    assert {p: p.stat().st_mtime_ns for p in (out / "pairs").rglob("*")} == before
    # a damaged image fails its checksum: that pair alone is made again, identically
    record = manifest.read(out)[1]
    image = out / record["folder"] / "cam2.png"
    original = image.read_bytes()
    image.write_bytes(original[:-10])
    log = io.StringIO()
    assert _cli(["generate", "--count", "6", "--out", str(out), "--seed", "11", *SIZE, "--workers", "1"], log) == 0
    assert "sha256 differs" in log.getvalue() or "size" in log.getvalue()
    assert "5 already finished (checksums verified), 1 to make" in log.getvalue()
    assert image.read_bytes() == original
    assert verify_pair(out / record["folder"], 11, 1, SMALL)[0] is not None


def test_another_config_in_the_same_folder_is_refused(made):
    out, _, _ = made
    log = io.StringIO()
    code = _cli(["generate", "--count", "6", "--out", str(out), "--seed", "11", "--size", f"200x{HEIGHT}"], log)
    assert code == 2
    assert (
        f"dataset.json: config.width: this folder holds a dataset with width {WIDTH}, this run asks 200"
        in log.getvalue()
    )


def test_a_pair_that_fails_validation_is_kept_apart_with_its_failing_checks(tmp_path):
    import validate

    strict = dataclasses.replace(validate.THRESHOLDS, detection_px=1e-6)  # no real detection is this good
    record = make_pair(4, 0, SMALL_FAST, tmp_path, limits=strict)
    assert record["status"] == "failed" and record["folder"] == "failed/pair-000000"
    assert "detection" in record["validation"]["failed_checks"]
    assert not (tmp_path / "pairs").exists()
    manifest.write(tmp_path, 4, SMALL_FAST)
    dataset.card.write(tmp_path, 4, SMALL_FAST, manifest.read(tmp_path), {})
    assert "- `failed/pair-000000` (6dof): detection" in (tmp_path / "README.md").read_text()
    assert [p.name for p in dataset.load(tmp_path, status="failed")] == ["pair-000000"]
    assert list(dataset.load(tmp_path)) == []
    # the same task run again returns the pair in place instead of making a second copy
    assert make_pair(4, 0, SMALL_FAST, tmp_path, limits=strict) == record


def test_a_killed_worker_loses_nothing(tmp_path):
    """Kill a worker process mid-run: Dask reruns its pair elsewhere; the dataset completes."""
    import dask
    from distributed import Client, LocalCluster

    out = tmp_path / "ds"
    with dask.config.set({"distributed.scheduler.allowed-failures": 6}):
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
        )
    with cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        killed = {}

        def kill_one_mid_run():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                scratch = out / ".staging"
                if scratch.is_dir() and any(scratch.glob("pair-*/pair-*/cam1.json")):  # a pair half rendered
                    address, keys = next((a, k) for a, k in client.processing().items() if k)
                    killed["pid"], killed["keys"] = pids[address], list(keys)
                    os.kill(pids[address], signal.SIGKILL)
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_one_mid_run)
        killer.start()
        with core.logs.capture() as log:  # a library call: its messages, collected
            result = dataset.generate(3, out, seed=2, config=SMALL_FAST, client=client)
        killer.join()
    assert killed, "no pair was in flight to kill"
    assert result["errors"] == {}, log.getvalue()
    records = manifest.read(out)
    assert [r["index"] for r in records] == [0, 1, 2]
    assert all(r["status"] == "passed" for r in records)
    assert killed["pid"] not in {r["worker"]["pid"] for r in records}  # its pairs were made by other processes
    for record in records:
        assert verify_pair(out / record["folder"], 2, record["index"], SMALL_FAST)[0] is not None
    assert not (out / ".staging").exists()  # the killed task's scratch is gone, and the folder with it
    names = sorted(p.name for sub in ("pairs", "failed") if (out / sub).is_dir() for p in (out / sub).iterdir())
    assert names == [f"pair-{i:06d}" for i in range(3)]  # nothing duplicated


def test_bad_arguments_exit_2_and_an_out_that_is_a_file_3_with_a_message(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        dataset.main(["generate", "--count", "2", "--out", str(tmp_path), "--classes", "7dof"])
    assert exit_info.value.code == 2
    assert "unknown motion class 7dof" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        dataset.main(["generate", "--count", "2", "--out", str(tmp_path), "--size", "160"])
    assert "expected WIDTHxHEIGHT" in capsys.readouterr().err
    file = tmp_path / "a-file"
    file.write_text("")
    log = io.StringIO()
    assert _cli(["generate", "--count", "1", "--out", str(tmp_path / "ds"), "--scheduler", "bogus"], log) == 2
    assert "--scheduler bogus: cannot connect (missing port number" in log.getvalue()
    log = io.StringIO()
    assert _cli(["generate", "--count", "1", "--out", str(file)], log) == 3  # the file system, as render and validate
    assert f"{file}: is a file, not a folder; remove it, or choose another --out" in log.getvalue()


def test_a_worker_without_povray_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("POVRAY", "no-such-povray-executable")  # the worker processes inherit it
    log = io.StringIO()
    code = _cli(["generate", "--count", "1", "--out", str(tmp_path / "ds"), *FAST, "--workers", "1"], log)
    assert code == 2
    assert "POV-Ray is not usable" in log.getvalue() and "no-such-povray-executable" in log.getvalue()
    assert not (tmp_path / "ds" / "pairs").exists()


@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_an_interrupted_run_keeps_its_pairs_and_a_rerun_finishes(tmp_path, how):
    """SIGTERM the command, or Ctrl-C its terminal's process group (the Dask workers too), mid-run.

    Exit 143 or 130 with one line, no worker's traceback; finished pairs listed and intact; the
    rerun makes the rest.
    """
    import os
    import subprocess
    import sys

    out = tmp_path / "ds"
    argv = [
        sys.executable,
        "-m",
        "dataset",
        "generate",
        "--count",
        "4",
        "--out",
        str(out),
        "--seed",
        "5",
        *FAST,
        "--workers",
        "2",
    ]
    # as from a terminal's shell: SIGINT at its default (a pytest-xdist worker ignores it, and an
    # ignored signal is inherited: the command would then ignore Ctrl-C, as under nohup)
    process = subprocess.Popen(
        argv,
        stderr=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).parents[2],
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / "pairs").glob("pair-*")) and process.poll() is None:
        time.sleep(0.1)
    if how == "sigterm":
        process.send_signal(signal.SIGTERM)
    else:  # a terminal's Ctrl-C: SIGINT to the whole process group
        os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == (143 if how == "sigterm" else 130), err
    assert "interrupted: finished pairs are kept" in err and "Traceback" not in err, err
    records = manifest.read(out)
    assert 1 <= len(records) < 4  # the pair seen done, and those in flight when the signal came
    for record in records:
        assert verify_pair(out / record["folder"], 5, record["index"], SMALL_FAST)[0] is not None
    log = io.StringIO()
    assert _cli(argv[3:], log) == 0
    assert f"{len(records)} already finished (checksums verified), {4 - len(records)} to make" in log.getvalue()
    assert [r["index"] for r in manifest.read(out)] == list(range(4))


def test_an_existing_cluster_started_with_the_dask_commands(tmp_path):
    """`dask scheduler` + `dask worker` as docs/dataset.md says, then `--scheduler ADDRESS`."""
    import subprocess
    import sys

    dask_cli = Path(sys.executable).parent / "dask"
    info = tmp_path / "scheduler.json"
    started = []
    try:
        started.append(
            subprocess.Popen(
                [str(dask_cli), "scheduler", "--port", "0", "--dashboard-address", ":0", "--scheduler-file", str(info)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        # The scheduler creates its file and then writes it (not atomically): wait for the whole
        # JSON, not for the file (an empty file once failed json.loads here under load).
        deadline, address = time.monotonic() + 60, None
        while address is None and time.monotonic() < deadline:
            try:
                address = json.loads(info.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        assert address, f"dask scheduler wrote no address to {info} in 60 s"
        started.append(
            subprocess.Popen(
                [str(dask_cli), "worker", "--scheduler-file", str(info), "--nworkers", "1", "--nthreads", "1"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        log = io.StringIO()
        code = _cli(
            [
                "generate",
                "--count",
                "1",
                "--out",
                str(tmp_path / "ds"),
                "--seed",
                "8",
                *FAST,
                "--classes",
                "concentric",
                "--scheduler",
                address,
            ],
            log,
        )
        assert code == 0, log.getvalue()
        assert f"worker(s) at {address}" in log.getvalue()
        records = manifest.read(tmp_path / "ds")
        assert [(r["index"], r["motion_class"]) for r in records] == [(0, "concentric")]
        assert all(r["status"] == "passed" for r in records)
    finally:
        for process in reversed(started):
            process.terminate()
            process.wait(timeout=60)


def test_a_folder_without_a_finished_pair_takes_the_next_runs_options(tmp_path):
    """A run that made no pair (no scheduler reached, or stopped first) does not hold the folder to its options."""
    import importlib
    import json

    generate = importlib.import_module("dataset.generate")  # the module (the package's ``generate`` is its function)
    out = tmp_path / "ds"
    out.mkdir()
    generate._dataset_file(out, 11, Config(width=320, height=192))  # the first run's options, and no pair
    (out / ".staging" / "pair-000000").mkdir(parents=True)  # a pair in flight when it stopped is no pair
    assert generate._dataset_file(out, 12, SMALL)["config"]["width"] == WIDTH
    assert json.loads((out / "dataset.json").read_text())["seed"] == 12
    # once a pair is finished, passed or failed, the folder's options are fixed
    (out / "failed" / "pair-000000").mkdir(parents=True)
    (out / "failed" / "pair-000000" / "pair.json").write_text("{}")
    with pytest.raises(generate.DatasetError, match="config.width: this folder holds a dataset with width 160"):
        generate._dataset_file(out, 12, Config(width=320, height=192))
