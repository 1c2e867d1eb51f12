"""Running trained enhancement networks: PyTorch, or ONNX Runtime when a model is exported.

``NetworkEnhancer`` runs a network at the image's own resolution (all of ours are fully
convolutional), so people keep their native-resolution detail. ``export_onnx`` writes a
model with dynamic batch, height and width; ``OnnxEnhancer`` runs such a file.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from ..checks import check_same_shape
from ..errors import ModelError
from ..io import atomic_path
from ..pose.onnx_runtime import onnx_available, session_options


def _check_batch(images: Sequence[np.ndarray]) -> None:
    for k, im in enumerate(images):
        check_same_shape(images[0], im, ("image 0", f"image {k}"))


def _to_tensor(batch: Sequence[np.ndarray]) -> torch.Tensor:
    arr = np.stack([np.ascontiguousarray(b) for b in batch]).astype(np.float32) / 255.0
    return torch.from_numpy(arr).permute(0, 3, 1, 2).contiguous()


def _to_uint8(t: np.ndarray) -> np.ndarray:
    return np.clip(t.transpose(0, 2, 3, 1) * 255.0 + 0.5, 0, 255).astype(np.uint8)


class NetworkEnhancer:
    """A trained network as an enhancer: HxWx3 uint8 RGB in, same size out.

    Args:
        model: a network mapping (B, 3, H, W) [0, 1] → (B, 3, H, W).
        name: the registry name, for reports.
        threads: torch threads (None: leave torch's setting).
    """

    def __init__(self, model: torch.nn.Module, name: str, threads: int | None = None, meta: dict | None = None) -> None:
        self.model = model.eval()
        self.name = name
        self.meta = meta or {}
        if threads:
            torch.set_num_threads(threads)

    def enhance_batch(self, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Enhance HxWx3 uint8 RGB images of one size together."""
        _check_batch(images)
        with torch.inference_mode():
            out = self.model(_to_tensor(images)).numpy()
        return list(_to_uint8(out))

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        return self.enhance_batch([rgb])[0]


#: The keys of an exported enhancer's ONNX metadata that hold its architecture and its kwargs
#: (JSON), as a weights file's metadata does.
ONNX_ARCH_KEY, ONNX_KWARGS_KEY = "arch", "kwargs"


def export_onnx(model: torch.nn.Module, path: str | os.PathLike, opset: int = 17, arch: str | None = None,
                kwargs: dict | None = None) -> Path:
    """Export ``model`` to ONNX with dynamic batch, height and width (atomically); ``arch`` (and
    its ``kwargs``) are recorded in the file's metadata, where :class:`OnnxEnhancer` checks them."""
    import json

    model = model.eval()
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and tracer notes
        torch.onnx.export(model, torch.rand(1, 3, 240, 320), str(tmp), input_names=["image"],
                          output_names=["enhanced"], opset_version=opset, dynamo=False,
                          dynamic_axes={"image": {0: "batch", 2: "height", 3: "width"},
                                        "enhanced": {0: "batch", 2: "height", 3: "width"}})
        if arch:
            import onnx

            graph = onnx.load(str(tmp))
            onnx.helper.set_model_props(graph, {ONNX_ARCH_KEY: _architecture(arch),
                                                ONNX_KWARGS_KEY: json.dumps(kwargs or {})})
            onnx.save(graph, str(tmp))
    return Path(path)


def _architecture(name: str) -> str:
    return "fast" if name == "default" else name


class OnnxEnhancer:
    """An exported network run by ONNX Runtime (CPU)."""

    def __init__(self, path: str | os.PathLike, name: str = "onnx", threads: int | None = None,
                 expected_arch: str | None = None) -> None:
        """``expected_arch``: refuse a file whose metadata records another architecture (files
        exported before the architecture was recorded carry none and are taken as they are)."""
        try:
            import onnxruntime as ort
        except ImportError:
            raise ModelError("onnxruntime is not installed (pip install onnxruntime)") from None
        p = Path(path)
        if not p.is_file():
            raise ModelError(f"{p}: no such ONNX file")
        try:   # options for a CPU shared with other work (no spinning threads): pose.onnx_runtime
            self.session = ort.InferenceSession(str(p), session_options(threads), providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ModelError(f"{p}: cannot load ONNX model ({str(exc).splitlines()[0]})") from None
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if [i.name for i in inputs] != ["image"] or len(inputs[0].shape) != 4 or inputs[0].shape[1] != 3 \
                or len(outputs) < 1 or len(outputs[0].shape) != 4 or outputs[0].shape[1] != 3:
            raise ModelError(f"{p}: not an exported enhancer (expects one input 'image' of (N, 3, H, W) and an "
                             "(N, 3, H, W) output; `shadowpose export` writes one)")
        self.arch = self.session.get_modelmeta().custom_metadata_map.get(ONNX_ARCH_KEY)
        if expected_arch and self.arch and self.arch != _architecture(expected_arch):
            raise ModelError(f"{p}: holds a {self.arch!r} network, not {_architecture(expected_arch)!r} "
                             f"(run it as --enhancer {self.arch}:{p})")
        self.name = name

    def enhance_batch(self, images: Sequence[np.ndarray]) -> list[np.ndarray]:
        _check_batch(images)
        out = self.session.run(None, {"image": _to_tensor(images).numpy()})[0]
        return list(_to_uint8(out))

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        return self.enhance_batch([rgb])[0]


def with_onnx_runtime(enhancer, threads: int | None = None):
    """A network enhancer moved to ONNX Runtime when it is installed (exported to a temporary
    folder), else unchanged. Returns (enhancer, the folder or None); the folder holds the
    model while it is used and is removed by ``cleanup()`` or when collected."""
    if not (isinstance(enhancer, NetworkEnhancer) and onnx_available()):
        return enhancer, None
    import tempfile

    tmpdir = tempfile.TemporaryDirectory(prefix="shadowpose-onnx-")
    path = export_onnx(enhancer.model, Path(tmpdir.name) / "model.onnx", arch=enhancer.meta.get("arch"),
                       kwargs=enhancer.meta.get("kwargs"))
    return OnnxEnhancer(path, enhancer.name, threads), tmpdir
