"""The film network's engines on an idle CPU and beside CPU-bound neighbours.

Usage (nothing else of yours running):
    .venv/bin/python benchmarks/stream/engines_under_load.py [--backend openpose-film-fast] [--size 256x192]
        [--busy 0 1] [--passes 60]

1. One network pass (no grouping) at --size, median and 90th percentile ms over --passes: ONNX
   Runtime with 1 or 2 intra-op threads, its threads spinning (ONNX Runtime's default) or not
   (shadowpose's sessions, `pose.onnx_runtime.session_options`); cv2.dnn reading the network
   exported to ONNX with a fixed input size (it cannot read the dynamic-size export); PyTorch.
2. Frames per second of whole `predict` calls (network and grouping) over real covered frames,
   one call at a time against one per core in threads (what `run`'s pose workers do).

Each under --busy N CPU-bound neighbour processes (`while True: pass`), side by side.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from shadowpose.pose import create_estimator, parse_backend, shipped_weights
from shadowpose.pose.openpose import parse_resolution


def ort_session(path: Path, threads: int, spin: bool):
    import onnxruntime as ort

    options = ort.SessionOptions()   # as pose.onnx_runtime.session_options, spinning or not
    options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
    options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    return lambda blob: session.run(None, {"bgr": blob})[0]


def passes(fn, blob, n: int) -> tuple[float, float]:
    for _ in range(5):
        fn(blob)
    ms = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn(blob)
        ms.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ms)), float(np.percentile(ms, 90))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="openpose-film-fast")
    ap.add_argument("--size", default="256x192", help="network input WxH (multiples of 16)")
    ap.add_argument("--busy", type=int, nargs="+", default=[0, 1], help="neighbour processes (default: 0 1)")
    ap.add_argument("--passes", type=int, default=60)
    ap.add_argument("--video", default="bench_out/stream/film_640x480_L2.mp4",
                    help="covered frames for part 2 (benchmarks/stream/stream_speed.py makes this one)")
    args = ap.parse_args()
    import torch

    from shadowpose.pose.torch_openpose import export_onnx, load_weights

    w, h = parse_resolution(args.size)
    name, weights = parse_backend(args.backend)
    net, _ = load_weights(weights or shipped_weights(name))
    folder = Path(tempfile.mkdtemp(prefix="shadowpose-engines-"))
    dynamic = export_onnx(net, folder / "dynamic.onnx")
    fixed = folder / "fixed.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the tracer's notes on the padding's Python arithmetic
        torch.onnx.export(net.eval(), torch.zeros(1, 3, h, w), str(fixed), input_names=["bgr"], output_names=["maps"],
                          opset_version=17, dynamo=False)
    cv2_net = cv2.dnn.readNetFromONNX(str(fixed))
    blob = np.random.default_rng(0).uniform(0, 255, (1, 3, h, w)).astype(np.float32)

    def cv2_run(threads):
        def run(b):
            cv2.setNumThreads(threads)
            cv2_net.setInput(b)
            return cv2_net.forward()
        return run

    def torch_run(threads):
        def run(b):
            torch.set_num_threads(threads)
            with torch.no_grad():
                return net(torch.from_numpy(b)).numpy()
        return run

    engines = {f"ONNX Runtime, {t} thread{'s' if t > 1 else ''}, {'spinning' if s else 'not spinning'}":
               ort_session(dynamic, t, s) for t in (2, 1) for s in (True, False)}
    engines.update({f"cv2.dnn (fixed-size ONNX), {t} thread{'s' if t > 1 else ''}": cv2_run(t) for t in (2, 1)})
    engines.update({f"PyTorch, {t} thread{'s' if t > 1 else ''}": torch_run(t) for t in (2, 1)})

    cap = cv2.VideoCapture(args.video)
    frames = []
    while len(frames) < 100:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.resize(np.ascontiguousarray(bgr[:, :, ::-1]), (w, h), interpolation=cv2.INTER_AREA))
    estimators = {t: create_estimator(args.backend, net_resolution=args.size, threads=t) for t in (1, 2)}
    cores = os.cpu_count() or 1

    def predict_fps(threads, workers):
        est = estimators[threads]
        cv2.setNumThreads(threads)
        for f in frames[:4]:
            est.predict(f)
        t0 = time.perf_counter()
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(est.predict, frames * 2))
        return 2 * len(frames) / (time.perf_counter() - t0)

    print(f"{args.backend} at {args.size}, os.cpu_count() = {cores}\n")
    print("| neighbours | engine | median ms | p90 ms |")
    print("|---|---|---|---|")
    results = []
    for busy in args.busy:
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
        try:
            time.sleep(0.5)
            for label, fn in engines.items():
                med, p90 = passes(fn, blob, args.passes)
                print(f"| {busy} | {label} | {med:.1f} | {p90:.1f} |", flush=True)
            if frames:
                results.append((busy, "one call at a time, 2 threads", predict_fps(2, 1)))
                results.append((busy, f"{cores} calls at once (pose workers), 1 thread each", predict_fps(1, cores)))
                results.append((busy, "one call at a time, 1 thread", predict_fps(1, 1)))
        finally:
            for p in hogs:
                p.kill()
                p.wait()
    if results:
        print("\n| neighbours | predict (network + grouping) on covered frames | frames/s |")
        print("|---|---|---|")
        for busy, label, fps in results:
            print(f"| {busy} | {label} | {fps:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
