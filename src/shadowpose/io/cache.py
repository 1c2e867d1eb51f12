"""The per-item result cache of long runs (evaluate, privacy-audit): a killed run resumes.

A cache folder holds ``config.json`` (the settings its results were made with; other
settings are refused, so results never mix) and ``results.jsonl``, one JSON record per
item, appended and flushed to disk as each is computed.

A damaged cache is never trusted: a ``config.json`` that is not a JSON object, or a line of
``results.jsonl`` that is not UTF-8 JSON, not an object with a ``key``, or not a record of the
reader's kind (its ``check``), is a one-line error that says to delete the cache. Only the
fragment a kill leaves at the very end (no newline) is dropped silently: it is the item being
computed, and it is computed again.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError
from .files import sha256_of, write_json


#: How every line of results.jsonl starts (``put`` writes the key first).
RECORD_START = b'{"key": '


class ResultCache:
    """Append-only JSON-lines cache of per-image results, keyed by an item key."""

    def __init__(self, folder: Path, key: dict, check: Callable[[dict], object] | None = None) -> None:
        """``check(record)`` raises ValueError, TypeError or KeyError for a record that is not
        one of the reader's (a pydantic model's ``model_validate`` does)."""
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        cfg = folder / "config.json"
        if cfg.exists():
            try:
                old = json.loads(cfg.read_bytes().decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                old = None
            if not isinstance(old, dict):
                raise self._damaged(cfg, "not the settings of a cache")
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
                # would be appended to it and lost too (a fragment starts as every record does)
                cut = raw.rfind(b"\n") + 1
                fragment = raw[cut:]
                if not (fragment.startswith(RECORD_START) or RECORD_START.startswith(fragment)):
                    raise self._damaged(self.path, "its last line is neither a record nor part of one")
                raw = raw[:cut]
                self.path.write_bytes(raw)
            for n, line in enumerate(raw.split(b"\n")[:-1], 1):
                try:
                    rec = json.loads(line.decode("utf-8"))
                except (UnicodeDecodeError, json.JSONDecodeError):
                    raise self._damaged(self.path, f"line {n} is not JSON text") from None
                if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
                    raise self._damaged(self.path, f"line {n} is not a result record")
                if check is not None:
                    try:
                        check(rec)
                    except (ValueError, TypeError, KeyError):
                        raise self._damaged(self.path, f"line {n} is not a result of this command") from None
                self.items[rec["key"]] = rec
        self._fh = open(self.path, "a", encoding="utf-8")

    def _damaged(self, path: Path, why: str) -> InputError:
        return InputError(f"{path}: damaged cache ({why}); delete {self.folder} to compute the results again")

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
