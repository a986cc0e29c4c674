"""The manifest ``DIR/manifest.jsonl``: one JSON line per finished pair (fields: docs/dataset.md).

Each line is the pair's own record (``DIR/pairs/<pair>/pair.json`` or ``DIR/failed/...``),
sorted by index; the manifest is derived from the pair folders and rewritten (atomically)
during and after every run, so a killed run loses nothing that a rerun does not rebuild.
"""

from __future__ import annotations

import json
from pathlib import Path

from core import files

from .distribution import Config
from .pair import FAILED, FORMAT, PASSED, RECORD, VERSION

MANIFEST = "manifest.jsonl"


def records(out: str | Path, seed: int | None = None, config: Config | None = None) -> list[dict]:
    """The records of every finished pair folder in ``out`` (files not re-hashed), by index.

    Folders whose record is missing, unreadable or of another seed / config are left out.
    """
    out = Path(out)
    found = []
    for sub in (PASSED, FAILED):
        folder = out / sub
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob(f"*/{RECORD}")):
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if record.get("format") != FORMAT or record.get("version") != VERSION:
                continue
            if seed is not None and record.get("seed") != seed:
                continue
            if config is not None and record.get("config") != config.to_json():
                continue
            found.append(record)
    return sorted(found, key=lambda r: r["index"])


def write(out: str | Path, seed: int | None = None, config: Config | None = None) -> list[dict]:
    """Rewrite ``out/manifest.jsonl`` from the pair folders; returns the records."""

    found = records(out, seed, config)
    text = "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in found)
    files.write_text(Path(out) / MANIFEST, text)
    return found


def read(out: str | Path) -> list[dict]:
    """The records of ``out/manifest.jsonl`` in file order (ValueError naming the line if bad)."""
    path = Path(out) / MANIFEST
    result = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            result.append(json.loads(line))
        except ValueError as error:
            raise ValueError(f"{path}: line {number}: not JSON ({error})") from None
    return result
