"""A seeded mutator feeds damaged sidecars, images and scenario files
to ``render`` and ``validate`` (their command lines, in-process) and checks every outcome:

- the exit status is 0, 1 or 2 (nothing here is a file-system problem, so never 3);
- a failure is one line (``error: ...`` / ``validate: error: ...``), never a traceback (an
  exception escaping the command line would fail the test);
- no file outside the out folder changes (a folder beside it, the scenario file itself);
- no temporary file or scratch folder is left in the out folder;
- render's up-to-date verdict and validate's reader agree: when render would skip both
  cameras, validate does not refuse its inputs (exit 0 or 1).

No POV-Ray: the render on disk is synthetic (tests/synthetic_render.py) and ``POVRAY`` points at
a missing file, so a camera render decides to render again ends with exit 1 and one line.
The mutations are seeded (``random.Random(seed)``), so a failure names a reproducible seed.
"""

from __future__ import annotations

import json
import math
import random
import re
import shutil

import pytest

import scenes
from render import pipeline
from render.pipeline import rendered_mode
from tests.reliability_helpers import (
    ROOT,
    TINY,
    cli_render,
    cli_validate,
    error_lines,
    scenario_loads_shared,
    snapshot,
    temporaries,
)
from tests.synthetic_render import write_synthetic_render
from validate.pipeline import load_pair

SIDECAR_SEEDS = range(200)
SCENARIO_SEEDS = range(140)
FIG4A = ROOT / "scenes" / "scenarios" / "fig4a.toml"

#: Replacement values: wrong types, non-finite and huge numbers, hostile names.
VALUES = (
    None,
    True,
    False,
    0,
    -1,
    1,
    2,
    7,
    10**9,
    10**30,
    -1e308,
    1e308,
    math.nan,
    math.inf,
    -math.inf,
    0.5,
    "",
    "x",
    "../escape",
    "/abs/path",
    "a" * 80,
    "cam2",
    [],
    [1, 2],
    [1.0, 2.0, 3.0],
    {},
    {"a": 1},
    "single-pass",
    "slits",
    "pushbroom-groundtruth",
)


def _mutate_tree(rng: random.Random, data):
    """Change one node of a JSON/TOML tree in place: walk down at random, then replace, delete or perturb."""
    node, depth = data, 0
    while True:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        if not keys:
            return
        key = rng.choice(keys)
        child = node[key]
        descend = isinstance(child, (dict, list)) and child and rng.random() < 0.75 ** (depth * 0.5)
        if not descend:
            break
        node, depth = child, depth + 1
    action = rng.random()
    if action < 0.2 and isinstance(node, dict):
        del node[key]
    elif action < 0.35 and isinstance(child, (int, float)) and not isinstance(child, bool):
        node[key] = child * rng.choice((-1, 0, 1 + 1e-6, 3, 1e6))
    elif action < 0.45 and isinstance(child, list):
        node[key] = child[: rng.randrange(len(child) + 1)]
    else:
        node[key] = rng.choice(VALUES)


def _mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    choice = rng.random()
    if choice < 0.4:
        return data[: rng.randrange(len(data))]
    data = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    return bytes(data)


def _check_outcome(code, captured, expected=(0, 1, 2)):
    text = captured.out + captured.err
    assert code in expected, text
    assert "Traceback" not in text
    if code != 0 and "FAIL" not in text:  # a failed check (exit 1) has the report instead
        assert len(error_lines(captured.err)) == 1, captured.err


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz") / "out"
    write_synthetic_render(TINY, out)
    return out


def _workspace(tmp_path, monkeypatch, render_folder, victim: str):
    """``tmp/out``, a copy of ``render_folder``, no POV-Ray, and a folder ``tmp/<victim>`` beside it to spare."""
    monkeypatch.setenv("POVRAY", str(tmp_path / "no-such-povray"))
    out = tmp_path / "out"
    shutil.copytree(render_folder, out)
    (tmp_path / victim).mkdir(parents=True)
    (tmp_path / victim / "cam1.png").write_bytes(b"not to be touched")
    return out


def test_mutated_sidecars_and_images(synthetic, tmp_path, monkeypatch, capsys):
    out = _workspace(tmp_path, monkeypatch, synthetic, "beside/tiny")
    scenario = tmp_path / "tiny.toml"
    shutil.copyfile(TINY, scenario)
    folder = out / "tiny"
    originals = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    outside = snapshot(tmp_path, exclude=out)
    planned = pipeline.planned_sidecars(scenes.load_scenario(scenario))
    seen = {0: 0, 1: 0, 2: 0}
    with scenario_loads_shared():  # tiny.toml is never mutated here: loaded once, not by each command
        for seed in SIDECAR_SEEDS:
            rng = random.Random(seed)
            for name, data in originals.items():
                (folder / name).write_bytes(data)
            target = rng.choice(("cam1.json", "cam1.json", "cam1.json", "cam2.json", "cam1.png"))
            if target.endswith(".json") and rng.random() < 0.8:
                data = json.loads(originals[target])
                for _ in range(rng.choice((1, 1, 2))):
                    _mutate_tree(rng, data)
                (folder / target).write_text(json.dumps(data))  # NaN / Infinity as Python writes them
            else:
                (folder / target).write_bytes(_mutate_bytes(rng, originals[target]))
            skipped = all(
                rendered_mode(sidecar, folder / f"{camera}.json")[0] is not None for camera, sidecar in planned.items()
            )
            if skipped and seed % 8:
                # Render would skip it: then validate's reader accepts it too (a refusal is exit 2).
                # Only every 8th such case runs all of validate's checks (about 1 s each).
                load_pair([folder / "cam1.json", folder / "cam2.json"])
                seen[0] += 1
            else:
                code = cli_validate([scenario, "--out", out, "--no-render", "--min-width", "160"])
                captured = capsys.readouterr()
                _check_outcome(code, captured)
                if skipped:
                    assert code in (0, 1), (seed, captured.err)
                seen[code] += 1
            if seed % 4 == 0:
                code = cli_render([scenario, "--out", out])
                captured = capsys.readouterr()
                _check_outcome(code, captured, (0, 1) if skipped else (1,))
                assert (
                    "rendering again" in captured.err
                    or "not rendered yet" in captured.err
                    or code == 0
                    or "does not exist" in captured.err
                ), (seed, captured)
            assert not temporaries(out), seed
            assert snapshot(tmp_path, exclude=out) == outside, seed
    print("sidecar outcomes (validate exit status: count):", seen)
    assert seen[2] > len(SIDECAR_SEEDS) // 3 and seen[0] + seen[1] > 0, seen  # the mutations did both


# --- scenario files ----------------------------------------------------------------------

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if value is None:
        return '"null"'  # TOML has no null: the nearest wrong value
    raise TypeError(value)


def _toml_key(key) -> str:
    key = str(key)
    return key if _BARE.match(key) else json.dumps(key)


def toml_text(data: dict, prefix: str = "") -> str:
    """A TOML document for ``data`` (tables as sections, lists of tables as ``[[...]]``)."""
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict) and value:
            tables.append((key, value, False))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.append((key, value, True))
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    text = "\n".join(lines) + "\n"
    for key, value, many in tables:
        name = f"{prefix}.{_toml_key(key)}" if prefix else _toml_key(key)
        for item in value if many else [value]:
            text += f"\n[[{name}]]\n" if many else f"\n[{name}]\n"
            text += toml_text(item, name)
    return text


def test_the_toml_writer_round_trips():
    import tomllib

    data = tomllib.loads(FIG4A.read_text())
    assert tomllib.loads(toml_text(data)) == data


@pytest.fixture(scope="module")
def synthetic_fig4a(tmp_path_factory):
    import scenes

    out = tmp_path_factory.mktemp("fuzz-fig4a") / "out"
    write_synthetic_render(FIG4A, out, scenes.load_scenario(FIG4A, width=160, height=60))
    return out


def test_mutated_scenario_files(synthetic_fig4a, tmp_path, monkeypatch, capsys):
    import tomllib

    out = _workspace(tmp_path, monkeypatch, synthetic_fig4a, "escape")
    scenario = tmp_path / "in" / "fig4a.toml"
    scenario.parent.mkdir()
    base = tomllib.loads(FIG4A.read_text())
    seen = {0: 0, 1: 0, 2: 0}
    for seed in SCENARIO_SEEDS:
        rng = random.Random(1000 + seed)
        if rng.random() < 0.25:
            text = _mutate_bytes(rng, FIG4A.read_bytes())
            scenario.write_bytes(text)
        else:
            data = json.loads(json.dumps(base))
            if rng.random() < 0.2:
                data["name"] = rng.choice(("../escape", "/abs/escape", "", ".", "figures", "ok-name", "a/b"))
            for _ in range(rng.choice((1, 1, 2))):
                _mutate_tree(rng, data)
            scenario.write_text(toml_text(data))
        outside = snapshot(tmp_path, exclude=out)
        code = cli_render([scenario, "--out", out])
        captured = capsys.readouterr()
        _check_outcome(code, captured, (1, 2))  # loads (and finds no POV-Ray: 1) or is refused (2)
        seen[code] += 1
        code = cli_validate([scenario, "--out", out, "--no-render", "--width", "160", "--height", "60"])
        _check_outcome(code, capsys.readouterr())
        assert not temporaries(out), seed
        assert snapshot(tmp_path, exclude=out) == outside, seed
    print("scenario outcomes (render exit status: count):", seen)
    assert seen[1] > 0 and seen[2] > len(SCENARIO_SEEDS) // 3, seen
