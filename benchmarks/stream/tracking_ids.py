"""How well `run`'s tracker keeps one id per person through the film: detections recorded once, trackers replayed.

Usage (after video_people.py has made its films and composites):
    .venv/bin/python benchmarks/stream/tracking_ids.py [--films bench_out/video_people] [--layers 0 1 2 3]
        [--backend openpose-film-fast] [--out bench_out/tracking]

`run`'s pipeline (tracking off) records each frame's people once per film video (cached as
.npz); every tracker setting is then replayed on the same detections, so the table compares
trackers, not detections. The videos: ``video_people.py``'s one-person films of ``cam4`` and
``indoor_1person.avi`` (the truth: one person) and its two-person composites (``cam4`` beside
``indoor_1person.avi``: the truth is the side of the frame a person is on, so a track that
crosses the middle has switched people). Per tracker:

- **ids / person**: distinct ids given to the people of a video (1 is ideal: each person one
  track throughout);
- **id changes / person**: how often the id of a person's largest detection (most parts) in a
  frame differs from the one of the frame they were last seen in (0 is ideal; a fragment
  that steals a person's track counts here);
- **switches**: tracks that were on both sides of the composite (an id handed to the other
  person);
- **longest track**: the share of the video's frames covered by a person's longest track
  (the mean over people; a person the network misses in some frames scores below 1 however
  well they are tracked).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from shadowpose.io.cache import file_sha256
from shadowpose.pose import backend_weights
from shadowpose.pose.keypoints import Person
from shadowpose.stream.pipeline import Pipeline
from shadowpose.stream.tracking import FALLBACK_FPS, Track, Tracker, keypoint_box, match_cost

#: (film video stem prefix, truth) — "one": one person; "sides": one person per half of the frame
VIDEOS = {"lab_1person_cam4": "one", "indoor_1person": "one", "lab_1person_cam4+indoor_1person": "sides"}


def record(film: Path, backend: str, cache: Path) -> tuple[list[list[np.ndarray]], list[float], int]:
    """Per frame, the (18, 3) keypoints of each person `run`'s pipeline reports untracked, and
    the frame's time (s); and the frame width. Cached in ``cache`` (.npz)."""
    weights = backend_weights(backend)   # a remade film or other weights are recorded again
    stamp = f"{film.stat().st_size}-{film.stat().st_mtime_ns}-{file_sha256(weights) if weights else backend}"
    if cache.is_file() and str(np.load(cache, allow_pickle=False)["film"]) == stamp:
        data = np.load(cache, allow_pickle=False)
        kps, counts = data["keypoints"], data["counts"]
        frames, at = [], 0
        for c in counts:
            frames.append([kps[at + i] for i in range(c)])
            at += c
        return frames, data["times"].tolist(), int(data["width"])
    pipe = Pipeline(enhancer="none", backend=backend, track=False, smooth=False, zoom=1.0)   # every frame whole
    frames, times, width = [], [], 0
    for r in pipe.stream(str(film)):
        frames.append([p.keypoints for p in r.people])
        times.append(r.time)
        width = r.width
    cache.parent.mkdir(parents=True, exist_ok=True)
    flat = [k for f in frames for k in f]
    np.savez(cache, keypoints=np.array(flat, np.float32).reshape(-1, 18, 3),
             counts=np.array([len(f) for f in frames]), times=np.array(times), width=width, film=stamp)
    return frames, times, width


class FramesTracker(Tracker):
    """The tracker before this release, for the comparison: one Hungarian assignment over all
    live tracks, and a track kept while at most ``max_frames`` frames unmatched (15). With
    ``max_frames=None`` the same assignment with the age limit in seconds."""

    def __init__(self, max_frames: int | None = 15, max_age_s: float = 1.0) -> None:
        super().__init__(max_age_s=max_age_s)
        self.max_frames = max_frames

    def update(self, people, t=None):
        now = self.frames / FALLBACK_FPS if t is None else float(t)
        self.frames += 1
        ids = [0] * len(people)
        if self.tracks and people:
            cost = np.array([[match_cost(tr.keypoints, p.keypoints) for p in people] for tr in self.tracks])
            for r, c in zip(*linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e6))):
                if cost[r, c] <= self.max_cost:
                    tr = self.tracks[r]
                    tr.keypoints, tr.age, tr.last_t = people[c].keypoints.copy(), -1, now
                    ids[c] = tr.id
        for i, p in enumerate(people):
            if ids[i] == 0:
                self.tracks.append(Track(self.next_id, p.keypoints.copy(), age=-1, last_t=now))
                ids[i], self.next_id = self.next_id, self.next_id + 1
        for tr in self.tracks:
            tr.age += 1
        self.tracks = [tr for tr in self.tracks
                       if (tr.age <= self.max_frames if self.max_frames is not None
                           else tr.age == 0 or now - tr.last_t <= self.max_age_s + 1e-9)]
        return ids


def side(kp: np.ndarray, width: int) -> int:
    box = keypoint_box(kp)
    return -1 if box is None else int((box[0] + box[2]) / 2 >= width / 2)


def score(frames: list[list[np.ndarray]], times: list[float], width: int, truth: str, make_tracker) -> dict:
    tracker = make_tracker()
    per_person: dict[int, dict[int, int]] = {}   # person (side, or 0) → id → frames
    sides: dict[int, set[int]] = {}
    main_ids: dict[int, list[int]] = {}          # person → the id of their largest detection, per frame seen
    for people, t in zip(frames, times):
        ids = tracker.update([Person(k, 1.0) for k in people], t)
        largest: dict[int, tuple[int, int]] = {}
        for i, k in zip(ids, people):
            who = side(k, width) if truth == "sides" else 0
            if who < 0:   # fewer than 2 parts: on no side
                continue
            per_person.setdefault(who, {}).setdefault(i, 0)
            per_person[who][i] += 1
            sides.setdefault(i, set()).add(who)
            parts = int((k[:, 2] > 0).sum())
            if parts > largest.get(who, (-1, 0))[0]:
                largest[who] = (parts, i)
        for who, (_, i) in largest.items():
            main_ids.setdefault(who, []).append(i)
    people_n = 2 if truth == "sides" else 1
    return {"ids": sum(len(v) for v in per_person.values()) / people_n,
            "changes": sum(sum(a != b for a, b in zip(v, v[1:])) for v in main_ids.values()) / people_n,
            "switches": sum(1 for s in sides.values() if len(s) > 1),
            "longest": float(np.mean([max(v.values()) / len(frames) for v in per_person.values()])) if per_person else 0.0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--films", default="bench_out/video_people")
    ap.add_argument("--layers", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--backend", default="openpose-film-fast")
    ap.add_argument("--out", default="bench_out/tracking")
    args = ap.parse_args()
    films = Path(args.films)
    trackers = {   # before: 15 frames (0.25 s at 60 frames/s, 0.5 s at 30) and one assignment over all tracks
        "before (15 frames, one assignment)": lambda: FramesTracker(15),
        "1 s, one assignment": lambda: FramesTracker(None, 1.0),
        **{f"{a:g} s, cascade": (lambda a=a: Tracker(max_age_s=a)) for a in (0.25, 0.5, 1.0, 2.0)},
        "1 s, cascade, max_cost 1.5": lambda: Tracker(max_age_s=1.0, max_cost=1.5)}
    print("| layers | video | tracker | ids / person | id changes / person | switches | longest track |")
    print("|---|---|---|---|---|---|---|")
    for n in args.layers:
        for stem, truth in VIDEOS.items():
            film = films / "films" / f"{stem}_L{n}_s1.mp4"
            if not film.is_file():
                print(f"{film}: missing (run video_people.py first)", file=sys.stderr)
                continue
            frames, times, width = record(film, args.backend, Path(args.out) / args.backend / f"{film.stem}.npz")
            for name, make in trackers.items():
                s = score(frames, times, width, truth, make)
                print(f"| {n} | {stem} | {name} | {s['ids']:.1f} | {s['changes']:.1f} | {s['switches']} | "
                      f"{s['longest']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
