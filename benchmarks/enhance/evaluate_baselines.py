"""Shadow (no enhancement), CLAHE and DCP on the test split, both pose backends, with SSEQ.

Usage:
    SHADOWPOSE_SSEQ_MODEL=../shared/models/sseq/model.mat \\
    .venv/bin/python benchmarks/enhance/evaluate_baselines.py [--data ../shared/data/coco_person] [--out bench_out/eval]

Makes the test-split pair folder once (`shadowpose simulate … --split test --seed 0`), then
runs `shadowpose evaluate` for every enhancer × backend (SSEQ and BRISQUE once, on the
openpose runs), and prints the Markdown tables of docs/benchmarks/enhancement.md. Each run's full
report is in OUT/<enhancer>-<backend>/report.md. Resumable like evaluate itself.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import iter_image_paths
from shadowpose.pose.formats import CocoGroundTruth


def f(v, d=3):
    return "—" if v is None else f"{v:.{d}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--out", default="bench_out/eval")
    ap.add_argument("--enhancers", nargs="+", default=["none", "clahe", "dcp"])
    ap.add_argument("--backends", nargs="+", default=["openpose", "mediapipe"])
    args = ap.parse_args()
    data, out = Path(args.data), Path(args.out)
    pairs = out / "pairs_test"
    gt = CocoGroundTruth(data / "person_keypoints.json")
    t0 = time.time()
    simulate_folder(iter_image_paths([data / "images"]), pairs, layers=(1, 2, 3), seed=0, gt=gt, split="test")
    results = {}
    for backend in args.backends:
        for enh in args.enhancers:
            cfg = EvalConfig(enhancer=enh, backend=backend, sseq=backend == "openpose", brisque=backend == "openpose")
            results[(enh, backend)] = evaluate_pairs(pairs, out / f"{enh}-{backend}", cfg)
    print(f"\n{len(gt.images)} photos → test split pairs in {pairs}; {time.time() - t0:.0f} s\n")
    print("| backend | enhancer | layers | KR | DR | SmAP | OKS AP clear | OKS AP test | PSNR | SSIM |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (enh, backend), m in results.items():
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            print(f"| {backend} | {enh} | {n} | {f(g['kr'])} | {f(g['dr'])} | {f(g['smap'])} | "
                  f"{f(g.get('oks_ap_clear'))} | {f(g.get('oks_ap_test'))} | {f(g['psnr'], 2)} | {f(g['ssim'])} |")
    print("\n| enhancer | layers | SSEQ clear | SSEQ test | SR | BRISQUE clear | BRISQUE test |")
    print("|---|---|---|---|---|---|---|")
    for (enh, backend), m in results.items():
        if backend != "openpose":
            continue
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            print(f"| {enh} | {n} | {f(g['sseq_clear'], 2)} | {f(g['sseq_test'], 2)} | {f(g['sr'])} | "
                  f"{f(g['brisque_clear'], 2)} | {f(g['brisque_test'], 2)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
