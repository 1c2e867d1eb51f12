"""Which parts of the film matter: the randomised family with one component off, scored on the
three model families none of the runs saw (issue 42, item 4).

Usage:
    OUT_ROOT=training/families/ablation benchmarks/training/train_queue.sh configs/families/ablation/*.toml
    .venv/bin/python benchmarks/pose/film_ablation.py [--runs training/families/ablation]
        [--out bench_out/film_ablation] [--pairs bench_out/film_families] [--families default second third]

Each run of ``training/families/ablation/`` is film_families.py's recipe and budget
(configs/families/base.toml: the 2-stage student from the original network, 450 steps) on the
randomised family alone (:mod:`shadowpose.film.randomised`): ``randomised-only`` with every
component at strength 1 (the control), ``randomised-no-C`` with component C at 0 (blur, haze,
colour, tone, noise: ``[data] film_options``; the issue's five — texture, vignette, glare and the
camera's lost resolution and JPEG stay on in every run). Every run is scored as film_families.py scores
its runs — a weight soup with the original network, (1 − α)·original + α·run, α = 0.5 — on the
40 COCO test photos through the default, second and third families at 1–3 layers (the pair
folders film_families.py made, ``--pairs``): KR against the original network on the clear photo,
with paired-bootstrap 95 % intervals photo by photo against the control, PCK@0.1 on the clear
photos, people per held-out empty room (2 layers); and the control beside film_families.py's arms at
the same budget (the one-family control, every family but the one scored, all four), from the
evaluations that script left in ``--pairs``. A component whose removal lowers KR on a
family the runs never saw is one that carries to films the simulators do not make.

Prints the Markdown table of docs/benchmarks/pose.md, writes OUT/results.json and the figure
docs/figures/film_ablation.png (``--figure``). Resumable: evaluations cache per image.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from film_families import LAYERS, family_pairs, score, soup   # sibling scripts (on sys.path)
from pose_film import METHODS, clear_pck
from unknown_film import paired_interval, per_photo_counts
from shadowpose.io import iter_image_paths, read_json, write_json
from shadowpose.io.reports import fmt, save_figure
from shadowpose.pose.formats import CocoGroundTruth

CONTROL = "randomised-only"
#: film_families.py's arms at the same budget (its --out, 450 steps) that the control is set beside:
#: the one-family control, every family but the one scored, all four, the shipped network
PROTOCOL_ARMS = ("default-only", "all-but-{family}", "all", "shipped_openpose-film-fast")
#: the model families every ablation run left out (the randomised family is their training family)
HELD_OUT = ("default", "second", "third")


def component(run: str) -> str:
    """The component a run turned off (``randomised-no-haze`` → ``haze``; the control: ``none``)."""
    return run.removeprefix("randomised-no-") if run != CONTROL else "none"


def figure(path: Path, rows: list[dict], families: list[str]) -> Path:
    """KR change against the control when each component is off, per held-out family, 2 and 3 layers,
    with the paired 95 % intervals: below zero, the component helps on a film the runs never saw."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ablated = sorted({r["name"] for r in rows if r["name"] != CONTROL})
    fig, axes = plt.subplots(1, len(families), figsize=(3.2 * len(families) + 0.4, 3.4), sharey=True, squeeze=False)
    for ax, fam in zip(axes[0], families):
        for k, (n, colour) in enumerate((("2", "tab:blue"), ("3", "tab:orange"))):
            xs, ys, lo, hi = [], [], [], []
            for i, name in enumerate(ablated):
                r = next((r for r in rows if r["name"] == name and r["family"] == fam), None)
                if r is None:
                    continue
                d, a, b = r["layers"][n]["kr_vs_control"]
                xs.append(i + (k - 0.5) * 0.3)
                ys.append(d)
                lo.append(d - a)
                hi.append(b - d)
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o", color=colour, capsize=2, label=f"{n} layers")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(range(len(ablated)), [f"no {component(a)}" for a in ablated], rotation=35, fontsize=8)
        ax.set_title(f"held out: {fam}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("KR change vs every component [95 %]")
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path, "The randomised film family, one component off: keypoints on families never trained on")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--rooms", default="../shared/data/sots_indoor/clear")
    ap.add_argument("--runs", default="training/families/ablation")
    ap.add_argument("--out", default="bench_out/film_ablation")
    ap.add_argument("--pairs", default="bench_out/film_families", help="where the families' test pairs are (made once)")
    ap.add_argument("--families", nargs="+", default=list(HELD_OUT), choices=list(HELD_OUT))
    ap.add_argument("--alpha", type=float, default=0.5)
    ap.add_argument("--figure", default="docs/figures/film_ablation.png")
    ap.add_argument("--report", action="store_true", help="only the table and the figure of OUT/results.json")
    args = ap.parse_args()
    if not 0 < args.alpha <= 1:
        ap.error(f"--alpha must be in (0, 1], got {args.alpha}")
    out = Path(args.out)
    if args.report:
        report(out, Path(args.figure))
        return 0
    runs = sorted(r for r in Path(args.runs).glob("randomised-*") if (r / "model.safetensors").is_file())
    if not any(r.name == CONTROL for r in runs):
        raise SystemExit(f"{Path(args.runs) / CONTROL}: the control has not finished (train it first)")
    for run in runs:
        METHODS[run.name] = (f"openpose-film-fast:{soup(run, args.alpha, out / 'weights')}", "none")
    data = Path(args.data)
    gt = CocoGroundTruth(data / "person_keypoints.json")
    photos = iter_image_paths([data / "images"])
    t0 = time.time()
    results: dict = {}
    counts: dict = {}
    pair_gts: dict = {}
    for fam in args.families:
        pairs = family_pairs(fam, photos, gt, Path(args.pairs))
        pair_gts[fam] = CocoGroundTruth(pairs / "annotations.json")
        for run in runs:
            results.setdefault(run.name, {})[fam], counts.setdefault(run.name, {})[fam] = score(
                run.name, fam, pairs, pair_gts[fam], out / fam / run.name, Path(args.rooms))
            print(f"{fam} {run.name}: {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    clear = clear_pck(gt, photos, backends=[METHODS[r.name][0] for r in runs])
    rows = []
    for run in runs:
        for fam in args.families:
            cells = {}
            for n in LAYERS:
                g = results[run.name][fam]["by_layers"][str(n)]
                cells[str(n)] = {"kr": g["kr"], "pck": g.get("pck_test")}
                if run.name != CONTROL:
                    a, b = counts[run.name][fam][n], counts[CONTROL][fam][n]
                    cells[str(n)]["kr_vs_control"] = paired_interval(a["kr"], b["kr"])
            rows.append({"name": run.name, "component_off": component(run.name), "family": fam, "layers": cells,
                         "false_people": results[run.name][fam]["false_people"],
                         "clear_pck": clear[METHODS[run.name][0]].pck})
    beside = []
    for fam in args.families:   # the randomised family alone against the leave-one-out protocol's arms
        for arm in PROTOCOL_ARMS:
            eval_dir = Path(args.pairs) / fam / arm.format(family=fam)
            if (eval_dir / "per_image.csv").is_file():
                theirs = per_photo_counts(eval_dir, pair_gts[fam])
                beside.append({"family": fam, "arm": arm.format(family=fam), "layers": {
                    str(n): {"kr": float(theirs[n]["kr"][:, 0].sum() / max(theirs[n]["kr"][:, 1].sum(), 1)),
                             "control_vs_arm": paired_interval(counts[CONTROL][fam][n]["kr"], theirs[n]["kr"])}
                    for n in LAYERS}})
    write_json(out / "results.json", {"alpha": args.alpha, "rows": rows, "beside_protocol": beside}, indent=1)
    report(out, Path(args.figure))
    print(f"\n{time.time() - t0:.0f} s", file=sys.stderr)
    return 0


def report(out: Path, figure_path: Path) -> None:
    """The Markdown table and the figure of OUT/results.json."""
    results = read_json(out / "results.json")
    rows = results["rows"]
    print("| component off | held-out family | KR 1 / 2 / 3 layers | KR change, 2 / 3 layers [95 %] | "
          "false people per empty room | clear PCK |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        c = r["layers"]
        change = " / ".join(f"{c[n]['kr_vs_control'][0]:+.3f} [{c[n]['kr_vs_control'][1]:+.3f}, "
                            f"{c[n]['kr_vs_control'][2]:+.3f}]" for n in ("2", "3")) if "kr_vs_control" in c["2"] else "–"
        print(f"| {r['component_off']} | {r['family']} | {' / '.join(fmt(c[str(n)]['kr']) for n in LAYERS)} | "
              f"{change} | {fmt(r['false_people'], 2)} | {fmt(r['clear_pck'])} |")
    print("\n| held-out family | film_families.py's arm (450 steps) | its KR 2 / 3 layers | "
          "the randomised family alone, minus the arm, 2 / 3 layers [95 %] |")
    print("|---|---|---|---|")
    for b in results.get("beside_protocol", []):
        c = b["layers"]
        print(f"| {b['family']} | {b['arm']} | {fmt(c['2']['kr'])} / {fmt(c['3']['kr'])} | "
              + " / ".join(f"{c[n]['control_vs_arm'][0]:+.3f} [{c[n]['control_vs_arm'][1]:+.3f}, "
                           f"{c[n]['control_vs_arm'][2]:+.3f}]" for n in ("2", "3")) + " |")
    print(figure(figure_path, rows, list(dict.fromkeys(r["family"] for r in rows))), file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
