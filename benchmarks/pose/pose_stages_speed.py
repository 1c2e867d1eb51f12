"""What a faster student would gain: mobilenet_thin's network time by number of stages.

Usage:
    .venv/bin/python benchmarks/pose/pose_stages_speed.py [--stages 6 3 2 1] [--repeats 20] [--threads 2]

Each network (the original's first N stages; weights do not change the cost) is exported to
ONNX with dynamic input sizes and timed with ONNX Runtime, the engine of `openpose-film`, on
a random input at 256x192 and 320x240 (the `run` sizes), all in one run, side by side.
Prints a Markdown table: median and minimum milliseconds per frame.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from shadowpose.pose.onnx_runtime import OnnxNetwork
from shadowpose.pose.torch_openpose import MobilenetThin, export_onnx

SIZES = ((256, 192), (320, 240))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stages", type=int, nargs="+", default=[6, 3, 2, 1])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print("| stages | " + " | ".join(f"{w}x{h} ms (median / min)" for w, h in SIZES) + " |")
    print("|---|" + "---|" * len(SIZES))
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.stages:
            path = export_onnx(MobilenetThin.from_graph(num_stages=n).eval(), Path(tmp) / f"stages{n}.onnx")
            net = OnnxNetwork(path, threads=args.threads)
            cells = []
            for w, h in SIZES:
                blob = (rng.random((1, 3, h, w)) * 255).astype(np.float32)
                for _ in range(3):
                    net(blob)
                times = []
                for _ in range(args.repeats):
                    t = time.perf_counter()
                    net(blob)
                    times.append((time.perf_counter() - t) * 1000)
                cells.append(f"{np.median(times):.1f} / {min(times):.1f}")
            print(f"| {n} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
