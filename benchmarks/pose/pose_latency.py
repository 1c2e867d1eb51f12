"""Latency of the pose backends per image on this machine's CPU.

Usage:
    .venv/bin/python benchmarks/pose/pose_latency.py [--threads 2] [--repeats 30]

For input images of 256x256 and 640x480 (scikit-image's astronaut, resized), times
``predict`` end to end (resize, network, upsampling, peak finding and grouping) and, for
openpose, the network alone. Prints a Markdown table of medians and minima: on a shared
(virtual) machine the median moves by ±30 % between runs, the minimum much less.
Stop other work on the machine first: a background job on the same cores skews the numbers.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time

import cv2
import numpy as np

from shadowpose.demo import demo_image
from shadowpose.pose import create_estimator


def timeit(fn, repeats: int, warmup: int = 3) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    times.sort()
    return statistics.median(times) * 1e3, times[0] * 1e3


def film_network_latency(rgb: np.ndarray, args) -> int:
    """openpose (cv2.dnn) beside openpose-film (ONNX Runtime) on a 640x480 frame."""
    print(f"\n{platform.processor() or platform.machine()}, {args.threads} threads, 640x480 frame, "
          f"median / minimum of {args.repeats} runs\n")
    print("| backend (engine) | net resolution | network only (ms) | predict end to end (ms) |")
    print("|---|---|---|---|")
    for res in ("256x192", "320x240", "432x368"):
        for backend in ("openpose", "openpose-film"):
            est = create_estimator(backend, net_resolution=res, threads=args.threads)
            net = timeit(lambda: est.infer_maps(rgb), args.repeats)
            full = timeit(lambda: est.predict(rgb), args.repeats)
            print(f"| {backend} ({est.engine}) | {res} | {net[0]:.1f} / {net[1]:.1f} | {full[0]:.1f} / {full[1]:.1f} |",
                  flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--film-only", action="store_true",
                    help="only openpose (cv2.dnn) beside openpose-film (ONNX Runtime) at the pipeline's input sizes")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)

    photo = demo_image()
    if args.film_only:
        return film_network_latency(cv2.resize(photo, (640, 480), interpolation=cv2.INTER_LINEAR), args)
    images = {"256x256": cv2.resize(photo, (256, 256), interpolation=cv2.INTER_AREA),
              "640x480": cv2.resize(photo, (640, 480), interpolation=cv2.INTER_LINEAR)}
    rows = []
    for size, rgb in images.items():
        h, w = rgb.shape[:2]
        for res in (f"{w}x{h}", "432x368"):
            est = create_estimator("openpose", net_resolution=res)
            net_ms = timeit(lambda: est.infer_maps(rgb), args.repeats)
            all_ms = timeit(lambda: est.predict(rgb), args.repeats)
            nw, nh = est.infer_maps(rgb)[2]
            rows.append((size, f"openpose, net {res} (input {nw}x{nh})", net_ms, all_ms, len(est.predict(rgb))))
        mp_est = create_estimator("mediapipe")
        ms = timeit(lambda: mp_est.predict(rgb), args.repeats)
        rows.append((size, "mediapipe (BlazePose full, 1 person)", None, ms, len(mp_est.predict(rgb))))
        mp_est.close()
    print(f"\n{platform.processor() or platform.machine()}, {args.threads} threads "
          f"(cv2.setNumThreads), median / minimum of {args.repeats} runs\n")
    print("| image | backend | network only (ms) | predict end to end (ms) | people |")
    print("|---|---|---|---|---|")
    for size, name, net, full, n in rows:
        net_s = f"{net[0]:.1f} / {net[1]:.1f}" if net else "—"
        print(f"| {size} | {name} | {net_s} | {full[0]:.1f} / {full[1]:.1f} | {n} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
