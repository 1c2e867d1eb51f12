"""The pose networks' ONNX graph: one ``Conv`` per layer against a ``Pad`` node before each.

Usage:
    .venv/bin/python benchmarks/pose/export_graph.py [--sizes 320x240 352x272 432x368] [--threads 1 2]
        [--rounds 3] [--busy 0]

Exports each shipped film network (and the 4-stage cut) twice: as shadowpose exports it now
(:data:`~shadowpose.pose.onnx_runtime.EXPORT_VERSION` 2: each "SAME" padding is the ``pads``
attribute of its ``Conv``) and as version 1 did (the exporter's own translation of ``F.pad``:
a ``Pad`` node before 30 of the 63 convolutions, which ONNX Runtime neither fuses nor runs in
its blocked NCHWc layout). Checks that the two give the same maps, then times them side by
side on a covered 640x480 frame's network input: for every size and thread count, the two
graphs alternate, ``--rounds`` rounds of 30 passes each (medians), ONNX Runtime sessions as
``run`` makes them (not spinning).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from shadowpose.demo import demo_image
from shadowpose.film import simulate
from shadowpose.pose import SHIPPED
from shadowpose.pose import torch_openpose
from shadowpose.pose.onnx_runtime import session_options
from shadowpose.pose.torch_openpose import export_onnx, first_stages, load_weights

NETWORKS = {"openpose-film-fast": ("openpose-film-fast", None), "openpose-film-4": ("openpose-film", 4),
            "openpose-film": ("openpose-film", None)}


def export_version_1(model, path: Path) -> Path:
    """``model`` exported as EXPORT_VERSION 1 did: F.pad then an unpadded convolution."""
    padded = torch_openpose._PaddedConv

    class Unfused:   # traced as it runs: F.pad's own export, a Pad node
        apply = staticmethod(torch_openpose.pad_then_conv)

    torch_openpose._PaddedConv = Unfused
    try:
        return export_onnx(model, path)
    finally:
        torch_openpose._PaddedConv = padded


def median_ms(session, blob, passes: int = 30) -> float:
    for _ in range(3):
        session.run(None, {"bgr": blob})
    times = []
    for _ in range(passes):
        t = time.perf_counter()
        session.run(None, {"bgr": blob})
        times.append((time.perf_counter() - t) * 1000)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="+", default=["320x240", "352x272", "432x368"])
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--networks", nargs="+", default=list(NETWORKS), choices=list(NETWORKS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--busy", type=int, default=0, help="CPU-bound neighbour processes while timing (default 0)")
    args = ap.parse_args()
    import onnx
    import onnxruntime as ort
    import torch

    frame = cv2.resize(simulate(demo_image(), 2, rng=0), (640, 480))[:, :, ::-1].astype(np.float32)
    folder = Path(tempfile.mkdtemp(prefix="export-graph-"))
    neighbours = []
    try:
        graphs = {}
        for name in args.networks:
            weights, stages = NETWORKS[name]
            model, _ = load_weights(SHIPPED[weights].verified())
            model = model if stages is None else first_stages(model, stages)
            v2 = export_onnx(model, folder / f"{name}-v2.onnx")
            v1 = export_version_1(model, folder / f"{name}-v1.onnx")
            ops = {v: sum(n.op_type == "Pad" for n in onnx.load(str(p)).graph.node) for v, p in (("v1", v1), ("v2", v2))}
            graphs[name] = (v1, v2)
            blob = np.ascontiguousarray(cv2.resize(frame, (352, 272)).transpose(2, 0, 1)[None])
            with torch.no_grad():
                ref = model(torch.from_numpy(blob)).numpy()
            diffs = [float(np.abs(ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
                                  .run(None, {"bgr": blob})[0] - ref).max()) for p in (v1, v2)]
            print(f"{name}: Pad nodes v1 {ops['v1']}, v2 {ops['v2']}; largest map difference against PyTorch "
                  f"v1 {diffs[0]:.2e}, v2 {diffs[1]:.2e}", flush=True)
        neighbours = [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
                      for _ in range(args.busy)]
        print(f"\n{args.busy} CPU-bound neighbour(s); median ms of {args.rounds} rounds (each the median of 30 passes)")
        print("| network | size | threads | version 1 (Pad nodes) ms | version 2 (one Conv) ms | speed-up |")
        print("|---|---|---|---|---|---|")
        for name, (v1, v2) in graphs.items():
            for size in args.sizes:
                w, h = (int(v) for v in size.split("x"))
                blob = np.ascontiguousarray(cv2.resize(frame, (w, h)).transpose(2, 0, 1)[None])
                for threads in args.threads:
                    sessions = [ort.InferenceSession(str(p), session_options(threads), providers=["CPUExecutionProvider"])
                                for p in (v1, v2)]
                    rounds = [[median_ms(s, blob) for s in sessions] for _ in range(args.rounds)]
                    a, b = (statistics.median(r[i] for r in rounds) for i in (0, 1))
                    print(f"| {name} | {w}x{h} | {threads} | {a:.1f} | {b:.1f} | {a / b:.2f}x |", flush=True)
    finally:
        for p in neighbours:
            p.kill()
            p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
