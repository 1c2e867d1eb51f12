"""Every signal through the film against the same signals on the clear twin, on real video.

Usage (nothing else running; about 15 minutes on 2 cores, the covered renderings cached):
    .venv/bin/python benchmarks/signals/through_film.py [--out bench_out/signals_film]
        [--films default:1 default:2 default:3 second:2 second:3 third:2 third:3] [--fov 60] [--videos ...]

Each shared video (the Sports2D walk and fitness clips, the NTU clip, the four lab views) goes
through `shadowpose run`'s pipeline with its defaults, clear and through each film, and the
signals are computed from its tracked keypoints as the pipeline does, with ``--camera-fov 60``
(the clips' lenses are not known: the covered and the clear run assume the same; the
keypoints are cached in ``--out``, the signals computed afresh each time). The films: the default simulator (severity 1, the video film of `shadowpose simulate --video`), and
the second and third independent film models (no network trained on them; one film per video,
noise per frame). The clear run's signals are the reference. Per film:

- **events** — gesture onsets, fall, long lie, engaged, and posture changes ("sitting",
  "standing", "lying" when the state turns to it from another known one): a covered event matches a clear one of the same name
  and person within ±1 s; precision, recall, F1, the median latency of the matched ones
  (covered minus clear: what the film adds), and the unmatched covered events per hour of
  video (false triggers);
- **states per frame** (frames where the clear run has the person; a person the covered run
  misses counts as a disagreement): agreement of posture and zone, and of each gesture's
  on/off; Cohen's κ of the engagement state;
- **distance**: the median relative difference of the covered distance from the clear one.

People are paired frame by frame (the nearest by mean keypoint distance; the videos show one
person, lab cam2 a second in the background). Writes ``--out/through_film.json`` and prints
the table of docs/benchmarks/signals.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "stream"))
from video_people import second_video  # noqa: E402

from shadowpose.signals import SignalTracker  # noqa: E402
from shadowpose.stream.pipeline import Pipeline  # noqa: E402

VIDEOS = ("../shared/data/videos/indoor_walk_1person.mp4", "../shared/data/videos/indoor_fitness_1person.mp4",
          "../shared/data/videos/indoor_1person.avi", "../shared/data/videos/lab_1person_cam1.mp4",
          "../shared/data/videos/lab_1person_cam2.mp4", "../shared/data/videos/lab_1person_cam3.mp4",
          "../shared/data/videos/lab_1person_cam4.mp4")
FILMS = ("default:1", "default:2", "default:3", "second:2", "second:3", "third:2", "third:3")
MATCH_S = 1.0
GESTURES = ("left_hand_raised", "right_hand_raised", "both_hands_raised", "waving", "arms_crossed", "pointing")


def third_video(src: str, out: Path, layers: int, seed: int = 0) -> Path:
    """``src`` through one film of the third model (noise per frame), as mp4v (made once)."""
    from shadowpose.film.third import render_third, sample_third
    from shadowpose.film.video import render_video

    if out.is_file():
        return out
    g = np.random.default_rng([seed, layers, 3])
    film = sample_third(g, layers)
    render_video(src, out, lambda rgb, n, fps: render_third(rgb, film, g), progress=False)
    return out


def covered(src: str, film: str, out: Path) -> Path:
    family, layers = film.split(":")
    path = out / f"{Path(src).stem}_{family}{layers}.mp4"
    if family == "default":
        if not path.is_file():
            from shadowpose.film.video import simulate_video

            simulate_video(src, path, int(layers), seed=0, progress=False)
        return path
    return (second_video if family == "second" else third_video)(src, path, int(layers))


def run(path: Path | str, fov: float, cache: Path) -> list[dict]:
    """`run`'s records of a video, their keypoints cached as JSON lines; the signals computed
    afresh from them (:func:`with_signals`), so a change to a rule needs no network pass."""
    if not cache.is_file():
        pipe = Pipeline(signals=False)
        records = [r.to_json() for r in pipe.stream(str(path))]
        cache.parent.mkdir(parents=True, exist_ok=True)
        part = cache.with_suffix(".part")   # written whole, then renamed: a stopped run leaves no half file
        part.write_text("".join(json.dumps(r) + "\n" for r in records))
        part.replace(cache)
    return with_signals([json.loads(line) for line in cache.read_text().splitlines()], fov)


def with_signals(records: list[dict], fov: float) -> list[dict]:
    """The records with each person's signals and the events, as the pipeline computes them
    from the same tracked keypoints (:meth:`SignalTracker.update`)."""
    tracker = SignalTracker(camera_fov=fov)
    for r in records:
        people, r["events"] = tracker.update(r["time"], r["width"], r["height"], [p["id"] for p in r["people"]],
                                             [np.array(p["keypoints"], np.float32) for p in r["people"]])
        for p, sig in zip(r["people"], people):
            p.update(sig.to_json())
    return records


def pair(a: list[dict], b: list[dict]) -> list[tuple[dict, dict | None]]:
    """Each person of ``a`` with the nearest of ``b`` (mean distance of common keypoints), or None."""
    out, used = [], set()
    for p in a:
        ka = np.array(p["keypoints"])
        best, best_d = None, np.inf
        for k, q in enumerate(b):
            if k in used:
                continue
            kb = np.array(q["keypoints"])
            both = (ka[:, 2] > 0) & (kb[:, 2] > 0)
            if both.sum() < 3:
                continue
            d = float(np.mean(np.hypot(*(ka[both, :2] - kb[both, :2]).T)))
            if d < best_d:
                best, best_d = k, d
        span = np.ptp(ka[ka[:, 2] > 0, :2], axis=0).max() if (ka[:, 2] > 0).sum() > 1 else 1.0
        if best is not None and best_d < 0.5 * span:
            used.add(best)
            out.append((p, b[best]))
        else:
            out.append((p, None))
    return out


def events(records: list[dict], ids: dict[int, int] | None = None) -> list[tuple[float, str, int]]:
    """(time, name, person) of a run's events and posture changes (from one known posture to
    another: sat down, stood up, lay down); ``ids`` maps the run's ids to the reference run's
    (covered → clear), unmapped ids stay as they are (negative)."""
    out, posture = [], {}
    for r in records:
        for e in r["events"]:
            out.append((r["time"], e["event"], e["id"]))
        for p in r["people"]:
            before = posture.get(p["id"], "unknown")
            if p["posture"] != "unknown":
                if before != "unknown" and p["posture"] != before:
                    out.append((r["time"], p["posture"], p["id"]))
                posture[p["id"]] = p["posture"]
    if ids is not None:
        out = [(t, n, ids.get(i, -i)) for t, n, i in out]
    return out


def kappa(a: list[str], b: list[str]) -> float | None:
    """Cohen's κ of two label sequences (None when the reference holds one label only)."""
    labels = sorted(set(a) | set(b))
    if len(a) == 0:
        return None
    po = np.mean([x == y for x, y in zip(a, b)])
    pe = sum((a.count(c) / len(a)) * (b.count(c) / len(b)) for c in labels)
    return None if pe >= 1 else float((po - pe) / (1 - pe))


def compare(clear: list[dict], cov: list[dict]) -> dict:
    by_frame = {r["frame"]: r for r in cov}
    posture = zone = frames = 0
    gesture_agree = {g: 0 for g in GESTURES}
    eng_a, eng_b, rel = [], [], []
    votes: dict[int, dict[int, int]] = {}
    for r in clear:
        c = by_frame.get(r["frame"], {"people": []})
        for p, q in pair(r["people"], c["people"]):
            frames += 1
            q = q or {"posture": "unknown", "zone": "unknown", "engagement": "unknown", "gestures": [], "distance": None}
            posture += p["posture"] == q["posture"]
            zone += p["zone"] == q["zone"]
            for g in GESTURES:
                gesture_agree[g] += (g in p["gestures"]) == (g in q["gestures"])
            eng_a.append(p["engagement"])
            eng_b.append(q["engagement"])
            if p["distance"] and q["distance"]:
                rel.append(abs(q["distance"] / p["distance"] - 1))
            if "id" in q:
                votes.setdefault(q["id"], {}).setdefault(p["id"], 0)
                votes[q["id"]][p["id"]] += 1
    ids = {cid: max(v, key=v.get) for cid, v in votes.items()}
    ref, got = events(clear), events(cov, ids)
    matched, latency, used = 0, [], set()
    for t, name, pid in ref:
        cands = [(abs(t2 - t), k) for k, (t2, n2, p2) in enumerate(got)
                 if k not in used and n2 == name and p2 == pid and abs(t2 - t) <= MATCH_S]
        if cands:
            _, k = min(cands)
            used.add(k)
            matched += 1
            latency.append(got[k][0] - t)
    duration_h = (clear[-1]["time"] - clear[0]["time"] + 1 / 30) / 3600 if clear else 0
    return {"frames": frames, "ref_events": len(ref), "events": len(got), "matched": matched,
            "latency_s": latency, "false": len(got) - matched, "hours": duration_h,
            "posture": posture, "zone": zone, "gestures": gesture_agree, "eng_a": eng_a, "eng_b": eng_b, "rel": rel,
            "ref_names": sorted({n for _, n, _ in ref})}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench_out/signals_film")
    ap.add_argument("--films", nargs="+", default=list(FILMS))
    ap.add_argument("--videos", nargs="+", default=list(VIDEOS))
    ap.add_argument("--fov", type=float, default=60.0)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    totals = {}
    for video in args.videos:
        clear = run(video, args.fov, out / "records" / f"{Path(video).stem}_clear.jsonl")
        for film in args.films:
            path = covered(video, film, out / "videos")
            cov = run(path, args.fov, out / "records" / f"{path.stem}.jsonl")
            res = compare(clear, cov)
            acc = totals.setdefault(film, {k: ([] if isinstance(v, list) else ({} if isinstance(v, dict) else 0))
                                           for k, v in res.items()})
            for k, v in res.items():
                if isinstance(v, list):
                    acc[k] += v
                elif isinstance(v, dict):
                    for g, n in v.items():
                        acc[k][g] = acc[k].get(g, 0) + n
                else:
                    acc[k] += v
            print(f"{Path(video).stem} {film}: {res['matched']}/{res['ref_events']} clear events found, "
                  f"{res['false']} extra; {time.time() - t0:.0f} s", file=sys.stderr)
    print("| film | clear events | covered events | precision | recall | F1 | median latency (s) | "
          "false triggers / hour | posture agreement | zone agreement | gesture agreement (min over gestures) | "
          "engagement κ | median distance difference |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    summary = {}
    for film, a in totals.items():
        p = a["matched"] / a["events"] if a["events"] else None
        r = a["matched"] / a["ref_events"] if a["ref_events"] else None
        f1 = 2 * p * r / (p + r) if p and r else None
        lat = float(np.median(a["latency_s"])) if a["latency_s"] else None
        gest = min(a["gestures"].values()) / a["frames"] if a["frames"] else None
        k = kappa(a["eng_a"], a["eng_b"])
        s = {"clear_events": a["ref_events"], "covered_events": a["events"], "precision": p, "recall": r, "f1": f1,
             "latency_s": lat, "false_per_hour": a["false"] / a["hours"] if a["hours"] else None,
             "posture": a["posture"] / a["frames"], "zone": a["zone"] / a["frames"],
             "gestures": {g: n / a["frames"] for g, n in a["gestures"].items()}, "engagement_kappa": k,
             "distance_rel": float(np.median(a["rel"])) if a["rel"] else None, "frames": a["frames"]}
        summary[film] = s
        f = (lambda v, d=3: "–" if v is None else f"{v:.{d}f}")
        print(f"| {film} | {s['clear_events']} | {s['covered_events']} | {f(p)} | {f(r)} | {f(f1)} | {f(lat, 2)} | "
              f"{f(s['false_per_hour'], 0)} | {f(s['posture'])} | {f(s['zone'])} | {f(gest)} | {f(k)} | "
              f"{f(s['distance_rel'])} |")
    (out / "through_film.json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
