"""False people against the grouping's mean-score threshold, on data the test split does not hold.

Usage:
    .venv/bin/python benchmarks/pose/grouping_threshold.py WEIGHTS [WEIGHTS ...] [--thresholds 0.4 0.45 0.5 0.55 0.6]
        [--scales 1 1.5 --flip]

For each pose weights file and each ``PafConfig(min_mean_score=t)`` (min_parts stays 4): the
people reported per photo on the *train-split* SOTS indoor rooms (ids not divisible by 5: the
held-out ones are ``pose_film.py``'s false-people benchmark), each through 2 films of 2 layers
(seeds [100 + k, i]), and the PCK@0.1 (clear, 2-layer film) on the pose trainer's 60 validation
photos (``shadowpose.pose.train.Validation``). How ``openpose-film``'s threshold was chosen:
docs/benchmarks/pose.md, "Hard negatives, a grouping threshold, and the 6-stage soup". With
``--scales``/``--flip`` the same for test-time augmentation (maps averaged over scales and the
mirror image). The network runs once per image (ONNX Runtime); every threshold groups the same
maps. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from shadowpose.data import coco_id_from_name, in_split
from shadowpose.film import simulate
from shadowpose.io import iter_image_paths, load_image
from shadowpose.metrics.groundtruth import pck
from shadowpose.pose.openpose import OpenPoseEstimator
from shadowpose.pose.paf import PafConfig
from shadowpose.pose.torch_openpose import load_weights
from shadowpose.pose.train import Validation
from shadowpose.pose.trainset import lspet_samples


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", nargs="+", type=Path, help="pose weights files (.safetensors)")
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.4, 0.45, 0.5, 0.55, 0.6])
    ap.add_argument("--rooms", default="../shared/data/sots_indoor/clear")
    ap.add_argument("--lspet", default="../shared/data/lspet")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0], help="test-time augmentation: input scales")
    ap.add_argument("--flip", action="store_true", help="test-time augmentation: and the mirror image")
    args = ap.parse_args()
    rooms = [p for p in iter_image_paths([Path(args.rooms)])
             if coco_id_from_name(p) is not None and not in_split(coco_id_from_name(p), "test")]
    films = [simulate(load_image(p), 2, rng=[100 + k, i]) for i, p in enumerate(rooms) for k in range(2)]
    val = Validation(lspet_samples(args.lspet, 480, part="val")[:60])
    augmentation = f"scales {' '.join(f'{x:g}' for x in args.scales)}" + (" + mirror" if args.flip else "")
    print(f"maps: {augmentation}")
    print("| weights | min_mean_score | false people / train room | validation PCK clear | validation PCK 2-layer film |")
    print("|---|---|---|---|---|")
    for path in args.weights:
        est = OpenPoseEstimator(weights=load_weights(path)[0], engine="onnx", scales=args.scales, flip=args.flip)
        sets = {"rooms": films, "clear": [s.image for s in val.samples], "film": val.film}
        maps = {k: [(est.infer_maps(im), im.shape[:2]) for im in images] for k, images in sets.items()}

        def people(k: str) -> dict:
            return {i: est.people_from_maps(*m, hw) for i, (m, hw) in enumerate(maps[k])}

        for t in args.thresholds:
            est.paf = replace(PafConfig(), min_mean_score=t)
            false = sum(len(found) for found in people("rooms").values()) / len(films)
            clear = pck(val.gt, people("clear"), min_keypoints=6, min_box_height=60).pck
            film = pck(val.gt, people("film"), min_keypoints=6, min_box_height=60).pck
            print(f"| {path} | {t:g} | {false:.2f} | {clear:.3f} | {film:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
