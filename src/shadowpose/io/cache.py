"""The per-item result cache of long runs (evaluate, privacy-audit): a killed run resumes.

A cache folder holds ``config.json`` (the settings its results were made with; other
settings are refused, so results never mix) and ``results.jsonl``, one JSON record per
item, appended and flushed to disk as each is computed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import InputError
from .files import sha256_of, write_json


class ResultCache:
    """Append-only JSON-lines cache of per-image results, keyed by an item key."""

    def __init__(self, folder: Path, key: dict) -> None:
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        cfg = folder / "config.json"
        if cfg.exists():
            try:
                old = json.loads(cfg.read_text())
            except json.JSONDecodeError:
                old = None
            if old != key:
                raise InputError(
                    f"{folder.parent}: holds results made with other settings ({old}); "
                    f"use another --out or delete {folder}"
                )
        else:
            write_json(cfg, key)
        self.items: dict[str, dict] = {}
        self.path = folder / "results.jsonl"
        if self.path.exists():
            raw = self.path.read_bytes()
            if raw and not raw.endswith(b"\n"):
                # a kill in the middle of a line: drop the fragment, or the next record
                # would be appended to it and lost too
                raw = raw[: raw.rfind(b"\n") + 1]
                self.path.write_bytes(raw)
            for line in raw.decode("utf-8").splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by a kill
                self.items[rec["key"]] = rec
        self._fh = open(self.path, "a", encoding="utf-8")

    def get(self, key: str) -> dict | None:
        return self.items.get(key)

    def put(self, key: str, rec: dict) -> dict:
        rec = {"key": key, **rec}
        self._fh.write(json.dumps(rec) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.items[key] = rec
        return rec

    def close(self) -> None:
        self._fh.close()


def file_sha256(path: Path) -> str | None:
    """SHA-256 of a file, or None when it does not exist (a cache key for optional inputs)."""
    return sha256_of(path) if Path(path).is_file() else None
