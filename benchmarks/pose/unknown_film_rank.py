"""Can anything label-free on the user's real footage tell a better network from a worse one?

Usage:
    .venv/bin/python benchmarks/pose/unknown_film_rank.py [--family second third sim16] [--out bench_out/unknown_film]

adapt's judgement sees only the *fitted* film, and every unknown-film run says that is where
it fails (docs/benchmarks/your-own-film.md "Your own film"). This diagnostic takes every network the protocol
has scored on the test split (``results.json``: the shipped one and each run's candidates)
and measures, on **fresh footage** of the user's real film that no run trained or judged on
(FAMILY/fresh/: other frames of the four videos, every 12th from frame 3, and 40 other
coco_extra photos, through the same 2-layer film; written once, under OUT), quantities a user's
machine could compute without labels:

- ``parts``: keypoints found per frame (what KR counts, true or not);
- ``score``: their mean confidence;
- ``flip``: the network's agreement with itself on the mirrored frame (PCK@0.1 of the direct
  keypoints against the mirrored pass's, turned back; people with ≥ 6 parts);
- ``vs shipped``: agreement with the shipped network's keypoints (PCK@0.1, as ``flip``);

and beside them adapt's own judgement, the candidate's PCK gain on its 40 validation photos
through the *fitted* film (the run's ``ship.json``), and what a few labels of the user's would
give instead: ``labelled``, the PCK gain on **labelled frames of the real film** —
FAMILY/labelled/ (``unknown_film.py labelled``: LSPET's 60 validation photos, which no run trains
on, through the user's film at 2 layers), standing in for frames of their own camera a user
labels, read as ``adapt --labels`` reads them. The Markdown also says which candidates a rule
"better on the first N labelled photos with 95 % confidence, clear photos within 0.02" would
ship for N = 20, 40, 60, and what they gained on the test split. LSPET's sports photos are not
the user's scene; ``scene labels`` is the same judgement on frames *of the scene*: the fresh
frames, each labelled by the original network's confident parts (score ≥ 0.3, people with ≥ 6
such parts, as adapt labels held-out clear photos) on its clear twin — what a user's labels of
their own frames would be, up to the original network's mistakes (only the benchmark has the
twins).

Each is set against the network's test-split gain over the shipped network (KR and PCK at 2
layers, and KR averaged over 1–3 layers) by Spearman's rank correlation over the family's
candidates and over all families pooled (changes and gains are over each family's shipped
network, which is left out). Writes OUT/rank.json and prints
the Markdown tables of docs/benchmarks/your-own-film.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr
from tqdm import tqdm

from unknown_film import (FOOTAGE_LAYERS, SHARED, VIDEOS, UserFilm, _fit, make_labelled, run_root,   # a sibling script
                          video_frames)
from shadowpose.data import in_split
from shadowpose.io import iter_image_paths, load_image, read_json, write_image, write_json
from shadowpose.metrics.groundtruth import PckGroundTruth
from shadowpose.pose import create_estimator
from shadowpose.pose.keypoints import FLIP_COCO18_INDEX

MEASURES = ("fitted-film judgement", "labelled", "scene labels", "parts", "score", "flip", "vs shipped")
#: The labelled frames are read at adapt's judging size.
LABELLED_LONG_SIDE = 480
#: A candidate's name in results.json → its name in the run's ship.json judgements.
JUDGED = {"adapted, last step (refused)": "adapted", "adapted+shipped (refused)": "adapted+shipped",
          "0.25 adapted+shipped (refused)": "0.25 adapted+shipped", "adapted (written)": None}
GAINS = ("KR 2 L", "PCK 2 L", "KR mean")


def fresh_sources() -> list[tuple[str, np.ndarray, int]]:
    """(name, clear image, noise seed) of each fresh frame: every 12th frame of the four videos
    from frame 3 (15 each), and 40 other coco_extra photos."""
    sources = []
    for v in VIDEOS:
        for name, rgb in video_frames(SHARED / "videos" / v, 12, 3, 15):
            sources.append((name, rgb, 20000 + len(sources)))
    extra = [p for p in iter_image_paths([SHARED / "coco_extra"]) if in_split(int(p.stem), "train")]
    # unknown_film uses [:60], unknown_film_fit [60:72]
    sources += [(p.stem, _fit(load_image(p)), 21000 + i) for i, p in enumerate(extra[72:112])]
    return sources


def make_fresh(family: str, out: Path) -> Path:
    """FAMILY/fresh/: covered frames no run saw (written once)."""
    folder = out / family / "fresh"
    if folder.is_dir() and any(folder.iterdir()):
        return folder
    film = UserFilm(family)
    for name, rgb, seed in fresh_sources():
        write_image(folder / f"{name}.png", film(rgb, FOOTAGE_LAYERS, seed))
    return folder


def labelled_frames(family: str, out: Path):
    """(ground truth, the labelled frames through the user's real film, the same photos clear),
    as ``adapt --labels`` reads FAMILY/labelled/labels.json."""
    from shadowpose.pose.trainset import labels_file_samples, lspet_samples

    path = out / family / "labelled" / "labels.json"
    if not path.is_file():
        make_labelled(family, out)
    samples = labels_file_samples(path, LABELLED_LONG_SIDE)[0]
    clear = [s.image for s in lspet_samples(SHARED / "lspet", LABELLED_LONG_SIDE, part="val")][:len(samples)]
    return PckGroundTruth({i: s.people for i, s in enumerate(samples)}), [s.image for s in samples], clear


def scene_labels(family: str, out: Path, covered: list[np.ndarray]):
    """(ground truth, covered frames): of the fresh frames (``covered``, read by name), those
    whose clear twin holds a confident person of the original network's, labelled with those parts."""
    from shadowpose.pose.adapt import photos_labelled_by_the_original

    twins = {name: rgb for name, rgb, _ in fresh_sources()}
    clear = [twins[p.stem] for p in iter_image_paths([make_fresh(family, out)])]
    labelled, _ = photos_labelled_by_the_original(clear, max(max(c.shape[:2]) for c in clear))
    keep = [int(s.name.removeprefix("clear")) for s in labelled]
    return PckGroundTruth({i: s.people for i, s in enumerate(labelled)}), [covered[k] for k in keep]


def mirrored_back(people, width: int) -> np.ndarray:
    out = []
    for p in people:
        kp = p.keypoints[list(FLIP_COCO18_INDEX)].copy()
        kp[:, 0] = np.where(kp[:, 2] > 0, width - 1 - kp[:, 0], 0)
        out.append(kp)
    return np.asarray(out, np.float32).reshape(-1, 18, 3)


def as_array(people) -> np.ndarray:
    return np.asarray([p.keypoints for p in people], np.float32).reshape(-1, 18, 3)


def agreement(pred: dict, ref: dict) -> float:
    """PCK@0.1 of ``pred``'s people against ``ref``'s keypoints as labels (frame → (P, 18, 3)),
    scored as adapt scores the footage agreement (:func:`shadowpose.pose.train.prediction_counts`)."""
    from shadowpose.pose.keypoints import Person
    from shadowpose.pose.train import pck_of_counts, prediction_counts

    frames = sorted(pred)
    counts = prediction_counts(PckGroundTruth({k: ref[i] for k, i in enumerate(frames)}),
                               [[Person(p) for p in pred[i]] for i in frames])
    return pck_of_counts(counts)


def measure(backend: str, frames: list[np.ndarray]) -> dict:
    est = create_estimator(backend)
    direct, mirror = {}, {}
    for i, f in enumerate(frames):
        direct[i] = as_array(est.predict(f))
        mirror[i] = mirrored_back(est.predict(np.ascontiguousarray(f[:, ::-1])), f.shape[1])
    found = np.concatenate([d[..., 2].reshape(-1) for d in direct.values()])
    found = found[found > 0]
    return {"parts": float(len(found) / len(frames)), "score": float(found.mean()) if len(found) else 0.0,
            "flip": 0.5 * (agreement(direct, mirror) + agreement(mirror, direct)), "_direct": direct}


def gains(result: dict, shipped: dict) -> dict:
    b, s = result["by_layers"], shipped["by_layers"]
    return {"KR 2 L": b["2"]["kr"] - s["2"]["kr"], "PCK 2 L": b["2"]["pck_test"] - s["2"]["pck_test"],
            "KR mean": float(np.mean([b[n]["kr"] - s[n]["kr"] for n in "123"]))}


def judged_gain(out: Path, family: str, result: dict) -> float | None:
    """adapt's fitted-film PCK gain of a candidate over the shipped network (its run's ship.json)."""
    recipe, name = result["name"].split(": ", 1) if ": " in result["name"] else ("adapt", result["name"])
    key = JUDGED.get(name)
    path = run_root(out, family, recipe) / "adapted.safetensors.adapt" / "ship.json"
    if key is None or not path.is_file():
        return None
    judged = read_json(path)["judged"]
    return judged[key]["film_pck"] - judged["shipped"]["film_pck"] if key in judged else None


def labelled_counts(backend: str, labelled) -> dict:
    """Per photo [found, labelled] on the labelled frames, through the real film and clear."""
    from shadowpose.pose.train import photo_counts

    gt, covered, clear = labelled
    est = create_estimator(backend)
    return {"labelled_counts": photo_counts(gt, covered, est).tolist(),
            "labelled_clear_counts": photo_counts(gt, clear, est).tolist()}


def family_rows(family: str, out: Path, done: list[dict]) -> list[dict]:
    """Every scored network's row; rows of ``done`` (an earlier run) are kept and only what
    they lack is measured (networks scored since, the labelled frames)."""
    results = read_json(out / family / "results.json")
    kept = {r["name"]: r for r in done}
    shipped = next(r for r in results.values() if r["name"] == "shipped")
    frames, labelled, scene = None, None, None

    def fresh_frames() -> list[np.ndarray]:
        nonlocal frames
        frames = frames if frames is not None else [load_image(p) for p in iter_image_paths([make_fresh(family, out)])]
        return frames

    rows, reference = [], None
    for r in tqdm(sorted(results.values(), key=lambda r: r["name"] != "shipped"), desc=family, unit="network"):
        row = dict(kept.get(r["name"], {}))
        if "parts" not in row:
            m = measure(r["backend"], fresh_frames())
            direct = m.pop("_direct")
            if r["name"] == "shipped":
                reference = direct
            elif reference is None:   # the shipped network's keypoints, measured again for a new candidate
                reference = measure(shipped["backend"], fresh_frames())["_direct"]
            m["vs shipped"] = 0.5 * (agreement(direct, reference) + agreement(reference, direct))
            row.update(m)
        if "labelled_counts" not in row:
            labelled = labelled if labelled is not None else labelled_frames(family, out)
            row.update(labelled_counts(r["backend"], labelled))
        if "scene_counts" not in row:
            from shadowpose.pose.train import photo_counts

            scene = scene if scene is not None else scene_labels(family, out, fresh_frames())
            row["scene_counts"] = photo_counts(scene[0], scene[1], create_estimator(r["backend"])).tolist()
        row["fitted-film judgement"] = 0.0 if r["name"] == "shipped" else judged_gain(out, family, r)
        row.update({"family": family, "name": r["name"], **gains(r, shipped)})
        rows.append(row)
    base = rows[0]
    for row in rows:
        row["labelled"] = pck_gain(row["labelled_counts"], base["labelled_counts"])
        row["scene labels"] = pck_gain(row["scene_counts"], base["scene_counts"])
    return rows


def pck_gain(counts, base_counts, n: int | None = None) -> float:
    """PCK gain from per-photo counts (the first ``n`` photos)."""
    from shadowpose.pose.train import pck_of_counts

    return pck_of_counts(np.asarray(counts)[:n]) - pck_of_counts(np.asarray(base_counts)[:n])


def labelled_rule(rows: list[dict], counts_key: str, sizes=(20, 40, None)) -> str:
    """What a ship rule on the first N labelled frames (``counts_key``: LSPET's, or the
    scene's; None: all) would have done: better with 95 % confidence (the paired bootstrap
    adapt uses, :func:`shadowpose.pose.adapt.film_gain_lower_bound`) and LSPET's clear photos
    within ``MAX_CLEAR_LOSS``; the shipped candidates' test gains."""
    from shadowpose.pose.adapt import MAX_CLEAR_LOSS, film_gain_lower_bound

    lines = [f"| {counts_key}: frames (with a person PCK counts) | candidates shipped | of them worse on the test split (KR 2 L) | their mean KR 2 L / "
             "PCK 2 L gain | the best shipped (KR 2 L / PCK 2 L) | Spearman ρ (KR 2 L / PCK 2 L), all 21+ |",
             "|---|---|---|---|---|---|"]
    for n in sizes:
        shipped_rows, xs = [], []
        for fam in dict.fromkeys(r["family"] for r in rows):
            fam_rows = [r for r in rows if r["family"] == fam]
            base = fam_rows[0]
            for r in fam_rows[1:]:
                xs.append((pck_gain(r[counts_key], base[counts_key], n), r))
                bound = film_gain_lower_bound(np.asarray(r[counts_key])[:n], np.asarray(base[counts_key])[:n])
                clear = pck_gain(r["labelled_clear_counts"], base["labelled_clear_counts"])
                if bound > 0 and clear >= -MAX_CLEAR_LOSS:
                    shipped_rows.append(r)
        rho = [spearmanr([x for x, _ in xs], [r[g] for _, r in xs]).statistic for g in ("KR 2 L", "PCK 2 L")]
        worse = sum(r["KR 2 L"] < 0 for r in shipped_rows)
        mean = (f"{np.mean([r['KR 2 L'] for r in shipped_rows]):+.3f} / {np.mean([r['PCK 2 L'] for r in shipped_rows]):+.3f}"
                if shipped_rows else "")
        best = max(shipped_rows, key=lambda r: r["KR 2 L"], default=None)
        best_s = f"{best['family']} {best['name']}: {best['KR 2 L']:+.3f} / {best['PCK 2 L']:+.3f}" if best else ""
        counts = np.asarray(rows[0][counts_key])[:n]
        lines.append(f"| {len(counts)} ({int((counts[:, 1] > 0).sum())}) | {len(shipped_rows)} | {worse} | {mean} | {best_s} | {rho[0]:+.2f} / {rho[1]:+.2f} |")
    return "\n".join(lines)


def correlations(rows: list[dict]) -> dict:
    """measure → gain → Spearman's ρ over the candidates (each family's shipped network is the
    origin of its changes and gains, and is left out)."""
    base = {r["family"]: r for r in rows if r["name"] == "shipped"}
    out = {}
    for m in MEASURES:
        cands = [r for r in rows if r["name"] != "shipped" and r.get(m) is not None]
        x = np.array([r[m] - (base[r["family"]][m] if m in ("parts", "score", "flip") else 0.0)
                      for r in cands])
        out[m] = {g: float(spearmanr(x, [r[g] for r in cands]).statistic) for g in GAINS}
    return out


def tables(rows: list[dict], corr: dict) -> str:
    lines = ["| film | network | fitted-film judgement | labelled frames | scene labels | parts / frame | mean score | flip agreement | vs shipped | "
             "KR 2 L gain | PCK 2 L gain | KR gain (mean of 1–3 L) |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        judged = "" if r.get("fitted-film judgement") is None else f"{r['fitted-film judgement']:+.3f}"
        lines.append(f"| {r['family']} | {r['name']} | {judged} | {r['labelled']:+.3f} | {r['scene labels']:+.3f} | {r['parts']:.2f} | {r['score']:.3f} | {r['flip']:.3f} | "
                     f"{r['vs shipped']:.3f} | {r['KR 2 L']:+.3f} | {r['PCK 2 L']:+.3f} | {r['KR mean']:+.3f} |")
    lines += ["", "| Spearman ρ with the gain: networks of, measure | " + " | ".join(GAINS) + " |",
              "|---|" + "---|" * len(GAINS)]
    for scope, c in corr.items():
        for m in MEASURES:
            lines.append(f"| {scope}: {m} | " + " | ".join(f"{c[m][g]:+.2f}" for g in GAINS) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", nargs="+", default=["second", "third", "sim16"])
    ap.add_argument("--out", type=Path, default=Path("bench_out/unknown_film"))
    args = ap.parse_args()
    path = args.out / "rank.json"
    done = read_json(path) if path.is_file() else {}
    for fam in args.family:
        if not (args.out / fam / "results.json").is_file():
            print(f"{args.out / fam / 'results.json'}: missing; run unknown_film.py evaluate first", file=sys.stderr)
            return 2
        done[fam] = family_rows(fam, args.out, done.get(fam, []))
        write_json(path, done, indent=1)
    rows = [r for fam in args.family for r in done[fam]]
    corr = {fam: correlations(done[fam]) for fam in args.family if len(done[fam]) > 2}
    corr["pooled"] = correlations(rows)
    print(tables(rows, corr))
    print()
    for key in ("labelled_counts", "scene_counts"):
        print()
        print(labelled_rule(rows, key))
    return 0


if __name__ == "__main__":
    sys.exit(main())
