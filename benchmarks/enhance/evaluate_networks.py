"""KR, DR and SmAP by layers of every enhancer on the test split (openpose backend).

Usage:
    SHADOWPOSE_SSEQ_MODEL=../shared/models/sseq/model.mat \
    .venv/bin/python benchmarks/enhance/evaluate_networks.py [--out bench_out/eval]
        [--ref ../shared/models/reference_minires/200_.h5] [--default WEIGHTS]
        [--backend openpose|mediapipe] [--model LABEL=SPEC ...]

``--model`` adds enhancers to the table, e.g.
``--model minires-20min=minires:training/minires-20min/model.safetensors``.
``--backend mediapipe`` judges with BlazePose (a pose network none of the losses sees).

Reuses the pair folder and the cached results of benchmarks/enhance/evaluate_baselines.py (run it
first, or this makes the pair folder itself), then evaluates the authors' released MiniRes
(their weights and processing) and the default model, and prints the table of
docs/benchmarks/enhancement.md with the KR gain over the film image at each layer count.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import iter_image_paths
from shadowpose.pose.formats import CocoGroundTruth


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--out", default="bench_out/eval")
    ap.add_argument("--ref", default="../shared/models/reference_minires/200_.h5")
    ap.add_argument("--default", default=None, help="weights of the default model (default: the shipped one)")
    ap.add_argument("--backend", default="openpose", choices=("openpose", "mediapipe"))
    ap.add_argument("--model", action="append", default=[], metavar="LABEL=SPEC", help="another enhancer to evaluate")
    ap.add_argument("--only-models", action="store_true", help="skip the standard rows (film, clahe, dcp, ...)")
    ap.add_argument("--sseq-model", default="../shared/models/sseq/model.mat",
                    help="SSEQ model.mat for the classical rows (default: $SHADOWPOSE_SSEQ_MODEL, else ../shared's)")
    args = ap.parse_args()
    os.environ.setdefault("SHADOWPOSE_SSEQ_MODEL", args.sseq_model)
    out = Path(args.out)
    pairs = out / "pairs_test"
    if not (pairs / "meta.csv").exists():
        data = Path(args.data)
        simulate_folder(iter_image_paths([data / "images"]), pairs, seed=0,
                        gt=CocoGroundTruth(data / "person_keypoints.json"), split="test")
    specs = {"none": "none", "clahe": "clahe", "dcp": "dcp", "minires-ref": f"minires-ref:{args.ref}",
             "default": f"default:{args.default}" if args.default else "default"}
    if args.only_models:
        specs = {"none": "none"}
    for item in args.model:
        label, sep, spec = item.partition("=")
        if not sep:
            ap.error(f"--model wants LABEL=SPEC, got {item!r}")
        specs[label] = spec
    results = {}
    for label, spec in specs.items():
        # same settings as evaluate_baselines.py for the classical rows, so they are cached
        classical = label in ("none", "clahe", "dcp") and args.backend == "openpose"
        cfg = EvalConfig(enhancer=spec, backend=args.backend, sseq=classical, brisque=classical)
        results[label] = evaluate_pairs(pairs, out / f"{label}-{args.backend}", cfg)
    base = results["none"]["by_layers"]
    print(f"\nbackend: {args.backend}")
    print("\n| enhancer | layers | KR | KR gain over film | DR | SmAP | OKS AP enhanced |")
    print("|---|---|---|---|---|---|---|")
    for label, m in results.items():
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            gain = g["kr"] - base[n]["kr"]
            print(f"| {label} | {n} | {g['kr']:.3f} | {gain:+.3f} | {g['dr']:.3f} | {g['smap']:.3f} | "
                  f"{g.get('oks_ap_test') if g.get('oks_ap_test') is not None else float('nan'):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
