"""Enhancers: turn a film ("shadow") image into one on which pose estimation works again.

One registry (:data:`ENHANCERS`), one spec everywhere: ``NAME[:WEIGHTS]`` (CLI: ``--enhancer NAME[:WEIGHTS]``),
e.g. ``none``, ``clahe``, ``dcp``. Every enhancer maps an HxWx3 uint8 RGB image to an
HxWx3 uint8 RGB image of the same size (``enhance(rgb)``).

>>> from shadowpose.enhance import create_enhancer
>>> create_enhancer("clahe").name
'clahe'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ..checks import check_image
from ..errors import InputError
from ..registry import Registry, ShippedWeights


@runtime_checkable
class Enhancer(Protocol):
    name: str

    def enhance(self, rgb: np.ndarray) -> np.ndarray: ...


@dataclass
class Identity:
    """``none``: the image as the camera gave it (the shadow baseline)."""

    name: str = "none"

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        return check_image(rgb)


#: Every enhancer by name: ``factory(weights_path_or_None) -> Enhancer``.
ENHANCERS = Registry("enhancer")
MODELS_DIR = Path(__file__).resolve().parent / "models"


def _shipped(name: str, sha256: str, run: str) -> ShippedWeights:
    return ShippedWeights(MODELS_DIR / f"{name}.safetensors", sha256, run)


#: The trained weights that ship in the package (their runs are in the repository's training/).
SHIPPED = {
    "fast": _shipped("fast", "e50be11562b76b161f460f54bb9ec3e4ba1159e0b9f5f20d3006947902da5e91", "training/fast"),
    "minires": _shipped("minires", "174f5da9b7c200f379c60a5d17f9b09e6f50585f450955534f96c5c18e090b89",
                        "training/minires-haze-film-15min"),
    "aodnet": _shipped("aodnet", "0346d9a5740147f15187cac3cd5698e897fd15220999d6a5581199ae73be5e34",
                       "training/aodnet-20min"),
    "mbllen": _shipped("mbllen", "4bbb8f5d2db83c9be295a45996e0540533701012717af3ffbb8eddc4b3536f16",
                       "training/mbllen-30min"),
    "attacker": _shipped("attacker", "54143ee978dedaacc3ced80eb732018138f712f4471a1137db6cbbd79e1f35a1",
                         "training/attacker-fidelity"),
}


def shipped_weights(name: str) -> Path | None:
    """The installed weights file of an enhancer name (``default`` = ``fast``), or None."""
    if name not in ENHANCERS:
        return None
    w = ENHANCERS.get(name).weights
    return w.file if w is not None and w.file.is_file() else None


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
    entry = ENHANCERS.get(name)
    if weights is not None and not entry.takes_weights:
        raise InputError(f"enhancer {name!r} takes no weights (got {spec!r})")
    return entry.factory(weights)


def weights_path(spec: str) -> Path | None:
    """The weights file an enhancer spec uses: its own path, else the packaged weights of its
    name (None for weightless enhancers or a missing file)."""
    name, weights = parse_spec(spec)
    path = Path(weights) if weights is not None else shipped_weights(name)
    return path if path is not None and path.is_file() else None


def weights_fingerprint(spec: str) -> str | None:
    """SHA-256 of the weights file an enhancer spec uses (None for weightless enhancers)."""
    from ..io.files import sha256_of

    path = weights_path(spec)
    return sha256_of(path) if path is not None else None


def _classical(cls):
    def factory(weights):
        return cls()

    return factory


from .classical import Clahe, DarkChannelPrior  # noqa: E402


def _network(arch: str, name: str):
    """A network enhancer of architecture ``arch`` called ``name``; without a path it loads
    the weights shipped for ``name`` (checksum verified)."""

    def factory(weights):
        from ..errors import ModelError
        from .inference import NetworkEnhancer, OnnxEnhancer
        from .weights import load_model

        if weights is None:
            if shipped_weights(name) is None:
                raise ModelError(f"enhancer {name!r} has no weights installed with the package: "
                                 f"--enhancer {name}:PATH (train them with `shadowpose train`)")
            weights = str(ENHANCERS.get(name).weights.verified())
        if str(weights).endswith(".onnx"):
            return OnnxEnhancer(weights, name=name, expected_arch=arch)
        model, meta = load_model(weights, expected_arch=arch)
        return NetworkEnhancer(model, name, meta=meta)

    return factory


def _reference(weights):
    from ..errors import ModelError
    from .reference import ReferenceEnhancer

    if weights is None:
        raise ModelError("enhancer 'minires-ref' needs the authors' weights: --enhancer minires-ref:PATH/200_.h5")
    return ReferenceEnhancer(weights)


ENHANCERS.add("none", lambda w: Identity(), "no enhancement: the film image itself")
ENHANCERS.add("clahe", _classical(Clahe), "CLAHE on the CIELAB lightness (classical)")
ENHANCERS.add("dcp", _classical(DarkChannelPrior), "dark-channel-prior dehazing, He et al. 2009 (classical)")
ENHANCERS.add("fast", _network("fast", "fast"), "our real-time network (low-resolution affine transform + detail)",
              weights=SHIPPED["fast"])
ENHANCERS.add("default", _network("fast", "default"), "the shipped default model (= fast)", weights=SHIPPED["fast"])
ENHANCERS.add("minires", _network("minires", "minires"), "the paper's MiniRes, as described (trained weights)",
              weights=SHIPPED["minires"])
ENHANCERS.add("aodnet", _network("aodnet", "aodnet"), "AOD-Net, Li et al. 2017 (a baseline of the paper)",
              weights=SHIPPED["aodnet"])
ENHANCERS.add("mbllen", _network("mbllen", "mbllen"), "MBLLEN, Lv et al. 2018 (a baseline of the paper)",
              weights=SHIPPED["mbllen"])
ENHANCERS.add("attacker", _network("fast", "attacker"),
              "a reconstruction attacker for privacy audits: the default network trained for image fidelity "
              "(PSNR/SSIM), not pose", weights=SHIPPED["attacker"])
ENHANCERS.add("minires-ref", _reference, "the authors' released MiniRes with their Keras weights (.h5)",
              takes_weights=True)

__all__ = ["ENHANCERS", "SHIPPED", "Clahe", "DarkChannelPrior", "Enhancer", "Identity", "create_enhancer",
           "parse_spec", "shipped_weights", "weights_fingerprint", "weights_path"]
