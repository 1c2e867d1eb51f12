"""The figure of docs/FILM.md: clear / 1 / 2 / 3 layers of the default film.

Usage:
    .venv/bin/python benchmarks/film_figure.py [--out docs/figures/film_layers.png] [--seed 0]

Uses public-domain photos shipped with scikit-image (astronaut: NASA; camera: the
"cameraman"), so the figure can be redistributed. For your own photos:
``shadowpose simulate PHOTOS/ --out PAIRS/ --figure fig.png``.
"""

from __future__ import annotations

import argparse
import sys

import cv2
from skimage import data

from shadowpose.film.dataset import film_figure
from shadowpose.io import to_rgb_uint8


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/figures/film_layers.png")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    images = [cv2.resize(data.astronaut(), (480, 480), interpolation=cv2.INTER_AREA),
              cv2.resize(to_rgb_uint8(data.camera()), (480, 480), interpolation=cv2.INTER_AREA)]
    print(film_figure(images, args.out, seed=args.seed, names=["astronaut.png", "camera.png"], dpi=60))
    return 0


if __name__ == "__main__":
    sys.exit(main())
