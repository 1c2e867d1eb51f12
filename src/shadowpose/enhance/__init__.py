"""Enhancers: turn a film ("shadow") image into one on which pose estimation works again.

One registry, one spec everywhere: ``NAME[:WEIGHTS]`` (CLI: ``--enhancer NAME[:WEIGHTS]``),
e.g. ``none``, ``clahe``, ``dcp``. Every enhancer maps an HxWx3 uint8 RGB image to an
HxWx3 uint8 RGB image of the same size (``enhance(rgb)``).

>>> from shadowpose.enhance import create_enhancer
>>> create_enhancer("clahe").name
'clahe'
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InputError


@runtime_checkable
class Enhancer(Protocol):
    name: str

    def enhance(self, rgb: np.ndarray) -> np.ndarray: ...


@dataclass
class Identity:
    """``none``: the image as the camera gave it (the shadow baseline)."""

    name: str = "none"

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        return rgb


@dataclass(frozen=True)
class EnhancerEntry:
    name: str
    factory: Callable[[str | None], Enhancer]
    description: str
    takes_weights: bool = False


REGISTRY: dict[str, EnhancerEntry] = {}


def register_enhancer(name: str, factory: Callable[[str | None], Enhancer], description: str,
                      takes_weights: bool = False) -> None:
    """Add an enhancer to the registry (``factory(weights_or_None) -> Enhancer``)."""
    REGISTRY[name] = EnhancerEntry(name, factory, description, takes_weights)


def parse_spec(spec: str) -> tuple[str, str | None]:
    """``"NAME[:WEIGHTS]"`` → (name, weights or None)."""
    name, sep, weights = str(spec).partition(":")
    return name.strip(), (weights if sep else None)


def create_enhancer(spec: str) -> Enhancer:
    """Build an enhancer from its spec, e.g. ``"dcp"`` or ``"minires-ref:200_.h5"``.

    Raises:
        InputError: an unknown name, or weights given to an enhancer that takes none.
    """
    name, weights = parse_spec(spec)
    entry = REGISTRY.get(name)
    if entry is None:
        raise InputError(f"unknown enhancer {name!r} (available: {', '.join(sorted(REGISTRY))})")
    if weights is not None and not entry.takes_weights:
        raise InputError(f"enhancer {name!r} takes no weights (got {spec!r})")
    return entry.factory(weights)


def _classical(cls):
    def factory(weights):
        return cls()

    return factory


from .classical import Clahe, DarkChannelPrior  # noqa: E402


def _network(arch: str, shipped: str | None = None):
    """A network enhancer of architecture ``arch``; without a path it loads the weights
    shipped as ``models/<shipped or arch>.safetensors``."""
    shipped = shipped or arch

    def factory(weights):
        from ..errors import ModelError
        from .inference import NetworkEnhancer, OnnxEnhancer, packaged_weights
        from .weights import load_model

        if weights is None:
            path = packaged_weights(shipped)
            if path is None:
                raise ModelError(f"enhancer {shipped!r} has no weights installed with the package: "
                                 f"--enhancer {shipped}:PATH (train them with `shadowpose train`)")
            weights = str(path)
        if str(weights).endswith(".onnx"):
            return OnnxEnhancer(weights, name=shipped)
        model, meta = load_model(weights, expected_arch=arch)
        return NetworkEnhancer(model, shipped, meta=meta)

    return factory


def _reference(weights):
    from ..errors import ModelError
    from .reference import ReferenceEnhancer

    if weights is None:
        raise ModelError("enhancer 'minires-ref' needs the authors' weights: --enhancer minires-ref:PATH/200_.h5")
    return ReferenceEnhancer(weights)


register_enhancer("none", lambda w: Identity(), "no enhancement: the film image itself")
register_enhancer("clahe", _classical(Clahe), "CLAHE on the CIELAB lightness (classical)")
register_enhancer("dcp", _classical(DarkChannelPrior), "dark-channel-prior dehazing, He et al. 2009 (classical)")
register_enhancer("fast", _network("fast"), "our real-time network (low-resolution affine transform + detail)", True)
register_enhancer("default", _network("default"), "the shipped default model (= fast)", True)
register_enhancer("minires", _network("minires"), "the paper's MiniRes, as described (trained weights)", True)
register_enhancer("aodnet", _network("aodnet"), "AOD-Net, Li et al. 2017 (a baseline of the paper; trained weights)", True)
register_enhancer("mbllen", _network("mbllen"), "MBLLEN, Lv et al. 2018 (a baseline of the paper; trained weights)", True)
register_enhancer("attacker", _network("fast", shipped="attacker"),
                  "a reconstruction attacker for privacy audits: the default network trained for image fidelity "
                  "(PSNR/SSIM), not pose", True)
register_enhancer("minires-ref", _reference, "the authors' released MiniRes with their Keras weights (.h5)", True)

__all__ = ["Clahe", "DarkChannelPrior", "Enhancer", "Identity", "REGISTRY", "create_enhancer", "parse_spec",
           "register_enhancer"]
