"""Can anything label-free on the user's real footage tell a better network from a worse one?

Usage:
    .venv/bin/python benchmarks/pose/unknown_film_rank.py [--family second third sim16] [--out bench_out/unknown_film]

adapt's judgement sees only the *fitted* film, and every unknown-film run says that is where
it fails (docs/BENCHMARKS.md "Your own film"). This diagnostic takes every network the protocol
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
through the *fitted* film (the run's ``ship.json``).

Each is set against the network's test-split gain over the shipped network (KR and PCK at 2
layers, and KR averaged over 1–3 layers) by Spearman's rank correlation over the family's
candidates and over all families pooled (changes and gains are over each family's shipped
network, which is left out). Writes OUT/rank.json and prints
the Markdown tables of docs/BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr
from tqdm import tqdm

from unknown_film import (FOOTAGE_LAYERS, SHARED, VIDEOS, UserFilm, _fit, run_root,   # a sibling script
                          video_frames)
from shadowpose.data import in_split
from shadowpose.io import iter_image_paths, load_image, read_json, write_image, write_json
from shadowpose.metrics.groundtruth import PckGroundTruth
from shadowpose.pose import create_estimator
from shadowpose.pose.keypoints import FLIP_COCO18_INDEX

MEASURES = ("fitted-film judgement", "parts", "score", "flip", "vs shipped")
#: A candidate's name in results.json → its name in the run's ship.json judgements.
JUDGED = {"adapted, last step (refused)": "adapted", "adapted+shipped (refused)": "adapted+shipped",
          "0.25 adapted+shipped (refused)": "0.25 adapted+shipped", "adapted (written)": None}
GAINS = ("KR 2 L", "PCK 2 L", "KR mean")


def make_fresh(family: str, out: Path) -> Path:
    """FAMILY/fresh/: covered frames no run saw (written once)."""
    folder = out / family / "fresh"
    if folder.is_dir() and any(folder.iterdir()):
        return folder
    film = UserFilm(family)
    n = 0
    for v in VIDEOS:
        for name, rgb in video_frames(SHARED / "videos" / v, 12, 3, 15):
            write_image(folder / f"{name}.png", film(rgb, FOOTAGE_LAYERS, 20000 + n))
            n += 1
    extra = [p for p in iter_image_paths([SHARED / "coco_extra"]) if in_split(int(p.stem), "train")]
    for i, p in enumerate(extra[72:112]):   # unknown_film uses [:60], unknown_film_fit [60:72]
        write_image(folder / f"{p.stem}.png", film(_fit(load_image(p)), FOOTAGE_LAYERS, 21000 + i))
    return folder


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


def family_rows(family: str, out: Path) -> list[dict]:
    results = read_json(out / family / "results.json")
    frames = [load_image(p) for p in iter_image_paths([make_fresh(family, out)])]
    shipped = next(r for r in results.values() if r["name"] == "shipped")
    rows, reference = [], None
    for r in tqdm(sorted(results.values(), key=lambda r: r["name"] != "shipped"), desc=family, unit="network"):
        m = measure(r["backend"], frames)
        direct = m.pop("_direct")
        if reference is None:
            reference = direct   # the shipped network's keypoints (it comes first)
        m["vs shipped"] = 0.5 * (agreement(direct, reference) + agreement(reference, direct))
        m["fitted-film judgement"] = 0.0 if r["name"] == "shipped" else judged_gain(out, family, r)
        rows.append({"family": family, "name": r["name"], **m, **gains(r, shipped)})
    return rows


def correlations(rows: list[dict]) -> dict:
    """measure → gain → Spearman's ρ over the candidates (each family's shipped network is the
    origin of its changes and gains, and is left out)."""
    base = {r["family"]: r for r in rows if r["name"] == "shipped"}
    out = {}
    for m in MEASURES:
        cands = [r for r in rows if r["name"] != "shipped" and r.get(m) is not None]
        x = np.array([r[m] - (base[r["family"]][m] if m not in ("vs shipped", "fitted-film judgement") else 0.0)
                      for r in cands])
        out[m] = {g: float(spearmanr(x, [r[g] for r in cands]).statistic) for g in GAINS}
    return out


def tables(rows: list[dict], corr: dict) -> str:
    lines = ["| film | network | fitted-film judgement | parts / frame | mean score | flip agreement | vs shipped | "
             "KR 2 L gain | PCK 2 L gain | KR gain (mean of 1–3 L) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        judged = "" if r.get("fitted-film judgement") is None else f"{r['fitted-film judgement']:+.3f}"
        lines.append(f"| {r['family']} | {r['name']} | {judged} | {r['parts']:.2f} | {r['score']:.3f} | {r['flip']:.3f} | "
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
        if fam not in done:
            if not (args.out / fam / "results.json").is_file():
                print(f"{args.out / fam / 'results.json'}: missing; run unknown_film.py evaluate first", file=sys.stderr)
                return 2
            done[fam] = family_rows(fam, args.out)
            write_json(path, done, indent=1)
    rows = [r for fam in args.family for r in done[fam]]
    corr = {fam: correlations(done[fam]) for fam in args.family if len(done[fam]) > 2}
    corr["pooled"] = correlations(rows)
    print(tables(rows, corr))
    return 0


if __name__ == "__main__":
    sys.exit(main())
