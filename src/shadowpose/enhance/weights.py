"""Saving and loading network weights as safetensors, with the architecture in the metadata.

A weights file is self-describing: its safetensors metadata holds ``arch`` (a name of
:data:`shadowpose.enhance.nets.ARCHITECTURES`), ``kwargs`` (JSON) and free-form
provenance (film version, training steps and time), so ``--enhancer fast:PATH`` needs
nothing else. Nothing here unpickles.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from ..errors import ModelError, ShadowposeError
from ..io import atomic_path
from .nets import check_architecture, create_model


def save_weights(path: str | os.PathLike, model: torch.nn.Module, arch: str, kwargs: dict | None = None,
                 **provenance) -> Path:
    """Write ``model``'s state dict to ``path`` (safetensors, atomically)."""
    meta = {"arch": arch, "kwargs": json.dumps(kwargs or {}), "format": "shadowpose-enhancer-1"}
    meta.update({k: json.dumps(v) for k, v in provenance.items()})
    state = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        save_file(state, str(tmp), metadata=meta)
    return Path(path)


def read_metadata(path: str | os.PathLike) -> dict:
    """The metadata of a weights file (values JSON-decoded where possible)."""
    from safetensors import safe_open

    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such weights file")
    try:
        with safe_open(str(p), framework="pt") as f:
            meta = f.metadata() or {}
    except (SafetensorError, OSError, ValueError) as exc:
        raise ModelError(f"{p}: not a safetensors weights file ({exc})") from None
    out = {}
    for k, v in meta.items():
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def load_model(path: str | os.PathLike, expected_arch: str | None = None) -> tuple[torch.nn.Module, dict]:
    """Build the network a weights file describes and load it (eval mode).

    Raises:
        ModelError: not a shadowpose weights file, another architecture than
            ``expected_arch``, or tensors that do not fit.
    """
    meta = read_metadata(path)
    arch = meta.get("arch")
    if not arch:
        raise ModelError(f"{path}: has no 'arch' in its metadata (not a shadowpose enhancer weights file)")
    if expected_arch and arch != expected_arch and not (expected_arch == "default" and arch == "fast"):
        raise ModelError(f"{path}: holds a {arch!r} network, not {expected_arch!r}")
    kwargs = meta.get("kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ModelError(f"{path}: damaged metadata (kwargs is {kwargs!r}, not a JSON object)")
    try:
        check_architecture(arch, kwargs)   # shapes only: a huge width is refused, not allocated
        model = create_model(arch, **kwargs)
    except (TypeError, ValueError, RuntimeError, ShadowposeError) as exc:   # e.g. a negative width
        raise ModelError(f"{path}: its metadata describes no network shadowpose can build ({exc})") from None
    try:
        model.load_state_dict(load_file(str(path)))
    except (RuntimeError, SafetensorError) as exc:
        raise ModelError(f"{path}: weights do not fit the {arch} network ({str(exc).splitlines()[0]})") from None
    return model.eval(), meta
