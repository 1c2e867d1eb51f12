"""How much of the film's damage can be undone at all? An oracle inverse, as a ceiling.

Usage:
    .venv/bin/python benchmarks/film/film_oracle.py [--pairs bench_out/eval/pairs_test] [--data ../shared/data/coco_person]

For every test pair the oracle knows the exact film that made it (the same seed as the
pair folder) *and the clear image*: it undoes the camera's tone curve and exposure gain,
subtracts the exact scattered light and veils, and divides by the exact ballistic
transmission — everything the film does except the sensor noise, the JPEG compression
and the sub-pixel roughness blur, which it cannot undo. Its KR is what an enhancer that
perfectly restores contrast and removes the veil could reach; what is left to the clear
image's KR of 1 is what the noise and compression destroyed. Prints KR/DR/SmAP by layers
(openpose backend, 432x368, the evaluation's 25 px threshold) beside the film image's.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from tqdm import tqdm

from shadowpose.data import PairFolder
from shadowpose.film import sample_fields
from shadowpose.film.dataset import image_film
from shadowpose.film.forward import decode, linear_to_srgb, mean_luminance, smooth_and_ballistic, srgb_to_linear
from shadowpose.metrics.pose import TwinCounts, keypoint_threshold, twin_counts
from shadowpose.pose import create_estimator


def oracle_inverse(clear: np.ndarray, shadow: np.ndarray, params, fields) -> np.ndarray:
    lin = decode(clear)
    smooth, ballistic, _ = smooth_and_ballistic(lin, params, fields)
    transmitted = ballistic[..., None] * lin + smooth          # (the roughness blur aside)
    gain = params.exposure * mean_luminance(lin) / max(mean_luminance(transmitted), 1e-6)
    # the camera's tone curve: code = 255·srgb(v)^gamma → v
    v = (shadow.astype(np.float64) / 255.0) ** (1.0 / params.gamma)
    v = srgb_to_linear(v)
    x = (v / gain - smooth) / np.maximum(ballistic[..., None], 1e-3)
    x = np.clip(x, 0.0, 1.0)
    srgb = linear_to_srgb(x)
    return np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default="bench_out/eval/pairs_test")
    ap.add_argument("--seed", type=int, default=0, help="the pair folder's simulate seed")
    args = ap.parse_args()
    folder = PairFolder(args.pairs)
    est = create_estimator("openpose")
    counts = {n: {"film": TwinCounts(), "oracle": TwinCounts()} for n in folder.layers}
    clear_people = {}
    for pair in tqdm(list(folder), desc="oracle", file=sys.stderr):
        clear, shadow = pair.load()
        film, g = image_film(args.seed, pair.name)
        fields = sample_fields(g, film, clear.shape[0], clear.shape[1])
        params = film.with_layers(pair.layers)
        oracle = oracle_inverse(clear, shadow, params, fields)
        if pair.name not in clear_people:
            clear_people[pair.name] = est.predict(clear)
        thr = keypoint_threshold(clear.shape)
        for label, img in (("film", shadow), ("oracle", oracle)):
            counts[pair.layers][label] = counts[pair.layers][label] + twin_counts(clear_people[pair.name], est.predict(img), thr)
    print("| layers | image | KR | DR | SmAP |")
    print("|---|---|---|---|---|")
    for n in folder.layers:
        for label, c in counts[n].items():
            print(f"| {n} | {label} | {c.kr:.3f} | {c.dr:.3f} | {c.smap:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
