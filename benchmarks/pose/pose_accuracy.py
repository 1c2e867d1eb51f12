"""Accuracy of the pose backends against COCO ground truth (OKS AP and PCK@0.1).

Usage:
    .venv/bin/python benchmarks/pose/pose_accuracy.py [--data ../shared/data/coco_person]
        [--configs openpose:432x368 openpose:656x368 mediapipe mediapipe-multi]
        [--limit N] [--json OUT.json]

Prints a Markdown table (the one in docs/benchmarks/pose.md). PCK counts a labelled keypoint
correct within 0.1 × the larger side of the person's box, for people with ≥ 10 labelled
keypoints and boxes ≥ 120 px high; ``offset`` is the mean detection − ground-truth
displacement of the correct keypoints (a check of the coordinate mapping).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm

from shadowpose.io import load_image
from shadowpose.metrics import coco_oks_ap, pck
from shadowpose.pose import create_estimator
from shadowpose.pose.formats import CocoGroundTruth


def make(config: str):
    name, _, opt = config.partition(":")
    if name == "openpose":
        return create_estimator("openpose", net_resolution=opt or "432x368")
    if name == "mediapipe":
        return create_estimator("mediapipe")
    if name == "mediapipe-multi":
        return create_estimator("mediapipe", person_detector=create_estimator("openpose", net_resolution=opt or "432x368"))
    raise SystemExit(f"unknown config {config}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--configs", nargs="+",
                    default=["openpose:432x368", "openpose:656x368", "mediapipe", "mediapipe-multi"])
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    data = Path(args.data)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    images = sorted(gt.images.values(), key=lambda im: im["id"])[: args.limit]
    n_people = sum(len(gt.people(im["id"])) for im in images)
    rows = []
    for config in args.configs:
        est = make(config)
        preds, t0 = {}, time.perf_counter()
        for im in tqdm(images, desc=config, file=sys.stderr):
            preds[im["id"]] = est.predict(load_image(data / "images" / im["file_name"]))
        secs = (time.perf_counter() - t0) / len(images)
        ap_ = coco_oks_ap(gt, preds)
        pk = pck(gt, preds)
        rows.append({"config": config, **ap_, "pck": pk.pck, "pck_people": pk.n_people,
                     "pck_matched": pk.n_matched, "pck_labelled": pk.n_labelled,
                     "offset": pk.mean_offset, "sec_per_image": secs})
    print(f"\n{len(images)} images, {n_people} labelled people ({data})\n")
    print("| backend | OKS AP | AP50 | AP75 | AR | PCK@0.1 | people scored by PCK (matched) | offset x, y (px) | s/image |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['config']} | {r['ap']:.3f} | {r['ap50']:.3f} | {r['ap75']:.3f} | {r['ar']:.3f} | "
              f"{r['pck']:.3f} | {r['pck_people']} ({r['pck_matched']}) | "
              f"{r['offset'][0]:+.2f}, {r['offset'][1]:+.2f} | {r['sec_per_image']:.3f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
