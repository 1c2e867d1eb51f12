"""Film no network here was trained on: every method on the second film model (`shadowpose.film.second`).

Usage:
    .venv/bin/python benchmarks/pose/second_film.py [--data ../shared/data/coco_person] [--out bench_out/second_film]
        [--methods film default dcp openpose-film openpose-film-fast] [--candidate NAME=BACKEND,ENHANCER ...]
        [--first bench_out/pose_film/severity_1] [--scales 1 1.5] [--flip]

The 40 test photos through 1–3 layers of the second film model (film seed: the COCO id, so each photo's film gains layers),
each method one `shadowpose evaluate` counted against the **original network on the clear
image**, as `pose_film.py` does on the first model; KR / DR / SmAP, OKS AP, PCK@0.1 and
precision against the COCO ground truth. With ``--first`` (the first model's severity-1
results of `pose_film.py`, reused from its cache), the figure OUT/second_film.png puts each
method's KR on both film models side by side. ``--scales``, ``--flip``: every method with that
test-time augmentation (results in OUT/METHOD-aug-…; the first model's augmented numbers are
``benchmarks/pose/pose_augmentation.py``'s, so ``--first`` is not used). Resumable (cached per image).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path


import numpy as np

from pose_film import METHODS, add_candidates, evaluate, method_spec   # a sibling script (the script's folder is on sys.path)
from shadowpose.data import in_split
from shadowpose.film.dataset import rekey_annotations
from shadowpose.film.second import SECOND_FILM_VERSION, sample_second, simulate_second
from shadowpose.io import atomic_path, iter_image_paths, load_image, write_image, write_json
from shadowpose.io.reports import fmt, layer_labels, save_figure
from shadowpose.pose.formats import CocoGroundTruth

METHODS.setdefault("openpose-film-fast", ("openpose-film-fast", "none"))
LAYERS = (1, 2, 3)


def second_pairs(photos, gt: CocoGroundTruth, out: Path) -> Path:
    """A pair folder of the test photos through the second model (made once, then reused)."""
    test = [p for p in photos if in_split(gt.image_id(p), "test")]
    if not test:
        raise SystemExit(f"{out}: no test-split photos to put through the second model")
    rows = []
    for path in test:
        clear = None
        image_id = gt.image_id(path)
        for n in LAYERS:
            target = out / f"shadow_L{n}" / f"{path.stem}.png"
            film = sample_second(np.random.default_rng(image_id), n)   # simulate_second's draw: the row needs it
            if not target.exists():   # rendering is the slow part: only for images not made yet
                clear = clear if clear is not None else load_image(path)
                write_image(target, simulate_second(clear, n, seed=image_id)[0])
            rows.append({"name": f"{path.stem}.png", "layers": n, "model": f"second-{SECOND_FILM_VERSION}",
                         **{k: v for k, v in film.to_row().items() if k != "layers"}})
        if not (out / "clear" / f"{path.stem}.png").exists():
            write_image(out / "clear" / f"{path.stem}.png", clear if clear is not None else load_image(path))
    with atomic_path(out / "meta.csv") as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    write_json(out / "annotations.json", rekey_annotations(gt, test))
    return out


def rms_contrast_kept(pairs: Path) -> dict[int, float]:
    """Per layer count, the mean over photos of the film image's RMS contrast (the standard
    deviation of its luminance) over the clear image's."""
    import cv2
    import numpy as np

    def rms(path: Path) -> float:
        return float(cv2.cvtColor(load_image(path), cv2.COLOR_RGB2GRAY).astype(np.float64).std())

    clear = {p.name: rms(p) for p in sorted((pairs / "clear").glob("*.png"))}
    return {n: float(np.mean([rms(pairs / f"shadow_L{n}" / name) / c for name, c in clear.items()])) for n in LAYERS}


def print_contrast(second: Path, first: Path) -> None:
    kept = {"the second model": rms_contrast_kept(second)}
    if (first / "clear").is_dir():
        kept["the simulator (severity 1)"] = rms_contrast_kept(first)
    print("| film model | RMS contrast kept, 1 / 2 / 3 layers |\n|---|---|")
    for name, k in kept.items():
        print(f"| {name} | {' / '.join(f'{k[n]:.2f}' for n in LAYERS)} |")
    print()


def figure(path: Path, second: dict, first: dict) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.2), sharey=True)
    for ax, results, title in ((axes[0], first, "the first film model (trained on)"),
                               (axes[1], second, "the second film model (never trained on)")):
        for method, m in results.items():
            layers = sorted(m["by_layers"], key=int)
            ax.plot(range(len(layers)), [m["by_layers"][n]["kr"] for n in layers], marker="o", label=method)
        ax.set_xticks(range(len(LAYERS)), layer_labels([str(n) for n in LAYERS]))
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("KR (reference: original on clear)")
    axes[1].legend(fontsize=7, loc="lower left")
    return save_figure(fig, path, "Keypoints recovered on a film model no network was trained on, test split")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--out", default="bench_out/second_film")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--candidate", action="append", default=[], type=method_spec, metavar="NAME=BACKEND,ENHANCER")
    ap.add_argument("--first", default="bench_out/pose_film/severity_1",
                    help="pose_film.py's severity-1 results (METHOD/ folders) for the side-by-side figure ('' to skip)")
    ap.add_argument("--scales", type=float, nargs="+", default=None, help="test-time augmentation: input scales")
    ap.add_argument("--flip", action="store_true", help="test-time augmentation: the mirror image too")
    args = ap.parse_args()
    add_candidates(args)
    augmentation = {"scales": args.scales, "flip": args.flip}
    suffix = ""
    if args.scales or args.flip:
        suffix = "-aug" + ("-scales" + "+".join(f"{x:g}" for x in args.scales) if args.scales else "") + \
            ("-flip" if args.flip else "")
        args.first = ""
    data, out = Path(args.data), Path(args.out)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    t0 = time.time()
    # the model's version names the folder: a changed model makes new images, never mixes them with old ones
    pairs = second_pairs(iter_image_paths([data / "images"]), gt, out / f"pairs_v{SECOND_FILM_VERSION}")
    print(f"pairs: {time.time() - t0:.0f} s", file=sys.stderr)
    if args.first:
        print_contrast(pairs, Path(args.first).parent / "pairs_severity_1")
    second, first = {}, {}
    for method in args.methods:
        second[method] = evaluate(method, pairs, out / (method + suffix), **augmentation)
        print(f"{method}: {time.time() - t0:.0f} s", file=sys.stderr)
        if args.first and (Path(args.first) / method).is_dir():
            # pose_film.py's folder: its cache answers without new work when the config matches
            first_pairs = Path(args.first).parent / "pairs_severity_1"
            first[method] = evaluate(method, first_pairs, Path(args.first) / method)
    print("| method | layers | KR | DR | SmAP | OKS AP | PCK@0.1 | precision | KR on the first model |")
    print("|---|---|---|---|---|---|---|---|---|")
    for method, m in second.items():
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            kr_first = first[method]["by_layers"][n]["kr"] if method in first else None
            print(f"| {method} | {n} | {fmt(g['kr'])} | {fmt(g['dr'])} | {fmt(g['smap'])} | "
                  f"{fmt(g.get('oks_ap_test'))} | {fmt(g.get('pck_test'))} | {fmt(g.get('pck_precision_test'))} | "
                  f"{fmt(kr_first)} |")
    g = next(iter(next(iter(second.values()))["by_layers"].values()))
    print(f"\nclear images, original network: OKS AP {fmt(g.get('oks_ap_clear'))}, PCK@0.1 {fmt(g.get('pck_clear'))}")
    if first:
        figure(out / "second_film.png", second, {m: first[m] for m in second if m in first})
    print(f"\n{time.time() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
