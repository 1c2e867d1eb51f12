"""Weight-space ensembles of a film-adapted pose network and the original (WiSE-FT).

Usage:
    .venv/bin/python benchmarks/pose/weight_interpolation.py [--weights training/openpose-film-r1/model.safetensors]
        [--backend openpose-film] [--alphas 0.3 0.4 0.5 0.6 0.75] [--out bench_out/interpolation]
        [--validation-only]

Wortsman et al., "Robust fine-tuning of zero-shot models" (CVPR 2022): the weights
θ(α) = (1 − α)·θ_original + α·θ_fine-tuned of a network fine-tuned from a pretrained one often
keep most of the fine-tuned network's gain under the new distribution and most of the
original's accuracy on the old one — here the film and the clear image
(``torch_openpose.interpolate_with_original``). No training: each α is one weights file, written to OUT/NAME-aALPHA.safetensors
with its provenance (NAME: the weights file's stem). α is chosen on the pose trainer's
validation photos (the held-out LSPET photos, never the test split): PCK@0.1 clear and
through 2-layer film, for α = 0, the given ones and 1. Among the α within 0.02 of the
original's clear PCK (all of them when none is), the choice is the smallest α whose film PCK
is within 0.02 of the best one's: 0.02 is about one binomial standard error of a PCK over the
~800 joints of 60 photos, and
of α's that score alike the one nearest the original keeps more of its clear-image accuracy
and precision. Every α is then scored as ``benchmarks/pose/pose_film.py`` scores a method (test
split, severity 1: KR / PCK@0.1 / precision by layers; PCK on the clear test photos; false
people on the held-out empty rooms; its cached evaluations are shared). Prints the tables
and writes OUT/NAME.png (the scores against α). The chosen α ships with
``benchmarks/pose/ship_pose_network.py RUN --alpha A``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pose_film   # a sibling script (the script's folder is on sys.path)

from shadowpose.io.files import sha256_of
from shadowpose.pose.torch_openpose import MobilenetThin, interpolate_with_original, load_weights, save_weights

#: the clear-image PCK an α may give up against the original network (issue 17's target)
CLEAR_MARGIN = 0.02
#: validation film PCKs this close count as a tie (about one binomial standard error over ~800 joints)
FILM_TIE = 0.02


def interpolate(weights: Path, alpha: float, out: Path) -> Path:
    """The α-mix of ``weights`` and the original network's weights at ``out``: made once, and
    again when ``weights`` changed (its checksum is in the mix's metadata)."""
    source = sha256_of(weights)
    if out.is_file() and load_weights(out)[1].get("interpolated_from_sha256") == source:
        return out
    tuned, meta = load_weights(weights)
    keep = {k: v for k, v in meta.items() if k not in ("format", "arch", "num_stages")}
    return save_weights(out, interpolate_with_original(tuned, alpha), **keep, interpolated_from=str(weights),
                        interpolated_from_sha256=source, alpha=alpha)


def validate(weights: dict[float, Path], lspet: str, photos: int = 60, long_side: int = 480) -> tuple[float, dict]:
    """Prints each α's validation PCK (clear, 2-layer film); returns the chosen α and the
    scores (α → (clear, film))."""
    from shadowpose.pose.train import Validation
    from shadowpose.pose.trainset import lspet_samples

    check = Validation(lspet_samples(lspet, long_side, part="val")[:photos])
    scores = {alpha: check(load_weights(path)[0]) for alpha, path in sorted(weights.items())}
    reference = check(MobilenetThin.from_graph())[0]   # the original network, all stages
    eligible = {a: s for a, s in scores.items() if s[0] >= reference - CLEAR_MARGIN} or scores
    best = max(film for _, film in eligible.values())
    chosen = min(a for a, (_, film) in eligible.items() if film >= best - FILM_TIE)
    print(f"\nvalidation ({photos} held-out LSPET photos; original network clear PCK {reference:.3f})")
    print("| α | clear PCK | 2-layer film PCK | |\n|---|---|---|---|")
    for alpha, (clear, film) in sorted(scores.items()):
        print(f"| {alpha:g} | {clear:.3f} | {film:.3f} | {'chosen' if alpha == chosen else ''} |")
    return chosen, scores


def test_scores(weights: dict[float, Path], name: str, backend: str, data: Path, evaluations: Path,
                negatives: str) -> dict:
    """α → {"by_layers": pose_film's per-layer scores, "clear": PckResult, "false_people": float}."""
    from shadowpose.io import iter_image_paths
    from shadowpose.pose.formats import CocoGroundTruth

    gt = CocoGroundTruth(data / "person_keypoints.json")
    photos = iter_image_paths([data / "images"])
    pairs = pose_film.film_pairs(photos, gt, evaluations, 1.0)
    methods = {alpha: f"{name}-a{alpha:g}" for alpha in weights}
    for alpha, method in methods.items():
        pose_film.METHODS[method] = (f"{backend}:{weights[alpha]}", "none")
    clear = pose_film.clear_pck(gt, photos, [pose_film.METHODS[m][0] for m in methods.values()])
    empty = pose_film.false_people(Path(negatives), list(methods.values())) if Path(negatives).is_dir() else {}
    out = {}
    for alpha, method in sorted(methods.items()):
        res = pose_film.evaluate(method, pairs, evaluations / "severity_1" / method)
        out[alpha] = {"by_layers": res["by_layers"], "clear": clear[pose_film.METHODS[method][0]],
                      "false_people": empty.get(method)}
    return out


def figure(path: Path, name: str, test: dict, val: dict, chosen: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shadowpose.io.reports import save_figure

    alphas = sorted(test)
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 4.2))
    left.plot(alphas, [test[a]["clear"].pck for a in alphas], marker="o", color="k", label="test, clear photos")
    for n in ("1", "2", "3"):
        left.plot(alphas, [test[a]["by_layers"][n]["pck_test"] for a in alphas], marker="o",
                  label=f"test, {n} layer{'s' if n != '1' else ''}")
    left.plot(sorted(val), [val[a][1] for a in sorted(val)], ls="--", color="grey",
              label="validation (LSPET), 2 layers")
    left.set_ylabel("PCK@0.1 against ground truth")
    right.plot(alphas, [test[a]["by_layers"]["2"]["kr"] for a in alphas], marker="o", label="KR, 2 layers")
    right.plot(alphas, [test[a]["by_layers"]["2"]["pck_precision_test"] for a in alphas], marker="o",
               label="precision, 2 layers")
    if all(test[a]["false_people"] is not None for a in alphas):
        right.plot(alphas, [test[a]["false_people"] for a in alphas], marker="s", color="tab:red",
                   label="false people / empty room")
    for ax in (left, right):
        ax.axvline(chosen, color="tab:green", alpha=0.4, lw=4, label=f"chosen α = {chosen:g}")
        ax.set_xlabel("α (0: the original network, 1: the trained one)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)   # below: never on a curve
    return save_figure(fig, path, f"{name}: (1 − α)·original + α·trained, test split, film severity 1")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", type=Path, default=Path("training/openpose-film-r1/model.safetensors"),
                    help="the trained network (a run's weights, not a shipped mix)")
    ap.add_argument("--name", help="the rows' name (default: the run folder of a model.safetensors or a "
                                   "stopped.safetensors, RUN-best of a best.safetensors, else the file's stem)")
    ap.add_argument("--backend", default="openpose-film", help="the backend the weights run under")
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.3, 0.4, 0.5, 0.6, 0.75])
    ap.add_argument("--out", type=Path, default=Path("bench_out/interpolation"))
    ap.add_argument("--validation-only", action="store_true", help="choose α; skip the test-split scores")
    ap.add_argument("--lspet", default="../shared/data/lspet", help="the validation photos' LSPET folder")
    ap.add_argument("--data", type=Path, default=Path("../shared/data/coco_person"), help="pose_film.py's --data")
    ap.add_argument("--evaluations", type=Path, default=Path("bench_out/pose_film"), help="pose_film.py's --out")
    ap.add_argument("--negatives", default="../shared/data/sots_indoor/clear")
    args = ap.parse_args()
    stem, run = args.weights.stem, args.weights.parent.name
    name = args.name or {"model": run, "stopped": run, "best": f"{run}-best"}.get(stem, stem)
    args.out.mkdir(parents=True, exist_ok=True)
    weights = {1.0: args.weights}
    for alpha in sorted({0.0, *args.alphas} - {1.0}):
        weights[alpha] = interpolate(args.weights, alpha, args.out / f"{name}-a{alpha:g}.safetensors")
    chosen, val = validate(weights, args.lspet)
    print(f"chosen on the validation photos: alpha {chosen:g}\n", flush=True)
    if args.validation_only:
        return 0
    test = test_scores(weights, name, args.backend, args.data, args.evaluations, args.negatives)
    print("| α | KR 1 / 2 / 3 layers | PCK@0.1 1 / 2 / 3 | precision 2 layers | PCK clear | false people / empty room |")
    print("|---|---|---|---|---|---|")
    for alpha, t in test.items():
        by = t["by_layers"]
        kr = " / ".join(f"{by[n]['kr']:.3f}" for n in ("1", "2", "3"))
        pck = " / ".join(f"{by[n]['pck_test']:.3f}" for n in ("1", "2", "3"))
        empty = "–" if t["false_people"] is None else f"{t['false_people']:.2f}"
        print(f"| {alpha:g} | {kr} | {pck} | {by['2']['pck_precision_test']:.3f} | {t['clear'].pck:.3f} | {empty} |")
    print(f"\nfigure: {figure(args.out / f'{name}.png', name, test, val, chosen)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
