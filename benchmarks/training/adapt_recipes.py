"""Which fine-tuning recipe ``shadowpose adapt`` uses: short runs from the shipped network on a fitted film.

Usage:
    .venv/bin/python benchmarks/training/adapt_recipes.py --film STATE/film.json --clear CLEAR_DIR
        [--steps 80] [--val-every 40] [--out bench_out/adapt_recipes] [RECIPE ...]

Each recipe is adapt's fine-tune (:class:`shadowpose.pose.adapt.Adapt`'s trainer settings: the
teacher on the clear twin, ground truth, hard negatives, ``false_peaks = "background"``, the
L2 anchor, ``layers = [0, L, L, L]`` of the film spec) with some settings changed, run for
``--steps`` steps from the shipped ``openpose-film`` with the same seed and data order, and
judged every ``--val-every`` steps by the trainer's validation (PCK@0.1 on 30 held-out LSPET
photos, clear and through the film spec). ``--film``: the film spec an adapt run fitted
(``OUT.adapt/film.json``; docs/benchmarks/your-own-film.md used the second film model's, from
``benchmarks/pose/unknown_film.py``); ``--clear``: that run's ``--clear`` photos. Runs are
kept under ``--out`` (a finished one is not rerun). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import replace
from pathlib import Path

RECIPES = {
    "all layers, lr 1.5e-5": {},
    "all layers, lr 5e-6": {"lr": 5e-6},
    "all layers, lr 1e-5, layers 0-3": {"layers": [0, 1, 2, 3], "lr": 1e-5},
    "all layers, lr 1e-5, teacher only": {"ground_truth": False, "false_peaks": "everywhere", "negative_dirs": [],
                                          "lr": 1e-5},
    "trunk:1, lr 5e-5": {"trainable": "trunk:1", "lr": 5e-5},
    "trunk:3, lr 2e-5": {"trainable": "trunk:3", "lr": 2e-5},
    "trunk:3, lr 5e-5": {"trainable": "trunk:3", "lr": 5e-5},
    "trunk:3, lr 2e-4": {"trainable": "trunk:3", "lr": 2e-4},
    "trunk:6, lr 5e-5": {"trainable": "trunk:6", "lr": 5e-5},
}


def base_config(film: Path, clear: Path, data: Path, steps: int, val_every: int):
    from shadowpose.film.spec import read_film_spec
    from shadowpose.pose import shipped_weights
    from shadowpose.pose.train import PoseTrainConfig

    spec = read_film_spec(film)
    return PoseTrainConfig(
        num_stages=6, init=str(shipped_weights("openpose-film")),
        coco_dirs=[str(data / "coco_person")], lspet_dirs=[str(data / "lspet")],
        clear_dirs=[str(data / "coco_extra"), str(clear)], exclude_test_split=[str(data / "coco_extra")],
        negative_dirs=[str(data / "sots_indoor" / "clear")], negative_repeat=2,
        long_side=[320, 480], crop=224, layers=[0] + [spec.layers] * 3, film=str(film), batch_size=8, lr=1.5e-5,
        max_steps=steps, checkpoint_every=val_every, log_every=5, val_every=val_every, val_photos=30, seed=0,
        num_workers=1, threads=2, foreground=20.0, anchor=0.02, symmetric=True, false_peaks="background")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recipes", nargs="*", metavar="RECIPE", help=f"recipes to run (default all: {', '.join(RECIPES)})")
    ap.add_argument("--film", required=True, type=Path, help="a fitted film spec (an adapt run's film.json)")
    ap.add_argument("--clear", required=True, type=Path, help="the clear photos that adapt run was given")
    ap.add_argument("--data", default=Path("../shared/data"), type=Path)
    ap.add_argument("--steps", type=int, default=80)
    ap.add_argument("--val-every", type=int, default=40)
    ap.add_argument("--out", default=Path("bench_out/adapt_recipes"), type=Path)
    args = ap.parse_args()
    unknown = [r for r in args.recipes if r not in RECIPES]
    if unknown:
        ap.error(f"unknown recipe(s) {unknown}; known: {list(RECIPES)}")
    from shadowpose.pose.train import train_pose

    base = base_config(args.film, args.clear, args.data, args.steps, args.val_every)
    rows = {}
    for name in args.recipes or list(RECIPES):
        run = args.out / name.replace(" ", "_").replace(",", "")
        if not (run / "model.safetensors").is_file():
            t0 = time.perf_counter()
            train_pose(replace(base, **RECIPES[name]), run, resume=(run / "ckpt" / "latest.json").is_file(),
                       progress=False)
            print(f"{name}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        with open(run / "metrics.csv") as f:
            rows[name] = [(int(r["step"]), float(r["val_clear_pck"]), float(r["val_film2_pck"]))
                          for r in csv.DictReader(f) if r["val_clear_pck"]]
    steps = sorted({s for r in rows.values() for s, _, _ in r})
    print("| recipe | " + " | ".join(f"step {s}: clear / film" for s in steps) + " |")
    print("|---|" + "---|" * len(steps))
    for name, r in rows.items():
        by = {s: (c, f) for s, c, f in r}
        print(f"| {name} | " + " | ".join(f"{by[s][0]:.3f} / {by[s][1]:.3f}" if s in by else "—" for s in steps) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
