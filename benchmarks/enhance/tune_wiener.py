"""Tune the Wiener attack's regulariser K per number of layers on the COCO *train* split.

Usage:
    .venv/bin/python benchmarks/enhance/tune_wiener.py [--data ../shared/data/coco_person] [--limit 30]

Simulates film pairs (seed 1, so not the test split's films) for the first ``--limit`` train
photos, runs :func:`shadowpose.privacy.attacks.wiener_attack` with each K of the grid, and prints the
mean PSNR to the clear image per K and layer count; the best K per layer count is what
``shadowpose.privacy.attacks.WIENER_K`` holds. The test split is never looked at.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from shadowpose.data import PairFolder, in_split
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import iter_image_paths
from shadowpose.metrics.quality import psnr
from shadowpose.pose.formats import CocoGroundTruth
from shadowpose.privacy.attacks import wiener_attack

GRID = (3e-3, 1e-2, 2e-2, 3e-2, 5e-2, 1e-1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--limit", type=int, default=30, help="train photos used (default 30)")
    args = ap.parse_args()
    data = Path(args.data)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    train = [p for p in iter_image_paths([data / "images"]) if in_split(gt.image_id(p), "train")][: args.limit]
    with tempfile.TemporaryDirectory() as tmp:
        simulate_folder(train, tmp, seed=1, progress=False)
        scores = {(n, k): [] for n in (1, 2, 3) for k in GRID}
        film = {n: [] for n in (1, 2, 3)}
        for pair in PairFolder(tmp):
            clear, shadow = pair.load()
            film[pair.layers].append(psnr(clear, shadow))
            for k in GRID:
                scores[(pair.layers, k)].append(psnr(clear, wiener_attack(shadow, pair.layers, k)))
    print(f"{len(train)} train photos; mean PSNR (dB) to the clear image\n")
    print("| layers | film | " + " | ".join(f"K={k:g}" for k in GRID) + " | best K |")
    print("|---|---|" + "---|" * len(GRID) + "---|")
    for n in (1, 2, 3):
        means = [float(np.mean(scores[(n, k)])) for k in GRID]
        best = GRID[int(np.argmax(means))]
        print(f"| {n} | {np.mean(film[n]):.2f} | " + " | ".join(f"{m:.2f}" for m in means) + f" | {best:g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
