"""How well `run`'s tracker keeps one id per person through the film: detections recorded once, trackers replayed.

Usage (after video_people.py has made its films and composites):
    .venv/bin/python benchmarks/tracking_ids.py [--films bench_out/video_people] [--layers 0 1 2 3]
        [--backend openpose-film-fast] [--out bench_out/tracking]

`run`'s pipeline (tracking off) records each frame's people once per film video (cached as
.npz); every tracker setting is then replayed on the same detections, so the table compares
trackers, not detections. The videos: ``video_people.py``'s one-person films of ``cam4`` and
``indoor_1person.avi`` (the truth: one person) and its two-person composites (``cam4`` beside
``indoor_1person.avi``: the truth is the side of the frame a person is on, so a track that
crosses the middle has switched people). Per tracker:

- **ids / person**: distinct ids given to the people of a video (1 is ideal: each person one
  track throughout);
- **switches**: tracks that were on both sides of the composite (an id handed to the other
  person);
- **longest track**: the mean share of a person's frames covered by their longest track.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from shadowpose.pose.keypoints import Person
from shadowpose.stream.pipeline import Pipeline
from shadowpose.stream.tracking import Tracker, keypoint_box

#: (film video stem prefix, truth) — "one": one person; "sides": one person per half of the frame
VIDEOS = {"lab_1person_cam4": "one", "indoor_1person": "one", "lab_1person_cam4+indoor_1person": "sides"}


def record(film: Path, backend: str, cache: Path) -> tuple[list[list[np.ndarray]], int]:
    """Per frame, the (18, 3) keypoints of each person `run`'s pipeline reports untracked; and
    the frame width."""
    if cache.is_file():
        data = np.load(cache, allow_pickle=False)
        kps, counts = data["keypoints"], data["counts"]
        frames, at = [], 0
        for c in counts:
            frames.append([kps[at + i] for i in range(c)])
            at += c
        return frames, int(data["width"])
    pipe = Pipeline(enhancer="none", backend=backend, track=False, smooth=False)
    frames, width = [], 0
    for r in pipe.stream(str(film)):
        frames.append([p.keypoints for p in r.people])
        width = r.width
    cache.parent.mkdir(parents=True, exist_ok=True)
    flat = [k for f in frames for k in f]
    np.savez(cache, keypoints=np.array(flat, np.float32).reshape(-1, 18, 3),
             counts=np.array([len(f) for f in frames]), width=width)
    return frames, width


def side(kp: np.ndarray, width: int) -> int:
    box = keypoint_box(kp)
    return -1 if box is None else int((box[0] + box[2]) / 2 >= width / 2)


def score(frames: list[list[np.ndarray]], width: int, truth: str, make_tracker) -> dict:
    tracker = make_tracker()
    per_person: dict[int, dict[int, int]] = {}   # person (side, or 0) → id → frames
    sides: dict[int, set[int]] = {}
    for people in frames:
        ids = tracker.update([Person(k, 1.0) for k in people])
        for i, k in zip(ids, people):
            who = side(k, width) if truth == "sides" else 0
            per_person.setdefault(who, {}).setdefault(i, 0)
            per_person[who][i] += 1
            sides.setdefault(i, set()).add(who)
    people_n = 2 if truth == "sides" else 1
    ids_per_person = sum(len(v) for v in per_person.values()) / people_n
    longest = np.mean([max(v.values()) / len(frames) for v in per_person.values()]) if per_person else 0.0
    switches = sum(1 for s in sides.values() if len(s) > 1)
    return {"ids": ids_per_person, "switches": switches, "longest": float(longest)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--films", default="bench_out/video_people")
    ap.add_argument("--layers", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--backend", default="openpose-film-fast")
    ap.add_argument("--out", default="bench_out/tracking")
    args = ap.parse_args()
    films = Path(args.films)
    trackers = {
        "current (max_age 15)": lambda: Tracker(max_age=15),
        "max_age 45": lambda: Tracker(max_age=45),
        "max_cost 1.5": lambda: Tracker(max_cost=1.5),
        "max_age 45, max_cost 1.5": lambda: Tracker(max_age=45, max_cost=1.5),
    }
    print("| layers | video | tracker | ids / person | switches | longest track |")
    print("|---|---|---|---|---|---|")
    for n in args.layers:
        for stem, truth in VIDEOS.items():
            film = films / "films" / f"{stem}_L{n}_s1.mp4"
            if not film.is_file():
                print(f"{film}: missing (run video_people.py first)", file=sys.stderr)
                continue
            frames, width = record(film, args.backend, Path(args.out) / args.backend / f"{film.stem}.npz")
            for name, make in trackers.items():
                s = score(frames, width, truth, make)
                print(f"| {n} | {stem} | {name} | {s['ids']:.1f} | {s['switches']} | {s['longest']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
