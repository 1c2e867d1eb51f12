"""KR, DR and SmAP by layers of every enhancer on the test split (openpose backend).

Usage:
    SHADOWPOSE_SSEQ_MODEL=../shared/models/sseq/model.mat \
    .venv/bin/python benchmarks/evaluate_networks.py [--out bench_out/eval]
        [--ref ../shared/models/reference_minires/200_.h5] [--default WEIGHTS]

Reuses the pair folder and the cached results of benchmarks/evaluate_baselines.py (run it
first, or this makes the pair folder itself), then evaluates the authors' released MiniRes
(their weights and processing) and the default model, and prints the table of
docs/BENCHMARKS.md with the KR gain over the film image at each layer count.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shadowpose.evaluate import EvalConfig, evaluate_pairs
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import iter_image_paths
from shadowpose.pose.formats import CocoGroundTruth


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--out", default="bench_out/eval")
    ap.add_argument("--ref", default="../shared/models/reference_minires/200_.h5")
    ap.add_argument("--default", default=None, help="weights of the default model (default: the shipped one)")
    args = ap.parse_args()
    out = Path(args.out)
    pairs = out / "pairs_test"
    if not (pairs / "meta.csv").exists():
        data = Path(args.data)
        simulate_folder(iter_image_paths([data / "images"]), pairs, seed=0,
                        gt=CocoGroundTruth(data / "person_keypoints.json"), split="test")
    specs = {"none": "none", "clahe": "clahe", "dcp": "dcp", "minires-ref": f"minires-ref:{args.ref}",
             "default": f"default:{args.default}" if args.default else "default"}
    results = {}
    for label, spec in specs.items():
        classical = label in ("none", "clahe", "dcp")  # same settings as evaluate_baselines.py: cached
        cfg = EvalConfig(enhancer=spec, sseq=classical, brisque=classical)
        results[label] = evaluate_pairs(pairs, out / f"{label}-openpose", cfg)
    base = results["none"]["by_layers"]
    print("\n| enhancer | layers | KR | KR gain over film | DR | SmAP | OKS AP enhanced |")
    print("|---|---|---|---|---|---|---|")
    for label, m in results.items():
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            gain = g["kr"] - base[n]["kr"]
            print(f"| {label} | {n} | {g['kr']:.3f} | {gain:+.3f} | {g['dr']:.3f} | {g['smap']:.3f} | "
                  f"{g.get('oks_ap_test', float('nan')):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
