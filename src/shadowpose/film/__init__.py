"""A physically grounded simulator of a camera covered by layers of translucent film.

>>> import numpy as np
>>> from shadowpose.film import simulate
>>> clear = np.full((48, 64, 3), 128, np.uint8)
>>> shadow = simulate(clear, layers=2, rng=0)
>>> shadow.shape, shadow.dtype
((48, 64, 3), dtype('uint8'))

``simulate`` samples a film (domain randomisation within :data:`DEFAULT_RANGES`, the frozen
default severity of :data:`FILM_VERSION`) and renders it. For control, sample the
parameters and noise fields yourself and call :func:`render` (numpy) or
:func:`shadowpose.film.forward_torch.render_torch` (torch, same result within 1/255).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import (
    DEFAULT_RANGES, FILM_VERSION, MAX_LAYERS, MAX_SEVERITY, SEVERITY_VERSION, FilmParams, FilmRanges, LayerParams,
    NoiseFields, sample_fields, sample_params, severity_ranges,
)
from .forward import render


def as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    """A Generator from a Generator, a seed, or None (fresh entropy)."""
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


@dataclass
class Simulation:
    """A simulated film image and what produced it."""

    image: np.ndarray
    params: FilmParams


def simulate_film(
    image: np.ndarray,
    layers: int,
    rng: np.random.Generator | int | None = None,
    ranges: FilmRanges = DEFAULT_RANGES,
    compress: bool = True,
) -> Simulation:
    """Sample a film of ``layers`` layers and render ``image`` through it.

    Args:
        image: clear HxWx3 uint8 RGB image.
        layers: number of film layers, 0..3 (0: the camera alone).
        rng: a numpy Generator or an int seed (same seed, same result).
        ranges: parameter ranges (default: the frozen default severity).
        compress: apply the sampled camera's JPEG compression.
    """
    g = as_rng(rng)
    params = sample_params(g, layers, ranges)
    fields = sample_fields(g, params, image.shape[0], image.shape[1])
    return Simulation(render(image, params, fields, compress=compress), params)


def simulate(image: np.ndarray, layers: int, rng: np.random.Generator | int | None = None, **kwargs) -> np.ndarray:
    """``image`` (HxWx3 uint8 RGB) as a camera under ``layers`` layers of film sees it."""
    return simulate_film(image, layers, rng, **kwargs).image


__all__ = [
    "DEFAULT_RANGES", "FILM_VERSION", "MAX_LAYERS", "FilmParams", "FilmRanges", "LayerParams", "NoiseFields",
    "MAX_SEVERITY", "SEVERITY_VERSION", "Simulation", "as_rng", "render", "sample_fields", "sample_params", "severity_ranges",
    "simulate", "simulate_film",
]
