"""The film-adapted pose network against enhancement in front of the original, on the test split.

Usage:
    .venv/bin/python benchmarks/pose/pose_film.py [--data ../shared/data/coco_person] [--out bench_out/pose_film]
        [--severities 1.0 1.3 1.6] [--methods film default dcp openpose-film]
        [--candidate NAME=BACKEND,ENHANCER ...] [--negatives ../shared/data/sots_indoor/clear]
        [--negatives-only] [--clear-only] [--no-distance]

For each film severity, the 40 test photos of the COCO folder through 1–3 layers (seed 0;
severity 1 is the frozen default film, the test split of every other benchmark), and the
paper's two distances at severity 1 (`reproduce`'s 2 m / 4 m pairs). Each method is one
`shadowpose evaluate`, always counted against the **original network on the clear image**:

- ``film``: the original network on the film image (``--backend openpose --enhancer none``);
- ``default``, ``dcp``: the original network on the enhanced film image;
- ``openpose-film``: the film-adapted network on the film image, no enhancement
  (``--backend openpose-film --reference-backend openpose``);
- ``--candidate NAME=BACKEND,ENHANCER``: any other pair, e.g. a training run's weights
  (``r3=openpose-film:training/openpose-film-r3/model.safetensors,none``).

Precision is the share of the keypoints a matched detection reports where its person is
labelled that are within the PCK threshold (``metrics.groundtruth.pck``). With
``--negatives DIR`` (photos without people, RESIDE SOTS indoor by default), each method also
counts the people it reports on its held-out photos (ids divisible by 5: 10 scenes, five
films each; the other 40 may be training negatives) through 2-layer film: false people per
photo.

Prints the Markdown tables of docs/benchmarks/pose.md (KR / DR / SmAP, OKS AP and PCK@0.1 against
the COCO ground truth) and writes OUT/severity.png (KR against layers × severity).
Resumable: every evaluation caches its per-image results.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from shadowpose.experiments.conditions import build_condition_pairs
from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.film import severity_ranges
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import iter_image_paths
from shadowpose.io.reports import fmt, layer_labels, save_figure
from shadowpose.pose.formats import CocoGroundTruth

#: method → (pose backend, enhancer); the reference is always the original network on the clear image.
METHODS = {
    "film": ("openpose", "none"),
    "default": ("openpose", "default"),
    "dcp": ("openpose", "dcp"),
    "openpose-film": ("openpose-film", "none"),
}


def method_spec(spec: str) -> tuple[str, tuple[str, str]]:
    """An argparse type: ``NAME=BACKEND[,ENHANCER]`` → (name, (backend, enhancer or "none"))."""
    name, _, pair = spec.partition("=")
    backend, _, enhancer = pair.partition(",")
    if not name or not backend:
        raise argparse.ArgumentTypeError(f"{spec!r}: give NAME=BACKEND[,ENHANCER]")
    return name, (backend, enhancer or "none")


def add_candidates(args: argparse.Namespace) -> None:
    """Register ``--candidate NAME=BACKEND,ENHANCER`` methods in :data:`METHODS` and
    ``args.methods``."""
    for name, pair in args.candidate:
        METHODS[name] = pair
        args.methods.append(name)


def evaluate(method: str, pairs: Path, out: Path, group_by=(), scales=None, flip: bool = False) -> dict:
    """One ``shadowpose evaluate`` of ``method`` against the original network on the clear
    image; ``scales``, ``flip``: the method's test-time augmentation (the reference: one pass)."""
    backend, enhancer = METHODS[method]
    cfg = EvalConfig(enhancer=enhancer, backend=backend, reference_backend="openpose", group_by=list(group_by),
                     scales=list(scales) if scales else None, flip=flip)
    return evaluate_pairs(pairs, out, cfg, progress=False)


def severity_figure(path: Path, results: dict, severities: list[float], methods: list[str]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, panels = plt.subplots(1, len(severities) + 1, figsize=(3.2 * len(severities) + 1.6, 3.0),
                               gridspec_kw={"width_ratios": [1] * len(severities) + [0.5]})
    axes, key = list(panels[:-1]), panels[-1]
    for ax in axes[1:]:
        ax.sharey(axes[0])
    for ax, sev in zip(axes, severities):
        for method in methods:
            by = results[(method, sev)]["by_layers"]
            layers = sorted(by, key=int)
            ax.plot(range(len(layers)), [by[n]["kr"] for n in layers], marker="o", label=method)
        ax.set_xticks(range(len(layers)), layer_labels(layers))
        ax.set_title(f"film severity {sev:g}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("KR (reference: original on clear)")
    handles, labels = axes[0].get_legend_handles_labels()
    key.axis("off")   # the legend in a panel of its own: inside a plot it hides the curves
    key.legend(handles, labels, fontsize=8, loc="center left")
    return save_figure(fig, path, "Keypoints recovered through the film, test split")


def clear_pck(gt: CocoGroundTruth, photos, backends=("openpose", "openpose-film"), **pose_options) -> dict:
    """PCK@0.1 against COCO of pose backends on the clear test photos: backend → ``PckResult``
    (``pose_options``: create_estimator's keywords for every backend, e.g. test-time augmentation)."""
    from shadowpose.data import in_split
    from shadowpose.io import load_image
    from shadowpose.metrics.groundtruth import pck
    from shadowpose.pose import create_estimator

    test = [p for p in photos if in_split(gt.image_id(p), "test")]
    images = {gt.image_id(p): load_image(p) for p in test}
    scores = {}
    for backend in backends:
        est = create_estimator(backend, **pose_options)
        scores[backend] = pck(gt, {i: est.predict(im) for i, im in images.items()})
    return scores


def film_pairs(photos, gt: CocoGroundTruth, out: Path, severity: float) -> Path:
    """The test photos through 1–3 layers of film of ``severity`` (seed 0), made once."""
    pairs = out / f"pairs_severity_{severity:g}"
    simulate_folder(photos, pairs, seed=0, gt=gt, split="test", ranges=severity_ranges(severity), progress=False)
    return pairs


def false_people(folder: Path, methods: list[str], layers: int = 2, films_per_photo: int = 5,
                 **pose_options) -> dict[str, float]:
    """People reported per photo on photos without people, through ``layers`` of film: the
    held-out photos only (a file name divisible by 5, as the COCO split; the pose trainer's
    ``negative_dirs`` trains on the others), each through ``films_per_photo`` films (seeds
    [k, i]). ``pose_options``: create_estimator's keywords for every method (not the clear row)."""
    from shadowpose.data import coco_id_from_name, in_split
    from shadowpose.enhance import create_enhancer
    from shadowpose.film import simulate
    from shadowpose.io import load_image
    from shadowpose.pose import create_estimator

    held_out = [p for p in iter_image_paths([folder])
                if coco_id_from_name(p) is not None and in_split(coco_id_from_name(p), "test")]
    photos = [load_image(p) for p in held_out]
    films = [simulate(im, layers, rng=[k, i]) for i, im in enumerate(photos) for k in range(films_per_photo)]
    print(f"false people: {len(photos)} held-out photos x {films_per_photo} films", file=sys.stderr)
    counts = {"original network on the clear photo": sum(len(create_estimator("openpose").predict(im))
                                                          for im in photos) / len(photos)}
    for method in methods:
        backend, enhancer = METHODS[method]
        est, enh = create_estimator(backend, **pose_options), create_enhancer(enhancer)
        counts[method] = sum(len(est.predict(enh.enhance(im))) for im in films) / len(films)
    return counts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--out", default="bench_out/pose_film")
    ap.add_argument("--severities", type=float, nargs="+", default=[1.0, 1.3, 1.6])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--candidate", action="append", default=[], type=method_spec, metavar="NAME=BACKEND,ENHANCER",
                    help="one more method, e.g. r3=openpose-film:training/openpose-film-r3/model.safetensors,none")
    ap.add_argument("--negatives", default="../shared/data/sots_indoor/clear",
                    help="photos without people: false people per photo through 2 layers ('' to skip)")
    ap.add_argument("--negatives-only", action="store_true", help="only the false people on --negatives")
    ap.add_argument("--no-distance", action="store_true", help="skip the 2 m / 4 m pairs")
    ap.add_argument("--clear-only", action="store_true",
                    help="only PCK@0.1 of openpose and openpose-film on the clear test photos (the film taken off)")
    args = ap.parse_args()
    add_candidates(args)
    data, out = Path(args.data), Path(args.out)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    photos = iter_image_paths([data / "images"])
    if args.clear_only:
        backends = ["openpose"] + list(dict.fromkeys(METHODS[m][0] for m in args.methods if METHODS[m][0] != "openpose"))
        for backend, res in clear_pck(gt, photos, backends).items():
            print(f"{backend}: PCK@0.1 {res.pck:.3f}, precision {res.precision:.3f} on the clear test photos")
        return 0
    if args.negatives_only:
        args.severities, args.no_distance = [], True
    t0 = time.time()
    results = {}
    for sev in args.severities:
        pairs = film_pairs(photos, gt, out, sev)
        for method in args.methods:
            results[(method, sev)] = evaluate(method, pairs, out / f"severity_{sev:g}" / method)
            print(f"severity {sev:g} {method}: {time.time() - t0:.0f} s", file=sys.stderr)
    print("| film severity | method | layers | KR | DR | SmAP | OKS AP | PCK@0.1 | precision |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (method, sev), m in results.items():
        for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
            print(f"| {sev:g} | {method} | {n} | {fmt(g['kr'])} | {fmt(g['dr'])} | {fmt(g['smap'])} | "
                  f"{fmt(g.get('oks_ap_test'))} | {fmt(g.get('pck_test'))} | {fmt(g.get('pck_precision_test'))} |")
    if results:
        first = results[(args.methods[0], args.severities[0])]["by_layers"]
        g = next(iter(first.values()))
        print(f"\nclear images, original network: OKS AP {fmt(g.get('oks_ap_clear'))}, "
              f"PCK@0.1 {fmt(g.get('pck_clear'))}")
        severity_figure(out / "severity.png", results, args.severities, args.methods)
    if args.negatives and Path(args.negatives).is_dir():
        print("\n| method | people reported per photo without people (2 layers) |\n|---|---|")
        for method, n in false_people(Path(args.negatives), args.methods).items():
            print(f"| {method} | {n:.2f} |")
    if not args.no_distance:
        conditions = build_condition_pairs(data, out / "conditions", split="test", progress=False)
        print("\n| method | distance | layers | KR | DR | SmAP |")
        print("|---|---|---|---|---|---|")
        for method in args.methods:
            m = evaluate(method, conditions, out / "conditions" / "eval" / method, group_by=["distance"])
            for grp in m["groups"]:
                print(f"| {method} | {grp['distance']} | {grp['layers']} | {fmt(grp['kr'])} | {fmt(grp['dr'])} | "
                      f"{fmt(grp['smap'])} |")
    print(f"\n{time.time() - t0:.0f} s; figure {out / 'severity.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
