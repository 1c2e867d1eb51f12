"""Which film identification finds the user's film? The fit methods side by side, with an oracle.

Usage:
    .venv/bin/python benchmarks/pose/unknown_film_fit.py [--family second third sim16] [--seconds 46] [--seeds 0 1]
        [--out bench_out/unknown_film]

On the unknown-film protocol's footage (`unknown_film.py make`), each of
:data:`shadowpose.film.fit.METHODS` (gradient on statistics, evolution-strategy search on
statistics, adversarial with a patch discriminator) fits the film as adapt does — the same
frames (adapt's ``max_frames``), the same clear photos (``fit_photos`` spread over
FAMILY/clear), ``--seconds`` per method (adapt gives each of its two methods 46 s at
``--minutes 15``) — and is scored twice:

- **held-out distance**: what adapt judges by (statistics of held-out footage against the
  fitted film on held-out clear photos; label-free, available to a user);
- **oracle**: what only the benchmark knows — 12 other photos (coco_extra, train split, not in
  the footage or clear folders) through the user's *real* film (2 layers, as the footage) and
  through the fitted film, compared image to image: SSIM at 128 pixels (the structure the pose
  network must read: blur, contrast, veil) and the mean absolute difference at 32 pixels (levels
  and colour, 0–255). The default film (2 layers, severity 1) is the starting point.

Writes OUT/FAMILY/fit_methods.json (one entry per seed and method) and prints the Markdown table
of docs/benchmarks/your-own-film.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from unknown_film import FOOTAGE_LAYERS, SHARED, UserFilm   # a sibling script (the script's folder is on sys.path)
from shadowpose.data import in_split
from shadowpose.film import render, sample_fields
from shadowpose.film.fit import FIT_LONG_SIDE, METHODS, default_values, film_params, fit_size, identify
from shadowpose.film.footage import read_frames
from shadowpose.io import iter_image_paths, load_image, read_json, write_json
from shadowpose.pose.adapt import AdaptSizes

ORACLE_PHOTOS = 12
#: identify's own bound on the gradient and adversarial steps per layer count (adapt's).
MAX_STEPS = 200


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    from skimage.metrics import structural_similarity

    return float(structural_similarity(a, b, data_range=255, channel_axis=-1))


def oracle_photos() -> list[np.ndarray]:
    extra = [p for p in iter_image_paths([SHARED / "coco_extra"]) if in_split(int(p.stem), "train")]
    return [load_image(p) for p in extra[60:60 + ORACLE_PHOTOS]]   # unknown_film.make uses [:60]


def oracle(family: str, values: dict | None, layers: int, jpeg: int, photos: list[np.ndarray]) -> dict:
    """The fitted film against the real one, image to image, on the same photos (``values``
    None: the real film itself with other noise — the ceiling)."""
    film = UserFilm(family)
    s128, l32 = [], []
    for i, rgb in enumerate(photos):
        base = fit_size(rgb, 480)                      # the footage's size, then the fit's
        real = fit_size(film(base, FOOTAGE_LAYERS, 5000 + i), FIT_LONG_SIDE)
        if values is None:
            fitted = fit_size(film(base, FOOTAGE_LAYERS, 9000 + i), FIT_LONG_SIDE)
        else:
            clear = fit_size(base, FIT_LONG_SIDE)
            p = film_params(values, layers, float(i), jpeg)
            fitted = render(clear, p, sample_fields(np.random.default_rng([7, i]), p, *clear.shape[:2]))
        s128.append(ssim(fit_size(real, 128), fit_size(fitted, 128)))
        l32.append(float(np.abs(fit_size(real, 32).astype(float) - fit_size(fitted, 32).astype(float)).mean()))
    return {"ssim128": float(np.mean(s128)), "mad32": float(np.mean(l32))}


def run(family: str, out: Path, seconds: float, seed: int, photos: list[np.ndarray], methods=METHODS,
        max_steps: int = MAX_STEPS) -> dict:
    root = out / family
    sizes = AdaptSizes()
    frames = read_frames([root / "footage"], sizes.max_frames, min_frames=1)
    clear = [load_image(p) for p in iter_image_paths([root / "clear"])]
    idx = np.unique(np.linspace(0, len(clear) - 1, min(len(clear), sizes.fit_photos)).round().astype(int))
    t0 = time.perf_counter()
    ident = identify(frames, [clear[i] for i in idx], seconds=seconds * len(methods) / 0.85, methods=methods,
                     seed=seed, max_steps=max_steps)
    rows = {"the real film, other noise": {"layers": FOOTAGE_LAYERS, "held_out": None,
                                           **oracle(family, None, FOOTAGE_LAYERS, 0, photos)},
            "default film": {"layers": 2, "held_out": ident.before,
                             **oracle(family, default_values(), 2, 85, photos)}}
    for m, r in ident.methods.items():
        rows[m] = {"layers": r["layers"], "held_out": r["held_out"], "seconds": r["seconds"],
                   "evaluations": r["evaluations"], **oracle(family, r["values"], r["layers"], r["jpeg_quality"], photos)}
    print(f"{family} seed {seed}: {time.perf_counter() - t0:.0f} s; kept {ident.spec.fit['method']}", flush=True)
    return {"seed": seed, "seconds": seconds, "methods": list(methods), "max_steps": max_steps,
            "kept": ident.spec.fit["method"], "rows": rows}


def same_run(entry: dict, seed: int, seconds: float, methods, max_steps: int) -> bool:
    return (entry["seed"], entry["seconds"], entry["methods"], entry["max_steps"]) == \
        (seed, seconds, list(methods), max_steps)


def table(out: Path, families: list[str]) -> str:
    lines = ["| the user's film | seed, s per method | film | layers | held-out distance ↓ | oracle SSIM@128 ↑ | "
             "oracle MAD@32 ↓ |", "|---|---|---|---|---|---|---|"]
    for fam in families:
        path = out / fam / "fit_methods.json"
        if not path.is_file():
            continue
        for entry in read_json(path):
            for name, r in entry["rows"].items():
                kept = " (kept)" if name == entry["kept"] else ""
                held = "" if r["held_out"] is None else f"{r['held_out']:.3f}"
                steps = "" if entry["max_steps"] == MAX_STEPS else f", ≤ {entry['max_steps']} steps"
                lines.append(f"| {fam} | {entry['seed']}, {entry['seconds']:.0f} s{steps} | {name}{kept} | {r['layers']} | {held} | "
                             f"{r['ssim128']:.3f} | {r['mad32']:.1f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", nargs="+", default=["second", "third", "sim16"])
    ap.add_argument("--seconds", type=float, default=46.0, help="per method")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS,
                    help="gradient and adversarial steps per layer count at most (default: adapt's)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/unknown_film"))
    ap.add_argument("--table", action="store_true", help="only print the table of the runs on record")
    args = ap.parse_args()
    if not args.table:
        photos = oracle_photos()
        for fam in args.family:
            if not (args.out / fam / "footage").is_dir():
                print(f"{args.out / fam / 'footage'}: missing; run unknown_film.py make --family {fam} first",
                      file=sys.stderr)
                return 2
            path = args.out / fam / "fit_methods.json"
            done = read_json(path) if path.is_file() else []
            for seed in args.seeds:
                if any(same_run(e, seed, args.seconds, args.methods, args.max_steps) for e in done):
                    continue
                done.append(run(fam, args.out, args.seconds, seed, photos, args.methods, args.max_steps))
                write_json(path, done, indent=1)
    print(table(args.out, args.family))
    return 0


if __name__ == "__main__":
    sys.exit(main())
