"""Parameters, multiply-accumulates and CPU latency of the enhancement networks.

Usage:
    .venv/bin/python benchmarks/enhance/enhancer_speed.py [--threads 2]

Pause any training first (kill -STOP <pid>; kill -CONT <pid> after): it shares the cores.
Times one image per call (batch 1) at 256x256 and 640x480, PyTorch (inference mode) and,
for fast, ONNX Runtime; random weights (the cost does not depend on them).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from shadowpose.enhance.inference import OnnxEnhancer, export_onnx
from shadowpose.enhance.nets import count_macs, count_parameters, create_model


def bench(fn, repeats):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, min(times) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--archs", nargs="+", default=["fast", "minires", "minires-ref", "aodnet", "mbllen"])
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    sizes = [(256, 256), (480, 640)]
    print(f"\n{args.threads} threads, batch 1, median / best ms (frames/s from the median)\n")
    print("| network | parameters | MACs 256x256 | MACs 640x480 | PyTorch 256x256 | PyTorch 640x480 | ONNX Runtime 256x256 | ONNX Runtime 640x480 |")
    print("|---|---|---|---|---|---|---|---|")
    for arch in args.archs:
        net = create_model(arch).eval()
        macs = [count_macs(net, h, w) for h, w in sizes]
        cells = []
        for h, w in sizes:
            x = torch.rand(1, 3, h, w)
            reps = 30 if arch in ("fast", "aodnet") else 2
            with torch.inference_mode():
                med, best = bench(lambda: net(x), reps)
            cells.append(f"{med:.1f} / {best:.1f} ({1000 / med:.0f} fps)")
        onnx_cells = ["—", "—"]
        if arch in ("fast", "aodnet"):
            with tempfile.TemporaryDirectory() as tmp:
                enh = OnnxEnhancer(export_onnx(net, Path(tmp) / "m.onnx"), threads=args.threads)
                onnx_cells = []
                for h, w in sizes:
                    x = np.random.rand(1, 3, h, w).astype(np.float32)
                    med, best = bench(lambda: enh.session.run(None, {"image": x}), 30)
                    onnx_cells.append(f"{med:.1f} / {best:.1f} ({1000 / med:.0f} fps)")
        print(f"| {arch} | {count_parameters(net):,} | {macs[0] / 1e9:.3f} G | {macs[1] / 1e9:.3f} G | "
              f"{cells[0]} | {cells[1]} | {onnx_cells[0]} | {onnx_cells[1]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
