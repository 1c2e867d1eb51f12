"""Test-time augmentation of the film networks: maps averaged over input scales and the mirror image.

Usage:
    .venv/bin/python benchmarks/pose/pose_augmentation.py [--backends openpose-film openpose-film-fast]
        [--data ../shared/data/coco_person] [--lspet ../shared/data/lspet] [--out bench_out/pose_augmentation]
        [--validation-only]

``OpenPoseEstimator(scales=..., flip=...)`` (CLI: ``--scales 1 1.5 --flip``) averages the maps
of the image at several input sizes and of its mirror image before grouping — OpenPose's own
evaluation averaged four scales (Cao et al., TPAMI 2019, §5). One setting of :data:`SETTINGS`
per network is chosen on the pose trainer's validation photos (60 held-out LSPET photos, clear and
through 2-layer film: ``shadowpose.pose.train.Validation``), never on the test split: the
cheapest setting (fewest network passes) whose validation film PCK is within 0.02 of the best
one's and whose clear PCK is no worse than one pass's by more than 0.02 (the thresholds of
``benchmarks/pose/weight_interpolation.py``). Then every setting is scored as
``benchmarks/pose/pose_film.py`` scores a method (test split, severity 1, against the original network
on the clear image, which runs one pass: KR / PCK@0.1 / precision / OKS AP by layers; PCK on the
clear test photos; false people on the held-out empty rooms), with its time per photo (the
first test photo resized to 640x480, at 432x368, median of 5, measured side by side in this
run), and the chosen setting also in front of the paper's pipeline (the default enhancer + the
original network) — augmentation is not the film network's alone. Prints the Markdown tables of docs/benchmarks/pose.md,
writes OUT/augmentation.png (2-layer KR and PCK against time per photo). Resumable: the
evaluations cache their per-image results.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pose_film   # sibling scripts (the script's folder is on sys.path)
from weight_interpolation import CLEAR_MARGIN, FILM_TIE

from shadowpose.io import iter_image_paths, load_image
from shadowpose.io.reports import fmt, save_figure
from shadowpose.pose.formats import CocoGroundTruth

#: setting → create_estimator's test-time augmentation keywords (fixed before any was measured
#: on the validation photos; 1, 1.5, 2 with the mirror image, 14.5 passes, left out as too slow)
SETTINGS: dict[str, dict] = {
    "one pass": {},
    "flip": {"flip": True},
    "scale 1.5": {"scales": (1.5,)},
    "scale 1.5 + flip": {"scales": (1.5,), "flip": True},
    "scales 1, 1.5": {"scales": (1.0, 1.5)},
    "scales 1, 1.5 + flip": {"scales": (1.0, 1.5), "flip": True},
    "scales 1, 1.5, 2": {"scales": (1.0, 1.5, 2.0)},
}


def passes(options: dict) -> float:
    """Network cost of a setting in one-pass units (a scale s costs about s²)."""
    return sum(s * s for s in options.get("scales", (1.0,))) * (2 if options.get("flip") else 1)


def slug(setting: str) -> str:
    return setting.replace(", ", "_").replace(" + ", "_").replace(" ", "-")


def validate(backend: str, lspet: str, photos: int = 60, long_side: int = 480) -> tuple[str, dict]:
    """Validation PCK (clear, 2-layer film) of every setting; returns the chosen setting and the scores."""
    from shadowpose.pose import backend_weights
    from shadowpose.pose.paf import PafConfig
    from shadowpose.pose.torch_openpose import load_weights
    from shadowpose.pose.train import Validation
    from shadowpose.pose.trainset import lspet_samples

    check = Validation(lspet_samples(lspet, long_side, part="val")[:photos])
    net, meta = load_weights(backend_weights(backend))
    paf = PafConfig.from_metadata(meta.get("grouping"))   # a built network carries none: the file's own
    scores = {}
    for setting, options in SETTINGS.items():
        scores[setting] = check(net, paf=paf, engine="onnx", **options)   # ONNX Runtime: PyTorch's maps, faster
        print(f"validation {backend} {setting}: clear {scores[setting][0]:.3f}, film {scores[setting][1]:.3f}",
              file=sys.stderr)
    best = max(film for _, film in scores.values())
    one_pass_clear = scores["one pass"][0]
    eligible = [s for s, (clear, film) in scores.items() if film >= best - FILM_TIE and clear >= one_pass_clear - CLEAR_MARGIN]
    chosen = min(eligible, key=lambda s: passes(SETTINGS[s]))
    return chosen, scores


def photo_ms(backend: str, options: dict, rgb: np.ndarray, repeats: int = 5) -> float:
    """Median milliseconds of one ``predict`` (network and grouping) on ``rgb``."""
    from shadowpose.pose import create_estimator

    est = create_estimator(backend, **options)
    est.predict(rgb)   # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        est.predict(rgb)
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times))


def figure(path: Path, results: dict, chosen: dict) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for backend, rows in results.items():
        ms = [r["ms"] for r in rows.values()]
        for ax, key in zip(axes, ("kr", "pck_test")):
            vals = [r["by_layers"]["2"][key] for r in rows.values()]
            line, = ax.plot(ms, vals, "o", label=backend)
            for (setting, r), x, y in zip(rows.items(), ms, vals):
                ax.annotate(setting + (" (chosen)" if setting == chosen[backend] else ""), (x, y), fontsize=7,
                            xytext=(4, 2), textcoords="offset points", color=line.get_color())
    for ax, title in zip(axes, ("KR at 2 layers (vs the original on the clear photo)", "PCK@0.1 at 2 layers (vs COCO)")):
        ax.set_xscale("log")
        ax.set_xticks([50, 100, 200, 400, 800], ["50", "100", "200", "400", "800"])
        ax.minorticks_off()
        ax.set_xlabel("ms per 640x480 photo at 432x368 (2 CPU threads, log scale)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return save_figure(fig, path, "Test-time augmentation of the film networks, test split, severity 1")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backends", nargs="+", default=["openpose-film", "openpose-film-fast"])
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--lspet", default="../shared/data/lspet")
    ap.add_argument("--negatives", default="../shared/data/sots_indoor/clear")
    ap.add_argument("--out", default="bench_out/pose_augmentation")
    ap.add_argument("--validation-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    chosen, validation = {}, {}
    for backend in args.backends:
        chosen[backend], validation[backend] = validate(backend, args.lspet)
    print("| backend | setting | network passes | validation PCK clear | validation PCK 2-layer film | |")
    print("|---|---|---|---|---|---|")
    for backend, scores in validation.items():
        for setting, (clear, film) in scores.items():
            print(f"| {backend} | {setting} | {passes(SETTINGS[setting]):g} | {clear:.3f} | {film:.3f} | "
                  f"{'chosen' if setting == chosen[backend] else ''} |")
    if args.validation_only:
        return 0

    data = Path(args.data)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    photos = iter_image_paths([data / "images"])
    pairs = pose_film.film_pairs(photos, gt, out, 1.0)
    import cv2

    from shadowpose.data import in_split

    first_test = next(p for p in photos if in_split(gt.image_id(p), "test"))
    timing_photo = cv2.resize(load_image(first_test), (640, 480), interpolation=cv2.INTER_AREA)
    negatives = Path(args.negatives)
    t0 = time.time()
    results: dict[str, dict] = {}
    runs = [(backend, setting, SETTINGS[setting]) for backend in args.backends for setting in SETTINGS]
    runs.append(("paper", chosen[args.backends[0]], SETTINGS[chosen[args.backends[0]]]))
    runs.append(("paper", "one pass", {}))
    for backend, setting, options in runs:
        method = "default" if backend == "paper" else backend
        pose_film.METHODS.setdefault(method, (backend, "none"))
        res = pose_film.evaluate(method, pairs, out / slug(setting) / method, **options)
        pose_backend = pose_film.METHODS[method][0]
        res["clear"] = pose_film.clear_pck(gt, photos, [pose_backend], **options)[pose_backend]
        res["false_people"] = (pose_film.false_people(negatives, [method], **options)[method]
                               if negatives.is_dir() else None)
        res["ms"] = photo_ms(pose_backend, options, timing_photo)
        results.setdefault(backend, {})[setting] = res
        print(f"{backend} {setting}: {time.time() - t0:.0f} s", file=sys.stderr)

    print("\n| backend | setting | passes | ms / photo | layers | KR | DR | SmAP | OKS AP | PCK@0.1 | precision |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for backend, rows in results.items():
        for setting, r in rows.items():
            for n, g in sorted(r["by_layers"].items(), key=lambda kv: int(kv[0])):
                print(f"| {backend} | {setting} | {passes(SETTINGS[setting]):g} | {r['ms']:.0f} | {n} | {fmt(g['kr'])} | "
                      f"{fmt(g['dr'])} | {fmt(g['smap'])} | {fmt(g.get('oks_ap_test'))} | {fmt(g.get('pck_test'))} | "
                      f"{fmt(g.get('pck_precision_test'))} |")
    print("\n| backend | setting | clear PCK@0.1 | clear precision | false people / empty room (2 layers) |")
    print("|---|---|---|---|---|")
    for backend, rows in results.items():
        for setting, r in rows.items():
            fp = "—" if r["false_people"] is None else f"{r['false_people']:.2f}"
            print(f"| {backend} | {setting} | {r['clear'].pck:.3f} | {r['clear'].precision:.3f} | {fp} |")
    film_rows = {b: rows for b, rows in results.items() if b != "paper"}
    print(f"\n{time.time() - t0:.0f} s; figure {figure(out / 'augmentation.png', film_rows, chosen)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
