"""What the signals layer costs per frame, for 1 and 3 people, idle and beside a `run`.

Usage (after benchmarks/signals/through_film.py, whose cached clear records it reads, or it
runs `run`'s pipeline on ``--video`` itself; nothing else running):
    .venv/bin/python benchmarks/signals/cost.py [--video ../shared/data/videos/indoor_fitness_1person.mp4]
        [--records bench_out/signals_film/records] [--repeats 5]

The tracked keypoints of a real clip (the fitness clip: one person exercising, 540 frames),
and the same frames with three people — the person and two copies scaled to 0.7 and 0.5 of
its size and moved aside, each its own track — go through :meth:`SignalTracker.update` with
``camera_fov=60`` and ``camera_height=1.2`` (every cue on), as `run` calls it after tracking.
The time of each call is the layer's whole cost for that frame (geometry, position filter,
heading, engagement, gestures, posture, events). Twice: idle, then beside one `shadowpose run`
on the same clip in a loop (a known neighbour, its own process group, ended in ``finally``).
Prints the median and 95th percentile per frame in ms, the medians over ``--repeats`` passes.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shadowpose.signals import SignalTracker
from shadowpose.stream.pipeline import Pipeline


def tracks(video: str, records: Path) -> tuple[int, int, list[tuple[float, list[np.ndarray]]]]:
    """(width, height, [(time, [one person's (18, 3) keypoints]), ...]) of the clip's clear run."""
    cache = records / f"{Path(video).stem}_clear.jsonl"
    if cache.is_file():
        rows = [json.loads(line) for line in cache.read_text().splitlines()]
    else:
        rows = [r.to_json() for r in Pipeline(signals=False).stream(video)]
    frames = [(r["time"], [np.array(p["keypoints"], np.float32) for p in r["people"][:1]]) for r in rows]
    return rows[0]["width"], rows[0]["height"], frames


def three(kps: list[np.ndarray], width: int) -> list[np.ndarray]:
    """The person and two smaller copies of it beside it (scaled about its centre, moved aside)."""
    if not kps:
        return []
    out = [kps[0]]
    seen = kps[0][:, 2] > 0
    if seen.sum() < 2:
        return out
    centre = kps[0][seen, :2].mean(axis=0)
    for scale, dx in ((0.7, 0.3 * width), (0.5, -0.3 * width)):
        c = kps[0].copy()
        c[seen, :2] = (c[seen, :2] - centre) * scale + centre + (dx, 0)
        out.append(c)
    return out


def time_pass(width: int, height: int, frames, people: int) -> list[float]:
    tracker = SignalTracker(camera_fov=60.0, camera_height=1.2)
    ms = []
    for t, kps in frames:
        kp = three(kps, width) if people == 3 else kps
        ids = list(range(1, len(kp) + 1))
        t0 = time.perf_counter()
        tracker.update(t, width, height, ids, kp)
        ms.append(1e3 * (time.perf_counter() - t0))
    return ms


def measure(width: int, height: int, frames, repeats: int) -> dict[int, tuple[float, float]]:
    out = {}
    for people in (1, 3):
        runs = [time_pass(width, height, frames, people) for _ in range(repeats)]
        out[people] = (float(np.median([np.median(r) for r in runs])),
                       float(np.median([np.percentile(r, 95) for r in runs])))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default="../shared/data/videos/indoor_fitness_1person.mp4")
    ap.add_argument("--records", default="bench_out/signals_film/records")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    width, height, frames = tracks(args.video, Path(args.records))
    results = {"idle": measure(width, height, frames, args.repeats)}
    exe = Path(sys.executable).with_name("shadowpose")
    loop = f"while true; do '{exe}' run --source '{args.video}' >/dev/null 2>&1; done"
    neighbour = subprocess.Popen(["bash", "-c", loop], start_new_session=True)
    try:
        time.sleep(8.0)   # the neighbour's start-up (model load) over: it is running frames
        results["beside run"] = measure(width, height, frames, args.repeats)
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(neighbour.pid, sig)
            except ProcessLookupError:
                break
            time.sleep(0.5)
        neighbour.wait()
    print(f"{len(frames)} frames of {Path(args.video).name}, {width}x{height}; SignalTracker.update per frame")
    print("| condition | 1 person: median / p95 (ms) | 3 people: median / p95 (ms) |")
    print("|---|---|---|")
    for cond, r in results.items():
        print(f"| {cond} | {r[1][0]:.2f} / {r[1][1]:.2f} | {r[3][0]:.2f} / {r[3][1]:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
