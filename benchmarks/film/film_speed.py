"""Speed of the film simulator at 640x480 on one CPU core.

Usage:
    .venv/bin/python benchmarks/film/film_speed.py [--repeats 60]

Times ``shadowpose.film.simulate`` (sampling a film and its noise fields, rendering, the
camera's JPEG) per layer count on one thread (cv2.setNumThreads(1)), and the torch version
(``render_torch``, no JPEG) for comparison. Prints images/s from the median and the best
time: this is a shared virtual machine, on which medians move between runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import cv2
import numpy as np
import torch

from shadowpose.demo import demo_image
from shadowpose.film import sample_fields, sample_params, simulate
from shadowpose.film.forward_torch import render_torch


def bench(fn, repeats):
    for i in range(5):  # warm-up: allocator, caches, the noise bank
        fn(i)
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=60)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    img = cv2.resize(demo_image(), (640, 480), interpolation=cv2.INTER_LINEAR)
    img_t = torch.from_numpy(img).permute(2, 0, 1).contiguous()
    print("\n640x480, 1 thread, median / best of", args.repeats, "\n")
    print("| layers | numpy `simulate` (ms) | images/s | torch `render_torch` (ms) |")
    print("|---|---|---|---|")
    # Warm-up: the 41 possible gamma values' encoding tables are built once per process.
    for i in range(100):
        simulate(img, 3, 1000 + i)
    for n in (1, 2, 3):
        med, best = bench(lambda i: simulate(img, n, i), args.repeats)

        def torch_run(i):
            g = np.random.default_rng(i)
            p = sample_params(g, n)
            render_torch(img_t, p, sample_fields(g, p, 480, 640))

        tmed, tbest = bench(torch_run, max(10, args.repeats // 3))
        print(f"| {n} | {med * 1e3:.1f} / {best * 1e3:.1f} | {1 / med:.0f} / {1 / best:.0f} | "
              f"{tmed * 1e3:.1f} / {tbest * 1e3:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
