"""``shadowpose enhance``: enhance image files, keeping their stems and pixel sizes."""

from __future__ import annotations

import os
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from ..errors import InputError
from ..io import load_image, write_image
from . import create_enhancer
from .inference import NetworkEnhancer, with_onnx_runtime


#: The smallest side an image may have: the networks' receptive fields and MBLLEN's valid
#: convolutions need this much (a smaller image is not a camera frame).
MIN_SIDE = 16


def enhance_files(paths: Sequence[Path], out: str | os.PathLike, spec: str = "default", batch_size: int = 8,
                  threads: int | None = None, onnx: bool = True, progress: bool = True) -> int:
    """Enhance ``paths`` into ``out/<stem>.png``; returns the number of images written.

    Networks run in batches of same-size images, with ONNX Runtime when it is installed
    (the network is exported to a temporary file first) and PyTorch otherwise.
    """
    seen: dict[str, Path] = {}
    for p in paths:
        if p.stem in seen:
            raise InputError(f"{p}: has the same stem as {seen[p.stem]}; outputs are named by stem")
        seen[p.stem] = p
    enhancer = create_enhancer(spec)
    tmpdir = None
    if isinstance(enhancer, NetworkEnhancer):
        if threads:
            import torch

            torch.set_num_threads(threads)
        if onnx:
            enhancer, tmpdir = with_onnx_runtime(enhancer, threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done = 0
    bar = tqdm(total=len(paths), desc=f"enhance {spec}", unit="img", disable=not progress or None, file=sys.stderr)
    try:
        pending: dict[tuple, list] = defaultdict(list)

        def flush(key):
            items = pending.pop(key)
            imgs = [im for _, im in items]
            results = enhancer.enhance_batch(imgs) if hasattr(enhancer, "enhance_batch") else \
                [enhancer.enhance(im) for im in imgs]
            for (p, _), res in zip(items, results):
                write_image(out / f"{p.stem}.png", res)
            bar.update(len(items))
            return len(items)

        for p in paths:
            img = load_image(p)
            if min(img.shape[:2]) < MIN_SIDE:
                raise InputError(f"{p}: {img.shape[1]}x{img.shape[0]} is too small to enhance "
                                 f"(at least {MIN_SIDE}x{MIN_SIDE})")
            key = img.shape
            pending[key].append((p, img))
            if len(pending[key]) >= batch_size:
                done += flush(key)
        for key in list(pending):
            done += flush(key)
    finally:
        bar.close()
        if tmpdir is not None:
            tmpdir.cleanup()
    return done
