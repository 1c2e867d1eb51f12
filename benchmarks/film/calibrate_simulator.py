"""Make the simulator's calibration for `shadowpose calibrate` (src/shadowpose/film/calibration.json).

Usage (after benchmarks/enhance/evaluate_baselines.py or evaluate_networks.py made the test pairs and
the default model's evaluation, and a privacy audit of the same pairs):
    .venv/bin/shadowpose privacy-audit bench_out/eval/pairs_test --attack wiener --attack attacker \
        --out bench_out/audit/attacker
    .venv/bin/python benchmarks/film/calibrate_simulator.py --sseq-model ../shared/models/sseq/model.mat
(``--keep-statistics`` takes the image statistics from the existing calibration file and
updates only the expected accuracy and face rates, e.g. after a new audit.)

For the clear photos and the 1/2/3-layer films of the pair folder: the mean SSEQ, RMS
contrast and dark channel (shadowpose.privacy.calibrate.frame_statistics), the Shadow Ratio curve, the
default enhancer's KR/DR/SmAP by layers (from its metrics.json) and the face detection rates
(from the audit's audit.json). 0 layers is the clear image (KR = DR = SmAP = 1 by definition).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shadowpose.privacy.calibrate import frame_statistics
from shadowpose.data import PairFolder
from shadowpose.io import load_image, write_json
from shadowpose.metrics.quality import shadow_ratio


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default="bench_out/eval/pairs_test")
    ap.add_argument("--eval", default="bench_out/eval/default-openpose/metrics.json")
    ap.add_argument("--audit", default="bench_out/audit/attacker/audit.json")
    ap.add_argument("--sseq-model")
    ap.add_argument("--keep-statistics", action="store_true",
                    help="reuse the SSEQ/contrast/veil curves of the existing --out file")
    ap.add_argument("--out", default="src/shadowpose/film/calibration.json")
    args = ap.parse_args()
    folder = PairFolder(args.pairs)
    if args.keep_statistics:
        old = json.loads(Path(args.out).read_text())
        sseq_clear, curves = old["sseq_clear"], old["curves"]
    else:
        if not args.sseq_model:
            ap.error("--sseq-model is needed (or --keep-statistics)")
        stats: dict[int, list[dict]] = {0: []}
        for name in tqdm(folder.names, desc="clear"):
            stats[0].append(frame_statistics(load_image(folder.clear[name]), args.sseq_model))
        for pair in tqdm(list(folder), desc="film"):
            stats.setdefault(pair.layers, []).append(frame_statistics(load_image(pair.shadow_path), args.sseq_model))
        mean = {n: {k: float(np.mean([s[k] for s in v])) for k in ("sseq", "contrast", "veil")}
                for n, v in stats.items()}
        sseq_clear = mean[0]["sseq"]
        curves = {"sr": {str(n): shadow_ratio(m["sseq"], sseq_clear) for n, m in mean.items()},
                  "contrast": {str(n): m["contrast"] for n, m in mean.items()},
                  "veil": {str(n): m["veil"] for n, m in mean.items()}}
    ev = json.loads(Path(args.eval).read_text())
    audit = json.loads(Path(args.audit).read_text())
    expected = {"0": {"kr": 1.0, "dr": 1.0, "smap": 1.0}}
    expected.update({n: {m: g[m] for m in ("kr", "dr", "smap")} for n, g in ev["by_layers"].items()})
    faces = {"0": {k: 1.0 for k in audit["kinds"]}}
    faces.update({n: {k: v["face_rate"] for k, v in g["kinds"].items()} for n, g in audit["by_layers"].items()})
    film_version = sorted({p.meta.get("film_version", "") for p in folder} - {""})
    doc = {
        "made_from": f"{len(folder.names)} COCO test-split photos, film seed 0 (benchmarks/film/calibrate_simulator.py)",
        "film_version": film_version[0] if film_version else None,
        "n_images": len(folder.names),
        "sseq_clear": sseq_clear,
        "curves": curves,
        "expected": expected,
        "expected_of": {"enhancer": ev["config"]["enhancer"], "backend": ev["config"]["backend"],
                        "net_resolution": ev["config"]["net_resolution"]},
        "faces": faces,
        "faces_of": {"enhancer": audit["config"]["enhancer"], "attacks": audit["config"]["attacks"],
                     "detector": audit["face_detector"]},
    }
    write_json(args.out, doc, indent=1)
    for k, c in curves.items():
        print(k, " ".join(f"{n}:{v:.4f}" for n, v in c.items()))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
