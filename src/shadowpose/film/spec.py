"""A film spec file: a distribution of the simulator's films, as ``shadowpose adapt`` fits it.

JSON, written atomically::

    {"format": "shadowpose-film-spec", "spec_version": 1, "film_version": "1.0",
     "layers": 2,                      # the number of simulated layers of the fitted film
     "ranges": {...},                  # FilmRanges: every parameter's (low, high), drawn uniformly
     "fitted": {...},                  # the fitted point (the centre of the ranges)
     "fit": {...}}                     # how it was fitted (method, held-out distance, statistics)

``shadowpose simulate PHOTOS --film FILE --out PAIRS`` renders pair folders with it,
``shadowpose calibrate --film FILE`` says what it means (equivalent layers, expected accuracy),
and the pose trainer's ``film = "FILE"`` setting trains on it. A spec holds numbers only: no
frame of the footage it was fitted to.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ..errors import InputError
from ..io import read_json, write_json
from .params import FILM_VERSION, MAX_LAYERS, FilmRanges

SPEC_FORMAT = "shadowpose-film-spec"
SPEC_VERSION = 1


@dataclass(frozen=True)
class FilmSpec:
    """A fitted film: ``layers`` layers, each film drawn from ``ranges``."""

    layers: int
    ranges: FilmRanges
    fitted: dict = field(default_factory=dict)
    fit: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"format": SPEC_FORMAT, "spec_version": SPEC_VERSION, "film_version": FILM_VERSION,
                "layers": self.layers, "ranges": asdict(self.ranges), "fitted": self.fitted, "fit": self.fit}

    def write(self, path: str | os.PathLike) -> Path:
        return write_json(path, self.to_json(), indent=1)


def read_film_spec(path: str | os.PathLike) -> FilmSpec:
    """Read and check a film spec file; any problem is one :class:`InputError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such film spec file")
    doc = read_json(p)
    if not isinstance(doc, dict) or doc.get("format") != SPEC_FORMAT:
        raise InputError(f"{p}: not a film spec file (written by `shadowpose adapt`: format {SPEC_FORMAT!r})")
    if doc.get("spec_version") != SPEC_VERSION or doc.get("film_version") != FILM_VERSION:
        raise InputError(f"{p}: made for film model {doc.get('film_version')!r} (spec version "
                         f"{doc.get('spec_version')!r}); this shadowpose reads film {FILM_VERSION}, spec {SPEC_VERSION}")
    layers = doc.get("layers")
    if not isinstance(layers, int) or isinstance(layers, bool) or not 1 <= layers <= MAX_LAYERS:
        raise InputError(f"{p}: layers must be an integer 1..{MAX_LAYERS}, got {layers!r}")
    ranges = doc.get("ranges")
    if not isinstance(ranges, dict):
        raise InputError(f"{p}: ranges must be an object of the film's parameter ranges")
    known = {f.name for f in fields(FilmRanges)}
    unknown = sorted(set(ranges) - known)
    if unknown:
        raise InputError(f"{p}: unknown film parameter {unknown[0]!r} in ranges")
    values = {}
    for name, value in ranges.items():
        if name in ("jpeg_probability", "severity"):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise InputError(f"{p}: ranges.{name} must be a number, got {value!r}")
            values[name] = float(value)
            continue
        if not (isinstance(value, list) and len(value) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
                and value[0] <= value[1]):
            raise InputError(f"{p}: ranges.{name} must be [low, high] with low <= high, got {value!r}")
        values[name] = (float(value[0]), float(value[1]))
    if not 0.0 <= values.get("jpeg_probability", 0.85) <= 1.0:
        raise InputError(f"{p}: ranges.jpeg_probability must be in [0, 1]")
    for name in ("haze", "near_weight"):
        lo, hi = values.get(name, (0.0, 0.0))
        if lo < 0 or hi > 1:
            raise InputError(f"{p}: ranges.{name} must lie in [0, 1], got {[lo, hi]}")
    return FilmSpec(layers=layers, ranges=FilmRanges(**values), fitted=dict(doc.get("fitted") or {}),
                    fit=dict(doc.get("fit") or {}))
