"""The dataset card ``DIR/README.md`` and its histograms (``DIR/card/*.png``, drawn with OpenCV).

Written by every ``generate`` run from the manifest's records: the distribution, counts per
motion class, histograms of depth and of correspondence offsets, how the checks went, the
failed pairs with their failing checks, and how to load the dataset. When ``DIR/stereo.json``
exists (``python -m stereo evaluate DIR --out DIR``, docs/stereo.md), the card also gives the
built-in stereo matchers' scores per motion class (:func:`stereo_lines`); the stereo
evaluation refreshes that section itself (:func:`update_stereo`).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from core import files
from validate.table1 import TITLES

from .distribution import CLASSES, TABLE1_ROWS, VERSION, Config, pair_name

CARD_DIR = "card"
#: The stereo evaluation's file beside the card, its format, and the card section it gives.
STEREO_JSON, STEREO_FORMAT = "stereo.json", "pushbroom-stereo-evaluation"
STEREO_HEADING = "## Stereo matchers per motion class"
_WHITE, _INK, _GRID, _BAR = (255, 255, 255), (40, 40, 40), (215, 215, 215), (180, 110, 40)


def histogram_image(
    counts: np.ndarray,
    lo: float,
    hi: float,
    title: str,
    unit: str,
    outside: tuple[int, int] = (0, 0),
    size: tuple[int, int] = (560, 300),
) -> np.ndarray:
    """A bar chart ``(H, W, 3) uint8`` (BGR) of ``counts`` in equal bins over ``[lo, hi)``."""
    import cv2  # OpenCV loads only when an image is encoded or detected

    w, h = size
    image = np.full((h, w, 3), _WHITE, np.uint8)
    left, right, top, bottom = 56, 16, 34, 44
    counts = np.asarray(counts, dtype=np.int64)
    bins = len(counts)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(image, title, (left, 22), font, 0.5, _INK, 1, cv2.LINE_AA)
    total = int(counts.sum())
    if not total:
        cv2.putText(image, "no values", (left, h // 2), font, 0.5, _INK, 1, cv2.LINE_AA)
        return image
    peak = int(counts.max())
    plot_w, plot_h = w - left - right, h - top - bottom
    for k in range(5):  # horizontal grid lines with counts
        y = top + plot_h - int(round(plot_h * k / 4))
        cv2.line(image, (left, y), (w - right, y), _GRID, 1)
        cv2.putText(image, f"{peak * k / 4:.3g}", (4, y + 4), font, 0.36, _INK, 1, cv2.LINE_AA)
    for n, c in enumerate(counts):
        x0 = left + int(round(plot_w * n / bins))
        x1 = left + int(round(plot_w * (n + 1) / bins)) - 1
        y0 = top + plot_h - int(round(plot_h * c / peak))
        if c:
            cv2.rectangle(image, (x0, min(y0, top + plot_h - 1)), (max(x0, x1), top + plot_h), _BAR, -1)
    cv2.line(image, (left, top + plot_h), (w - right, top + plot_h), _INK, 1)
    for k in range(5):  # x ticks
        x = left + int(round(plot_w * k / 4))
        cv2.line(image, (x, top + plot_h), (x, top + plot_h + 4), _INK, 1)
        cv2.putText(
            image, f"{lo + (hi - lo) * k / 4:.3g}", (x - 12, top + plot_h + 18), font, 0.38, _INK, 1, cv2.LINE_AA
        )
    note = f"{unit}   (n = {total}, {bins} bins" + (f"; {outside[0]} below, {outside[1]} above" if any(outside) else "")
    cv2.putText(image, note + ")", (left, h - 8), font, 0.42, _INK, 1, cv2.LINE_AA)
    return image


def summed(records: list[dict], key: str) -> dict | None:
    """The records' ``histograms[key]`` added up (those with the same bins as the first)."""
    found = [r["histograms"][key] for r in records if key in r.get("histograms", {})]
    if not found:
        return None
    first = found[0]
    same = [h for h in found if (h["lo"], h["hi"], h["bins"]) == (first["lo"], first["hi"], first["bins"])]
    return {
        **first,
        "counts": np.sum([h["counts"] for h in same], axis=0).tolist(),
        "below": sum(h["below"] for h in same),
        "above": sum(h["above"] for h in same),
        "source": ", ".join(sorted({h["source"] for h in same})),
    }


def _write_png(path: Path, image: np.ndarray) -> None:
    import cv2  # OpenCV loads only when an image is encoded or detected

    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError(f"{path}: OpenCV could not encode the histogram")
    files.write_bytes(path, data.tobytes())


def _values(records, key: str) -> np.ndarray:
    return np.array([c[key] for r in records for c in r.get("correspondences", ())], dtype=np.float64)


def write(out: str | Path, seed: int, config: Config, records: list[dict], errors: dict) -> Path:
    """Write ``out/README.md`` and ``out/card/{depth,offset_u,offset_v}.png``; returns the README path."""

    out = Path(out)
    depths = np.concatenate([_values(records, "depth1_m"), _values(records, "depth2_m")])
    titles = {
        "depth_m": ("depth.png", "Depth z_k ({source}, both cameras)", "metres"),
        "du_px": ("offset_u.png", "Correspondence offset u2 - u1 ({source})", "pixels (columns)"),
        "dv_px": ("offset_v.png", "Correspondence offset v2 - v1 ({source})", "pixels (rows)"),
    }
    for key, (name, title, unit) in titles.items():
        total = summed(records, key) or {"lo": 0.0, "hi": 1.0, "counts": [0], "below": 0, "above": 0, "source": "-"}
        source = {"features": "feature observations", "dense": "every pixel"}.get(total["source"], total["source"])
        _write_png(
            out / CARD_DIR / name,
            histogram_image(
                total["counts"],
                total["lo"],
                total["hi"],
                title.format(source=source),
                unit,
                (total["below"], total["above"]),
            ),
        )

    by_class = {name: Counter() for name in config.classes}
    checks = Counter()
    check_seen = Counter()
    for record in records:
        by_class.setdefault(record["motion_class"], Counter())[record["status"]] += 1
        for name, check in record["validation"]["checks"].items():
            check_seen[name] += 1
            checks[name] += bool(check["passed"])
    passed = sum(r["status"] == "passed" for r in records)
    failed = [r for r in records if r["status"] == "failed"]
    lines = [
        f"# Pushbroom stereo dataset (seed {seed})",
        "",
        f"{len(records)} pair{'' if len(records) == 1 else 's'} at {config.width} x {config.height} pixels: "
        f"{passed} passed every check "
        f"(`pairs/`), {len(failed)} failed one (`failed/`)"
        + (f", {len(errors)} could not be made in the last run" if errors else "")
        + ".",
        f"Generated by `python -m dataset generate --seed {seed} --size {config.width}x{config.height} "
        f"--classes {','.join(config.classes)}` (scenario distribution v{VERSION}; "
        f"antialias {f'on, {config.supersample} x {config.supersample}' if config.antialias else 'off'}). "
        "Each pair folder holds its scenario file, which reproduces it (`python -m render scenario.toml`).",
        "",
        "## Distribution",
        "",
        "Pair `i` has motion class `classes[i % len(classes)]`; every other parameter (trajectory, focal "
        "length, room seed, props, panels, features) is drawn from `(seed, i)` alone "
        "(`dataset/distribution.py`, documented in the project's `docs/dataset.md`): translating rigs slide "
        "9-12 m along +X through a furnished room (6 DOF and 5 DOF with small sinusoids on every free pose "
        "parameter, slits looking 0.22-0.35 rad right and left), rotating rigs turn once on circles of "
        "0.25-0.7 m; 4-8 features per pair, each seen once by both cameras, at least 2 m away.",
        "",
        "| motion class | trajectories (both cameras) | Table 1 row | pairs | passed | failed |",
        "|---|---|---|---:|---:|---:|",
    ]
    for name in CLASSES:
        if name not in by_class:
            continue
        c = by_class[name]
        row = TITLES[TABLE1_ROWS[name]] if TABLE1_ROWS.get(name) else "none (general solver only)"
        kinds = sorted(
            {"`" + " / ".join(dict.fromkeys(r["trajectories"])) + "`" for r in records if r["motion_class"] == name}
        )
        lines.append(
            f"| `{name}` | {', '.join(kinds) or '-'} | {row} | {c['passed'] + c['failed']} | "
            f"{c['passed']} | {c['failed']} |"
        )
    features = [r["features"] for r in records]
    if records:
        lines += [
            "",
            f"Features per pair: {min(features)} .. {max(features)} (mean {np.mean(features):.1f}); "
            f"depth {depths.min():.2f} .. {depths.max():.2f} m (median {np.median(depths):.2f} m).",
        ]
    lines += [
        "",
        "## Depth and correspondence offsets",
        "",
        "![depth](card/depth.png)",
        "",
        "![offset u](card/offset_u.png)",
        "",
        "![offset v](card/offset_v.png)",
        "",
        "## Checks",
        "",
        "Every pair is validated by `validate` (its `report.md` and `figure.png` are in the pair folder); "
        "thresholds: `validate/thresholds.py`.",
        "",
        "| check | pairs passed | of |",
        "|---|---:|---:|",
    ]
    for name in sorted(check_seen):
        lines.append(f"| `{name}` | {checks[name]} | {check_seen[name]} |")
    if failed:
        lines += ["", "Failed pairs (kept apart in `failed/`, never in `pairs/`):", ""]
        for record in failed:
            v = record["validation"]
            lines.append(
                f"- `{record['folder']}` ({record['motion_class']}): {', '.join(v['failed_checks'])}"
                + (f"; features {v['failed_features']}" if v["failed_features"] else "")
            )
    if errors:
        lines += ["", "Pairs that could not be made in the last run (a rerun retries them):", ""]
        lines += [f"- `{pair_name(index)}`: {why}" for index, why in sorted(errors.items())]
    lines += stereo_lines(out)
    lines += [
        "",
        "## Loading",
        "",
        "```python",
        "import dataset",
        f"for pair in dataset.load({str(out)!r}):",
        "    left, right, (cam1, cam2) = pair.images[0], pair.images[1], pair.cameras",
        "```",
        "",
        "`pair.images` are `(H, W, 3)` float32 sRGB in 0..1, `pair.cameras` `pushbroom.PushbroomCamera` "
        "objects rebuilt from the sidecars, `pair.record` the manifest record "
        "(`manifest.jsonl`, one JSON line per pair; fields in `docs/dataset.md`). "
        '`dataset.load(DIR, status="failed")` iterates the failed pairs instead; `pair.dense()` and '
        "`pair.dense_correspondence()` load the per-pixel ground truth (when the dataset has it).",
        "",
    ]
    return files.write_text(out / "README.md", "\n".join(lines))


def _pct(value) -> str:
    return "-" if value is None else f"{value:.1f} %"


def stereo_lines(out: str | Path) -> list[str]:
    """The card's stereo section from ``out/stereo.json`` (blank line first); none without that file.

    The built-in matchers only (a user's ``module:function`` is left out), per motion class:
    pairs, completeness, bad-1 (% of the matched visible pixels off by more than 1 px), the
    median end-point error and depth error (medians of the pairs'). A file that is not a stereo
    evaluation of this dataset (per motion class) gives one line saying so.
    """
    path = Path(out) / STEREO_JSON
    if not path.is_file():
        return []
    lines = ["", STEREO_HEADING, ""]
    try:
        result = json.loads(path.read_text(encoding="utf-8"))
        if result.get("format") != STEREO_FORMAT or result.get("grouping") != "motion class":
            raise ValueError("not a stereo evaluation of a dataset")
        classes = result["classes"]
        names = [n for n in result["matchers"] if ":" not in n]
    except (OSError, ValueError, KeyError, TypeError) as error:
        return lines + [f"`{STEREO_JSON}` is here but cannot be used ({error}); see docs/stereo.md."]
    lines += [
        f"From `{STEREO_JSON}` ({result.get('machine', {}).get('date_utc', '?')} UTC; "
        "`python -m stereo evaluate DIR --out DIR`): scores on the pixels of camera 1 that the dense ground "
        "truth says camera 2 sees. bad-1: % of the matched pixels more than 1 px from the truth; "
        "completeness: % of the visible pixels matched; medians are of the pairs' medians (stereo.md has "
        "every pair).",
        "",
        "| motion class | matcher | pairs | completeness | bad-1 | median EPE | median depth error |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for klass, per in classes.items():
        for name in names:
            g = per.get(name, {})
            if not g.get("pairs"):
                lines.append(f"| `{klass}` | `{name}` | 0 | - | - | - | - |")
                continue
            epe = g.get("epe_median_px_median_of_pairs")
            lines.append(
                f"| `{klass}` | `{name}` | {g['pairs']} | {_pct(g.get('completeness_pct'))} | "
                f"{_pct(g.get('bad_1_pct'))} | {'-' if epe is None else f'{epe:.2f} px'} | "
                f"{_pct(g.get('depth_median_rel_pct_median_of_pairs'))} |"
            )
    return lines


def update_stereo(out: str | Path) -> Path | None:
    """Rewrite the stereo section of ``out/README.md`` from ``out/stereo.json`` (the rest kept); None without a card.

    The section goes before "## Loading" (where :func:`write` puts it), replacing an earlier one.
    """
    card = Path(out) / "README.md"
    if not card.is_file():
        return None
    text = card.read_text(encoding="utf-8").split("\n")
    if STEREO_HEADING in text:  # drop the old section: from its heading to the next heading
        start = text.index(STEREO_HEADING)
        end = next((n for n in range(start + 1, len(text)) if text[n].startswith("## ")), len(text))
        text = text[: start - 1] + text[end - 1 :] if start > 0 and text[start - 1] == "" else text[:start] + text[end:]
    at = text.index("## Loading") - 1 if "## Loading" in text else len(text)
    section = stereo_lines(out)
    return files.write_text(card, "\n".join(text[:at] + section + text[at:]))
