"""Score matchers against the dense ground truth: one pair (:func:`evaluate_pair`), many (:func:`evaluate`).

Inputs are named as on the command line: a **dataset folder** (``python -m dataset
generate``; its passed pairs, grouped by the manifest's motion class), a **pair folder**
(``cam1.json``, ``cam2.json`` and the dense files beside them), or a **scenario file**
(its rendered pair in ``out/<name>/``, ``out/<name>@<W>x<H>/`` with a size override, as
``render.outputs`` finds it; grouped per scenario). Nothing is rendered here (a scenario with
automatic features is placed, as ``validate --no-render`` places it, to tell whether its render is
current).

:func:`evaluate` writes ``out/stereo.json``, ``out/stereo.md`` and
``out/figures/<pair>-stereo.png`` (:mod:`stereo.report`), atomically. Evaluating a dataset
into its own folder (``--out`` the dataset folder) puts ``stereo.json`` beside the dataset
card, whose stereo section (scores per motion class) it then refreshes (``dataset.card``).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import core.machine
import render
import scenes
from core import files
from core.colour import srgb_from_linear
from dataset import card, manifest
from validate.images import to_display8, write_png

from . import metrics, registry, report
from .baselines import default_depth_range
from .estimate import save_estimate, structure
from .pair import StereoError, StereoPair, load_pair
from .truth import REGIONS, PairTruth, load_truth, require_truth

logger = logging.getLogger(__package__)

#: Display width of each panel of the figures, pixels.
PANEL_WIDTH = 480


@dataclass(frozen=True)
class Source:
    """One pair to evaluate: its folder, and the group it is pooled in (motion class or scenario)."""

    folder: Path
    group: str


def _is_dataset(path: Path) -> bool:
    return path.is_dir() and (path / manifest.MANIFEST).is_file()


def sources(inputs, out, *, width: int | None = None, height: int | None = None) -> tuple[list[Source], str]:
    """The pairs named by ``inputs`` and how they are grouped (``"motion class"`` or ``"scenario"``).

    Raises :class:`StereoError` naming the input that is none of the three kinds.
    """
    found, grouping, scenarios = [], "scenario", 0
    for item in inputs:
        path = Path(item)
        if _is_dataset(path):
            grouping = "motion class"
            try:
                records = manifest.read(path)
            except ValueError as error:
                raise StereoError(str(error)) from None
            passed = [r for r in records if r.get("status") == "passed"]
            if not passed:
                raise StereoError(f"{path / manifest.MANIFEST}: status: no pair passed its checks; nothing to evaluate")
            found += [Source(path / r["folder"], str(r["motion_class"])) for r in passed]
        elif path.is_dir():
            found.append(Source(path, path.name))
        elif path.is_file():
            try:
                scenario = scenes.load_scenario(path, width=width, height=height)
            except scenes.ScenarioError as error:
                raise StereoError(str(error)) from None
            # a render of another version of the scenario is refused, as validate --no-render refuses it
            # (under the folder's lock; a scenario with automatic features is placed for it, as there)
            with render.session(scenario, Path(out), render=False) as rendered:
                stale = dict(rendered.stale)
            for camera, why in stale.items():
                raise StereoError(
                    f"{rendered.camera(camera).sidecar}: the render is not up to date with {path}: {why}; "
                    f"render it again: python -m render {path} --out {out}{_size_flags(width, height)}"
                )
            found.append(Source(rendered.folder, str(scenario.name)))
            scenarios += 1
        else:
            raise StereoError(
                f"{path}: <input>: not found (expected a dataset folder, a pair folder or a scenario file)"
            )
    if (width is not None or height is not None) and not scenarios:
        raise StereoError(
            f"{inputs[0]}: --width/--height: the size of a scenario's render; these inputs are rendered pairs "
            "(folders), which have their own size: leave the flags out"
        )
    return found, grouping


def _shown(value) -> str:
    """A score for a log line: 4 significant digits, ``-`` where there is none (no matched pixel)."""
    return "-" if value is None else f"{value:.4g}"


def _plural(count: int, word: str) -> str:
    return f"{count} {word}{'' if count == 1 else 's'}"


def _size_flags(width: int | None, height: int | None) -> str:
    """The size overrides as command-line flags (for a hint), or nothing."""
    return "".join(f" --{flag} {value}" for flag, value in (("width", width), ("height", height)) if value is not None)


def _once(found: list[Source]) -> None:
    """:class:`StereoError` where one pair folder is named twice (a dataset and one of its pairs, say)."""
    seen = {}
    for source in found:
        key = source.folder.resolve()
        if key in seen:
            raise StereoError(f"{source.folder}: <input>: this pair is named twice in the inputs; name it once")
        seen[key] = source


def figure_stems(folders: list[Path]) -> list[str]:
    """A file stem per pair folder, unique among them: the folder's name, with its parents' where names repeat.

    ``out/fig4b`` and ``out/fig4b@160x60`` keep their names; two datasets' ``pairs/pair-000000`` become
    ``<dataset>-pair-000000`` (a dataset's ``pairs`` folder is left out of the name, never the root
    of an absolute path's). Names that stay equal (one folder twice) get ``-1``, ``-2``, ... until
    none is taken.
    """
    parts = [folder.parts[1:] if folder.anchor else folder.parts for folder in folders]
    depth = [1] * len(folders)

    def stem(n: int) -> str:
        chosen = parts[n][-depth[n] :]
        return "-".join(part for k, part in enumerate(chosen) if part != "pairs" or k == len(chosen) - 1) or "pair"

    while True:
        stems = [stem(n) for n in range(len(folders))]
        grown = False
        for n, name in enumerate(stems):
            if stems.count(name) > 1 and depth[n] < len(parts[n]):
                depth[n] += 1
                grown = True
        if not grown:
            break
    taken, unique = set(), []
    for name in stems:
        candidate, count = name, 0
        while candidate in taken or (candidate != name and candidate in stems):
            count += 1
            candidate = f"{name}-{count}"
        taken.add(candidate)
        unique.append(candidate)
    return unique


def matched_maps(pair: StereoPair, truth: PairTruth, estimate) -> tuple[np.ndarray, dict, np.ndarray, np.ndarray]:
    """``(z_k, scores, epe, bad1)`` of one checked estimate (:mod:`stereo.metrics`)."""
    z_k, _ = structure(pair, estimate)
    scores = metrics.score(truth, estimate.u2, estimate.v2, estimate.valid, z_k)
    epe, bad = metrics.error_maps(truth, estimate.u2, estimate.v2, estimate.valid)
    return z_k, scores, epe, bad


def evaluate_pair(
    pair: StereoPair, matchers, *, depth_range=None, group: str | None = None, figure: Path | None = None
) -> dict:
    """Run and score every matcher (``[(name, callable)]``) on ``pair``; returns its ``stereo.json`` entry.

    The ground truth is read first, so a pair without it fails before any matcher runs. The
    built-ins share one depth range: ``depth_range``, else the curve matcher's default from
    the pair's sparse matches (:func:`stereo.baselines.default_depth_range`), computed once; a
    user's matcher is given ``depth_range`` only. A built-in that cannot work on this pair (no
    depth range from its sparse matches, say) is recorded as ``{"error": message}`` and the
    others go on; a user's matcher that fails stops the run (:class:`StereoError` naming it).
    ``figure``: where to write the pair's figure (none when None).
    """
    truth = load_truth(pair)
    entry = {
        "name": pair.name,
        "folder": str(pair.folder),
        "class": group or pair.name,
        "shape": list(pair.shape),
        "visible": int(truth.visible.sum()),
        "textureless": int((truth.visible & truth.textureless).sum()),
        "matchers": {},
    }
    default = None
    if depth_range is not None:
        entry["depth_range"], entry["depth_range_source"] = [float(z) for z in depth_range], "given"
    elif any(name in registry.MATCHERS for name, _ in matchers):
        try:  # once per pair, for every built-in: the curve matcher's default (sparse matches, never the truth)
            default = default_depth_range(pair)
            entry["depth_range"] = [float(z) for z in default]
            entry["depth_range_source"] = "sparse matches (stereo.labels.depth_range)"
        except StereoError as error:
            entry["depth_range_error"] = str(error)
    maps = {}
    for name, function in matchers:
        logger.info(f"stereo: {pair.name}: running matcher {name}")
        start, cpu = time.perf_counter(), time.process_time()
        given = depth_range if depth_range is not None or name not in registry.MATCHERS else default
        try:
            estimate = registry.run(name, function, pair, given)
        except StereoError as error:
            if name not in registry.MATCHERS:
                raise  # a user's matcher that answers wrongly is bad input: reported, the run stops
            logger.warning(f"stereo: {pair.name}: {name}: no estimate: {error}")
            entry["matchers"][name] = {"error": str(error)}
            continue
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu
        z_k, scores, epe, bad = matched_maps(pair, truth, estimate)
        entry["matchers"][name] = {"seconds": round(seconds, 3), "cpu_seconds": round(cpu_seconds, 3), "scores": scores}
        maps[name] = (z_k, epe, bad, estimate.valid)
        v = scores["visible"]
        logger.info(
            f"stereo: {pair.name}: {name}: bad-1 {_shown(v['bad_1_pct'])} % of matched, completeness "
            f"{_shown(v['completeness_pct'])} %, median EPE {_shown(v['epe_median_px'])} px, median depth error "
            f"{_shown(v['depth_median_rel_pct'])} % ({seconds:.1f} s)"
        )
    entry["targets"] = report.check_targets(entry["matchers"])
    if figure is not None:
        entry["figure"] = str(figure)
        write_figure(pair, truth, maps, entry, figure)
    return entry


def write_figure(pair: StereoPair, truth: PairTruth, maps: dict, entry: dict, path: Path) -> Path:
    """The pair's figure (:func:`stereo.report.draw_pair_figure`, one summary line per matcher) written to ``path``."""
    image = to_display8(srgb_from_linear(np.clip(pair.images[0].astype(np.float64), 0, 1)))
    lines = [
        f"{n}: no estimate ({r['error']})"
        if "scores" not in r
        else f"{n}: bad-1 {report.fmt(r['scores']['visible']['bad_1_pct'], 1, ' %')}, completeness "
        f"{report.fmt(r['scores']['visible']['completeness_pct'], 1, ' %')}, median depth error "
        f"{report.fmt(r['scores']['visible']['depth_median_rel_pct'], 2, ' %')}"
        for n, r in entry["matchers"].items()
    ]
    canvas = report.draw_pair_figure(
        image,
        truth,
        maps,
        title=f"{pair.name}: matchers against the dense ground truth (visible pixels of camera 1)",
        summary_lines=lines,
        panel_width=PANEL_WIDTH,
    )
    return write_png(path, canvas)


def _pooled(pairs: list[dict], names) -> dict:
    """Per matcher, :func:`metrics.combine` of the pairs it scored (``pairs_failed``: those it could not)."""
    out = {}
    for n in names:
        scores = [p["matchers"][n]["scores"] for p in pairs if "scores" in p["matchers"][n]]
        scored = [s["visible"] for s in scores]
        out[n] = {**(metrics.combine(scored) if scored else {"pairs": 0}), "pairs_failed": len(pairs) - len(scored)}
        regions = {r: [s["regions"][r] for s in scores if r in s.get("regions", {})] for r in REGIONS}
        if any(regions.values()):
            out[n]["regions"] = {r: metrics.combine(g) for r, g in regions.items() if g}
    return out


def evaluate(
    inputs,
    out,
    *,
    matchers=None,
    depth_range=None,
    width: int | None = None,
    height: int | None = None,
    figures: bool = True,
) -> dict:
    """Evaluate ``matchers`` (names or ``module:function``; default every built-in) on the pairs of ``inputs``.

    Writes ``out/stereo.json``, ``out/stereo.md`` and (``figures``) ``out/figures/<pair>-stereo.png``;
    returns the ``stereo.json`` content. Every input and matcher is checked before any work.
    """
    out = Path(out)
    resolved = [registry.resolve(name) for name in (matchers or list(registry.MATCHERS))]
    names = [name for name, _ in resolved]
    if len(set(names)) != len(names):
        raise StereoError(f"--matcher: each matcher once, got {names}")
    if depth_range is not None:
        z_min, z_max = (float(z) for z in depth_range)
        if not (0 < z_min < z_max < float("inf")):
            raise StereoError(f"--depth-range: expected 0 < z_min < z_max (metres), got {z_min} {z_max}")
        depth_range = (z_min, z_max)
    found, grouping = sources(inputs, out, width=width, height=height)
    _once(found)
    for source in found:  # every pair and its truth are there before anything runs (read one at a time below)
        for name in ("cam1.json", "cam2.json"):
            if not (source.folder / name).is_file():
                load_pair(source.folder)  # its error names what is missing
        require_truth(source.folder)
    files.writable_folder(out / "figures" if figures else out)  # said now, not after the matchers
    stems = figure_stems([source.folder for source in found])
    entries = []
    for n, source in enumerate(found):
        pair, group = load_pair(source.folder), source.group
        logger.info(f"stereo: pair {n + 1} of {len(found)}: {pair.name} ({group})")
        figure = out / "figures" / f"{stems[n]}-stereo.png" if figures else None
        entries.append(evaluate_pair(pair, resolved, depth_range=depth_range, group=group, figure=figure))
    groups = {}
    for entry in entries:
        groups.setdefault(entry["class"], []).append(entry)
    result = {
        "format": report.FORMAT,
        "version": report.VERSION,
        "machine": core.machine.describe(),
        "inputs": [str(i) for i in inputs],
        "matchers": {name: registry.MATCHERS.get(name, name) for name in names},
        "descriptions": {name: registry.DESCRIPTIONS.get(name, "a user's matcher") for name in names},
        "thresholds": {
            "bad_px": list(metrics.BAD_THRESHOLDS_PX),
            "depth_within": metrics.DEPTH_WITHIN,
            "targets": report.TARGETS,
        },
        "grouping": grouping,
        "pairs": entries,
        "classes": {group: _pooled(members, names) for group, members in groups.items()},
        "overall": _pooled(entries, names) if entries else {},
    }
    files.write_text(out / "stereo.json", json.dumps(result, indent=1, allow_nan=False) + "\n")
    files.write_text(out / "stereo.md", report.markdown(result))
    logger.info(
        f"stereo: wrote {out / 'stereo.json'} and {out / 'stereo.md'} "
        f"({_plural(len(entries), 'pair')}, {_plural(len(names), 'matcher')})"
    )
    if any(_is_dataset(Path(i)) and Path(i).resolve() == out.resolve() for i in inputs):
        if card.update_stereo(out):
            logger.info(f"{out / 'README.md'}: the dataset card's stereo section is updated")
    if entries and not any("scores" in m for entry in entries for m in entry["matchers"].values()):
        first = next((e["name"], name, m["error"]) for e in entries for name, m in e["matchers"].items())
        raise StereoError(
            f"{out / 'stereo.json'}: no matcher gave an estimate on any pair (the first: {first[0]}: {first[1]}: "
            f"{first[2]})"
        )
    return result


def match(inputs, out, *, matcher: str = "curve", depth_range=None, width=None, height=None) -> list[tuple[Path, ...]]:
    """Run one matcher on the pairs of ``inputs`` and save its estimate beside each pair (``<pair>/stereo/``).

    Returns the written paths per pair (``.npz``, ``.exr``). Needs no ground truth.
    """
    name, function = registry.resolve(matcher)
    found, _ = sources(inputs, out, width=width, height=height)
    _once(found)
    pairs = [load_pair(source.folder) for source in found]
    written, failed = [], []
    for pair in pairs:
        logger.info(f"stereo: {pair.name}: running matcher {name}")
        start = time.perf_counter()
        try:
            estimate = registry.run(name, function, pair, depth_range)
        except StereoError as error:
            if name not in registry.MATCHERS:
                raise  # a user's matcher that answers wrongly is bad input: reported, the run stops
            logger.warning(f"stereo: {pair.name}: {name}: no estimate: {error}")  # the other pairs go on
            failed.append((pair, error))
            continue
        paths = save_estimate(pair, estimate, name)
        logger.info(
            f"stereo: {pair.name}: {name}: {int(estimate.valid.sum())} of {estimate.valid.size} pixels matched in "
            f"{time.perf_counter() - start:.1f} s -> {', '.join(str(p) for p in paths)}"
        )
        written.append(paths)
    if failed:
        pair, error = failed[0]
        raise StereoError(
            f"{len(failed)} of {len(pairs)} pairs {'has' if len(failed) == 1 else 'have'} no estimate of {name} "
            f"(the others are saved); the first: {error}"
        )
    return written
