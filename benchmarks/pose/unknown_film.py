"""The "unknown film" protocol of `shadowpose adapt`: a user's film no network was trained on.

Usage (each step is one command, so that each can run under the CPU lock by itself):
    .venv/bin/python benchmarks/pose/unknown_film.py make --family second|third|sim16|randomised [--out bench_out/unknown_film]
    .venv/bin/shadowpose adapt OUT/FAMILY/footage --clear OUT/FAMILY/clear --out OUT/FAMILY/adapted.safetensors --minutes 15
    .venv/bin/python benchmarks/pose/unknown_film.py evaluate --family FAMILY [--out ...]
    .venv/bin/python benchmarks/pose/unknown_film.py rejudge --family FAMILY [--recipe R] [--labels]   # today's ship rules on that run
    .venv/bin/python benchmarks/pose/unknown_film.py report [--out ...]
    # the same protocol with another recipe, side by side (FAMILY/recipe-NAME/, run in-process):
    .venv/bin/python benchmarks/pose/unknown_film.py adapt --family FAMILY --recipe film-only [--minutes 15] \
        [--same-fit-as adapt]   # start from that run's fitted film and pseudo-labels: one fit, two recipes
    .venv/bin/python benchmarks/pose/unknown_film.py evaluate --family FAMILY --recipe film-only
    .venv/bin/python benchmarks/pose/unknown_film.py paired --family FAMILY     # gains with paired 95 % intervals
    .venv/bin/python benchmarks/pose/unknown_film.py grouping --family FAMILY   # what grouping thresholds alone buy

For each film family — (a) the second film model (`shadowpose.film.second`), (b) the third
family (`shadowpose.film.third`), (c) the simulator at severity 1.6 — one film is drawn (the
user's bag: seed 31) and ``make`` writes, from photos and videos that are **not** the
evaluation photos:

- ``FAMILY/footage/``: unlabeled covered footage, 2 layers of that film: every 12th frame of
  four videos of ../shared/data/videos (at most 20 each) and 40 photos of coco_extra (train split);
- ``FAMILY/clear/``: the user's clear photos of the scenes, other frames of the same videos
  (6 frames later) and 20 other coco_extra photos (`adapt --clear`);
- ``FAMILY/labelled/``: the user's labelled frames (``adapt --labels FAMILY/labelled/labels.json``):
  LSPET's 60 validation photos (no run trains on them) through the same film at 2 layers, with
  their joints as COCO keypoints — a stand-in for frames of their own camera a user labels;
- ``FAMILY/pairs/``: the 40 test photos of coco_person through the same film at 1, 2, 3 layers
  (fresh noise per photo), with their ground truth; ``FAMILY/rooms/``: the 10 held-out SOTS
  rooms through 2 layers of it; ``FAMILY/empty/`` (made by ``adapt --recipe empty``): the other
  40 SOTS rooms through 2 layers of it, the user's empty room for ``adapt --empty``.

``evaluate`` scores the shipped ``openpose-film`` and the weights adapt wrote, or, when it
refused to write any, the two candidates the ship rules judged (:func:`rebuilt_candidates`:
the run's last step and its weight averages with the shipped network, with the shipped
network's grouping, as adapt judges them): KR against the original network on the clear photo, PCK@0.1 against the
ground truth by layers, PCK on the clear test photos, people per empty room. ``report`` prints
the Markdown table of docs/benchmarks/your-own-film.md and draws OUT/unknown_film.png (validation PCK on the
fitted film over the minutes of each run, and test PCK before/after). Frames of people are
written only under OUT (benchmark data, never in the repository).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import threading
from pathlib import Path

import cv2
import numpy as np

from shadowpose.data import in_split
from shadowpose.film.dataset import rekey_annotations
from shadowpose.io import iter_image_paths, load_image, read_json, write_image, write_json
from shadowpose.io.reports import fmt, save_figure
from shadowpose.pose.formats import CocoGroundTruth

SHARED = Path("../shared/data")
VIDEOS = ["lab_1person_cam1.mp4", "lab_1person_cam3.mp4", "indoor_walk_1person.mp4", "indoor_fitness_1person.mp4"]
FAMILIES = {"second": "the second film model", "third": "the third family", "sim16": "the simulator at severity 1.6",
            "randomised": "one draw of the randomised family"}
#: Recipes beside adapt's own (``AdaptSizes`` changes): "film-only" is adapt without
#: self-training on the footage and at the fitted layer count alone (the recipe before both),
#: "exact-layers" with the footage, at the fitted layer count alone; "mean-teacher": adapt's
#: recipe with the footage frames' teacher a mean teacher (shadowpose.pose.train.MeanTeacher).
#: "all-layers": "exact-layers" with every layer learning (at the rate the all-layer runs used);
#: "long": "exact-layers" again, for a longer budget (the curve over minutes on the test split:
#: ``adapt --recipe long --minutes 30 --same-fit-as exact-layers --snapshot-at 700``).
RECIPES = {"adapt": {}, "film-only": {"footage_share": 0.0, "layer_spread": 0},
           "exact-layers": {"layer_spread": 0}, "mean-teacher": {"footage_teacher": "mean"},
           "long": {"layer_spread": 0},
           "all-layers": {"layer_spread": 0, "trainable": "all", "lr": 1.5e-5},
           "labels": {}, "empty": {}}
#: Recipes whose runs are judged on FAMILY/labelled/ (``shadowpose adapt ... --labels``): "labels"
#: is adapt's recipe with the user's labelled frames.
JUDGED_ON_LABELS = ("labels",)
#: Recipes given the user's empty room (``adapt --empty FAMILY/empty``, issue 42): "empty" is adapt's
#: recipe with it (its frames: hard negatives, every layer learning, and the empty-room rule's judge).
WITH_EMPTY = ("empty",)
LABELLED_LONG_SIDE, LABELLED_NOISE_SEED = 480, 40000
FILM_SEED = 31
FOOTAGE_LAYERS = 2
LAYERS = (1, 2, 3)


class UserFilm:
    """One film of a family (the user's bag), rendering any photo at 1–3 layers with fresh noise."""

    def __init__(self, family: str, seed: int = FILM_SEED) -> None:
        self.family, self.seed = family, seed

    def __call__(self, rgb: np.ndarray, layers: int, noise_seed: int) -> np.ndarray:
        g = np.random.default_rng([self.seed, 97, noise_seed])
        if self.family == "second":
            from shadowpose.film.second import render_second, sample_second

            return render_second(rgb, sample_second(np.random.default_rng(self.seed), layers), g)
        if self.family == "third":
            from shadowpose.film.third import render_third, sample_third

            return render_third(rgb, sample_third(np.random.default_rng(self.seed), layers), g)
        if self.family == "randomised":
            from shadowpose.film.randomised import render_randomised, sample_randomised

            return render_randomised(rgb, sample_randomised(np.random.default_rng(self.seed), layers), g)
        from shadowpose.film import render, sample_fields, sample_params, severity_ranges

        params = sample_params(np.random.default_rng(self.seed), layers, severity_ranges(1.6))
        return render(rgb, params, sample_fields(g, params, rgb.shape[0], rgb.shape[1]))


def _fit(rgb: np.ndarray, long_side: int = 480) -> np.ndarray:
    s = long_side / max(rgb.shape[:2])
    return cv2.resize(rgb, (round(rgb.shape[1] * s), round(rgb.shape[0] * s)), interpolation=cv2.INTER_AREA) if s < 1 else rgb


def video_frames(path: Path, every: int, offset: int, limit: int) -> list[tuple[str, np.ndarray]]:
    cap, k, out = cv2.VideoCapture(str(path)), 0, []
    while len(out) < limit:
        ok, bgr = cap.read()
        if not ok:
            break
        if k % every == offset:
            out.append((f"{path.stem}_{k:05d}", _fit(np.ascontiguousarray(bgr[:, :, ::-1]))))
        k += 1
    cap.release()
    return out


def make(family: str, out: Path) -> None:
    film = UserFilm(family)
    root = out / family
    extra = [p for p in iter_image_paths([SHARED / "coco_extra"]) if in_split(int(p.stem), "train")]
    n = 0
    for v in VIDEOS:
        for name, rgb in video_frames(SHARED / "videos" / v, 12, 0, 20):
            write_image(root / "footage" / f"{name}.png", film(_fit(rgb), FOOTAGE_LAYERS, n))
            n += 1
        for name, rgb in video_frames(SHARED / "videos" / v, 36, 6, 5):
            write_image(root / "clear" / f"{name}.png", rgb)
    for i, p in enumerate(extra[:40]):
        write_image(root / "footage" / f"{p.stem}.png", film(_fit(load_image(p)), FOOTAGE_LAYERS, 1000 + i))
    for p in extra[40:60]:
        write_image(root / "clear" / f"{p.stem}.png", _fit(load_image(p)))
    gt = CocoGroundTruth(SHARED / "coco_person" / "person_keypoints.json")
    test = [p for p in iter_image_paths([SHARED / "coco_person" / "images"]) if in_split(gt.image_id(p), "test")]
    for p in test:
        clear = load_image(p)
        write_image(root / "pairs" / "clear" / f"{p.stem}.png", clear)
        for layers in LAYERS:
            write_image(root / "pairs" / f"shadow_L{layers}" / f"{p.stem}.png", film(clear, layers, gt.image_id(p)))
    with open(root / "pairs" / "meta.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", "layers", "model"])
        w.writerows([f"{p.stem}.png", n_, family] for p in test for n_ in LAYERS)
    write_json(root / "pairs" / "annotations.json", rekey_annotations(gt, test))
    rooms = [p for p in iter_image_paths([SHARED / "sots_indoor" / "clear"]) if in_split(int(p.stem), "test")]
    for p in rooms:
        write_image(root / "rooms" / f"{p.stem}.png", film(load_image(p), FOOTAGE_LAYERS, int(p.stem)))
    make_labelled(family, out)
    print(f"{root}: {len(list((root / 'footage').iterdir()))} footage frames, "
          f"{len(list((root / 'clear').iterdir()))} clear photos, {len(test)} test photos, {len(rooms)} rooms")


def make_empty(family: str, out: Path) -> Path:
    """FAMILY/empty/ (made once): the user's empty room, as ``adapt --empty`` takes it — the 40
    train-split SOTS rooms (the evaluation's held-out rooms are the others) through the user's
    film at 2 layers, fresh noise per frame: 40 frames of covered footage with nobody in view."""
    root = out / family / "empty"
    film = UserFilm(family)
    for p in iter_image_paths([SHARED / "sots_indoor" / "clear"]):
        target = root / f"{p.stem}.png"
        if in_split(int(p.stem), "train") and not target.exists():
            write_image(target, film(_fit(load_image(p)), FOOTAGE_LAYERS, 50000 + int(p.stem)))
    return root


def make_labelled(family: str, out: Path) -> Path:
    """FAMILY/labelled/: LSPET's validation photos through the user's film at 2 layers and
    labels.json (their joints as COCO keypoints); returns the labels file."""
    from shadowpose.pose.keypoints import coco18_to_coco17
    from shadowpose.pose.trainset import lspet_samples

    folder, film = out / family / "labelled", UserFilm(family)
    images, annotations = [], []
    for i, sample in enumerate(lspet_samples(SHARED / "lspet", LABELLED_LONG_SIDE, part="val")):
        name = f"lspet_val{i:02d}.png"
        write_image(folder / "images" / name, film(sample.image, FOOTAGE_LAYERS, LABELLED_NOISE_SEED + i))
        h, w = sample.image.shape[:2]
        images.append({"id": i + 1, "file_name": name, "width": w, "height": h})
        for kp18 in sample.people:
            kp = coco18_to_coco17(kp18)
            kp[:, 2] = np.where(kp[:, 2] > 0, 2, 0)
            xy = kp[kp[:, 2] > 0, :2]
            box = [float(xy[:, 0].min()), float(xy[:, 1].min()), float(np.ptp(xy[:, 0])), float(np.ptp(xy[:, 1]))]
            annotations.append({"id": len(annotations) + 1, "image_id": i + 1, "category_id": 1, "iscrowd": 0,
                                "bbox": box, "area": box[2] * box[3], "keypoints": kp.reshape(-1).tolist(),
                                "num_keypoints": int((kp[:, 2] > 0).sum())})
    write_json(folder / "labels.json", {"images": images, "annotations": annotations,
                                        "categories": [{"id": 1, "name": "person"}]})
    # the same, and 10 SOTS rooms of the training split through the film, listed with no one in
    # view (adapt's empty frames). The runs trained on these rooms (through the fitted film) as
    # hard negatives: a stand-in for the user's empty room that favours the candidates
    rooms = [p for p in iter_image_paths([SHARED / "sots_indoor" / "clear"]) if not in_split(int(p.stem), "test")]
    for k, p in enumerate(rooms[:10]):
        name = f"sots_room{p.stem}.png"
        covered = film(_fit(load_image(p)), FOOTAGE_LAYERS, LABELLED_NOISE_SEED + 500 + k)
        write_image(folder / "images" / name, covered)
        h, w = covered.shape[:2]
        images.append({"id": len(images) + 1, "file_name": name, "width": w, "height": h})
    write_json(folder / "labels_and_rooms.json", {"images": images, "annotations": annotations,
                                                  "categories": [{"id": 1, "name": "person"}]})
    return folder / "labels.json"


def eval_dir_name(candidate: str) -> str:
    """The evaluation folder of a scored candidate (under its run's eval/)."""
    return candidate.replace(" ", "_").replace("(", "").replace(")", "").replace(":", "")


def run_root(out: Path, family: str, recipe: str = "adapt") -> Path:
    """Where a recipe's run lives: FAMILY/ for adapt's own (the command above), else FAMILY/recipe-NAME/."""
    return out / family if recipe == "adapt" else out / family / f"recipe-{recipe}"


#: What a run reuses of another's (``adapt --same-fit-as``): its fitted film and pseudo-labels.
REUSED = ("film.json", "fit.json", "pseudo_labels.json")
#: … and the budget those took there, charged again (adapt's identification share at 15 min,
#: 108 s, and the 18 s of pseudo-labelling measured): the trainer gets the time it had there.
REUSED_SECONDS = 126.0


def reuse_fit(out: Path, family: str, source: str, recipe: str) -> None:
    """Start ``recipe``'s run from ``source``'s fitted film and labels, so that two recipes are
    compared on one fit (the fit's layer count is a draw: docs/benchmarks/your-own-film.md)."""
    import shutil

    src = run_root(out, family, source) / "adapted.safetensors.adapt"
    dst = run_root(out, family, recipe) / "adapted.safetensors.adapt"
    if (dst / "budget.json").is_file():
        return   # started before: resumed as it is
    missing = [n for n in REUSED if not (src / n).is_file()]
    if missing:
        raise SystemExit(f"{src}: no {', '.join(missing)} to reuse")
    dst.mkdir(parents=True, exist_ok=True)
    for n in REUSED:
        shutil.copyfile(src / n, dst / n)
    write_json(dst / "budget.json", {"used_s": REUSED_SECONDS, "minutes": 15.0, "fit_of": source})


def keep_snapshots(root: Path, at_seconds: list[float]) -> threading.Event:
    """While a run trains, copy its checkpoint's weights to ``root/snapshots/`` once the
    trainer's elapsed time passes each of ``at_seconds`` (the curve over minutes, scored on the
    test split like the run's end). Returns the event that stops the watcher."""
    import shutil
    import time

    ckpt, folder, stop = root / "adapted.safetensors.adapt" / "run" / "ckpt", root / "snapshots", threading.Event()
    pending = sorted(at_seconds)

    def watch() -> None:
        while pending and not stop.is_set():
            try:
                latest = read_json(ckpt / "latest.json")
            except Exception:   # not written yet, or being replaced
                latest = None
            if latest and latest["elapsed_s"] >= pending[0]:
                folder.mkdir(exist_ok=True)
                try:   # the compact checkpoints replace each other: a vanished step is taken at the next
                    shutil.copyfile(ckpt / f"step_{latest['step']}.safetensors",
                                    folder / f"train_{round(pending[0])}s_step{latest['step']}.safetensors")
                    pending.pop(0)
                except FileNotFoundError:
                    pass
            time.sleep(2.0)

    threading.Thread(target=watch, daemon=True).start()
    return stop


def adapt(family: str, out: Path, recipe: str, minutes: float, same_fit_as: str | None = None,
          snapshot_at: list[float] = ()) -> int:
    """``shadowpose adapt`` with a recipe's sizes, in-process (the command's own recipe: run the command)."""
    from shadowpose.cli.adapt import EXIT_REFUSED
    from shadowpose.pose.adapt import Adapt, AdaptSizes

    data, root = out / family, run_root(out, family, recipe)
    root.mkdir(parents=True, exist_ok=True)
    if same_fit_as:
        reuse_fit(out, family, same_fit_as, recipe)
    if snapshot_at:
        keep_snapshots(root, list(snapshot_at))
    labels = data / "labelled" / "labels.json" if recipe in JUDGED_ON_LABELS else None
    empty = [str(make_empty(family, out))] if recipe in WITH_EMPTY else []
    job = Adapt([str(data / "footage")], root / "adapted.safetensors", minutes=minutes, clear=[str(data / "clear")],
                resume=(root / "adapted.safetensors.adapt" / "budget.json").is_file(), labels=labels,
                empty=empty, sizes=AdaptSizes(**RECIPES[recipe]))
    job.check()
    result = job.run()
    print(f"{family} {recipe}: {result.written or 'refused: ' + '; '.join(result.reasons)} ({result.minutes} min)")
    return 0 if result.written else EXIT_REFUSED


def candidates(root: Path) -> dict[str, str]:
    out = {"shipped": "openpose-film"}
    written = root / "adapted.safetensors"
    if written.is_file():
        out["adapted (written)"] = f"openpose-film:{written}"
    last = root / "adapted.safetensors.adapt" / "run" / "model.safetensors"
    if last.is_file() and not written.is_file():   # refused: the candidates the rules judged, for the record
        for name, path in rebuilt_candidates(root, last).items():
            out[name] = f"openpose-film:{path}"
    for snap in sorted((root / "snapshots").glob("train_*s_step*.safetensors")):   # the curve over minutes
        seconds = snap.stem.split("_")[1]
        for name, path in rebuilt_candidates(root, snap, prefix=f"after {seconds} of training: ").items():
            out[name] = f"openpose-film:{path}"
    return out


def rebuilt_candidates(root: Path, last: Path, prefix: str = "") -> dict[str, Path]:
    """The two networks adapt's ship rules judged and refused, as weights files under
    ``eval/`` with the shipped network's grouping (adapt judges every candidate with it, and
    writes it with the weights it ships): the run's last step, and its averages with the
    shipped network (``adapt.WISE_ALPHAS``)."""
    from shadowpose.pose import shipped_weights
    from shadowpose.pose.adapt import WISE_ALPHAS, average_name, average_weights
    from shadowpose.pose.torch_openpose import load_weights, save_weights

    shipped, meta = load_weights(shipped_weights("openpose-film"))
    grouping = {"grouping": meta["grouping"]} if meta.get("grouping") else {}
    tuned = load_weights(last)[0]
    nets = {"adapted, last step": lambda: tuned}
    nets.update({average_name(a): (lambda a=a: average_weights(tuned, shipped, a)) for a in WISE_ALPHAS})
    paths = {}
    for name, build in nets.items():
        name = prefix + name
        path = root / "eval" / (name.replace(" ", "_").replace(",", "").replace(":", "") + ".safetensors")
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            save_weights(path, build(), **grouping)
        paths[f"{name} (refused)"] = path
    return paths


def evaluate(family: str, out: Path, recipe: str = "adapt") -> dict:
    from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
    from shadowpose.metrics.groundtruth import pck
    from shadowpose.pose import create_estimator

    data, root = out / family, run_root(out, family, recipe)
    results = read_json(data / "results.json") if (data / "results.json").is_file() else {}
    gt = CocoGroundTruth(data / "pairs" / "annotations.json")
    runs = candidates(root)
    if recipe != "adapt":   # the shipped network is scored once per family
        runs = {f"{recipe}: {name}": backend for name, backend in runs.items() if name != "shipped"}
    for name, backend in runs.items():
        key = f"{name}|{backend}"
        if key in results:
            continue
        cfg = EvalConfig(enhancer="none", backend=backend, reference_backend="openpose")
        m = evaluate_pairs(data / "pairs", root / "eval" / eval_dir_name(name), cfg, progress=False)
        est = create_estimator(backend)
        clear_preds = {gt.image_id(p): est.predict(load_image(p)) for p in sorted((data / "pairs" / "clear").glob("*.png"))}
        rooms = [len(est.predict(load_image(p))) for p in sorted((data / "rooms").glob("*.png"))]
        results[key] = {"name": name, "backend": backend, "recipe": recipe,
                        "by_layers": {n: {k: g.get(k) for k in ("kr", "pck_test")} for n, g in m["by_layers"].items()},
                        "clear_pck": pck(gt, clear_preds).pck, "people_per_room": float(np.mean(rooms))}
        write_json(data / "results.json", results, indent=1)
        print(name, results[key], flush=True)
    return results


def rejudge(family: str, out: Path, recipe: str = "adapt", labels: str | None = None) -> dict:
    """adapt's judging and ship rules of today's code over a finished run's candidates (the
    shipped network, and the written network or the refused ones, as :func:`candidates`),
    with the run's own fitted film: what the current rules say of it; with ``labels`` (a file
    name in FAMILY/labelled/), judged on it as ``adapt --labels`` judges. Writes
    ``rejudged[_LABELS].json`` in the run's folder."""
    from shadowpose.pose.adapt import Adapt, film_gain_lower_bound, judged_pck_key, ship_rules
    from shadowpose.pose.torch_openpose import load_weights

    data, root = out / family, run_root(out, family, recipe)
    job = Adapt([str(data / "footage")], root / "adapted.safetensors", clear=[str(data / "clear")], progress=False,
                labels=data / "labelled" / labels if labels else None)
    if labels:
        job.labelled, job.empty_frames = job._check_labels()
    judge, shipped_net, _ = job._judge_setup(job.state / "film.json")
    nets = {"shipped": shipped_net}
    nets.update({name: load_weights(Path(backend.split(":", 1)[1]))[0]
                 for name, backend in candidates(root).items() if name != "shipped"})
    judged = {name: judge(net) for name, net in nets.items()}
    key = judged_pck_key(judged["shipped"])
    counts = "labelled_counts" if key == "labelled_pck" else "film_counts"
    verdicts = {}
    for name, j in judged.items():
        if name == "shipped":
            continue
        bound = film_gain_lower_bound(j[counts], judged["shipped"][counts])
        verdicts[name] = {"film_pck": j["film_pck"], "clear_pck": j["clear_pck"], "false_people": j["false_people"],
                          "judged_pck": j[key], "gain_lower_bound": bound,
                          "failed_rules": ship_rules(j, judged["shipped"])}
        print(f"{family} {recipe}: {name}: {key} {j[key]:.3f} (shipped {judged['shipped'][key]:.3f}), "
              f"95 % lower bound of the gain {bound:+.3f}: {'; '.join(verdicts[name]['failed_rules']) or 'passes'}")
    write_json(root / (f"rejudged_{Path(labels).stem}.json" if labels else "rejudged.json"),
               {"judged": judged, "verdicts": verdicts}, indent=1)
    return verdicts


def per_photo_counts(eval_dir: Path, gt: CocoGroundTruth) -> dict[int, dict[str, np.ndarray]]:
    """Per layers, per test photo (sorted by name): KR's [N_te, N_c] (per_image.csv) and PCK's
    [found, labelled] (from the evaluation's cached keypoints): what a paired comparison needs."""
    from shadowpose.metrics.groundtruth import pck
    from shadowpose.pose.keypoints import Person

    with open(eval_dir / "per_image.csv") as f:
        kr_rows = list(csv.DictReader(f))
    people = {}
    with open(eval_dir / "cache" / "results.jsonl") as f:
        for line in f:
            rec = json.loads(line)
            people[rec["key"]] = [Person(np.asarray(p["k"], np.float32)) for p in rec["people"]]
    out = {}
    for layers in LAYERS:
        rows = sorted((r for r in kr_rows if int(r["layers"]) == layers), key=lambda r: r["name"])
        kr = np.array([(int(r["n_te"]), int(r["n_c"])) for r in rows])
        found = []
        for r in rows:
            res = pck(gt, {gt.image_id(Path(r["name"] + ".png")): people[f"twin/{layers}/{r['name']}"]})
            found.append((res.n_correct, res.n_labelled))
        out[layers] = {"names": [r["name"] for r in rows], "kr": kr, "pck": np.array(found)}
    return out


def paired_interval(a: np.ndarray, b: np.ndarray, resamples: int = 4000, seed: int = 0) -> tuple[float, float, float]:
    """(gain, 2.5 %, 97.5 %) of ratio(a) − ratio(b) over the same photos ([hits, total] rows), by a
    paired bootstrap of the photos (as adapt's film rule, two-sided here)."""
    idx = np.random.default_rng(seed).integers(0, len(a), size=(resamples, len(a)))
    ratio = lambda c: c[idx, 0].sum(axis=1) / np.maximum(c[idx, 1].sum(axis=1), 1)  # noqa: E731
    gains = ratio(a) - ratio(b)
    gain = a[:, 0].sum() / max(a[:, 1].sum(), 1) - b[:, 0].sum() / max(b[:, 1].sum(), 1)
    return float(gain), float(np.quantile(gains, 0.025)), float(np.quantile(gains, 0.975))


def paired(family: str, out: Path) -> dict:
    """Each scored candidate against the shipped network on the test split, photo by photo: the
    gain in KR and PCK by layers with its paired-bootstrap 95 % interval. Writes FAMILY/paired.json."""
    data = out / family
    gt = CocoGroundTruth(data / "pairs" / "annotations.json")
    results = read_json(data / "results.json")
    dirs = {}
    for r in results.values():
        root = run_root(out, family, r.get("recipe", "adapt"))
        dirs[r["name"]] = root / "eval" / eval_dir_name(r["name"])
    counts = {name: per_photo_counts(d, gt) for name, d in dirs.items()}
    base = counts.pop("shipped")
    table = {}
    for name, c in counts.items():
        table[name] = {}
        for layers in LAYERS:
            assert c[layers]["names"] == base[layers]["names"]
            table[name][layers] = {m: paired_interval(c[layers][m], base[layers][m]) for m in ("kr", "pck")}
            cells = ", ".join(f"{m.upper()} {g:+.3f} [{lo:+.3f}, {hi:+.3f}]" for m, (g, lo, hi) in table[name][layers].items())
            print(f"{family}: {name}, {layers} layer(s): {cells}")
    write_json(data / "paired.json", table, indent=1)
    return table


#: ``grouping``'s grid: the shipped network's peak threshold and mean part score (its own: 0.1, 0.55).
GROUPING_GRID = {"peak_threshold": (0.1, 0.08, 0.06, 0.04), "min_mean_score": (0.55, 0.5, 0.45, 0.4)}


def grouping(family: str, out: Path) -> list[dict]:
    """What the grouping thresholds alone could buy on the user's real film (a diagnostic on the
    test split, not a choice adapt could make from it): the shipped network's maps of the test
    photos at 1–3 layers and of the empty rooms, grouped with each setting of ``GROUPING_GRID``;
    KR, PCK and people per room. Writes FAMILY/grouping.json."""
    import itertools

    from shadowpose.metrics.groundtruth import pck
    from shadowpose.metrics.pose import TwinCounts, keypoint_threshold, twin_counts
    from shadowpose.pose import shipped_weights
    from shadowpose.pose.openpose import OpenPoseEstimator
    from shadowpose.pose.paf import PafConfig
    from shadowpose.pose.torch_openpose import load_weights

    data = out / family
    gt = CocoGroundTruth(data / "pairs" / "annotations.json")
    net, meta = load_weights(shipped_weights("openpose-film"))
    est, original = OpenPoseEstimator(weights=net, paf=PafConfig.from_metadata(meta.get("grouping"))), OpenPoseEstimator()
    photos = sorted((data / "pairs" / "clear").glob("*.png"))
    reference, shapes, maps = {}, {}, {n: {} for n in LAYERS}
    for p in photos:
        clear = load_image(p)
        reference[p.name], shapes[p.name] = original.predict(clear), clear.shape[:2]
        for n in LAYERS:
            maps[n][p.name] = est.infer_maps(load_image(data / "pairs" / f"shadow_L{n}" / p.name))
    rooms = []
    for p in sorted((data / "rooms").glob("*.png")):
        room = load_image(p)
        rooms.append((*est.infer_maps(room), room.shape[:2]))
    rows = []
    for peak, mean in itertools.product(*GROUPING_GRID.values()):
        est.paf = PafConfig.from_metadata({**(meta.get("grouping") or {}), "peak_threshold": peak, "min_mean_score": mean})
        row = {"peak_threshold": peak, "min_mean_score": mean}
        for n in LAYERS:
            counts, found = TwinCounts(), {}
            for p in photos:
                people = est.people_from_maps(*maps[n][p.name], shapes[p.name])
                counts = counts + twin_counts(reference[p.name], people, keypoint_threshold(shapes[p.name]))
                found[gt.image_id(p)] = people
            row[f"kr_{n}"], row[f"pck_{n}"] = counts.kr, pck(gt, found).pck
        row["people_per_room"] = float(np.mean([len(est.people_from_maps(h, f, size, hw)) for h, f, size, hw in rooms]))
        rows.append(row)
        print(f"{family}: peak {peak:g}, mean score {mean:g}: KR " + " / ".join(fmt(row[f'kr_{n}']) for n in LAYERS)
              + ", PCK " + " / ".join(fmt(row[f'pck_{n}']) for n in LAYERS) + f", {row['people_per_room']:.2f} people per room",
              flush=True)
    write_json(data / "grouping.json", rows, indent=1)
    return rows


def run_minutes(root: Path) -> float | None:
    b = root / "adapted.safetensors.adapt" / "budget.json"
    return float(read_json(b)["used_s"]) / 60 if b.is_file() else None


def report(out: Path) -> None:
    print("| film | network | KR 1 / 2 / 3 layers | PCK 1 / 2 / 3 layers | clear PCK | people per empty room | minutes |")
    print("|---|---|---|---|---|---|---|")
    curves = {}
    ship = {}
    for family, label in FAMILIES.items():
        root = out / family
        results = read_json(root / "results.json") if (root / "results.json").is_file() else {}
        for r in results.values():
            by = r["by_layers"]
            kr = " / ".join(fmt(by[str(n)]["kr"]) for n in LAYERS)
            pk = " / ".join(fmt(by[str(n)]["pck_test"]) for n in LAYERS)
            run = run_root(out, family, r.get("recipe", "adapt"))
            minutes = "" if r["name"] == "shipped" else fmt(run_minutes(run), 1)
            print(f"| {label} | {r['name']} | {kr} | {pk} | {fmt(r['clear_pck'])} | {r['people_per_room']:.2f} | {minutes} |")
        for recipe in RECIPES:
            state = run_root(out, family, recipe) / "adapted.safetensors.adapt"
            log = state / "run" / "metrics.csv"
            if log.is_file():
                with open(log) as f:
                    rows = [r for r in csv.DictReader(f) if r.get("val_film2_pck")]
                config = read_json(log.parent / "config.json")
                what = "footage + film" if config.get("footage_labels") else "film only"
                layers = "/".join(str(n) for n in sorted(set(config["layers"]) - {0}))
                teacher = ", mean teacher" if config.get("footage_teacher") == "mean" else ""
                curves[f"{label}, {recipe}: {what}{teacher} at {layers} layers "
                       f"({config.get('trainable', 'all')}, lr {config.get('lr'):g})"] = [
                    (float(r["elapsed_s"]) / 60, float(r["val_film2_pck"]), float(r["val_clear_pck"])) for r in rows]
            if (state / "ship.json").is_file():
                ship[f"{label}, {recipe}"] = read_json(state / "ship.json")
    for name, s in ship.items():
        print(f"\n{name}: ship rules: " + "; ".join(f"{k}: {', '.join(v) or 'passes'}" for k, v in s["failed_rules"].items()))
    if curves:
        figure(out, curves)


def test_curve(out: Path, family: str, recipe: str = "long") -> dict[str, list[tuple[float, float]]]:
    """Candidate kind → [(minutes of training, test KR at 2 layers)] of a run with snapshots
    (``adapt --snapshot-at``), its end included; {} without one."""
    root = run_root(out, family, recipe)
    latest = root / "adapted.safetensors.adapt" / "run" / "ckpt" / "latest.json"
    path = out / family / "results.json"
    if not latest.is_file() or not path.is_file() or not (root / "snapshots").is_dir():
        return {}
    end = float(read_json(latest)["elapsed_s"]) / 60
    curve: dict[str, list[tuple[float, float]]] = {}
    for r in read_json(path).values():
        if r.get("recipe") != recipe:
            continue
        name = r["name"].split(": ", 1)[1]
        minutes = end
        if name.startswith("after "):
            seconds, name = name[len("after "):].split("s of training: ", 1)
            minutes = float(seconds) / 60
        curve.setdefault(name.replace(" (refused)", ""), []).append((minutes, r["by_layers"]["2"]["kr"]))
    return {k: sorted(v) for k, v in curve.items()}


def figure(out: Path, curves: dict) -> None:
    """Left: the trainer's validation on the fitted film and clear over each run's minutes.
    Right: the test split (the real film) over the minutes of the runs kept at several points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 6.2), gridspec_kw={"width_ratios": [1.3, 1]})
    for label, pts in curves.items():
        pts = np.array(pts)
        line, = ax.plot(pts[:, 0], pts[:, 1], marker="o", ms=3, label=f"{label}: fitted film")
        ax.plot(pts[:, 0], pts[:, 2], ls="--", color=line.get_color(), label=f"{label}: clear")
    ax.set_xlabel("minutes of fine-tuning (2 CPU cores)")
    ax.set_ylabel("adapt's validation PCK@0.1 (LSPET val, fitted film / clear)")
    ax.set_title("what adapt sees", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=5.5, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    for family, label in FAMILIES.items():
        curve = test_curve(out, family)
        if not curve:
            continue
        shipped = next(r for r in read_json(out / family / "results.json").values() if r["name"] == "shipped")
        bx.axhline(shipped["by_layers"]["2"]["kr"], color="k", lw=1, ls=":", label=f"{label}: shipped")
        for kind, pts in curve.items():
            pts = np.array(pts)
            bx.plot(pts[:, 0], pts[:, 1], marker="o", label=f"{label}: {kind}")
    bx.set_xlabel("minutes of fine-tuning (2 CPU cores)")
    bx.set_ylabel("test split KR at 2 layers (the real film)")
    bx.set_title("what the user gets (a run kept at 6, 12, 18 minutes and its end)", fontsize=9)
    bx.grid(alpha=0.3)
    bx.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    print(f"\nfigure: {save_figure(fig, out / 'unknown_film.png', 'adapt: the fitted film against the real film, over the minutes')}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("step", choices=("make", "labelled", "adapt", "evaluate", "paired", "grouping", "rejudge",
                                     "report"))
    ap.add_argument("--family", choices=list(FAMILIES))
    ap.add_argument("--recipe", choices=list(RECIPES), default="adapt",
                    help="adapt / evaluate: the recipe's run (default: what `shadowpose adapt` does)")
    ap.add_argument("--minutes", type=float, default=15.0, help="adapt: the budget (default 15)")
    ap.add_argument("--same-fit-as", choices=list(RECIPES),
                    help="adapt: start from that recipe's run's fitted film and pseudo-labels")
    ap.add_argument("--snapshot-at", type=float, nargs="*", default=[],
                    help="adapt: keep the weights after these seconds of training too (scored by evaluate)")
    ap.add_argument("--labels", nargs="?", const="labels.json", metavar="FILE",
                    help="rejudge: judge on FAMILY/labelled/FILE (default labels.json; labels_and_rooms.json adds "
                         "empty rooms) as `adapt --labels` does")
    ap.add_argument("--out", default="bench_out/unknown_film", type=Path)
    args = ap.parse_args()
    if args.step != "report" and not args.family:
        ap.error(f"{args.step} needs --family")
    if args.step == "make":
        make(args.family, args.out)
    elif args.step == "labelled":
        print(make_labelled(args.family, args.out))
    elif args.step == "adapt":
        if args.recipe == "adapt":
            ap.error("adapt's own recipe: run `shadowpose adapt` (the usage above)")
        return adapt(args.family, args.out, args.recipe, args.minutes, args.same_fit_as, args.snapshot_at)
    elif args.step == "evaluate":
        evaluate(args.family, args.out, args.recipe)
    elif args.step == "paired":
        paired(args.family, args.out)
    elif args.step == "grouping":
        grouping(args.family, args.out)
    elif args.step == "rejudge":
        rejudge(args.family, args.out, args.recipe, args.labels)
    else:
        report(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
