"""People counted through the film on one-person videos: misses and false people, as `run` reports them.

Usage (nothing else running):
    .venv/bin/python benchmarks/video_people.py [--out bench_out/video_people] [--layers 1 2 3]
        [--severities 1.0 1.6] [--method NAME=BACKEND,ENHANCER ...] [--videos V ...]

Every shared video shows exactly one person in every frame, so a frame's count of people is
its truth: 0 is a miss, more than 1 a false person. The default videos are the ones no
pose training run saw (`lab_1person_cam2/cam4`: other views of the lab; `indoor_1person.avi`);
each goes through one film per layer count and severity (`shadowpose simulate --video`:
fixed film, per-frame noise, seed 0) and through `shadowpose run`'s pipeline (tracking and
smoothing on, every frame) of each method. Per method and film it prints the share of
frames with exactly one person, with none, and with more than one, and the people per
frame; and the same when a track is reported only from its 3rd consecutive frame (the
``min_hits`` of SORT-style trackers), computed from the same results' track ids.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pose_film import method_spec   # a sibling script (benchmarks/ is the script's folder on sys.path)
from shadowpose.film import severity_ranges
from shadowpose.film.video import simulate_video
from shadowpose.stream.pipeline import Pipeline

VIDEOS = ["../shared/data/videos/lab_1person_cam2.mp4", "../shared/data/videos/lab_1person_cam4.mp4",
          "../shared/data/videos/indoor_1person.avi"]
METHODS = {"paper": ("openpose", "default"), "openpose-film": ("openpose-film", "none")}
MIN_HITS = 3


def confirmed(ids_per_frame: list[list[int]], min_hits: int = MIN_HITS) -> list[int]:
    """People per frame when a track counts only from its ``min_hits``-th consecutive frame:
    ``Tracker.confirmed``'s rule (`run --min-hits`) replayed on recorded ids, so one pass of
    the pipeline gives both columns."""
    run: dict[int, int] = {}
    counts = []
    for ids in ids_per_frame:
        run = {i: run.get(i, 0) + 1 for i in ids}
        counts.append(sum(1 for i in ids if run[i] >= min_hits))
    return counts


def shares(counts: list[int]) -> tuple[float, float, float, float]:
    n = len(counts)
    return (sum(c == 1 for c in counts) / n, sum(c == 0 for c in counts) / n, sum(c > 1 for c in counts) / n,
            sum(counts) / n)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--videos", nargs="+", default=VIDEOS)
    ap.add_argument("--out", default="bench_out/video_people")
    ap.add_argument("--layers", type=int, nargs="+", default=[0, 1, 2, 3], help="0: the camera alone (once)")
    ap.add_argument("--severities", type=float, nargs="+", default=[1.0, 1.6])
    ap.add_argument("--method", action="append", default=[], type=method_spec, metavar="NAME=BACKEND,ENHANCER",
                    help="a method beside paper (openpose, default) and openpose-film (openpose-film, none)")
    args = ap.parse_args()
    methods = {**METHODS, **dict(args.method)}
    out = Path(args.out)
    films = []
    for sev in args.severities:
        for n in args.layers:
            if n == 0 and sev != args.severities[0]:
                continue
            for video in args.videos:
                path = out / "films" / f"{Path(video).stem}_L{n}_s{sev:g}.mp4"
                if not path.is_file():
                    simulate_video(video, path, n, seed=0, ranges=severity_ranges(sev), progress=False)
                films.append((sev, n, path))
    print(f"| film severity | layers | method | frames | exactly one | none | more than one | people / frame | "
          f"exactly one (min_hits {MIN_HITS}) | more than one (min_hits {MIN_HITS}) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for sev in args.severities:
        for n in args.layers:
            if n == 0 and sev != args.severities[0]:
                continue
            for name, (backend, enhancer) in methods.items():
                ids, kept = [], []   # per frame; confirmation runs within each video
                for s, m, path in films:
                    if (s, m) == (sev, n):
                        pipe = Pipeline(enhancer=enhancer, backend=backend)
                        video_ids = [list(r.ids) for r in pipe.stream(str(path))]
                        ids += video_ids
                        kept += confirmed(video_ids)
                one, none, more, per = shares([len(i) for i in ids])
                c_one, _, c_more, _ = shares(kept)
                print(f"| {sev:g} | {n} | {name} | {len(ids)} | {one:.3f} | {none:.3f} | {more:.3f} | {per:.2f} | "
                      f"{c_one:.3f} | {c_more:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
