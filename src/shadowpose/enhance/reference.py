"""The authors' released MiniRes weights (Keras 2.3, HDF5) and their pre/post-processing.

``--enhancer minires-ref:PATH/200_.h5``. The file is read with h5py (no Keras needed):
27 convs ``model_6/conv2d_{1..27}/{kernel:0, bias:0}``, kernels HWIO → PyTorch OIHW. Their
test script's processing, reproduced here so their model is a fair baseline:

1. the image as OpenCV BGR;
2. letterboxed to 256x256: the longer side resized to 256, centred on grey (128);
3. scaled to [−1, 1] (x / 127.5 − 1);
4. the network's last stage output, stretched per channel from its min..max to 0..255;
5. (ours, to compare at the input's resolution) the letterbox window cut out and resized
   back to the input's size.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import torch

from ..checks import check_image
from ..errors import ModelError
from .nets import MiniResRef

SIZE = 256
N_CONVS = 27


def read_keras_kernels(path: str | os.PathLike) -> list[tuple[np.ndarray, np.ndarray]]:
    """(kernel HWIO, bias) of conv2d_1 … conv2d_27 from the authors' HDF5 weights."""
    import h5py

    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such file (the authors' MiniRes weights, e.g. 200_.h5)")
    try:
        with h5py.File(p, "r") as f:
            group = f["model_6"]
            return [(np.asarray(group[f"conv2d_{k}"]["kernel:0"]), np.asarray(group[f"conv2d_{k}"]["bias:0"]))
                    for k in range(1, N_CONVS + 1)]
    except (OSError, KeyError) as exc:
        raise ModelError(f"{p}: not the authors' MiniRes weights ({exc})") from None


def load_reference(path: str | os.PathLike) -> MiniResRef:
    """A :class:`MiniResRef` with the authors' weights (eval mode)."""
    net = MiniResRef()
    layers = read_keras_kernels(path)
    for conv, (kernel, bias) in zip(net.convs(), layers):
        w = torch.from_numpy(np.ascontiguousarray(kernel.transpose(3, 2, 0, 1)))
        if w.shape != conv.weight.shape:
            raise ModelError(f"{path}: layer shape {tuple(kernel.shape)} does not fit {tuple(conv.weight.shape)}")
        with torch.no_grad():
            conv.weight.copy_(w)
            conv.bias.copy_(torch.from_numpy(bias))
    return net.eval()


def letterbox(bgr: np.ndarray, size: int = SIZE) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """Fit the longer side to ``size``, centre on grey 128; returns (image, (x0, y0, w, h))."""
    h, w = bgr.shape[:2]
    s = size / max(h, w)
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    canvas = np.full((size, size, 3), 128, np.uint8)
    x0, y0 = (size - nw) // 2, (size - nh) // 2
    canvas[y0:y0 + nh, x0:x0 + nw] = cv2.resize(bgr, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return canvas, (x0, y0, nw, nh)


def stretch(out: np.ndarray) -> np.ndarray:
    """Per-channel min..max → 0..255 of an (H, W, C) float output (their post-processing)."""
    lo = out.min(axis=(0, 1), keepdims=True)
    hi = out.max(axis=(0, 1), keepdims=True)
    return np.clip((out - lo) / np.maximum(hi - lo, 1e-8) * 255.0 + 0.5, 0, 255).astype(np.uint8)


class ReferenceEnhancer:
    """The authors' network with their processing; ``enhance(rgb)`` keeps the input's size."""

    name = "minires-ref"

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.net = load_reference(path)

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        check_image(rgb)
        h, w = rgb.shape[:2]
        boxed, (x0, y0, nw, nh) = letterbox(np.ascontiguousarray(rgb[:, :, ::-1]))
        x = torch.from_numpy(boxed.astype(np.float32) / 127.5 - 1.0).permute(2, 0, 1)[None]
        with torch.no_grad():
            out = self.net(x)[0].permute(1, 2, 0).numpy()
        bgr = stretch(out)[y0:y0 + nh, x0:x0 + nw]
        return np.ascontiguousarray(cv2.resize(bgr, (w, h), interpolation=cv2.INTER_LINEAR)[:, :, ::-1])
