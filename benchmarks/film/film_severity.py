"""How much the default film hurts pose estimation: detection rate by layers.

Usage:
    .venv/bin/python benchmarks/film/film_severity.py [--data ../shared/data/coco_person] [--seeds 0 1 2]

On the test split of the COCO photos (image id divisible by 5), each photo is rendered
through 1, 2 and 3 layers of the default film (each seed a different film per photo),
and both pose backends run on the clear and the film images. Detection rate, as in the
paper: DR = N_e / N_c, the keypoints detected on all film images over those detected on
the clear images (summed over the data set). mediapipe is an independent judge: the film
model was not designed against it. Also reported: RMS contrast and band-pass (fine-detail)
energy of the luminance, relative to the clear image.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from shadowpose.data import in_split
from shadowpose.film import FILM_VERSION, MAX_LAYERS, render, sample_fields
from shadowpose.film.dataset import image_film
from shadowpose.io import load_image
from shadowpose.pose import create_estimator
from shadowpose.pose.formats import CocoGroundTruth


def stats(rgb):
    y = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64)
    band = cv2.GaussianBlur(y, (0, 0), 1.0) - cv2.GaussianBlur(y, (0, 0), 3.0)
    return y.std(), band.var()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    data = Path(args.data)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    ids = [i for i in sorted(gt.images) if in_split(i, "test")]
    judges = {"openpose": create_estimator("openpose"), "mediapipe": create_estimator("mediapipe")}
    counts = {j: np.zeros((len(args.seeds), MAX_LAYERS + 1)) for j in judges}
    contrast = np.zeros((len(args.seeds), MAX_LAYERS + 1))
    detail = np.zeros_like(contrast)
    for s, seed in enumerate(args.seeds):
        for i in tqdm(ids, desc=f"seed {seed}", file=sys.stderr):
            name = gt.images[i]["file_name"]
            clear = load_image(data / "images" / name)
            film, g = image_film(seed, Path(name).stem)
            fields = sample_fields(g, film, *clear.shape[:2])
            c0, d0 = stats(clear)
            for n in range(MAX_LAYERS + 1):
                img = clear if n == 0 else render(clear, film.with_layers(n), fields)
                for j, est in judges.items():
                    counts[j][s, n] += sum(p.num_parts for p in est.predict(img))
                c, d = stats(img)
                contrast[s, n] += c / c0 / len(ids)
                detail[s, n] += d / d0 / len(ids)
    print(f"\nfilm {FILM_VERSION}, {len(ids)} test photos, seeds {args.seeds}; mean over seeds (min–max)\n")
    print("| layers | DR openpose | DR mediapipe (independent judge) | RMS contrast | fine-detail energy |")
    print("|---|---|---|---|---|")
    for n in range(1, MAX_LAYERS + 1):
        cells = []
        for j in judges:
            dr = counts[j][:, n] / counts[j][:, 0]
            cells.append(f"{dr.mean():.3f} ({dr.min():.3f}–{dr.max():.3f})")
        print(f"| {n} | {cells[0]} | {cells[1]} | {contrast[:, n].mean():.3f} | {detail[:, n].mean():.3f} |")
    print(f"\nN_c (keypoints on the clear photos): openpose {int(counts['openpose'][0, 0])}, "
          f"mediapipe {int(counts['mediapipe'][0, 0])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
