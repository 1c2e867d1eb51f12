"""Leave one film family out: does training on every family carry to a film none of them made?

Usage:
    benchmarks/training/train_queue.sh …   # OUT_ROOT=training/families, configs/families/*.toml (docs/benchmarks/pose.md)
    .venv/bin/python benchmarks/pose/film_families.py [--runs training/families] [--out bench_out/film_families]
        [--alpha 0.5] [--raw] [--families default second third randomised] [--add-to-shipped all default-only]
        [--only RUN ...]   # a run resumed for longer: score it (and the control) into another --out
        [--steps 450]   # each run's weights at that budget (stepN.safetensors beside a run resumed for longer)
        [--curve OUT:STEPS ...]   # only the figure of KR against steps (docs/figures/film_families_curve.png)

Each run of ``training/families/`` is one recipe and one budget (configs/families/base.toml: the
2-stage student from the original network, 450 steps) on other film families
(``[data] film_families``): ``default-only`` (the one family every shipped network learned: the
control), ``all-but-F`` (every family but F) and ``all``. Each run is scored as the shipped
networks are made, in a weight soup with the original network: (1 − α)·original + α·run
(``--alpha``, 0.5 as ``openpose-film-fast``; ``--raw`` adds the runs themselves), beside the shipped
``openpose-film-fast``; with ``--add-to-shipped RUN ...``, also the shipped soup with that run as a
fourth component (0.5·original + ⅛ each of its three runs and RUN: how a run would ship), on

- the 40 COCO test photos through each family at 1–3 layers (the default family: the test split
  of every other benchmark, seed 0, severity 1; the others: film seed = the COCO id, as
  ``second_film.py``): KR against the original network on the clear photo, PCK@0.1 against the
  ground truth, with paired-bootstrap 95 % intervals photo by photo against the one-family
  control (``unknown_film.paired_interval``);
- PCK@0.1 on the clear test photos;
- people reported per held-out empty room (the 10 held-out SOTS rooms, 5 films each of the family, 2 layers).

A run's number on the family it left out is the one that predicts a user's film; the table
marks it. Prints the Markdown tables of docs/benchmarks/pose.md, writes OUT/results.json and the
figure OUT/film_families.png (2- and 3-layer KR per held-out family: the control, the run that
left it out, the shipped network). Resumable: evaluations cache per image, pair folders are made once.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pose_film import METHODS, evaluate, film_pairs   # sibling scripts (the script's folder is on sys.path)
from unknown_film import paired_interval, per_photo_counts
from shadowpose.data import coco_id_from_name, in_split
from shadowpose.film.dataset import rekey_annotations
from shadowpose.film.families import FILM_FAMILIES, render_family
from shadowpose.io import iter_image_paths, load_image, read_json, write_image, write_json
from shadowpose.io.reports import fmt, layer_labels, save_figure
from shadowpose.pose.formats import CocoGroundTruth

LAYERS = (1, 2, 3)
CONTROL = "default-only"
SHIPPED = "shipped openpose-film-fast"


def family_pairs(family: str, photos, gt: CocoGroundTruth, out: Path) -> Path:
    """The test photos through 1–3 layers of ``family`` (made once): the default family as
    ``pose_film.py`` makes its test split; the others with the COCO id as the film's seed."""
    if family == "default":
        return film_pairs(photos, gt, out, 1.0)
    pairs = out / f"pairs_{family}"
    test = [p for p in photos if in_split(gt.image_id(p), "test")]
    for path in test:
        clear = None
        for n in LAYERS:
            target = pairs / f"shadow_L{n}" / f"{path.stem}.png"
            if not target.exists():
                clear = clear if clear is not None else load_image(path)
                write_image(target, render_family(family, clear, n, np.random.default_rng(gt.image_id(path))))
        if not (pairs / "clear" / f"{path.stem}.png").exists():
            write_image(pairs / "clear" / f"{path.stem}.png", clear if clear is not None else load_image(path))
    write_json(pairs / "annotations.json", rekey_annotations(gt, test))
    return pairs


#: ``--steps``: score each run's weights at this budget (``stepN.safetensors`` kept beside a run
#: resumed for longer, or its final weights if they are that budget's); None: the final weights
STEPS: int | None = None


def run_weights_file(run: Path) -> Path:
    """The weights of ``run`` that are scored (see :data:`STEPS`)."""
    if STEPS is not None and (run / f"step{STEPS}.safetensors").is_file():
        return run / f"step{STEPS}.safetensors"
    return run / "model.safetensors"


def run_steps(run: Path) -> int:
    """The steps of a run's scored weights (their metadata): a run resumed for longer is another network."""
    from shadowpose.pose.torch_openpose import load_weights

    steps = int(load_weights(run_weights_file(run))[1]["steps"])
    if STEPS is not None and steps != STEPS:
        raise SystemExit(f"{run}: no weights at {STEPS} steps (step{STEPS}.safetensors; its final weights: {steps})")
    return steps


def soup(run: Path, alpha: float, out: Path) -> Path:
    """(1 − α)·original + α·the run's final weights (float32), written once per run and step."""
    from shadowpose.pose.torch_openpose import load_weights, save_weights, weight_soup

    target = out / f"{run.name}-step{run_steps(run)}-a{alpha:g}.safetensors"
    if not target.is_file():
        net, meta = load_weights(run_weights_file(run))
        mixed = net if alpha == 1 else weight_soup([net], [alpha])
        save_weights(target, mixed, half=False, **{k: meta[k] for k in ("film_version", "severity_version") if k in meta},
                     run=str(run), alpha=alpha)
    return target


#: the runs of the shipped openpose-film-fast soup (training/README.md), each ⅙ of it beside 0.5 × the original
SHIPPED_RUNS = ("training/openpose-film-2stage", "training/openpose-film-2stage-r3", "training/openpose-film-2stage-camera")


def added_to_shipped(run: Path, out: Path) -> Path:
    """The shipped soup with ``run`` as a fourth component: 0.5·original + ⅛ each (written once)."""
    from ship_pose_network import run_weights
    from shadowpose.pose.torch_openpose import load_weights, save_weights, weight_soup

    target = out / f"shipped+{run.name}-step{run_steps(run)}.safetensors"
    if not target.is_file():
        paths = [run_weights(Path(r), latest=True)[0] for r in SHIPPED_RUNS] + [run_weights_file(run)]
        nets = [load_weights(p)[0] for p in paths]
        save_weights(target, weight_soup(nets, [0.125] * 4), half=False, run=" + ".join(map(str, paths)))
    return target


def false_people(family: str, method: str, rooms: Path, films_per_room: int = 5, layers: int = 2) -> float:
    """People reported per held-out empty room through ``layers`` of ``family`` (films [k, i])."""
    from shadowpose.pose import create_estimator

    held_out = [p for p in iter_image_paths([rooms])
                if coco_id_from_name(p) is not None and in_split(coco_id_from_name(p), "test")]
    est = create_estimator(METHODS[method][0])
    n = 0
    for i, path in enumerate(held_out):
        room = load_image(path)
        for k in range(films_per_room):
            n += len(est.predict(render_family(family, room, layers, np.random.default_rng([k, i]))))
    return n / (len(held_out) * films_per_room)


def score(method: str, family: str, pairs: Path, pair_gt: CocoGroundTruth, eval_dir: Path, rooms: Path) -> tuple[dict, dict]:
    """One method on one family's test pairs: its evaluation (with ``false_people`` per empty
    room, None without ``rooms``) and its per-photo counts for the paired intervals."""
    metrics = evaluate(method, pairs, eval_dir)
    metrics["false_people"] = false_people(family, method, rooms) if rooms.is_dir() else None
    return metrics, per_photo_counts(eval_dir, pair_gt)


#: the figure's curves: (run, line style, legend)
CURVES = ((CONTROL, "o--", "the control: the default family only, 450 steps"),
          (None, "o-", "every other family, 450 steps"),
          (SHIPPED, "s:", "shipped openpose-film-fast: the default family, 5,482 steps"))


def figure(path: Path, rows: list[dict], families: list[str]) -> Path:
    """2- and 3-layer KR on each held-out family: the control, the run that left it out, the shipped network."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kr = {(r["name"], r["family"]): [r["layers"][str(n)]["kr"] for n in LAYERS] for r in rows}
    families = [f for f in families if (CONTROL, f) in kr]
    fig, axes = plt.subplots(1, len(families), figsize=(3.0 * len(families) + 0.4, 3.6), sharey=True, squeeze=False)
    for ax, fam in zip(axes[0], families):
        for name, style, label in CURVES:
            name = name or f"all-but-{fam}"
            if (name, fam) in kr:
                ax.plot(range(len(LAYERS)), kr[(name, fam)], style, label=label)
        ax.set_xticks(range(len(LAYERS)), layer_labels([str(n) for n in LAYERS]))
        ax.set_title(f"held out: {fam}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("KR (reference: original on clear)")
    # the legend in an axis row of its own under the panels: inside one it hides the curves
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7, frameon=False)
    return save_figure(fig, path, "Film families left out of training: keypoints recovered on the family left out",
                       rect=(0, 0.07, 1, 1))


def curve_figure(path: Path, points: list[tuple[Path, int]], families: list[str]) -> Path:
    """KR on each held-out family against training steps: the control and the run that left the
    family out, one point per (OUT folder, steps) of ``points`` (``--curve``), beside the shipped network."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kr: dict[tuple[str, str, int], dict[int, float]] = {}
    for out, steps in points:   # each evaluation's own metrics (a later --only run rewrites results.json)
        for fam in families:
            for role, name in ((CONTROL, CONTROL), ("diverse", f"all-but-{fam}"), (SHIPPED, SHIPPED)):
                metrics = out / fam / name.replace(" ", "_") / "metrics.json"
                if metrics.is_file():
                    for n in (2, 3):
                        kr.setdefault((role, fam, n), {})[steps] = read_json(metrics)["by_layers"][str(n)]["kr"]
    families = [f for f in families if (CONTROL, f, 2) in kr and ("diverse", f, 2) in kr]
    fig, axes = plt.subplots(1, len(families), figsize=(3.4 * len(families) + 0.4, 3.6), sharey=True, squeeze=False)
    for ax, fam in zip(axes[0], families):
        for n, colour in ((2, "tab:blue"), (3, "tab:orange")):
            for role, style, label in ((CONTROL, "o--", "the default family only"),
                                       ("diverse", "o-", "every other family")):
                curve = kr.get((role, fam, n), {})
                xs = sorted(s for s in curve if (CONTROL, fam, n) in kr and s in kr[(CONTROL, fam, n)])
                ax.plot(xs, [curve[x] for x in xs], style, color=colour, label=f"{label}, {n} layers")
            shipped = kr.get((SHIPPED, fam, n), {})
            if shipped:
                ax.axhline(next(iter(shipped.values())), color=colour, ls=":", lw=1,
                           label=f"shipped openpose-film-fast (5,482 steps), {n} layers")
        ax.set_xlabel("training steps (batch 8)")
        ax.set_title(f"held out: {fam}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("KR on the family left out")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=6.5, frameon=False)
    return save_figure(fig, path, "Film families left out of training: the gain over training steps", rect=(0, 0.16, 1, 1))


def curve_point(text: str) -> tuple[Path, int]:
    """An argparse type: ``OUT:STEPS`` → (Path(OUT), STEPS)."""
    out, _, steps = text.rpartition(":")
    if not out or not steps.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: give OUT:STEPS, e.g. bench_out/film_families_900:900")
    return Path(out), int(steps)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--rooms", default="../shared/data/sots_indoor/clear")
    ap.add_argument("--runs", default="training/families")
    ap.add_argument("--out", default="bench_out/film_families")
    ap.add_argument("--alpha", type=float, default=0.5, help="the soup's share of the run (1 - ALPHA: the original)")
    ap.add_argument("--raw", action="store_true", help="also score the runs' own weights (alpha 1)")
    ap.add_argument("--families", nargs="+", default=FILM_FAMILIES.names(), choices=FILM_FAMILIES.names())
    ap.add_argument("--report", action="store_true", help="only the table and the figure of OUT/results.json")
    ap.add_argument("--steps", type=int, default=None, metavar="N",
                    help="score every run's weights at N steps (stepN.safetensors of a run resumed for longer; "
                         "default: the final weights). The 450-step table: --steps 450")
    ap.add_argument("--curve", nargs="+", type=curve_point, default=None, metavar="OUT:STEPS",
                    help="only the figure of KR against training steps from these scored folders, into FIGURE "
                         "(--curve-figure)")
    ap.add_argument("--curve-figure", default="docs/figures/film_families_curve.png", metavar="FIGURE")
    ap.add_argument("--only", nargs="+", default=None, metavar="RUN",
                    help="score only these runs (folder names under --runs; the control always)")
    ap.add_argument("--add-to-shipped", nargs="*", default=[], metavar="RUN",
                    help="these runs (folder names under --runs) also as a fourth component of the shipped soup")
    args = ap.parse_args()
    if not 0 < args.alpha <= 1:
        ap.error(f"--alpha must be in (0, 1], got {args.alpha}")
    global STEPS
    STEPS = args.steps
    data, out, runs = Path(args.data), Path(args.out), Path(args.runs)
    if args.report:
        report(out)
        return 0
    if args.curve:
        print(curve_figure(Path(args.curve_figure), args.curve, args.families))
        return 0
    gt = CocoGroundTruth(data / "person_keypoints.json")
    photos = iter_image_paths([data / "images"])
    finished = sorted(r for r in runs.glob("*") if (r / "model.safetensors").is_file()
                      and (args.only is None or r.name in args.only or r.name == CONTROL))
    if not any(r.name == CONTROL for r in finished):
        raise SystemExit(f"{runs / CONTROL}: the one-family control has not finished (train it first)")
    METHODS[SHIPPED] = ("openpose-film-fast", "none")
    names = [SHIPPED]
    trained_on = {SHIPPED: {"default"}}   # its soup's runs all learned the default simulator
    alphas = [args.alpha] + ([1.0] if args.raw and args.alpha != 1 else [])
    for run in finished:
        config = read_json(run / "config.json")
        for alpha in alphas:
            name = run.name if alpha == args.alpha else f"{run.name} (raw)"
            METHODS[name] = (f"openpose-film-fast:{soup(run, alpha, out / 'weights')}", "none")
            names.append(name)
            trained_on[name] = set(config.get("film_families", {"default": 1}))
        if run.name in args.add_to_shipped:
            name = f"shipped+{run.name}"
            METHODS[name] = (f"openpose-film-fast:{added_to_shipped(run, out / 'weights')}", "none")
            names.append(name)
            trained_on[name] = {"default"} | set(config.get("film_families", {"default": 1}))
        print(f"{run.name}: trained on {', '.join(config.get('film_families', {'default': 1}))}", file=sys.stderr)
    t0 = time.time()
    results: dict[str, dict] = {}
    counts: dict[str, dict] = {}
    for fam in args.families:
        pairs = family_pairs(fam, photos, gt, out)
        pair_gt = CocoGroundTruth(pairs / "annotations.json")
        for name in names:
            results.setdefault(name, {})[fam], counts.setdefault(name, {})[fam] = score(
                name, fam, pairs, pair_gt, out / fam / name.replace(" ", "_"), Path(args.rooms))
            print(f"{fam} {name}: {time.time() - t0:.0f} s", file=sys.stderr)
    from pose_film import clear_pck

    clear = clear_pck(gt, photos, backends=[METHODS[n][0] for n in names])
    rows = []
    for name in names:
        for fam in args.families:
            m = results[name][fam]
            cells = {}
            for n in LAYERS:
                g = m["by_layers"][str(n)]
                cells[n] = {"kr": g["kr"], "pck": g.get("pck_test")}
                if name != CONTROL and CONTROL in counts:
                    a, b = counts[name][fam][n], counts[CONTROL][fam][n]
                    cells[n]["kr_vs_control"] = paired_interval(a["kr"], b["kr"])
                    cells[n]["pck_vs_control"] = paired_interval(a["pck"], b["pck"])
            rows.append({"name": name, "family": fam, "held_out": fam not in trained_on[name],
                         "layers": cells, "false_people": m["false_people"],
                         "clear_pck": clear[METHODS[name][0]].pck})
    write_json(out / "results.json", {"alpha": args.alpha, "rows": rows}, indent=1)
    report(out)
    print(f"\n{time.time() - t0:.0f} s; figure {out / 'film_families.png'}", file=sys.stderr)
    return 0


def report(out: Path) -> None:
    """The Markdown table and the figure of OUT/results.json."""
    rows = read_json(out / "results.json")["rows"]
    print("| network | film family | family in its training? | KR 1 / 2 / 3 layers | PCK@0.1 1 / 2 / 3 | "
          "KR gain on the control, 2 / 3 layers [95 %] | false people per empty room | clear PCK |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = r["layers"]
        gain = " / ".join(f"{c[n]['kr_vs_control'][0]:+.3f} [{c[n]['kr_vs_control'][1]:+.3f}, {c[n]['kr_vs_control'][2]:+.3f}]"
                          for n in ("2", "3")) if "kr_vs_control" in c["2"] else "–"
        mark = "**no (held out)**" if r["held_out"] else "yes"
        print(f"| {r['name']} | {r['family']} | {mark} | {' / '.join(fmt(c[str(n)]['kr']) for n in LAYERS)} | "
              f"{' / '.join(fmt(c[str(n)]['pck']) for n in LAYERS)} | {gain} | {fmt(r['false_people'], 2)} | "
              f"{fmt(r['clear_pck'])} |")
    figure(out / "film_families.png", rows, list(dict.fromkeys(r["family"] for r in rows)))


if __name__ == "__main__":
    sys.exit(main())
