"""Every film simulator of the project by name: one registry, one way to render a family's film.

>>> import numpy as np
>>> from shadowpose.film.families import FILM_FAMILIES, render_family
>>> FILM_FAMILIES.names()
['default', 'second', 'third', 'randomised']
>>> clear = np.full((48, 64, 3), 128, np.uint8)
>>> render_family("third", clear, layers=2, rng=np.random.default_rng(0)).shape
(48, 64, 3)

- ``default``: the simulator every shipped network learned (:mod:`.forward`), its severity
  drawn per image from ``severity`` = [low, high] (:func:`~shadowpose.film.severity_ranges`);
- ``second``, ``third``: the two independent film models (:mod:`.second`, :mod:`.third`),
  written to share none of the first one's habits;
- ``randomised``: domain randomisation component by component (:mod:`.randomised`), with a
  strength per component (``blur``, ``haze``, ``texture``, ``colour``, ``tone``, ``vignette``,
  ``glare``, ``noise``, ``camera``: 0..2).

A family's options are checked by :func:`check_family_options` (``ValueError("family.option:
…")``), so a training config can be refused before anything is written. The pose trainer draws
one family per image with the config's ``film_families`` weights (:class:`FamilySampler`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields

import numpy as np

from ..registry import Registry
from .params import MAX_SEVERITY
from .randomised import MAX_STRENGTH, RandomisedOptions

#: A family's renderer: (clear HxWx3 uint8 RGB, layers 0..3, generator, options) → film image.
Render = Callable[[np.ndarray, int, np.random.Generator, Mapping], np.ndarray]


@dataclass(frozen=True)
class FamilyInfo:
    """A family's renderer and its options: name → (default, low, high) of a number, or of a
    [low, high] range when the default is a pair."""

    render: Render
    options: Mapping[str, tuple]


def _default(rgb, layers, rng, options):
    from . import simulate, severity_ranges

    severity = float(rng.uniform(*options["severity"]))   # (filled in by check_family_options)
    return simulate(rgb, layers, rng, ranges=severity_ranges(severity))


def _second(rgb, layers, rng, options):
    from .second import render_second, sample_second

    return render_second(rgb, sample_second(rng, layers), rng)


def _third(rgb, layers, rng, options):
    from .third import render_third, sample_third

    return render_third(rgb, sample_third(rng, layers), rng)


def _randomised(rgb, layers, rng, options):
    from .randomised import render_randomised, sample_randomised

    return render_randomised(rgb, sample_randomised(rng, layers, RandomisedOptions(**options)), rng)


FILM_FAMILIES = Registry("film family")
FILM_FAMILIES.add("default", FamilyInfo(_default, {"severity": ((1.0, 1.6), 0.0, MAX_SEVERITY)}),
                  "the simulator every shipped network learned (film/forward.py), severity drawn from [low, high]")
FILM_FAMILIES.add("second", FamilyInfo(_second, {}), "the second film model (film/second.py): Moffat glow, disk blur")
FILM_FAMILIES.add("third", FamilyInfo(_third, {}), "the third family (film/third.py): creases, refraction, glare")
FILM_FAMILIES.add("randomised", FamilyInfo(_randomised, {f.name: (f.default, 0.0, MAX_STRENGTH) for f in fields(RandomisedOptions)}),
                  "domain randomisation component by component (film/randomised.py)")


def _unknown(name: str) -> ValueError:
    return ValueError(f"{name}: unknown film family (known: {', '.join(FILM_FAMILIES.names())})")


def family(name: str) -> FamilyInfo:
    """The registered family ``name`` (an unknown name: InputError listing the known ones)."""
    return FILM_FAMILIES.get(name).factory


def check_family_options(name: str, options: Mapping) -> dict:
    """``options`` of family ``name`` checked against its ranges; returns them with the
    defaults filled in. ``ValueError("name.option: …")`` on an unknown option or a value out of range."""
    if name not in FILM_FAMILIES:
        raise _unknown(name)
    known = family(name).options
    out = {}
    for key in options:
        if key not in known:
            raise ValueError(f"{name}.{key}: unknown option of the {name} family "
                             f"(its options: {', '.join(known) or 'none'})")
    for key, (default, lo, hi) in known.items():
        value = options.get(key, default)
        pair = isinstance(default, tuple)
        values = list(value) if pair and isinstance(value, (list, tuple)) else [value]
        if pair and len(values) != 2:
            raise ValueError(f"{name}.{key}: give [low, high], got {value!r}")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise ValueError(f"{name}.{key}: must lie in [{lo:g}, {hi:g}], got {value!r}")
        if pair and values[0] > values[1]:
            raise ValueError(f"{name}.{key}: give [low, high] with low <= high, got {value!r}")
        out[key] = tuple(float(v) for v in values) if pair else float(values[0])
    return out


def check_family_weights(weights: Mapping[str, float]) -> dict[str, float]:
    """The families' sampling weights, checked (known names, finite and ≥ 0, not all zero);
    returns the normalised weights of the families drawn. ``ValueError("name: …")``."""
    if not weights:
        raise ValueError("no film family named (e.g. {default = 1})")
    for name, w in weights.items():
        if name not in FILM_FAMILIES:
            raise _unknown(name)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0:
            raise ValueError(f"{name}: a family's weight must be a number >= 0, got {w!r}")
    total = float(sum(weights.values()))
    if total <= 0:
        raise ValueError("the families' weights sum to zero: give at least one a weight above 0")
    return {name: float(w) / total for name, w in weights.items() if w > 0}


def render_family(name: str, rgb: np.ndarray, layers: int, rng: np.random.Generator,
                  options: Mapping | None = None) -> np.ndarray:
    """``rgb`` (HxWx3 uint8) through a film of family ``name`` with ``layers`` layers (0..3),
    drawn from ``rng``; ``options`` as :func:`check_family_options` accepts them."""
    return family(name).render(rgb, layers, rng, check_family_options(name, options or {}))


class FamilySampler:
    """Draws a family per image with ``weights`` (name → weight ≥ 0) and renders it with its
    ``options`` (name → the family's options). With a single family nothing is drawn, so a
    run on the default family alone draws what runs before families existed drew."""

    def __init__(self, weights: Mapping[str, float], options: Mapping[str, Mapping] | None = None) -> None:
        self.weights = check_family_weights(weights)
        options = dict(options or {})
        for name in options:
            if name not in FILM_FAMILIES:
                raise _unknown(name)
        self.options = {name: check_family_options(name, options.get(name, {})) for name in self.weights}
        self.names = list(self.weights)
        self.p = np.array([self.weights[n] for n in self.names])

    def pick(self, rng: np.random.Generator) -> str:
        return self.names[0] if len(self.names) == 1 else self.names[int(rng.choice(len(self.names), p=self.p))]

    def render(self, name: str, rgb: np.ndarray, layers: int, rng: np.random.Generator) -> np.ndarray:
        return family(name).render(rgb, layers, rng, self.options[name])
