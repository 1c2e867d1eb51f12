"""The figures of docs/FILM.md: clear / 1 / 2 / 3 layers of the default film, the same
photo through the simulator and through the second, independent film model side by side, and
the four film families (the simulator, the second model, the third family, the randomised family).

Usage:
    .venv/bin/python benchmarks/film/film_figure.py [--out docs/figures/film_layers.png]
        [--second-out docs/figures/film_models.png] [--third-out docs/figures/film_families.png] [--seed 0]

Uses public-domain photos shipped with scikit-image (astronaut: NASA; camera: the
"cameraman"), so the figure can be redistributed. For your own photos:
``shadowpose simulate PHOTOS/ --out PAIRS/ --figure fig.png``.
"""

from __future__ import annotations

import argparse
import sys

from pathlib import Path

import cv2
import numpy as np
from skimage import data

from shadowpose.film import FILM_VERSION, simulate
from shadowpose.film.dataset import film_figure
from shadowpose.film.second import SECOND_FILM_VERSION, simulate_second
from shadowpose.film.randomised import RANDOMISED_FILM_VERSION, simulate_randomised
from shadowpose.film.third import THIRD_FILM_VERSION, simulate_third
from shadowpose.io import atomic_path, to_rgb_uint8


def models_figure(rgb: np.ndarray, out: Path, seed: int = 0, dpi: int = 60, third: bool = False) -> Path:
    """Rows: the simulator (what the shipped networks learned), the second model (what they never
    saw) and, with ``third``, the third and the randomised families; columns: clear, 1, 2, 3
    layers, each film drawn with ``seed``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [(f"simulator {FILM_VERSION} (shipped networks)", lambda n: simulate(rgb, layers=n, rng=seed)),
            (f"second model {SECOND_FILM_VERSION}", lambda n: simulate_second(rgb, n, seed)[0])]
    if third:
        rows.append((f"third family {THIRD_FILM_VERSION}", lambda n: simulate_third(rgb, n, seed)[0]))
        rows.append((f"randomised {RANDOMISED_FILM_VERSION}", lambda n: simulate_randomised(rgb, n, seed)[0]))
    fig, axes = plt.subplots(len(rows), 4, figsize=(12, 3.3 * len(rows)), squeeze=False)
    for r, (label, film) in enumerate(rows):
        for c in range(4):
            ax = axes[r, c]
            ax.imshow(rgb if c == 0 else film(c))
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title("clear" if c == 0 else f"{c} layer{'s' if c > 1 else ''}")
            if c == 0:
                ax.set_ylabel(label)
    fig.suptitle(f"{'four' if third else 'two'} film families, the same photo (seed {seed})", fontsize=10)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/figures/film_layers.png")
    ap.add_argument("--second-out", default="docs/figures/film_models.png", type=Path)
    ap.add_argument("--third-out", default="docs/figures/film_families.png", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    images = [cv2.resize(data.astronaut(), (480, 480), interpolation=cv2.INTER_AREA),
              cv2.resize(to_rgb_uint8(data.camera()), (480, 480), interpolation=cv2.INTER_AREA)]
    print(film_figure(images, args.out, seed=args.seed, names=["astronaut.png", "camera.png"], dpi=60))
    print(models_figure(images[0], args.second_out, seed=args.seed))
    print(models_figure(images[0], args.third_out, seed=args.seed, third=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
