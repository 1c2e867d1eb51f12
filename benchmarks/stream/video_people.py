"""People counted through the film on indoor videos: misses and false people, as `run` reports them.

Usage (nothing else running):
    .venv/bin/python benchmarks/stream/video_people.py [--out bench_out/video_people] [--layers 1 2 3]
        [--severities 1.0 1.6] [--methods paper openpose-film] [--method NAME=BACKEND,ENHANCER ...]
        [--videos PATH=PEOPLE ...] [--two-people] [--film second] [--box oriented|fixed] [--net-resolution WxH]

Every shared video shows the same people in every frame, so a frame's count of people is
checked against that number: fewer is a miss, more a false person. The default videos are
the ones no pose training run saw: `lab_1person_cam2` and `cam4` (other views of the lab)
and `indoor_1person.avi`. They show one person each, except `cam2`, where a second one (a
researcher, about a fifth of the frame high) stands in the background of every frame: its
truth is 2. Each video goes through one film per layer count and severity (`shadowpose
simulate --video`: fixed film, per-frame noise, seed 0) and through `shadowpose run`'s
pipeline (tracking and smoothing on, every frame) of each method. Per method and film it
prints the share of frames with the right count of people, with fewer, and with more, and
the people per frame; and the same when a track is reported only from its 3rd consecutive
frame (the ``min_hits`` of SORT-style trackers), computed from the same results' track ids;
and the distinct track ids per person in the video (1 when each person is one track for the
whole video; below 1 when someone is never found).

``--two-people``: several people at once, as `run` will meet them. No shared video shows
several people moving, so each lab view is put side by side with ``indoor_1person.avi``
(both 720 px high, the landscape one cut to its centre 9:16, which holds its person; as long
as the shorter: 100 frames; 810x720, about the shape of a camera's frame) — two people
moving in different rooms, at different sizes (three with ``cam2``'s researcher) — and the
film goes over the whole composite. The composite runs at the left video's frame rate (the
lab's 60 frames/s beside a 30 frames/s video: the right-hand person moves at twice the speed).

``--film second``: the films come from the second, independent film model
(:mod:`shadowpose.film.second`, which no network here trained on) instead of the simulator:
one film per video and layer count (seed 0), the noise drawn afresh for every frame; the
severities are then not used.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pose"))   # benchmarks/pose: the methods' names
from pose_film import method_spec  # noqa: E402
from shadowpose.film import severity_ranges
from shadowpose.film.second import SECOND_FILM_VERSION
from shadowpose.film.video import simulate_video
from shadowpose.stream.pipeline import Pipeline

#: the test videos and the people each shows in every frame
VIDEOS = {"../shared/data/videos/lab_1person_cam2.mp4": 2, "../shared/data/videos/lab_1person_cam4.mp4": 1,
          "../shared/data/videos/indoor_1person.avi": 1}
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


def shares(counts: list[int], truth: list[int]) -> tuple[float, float, float, float]:
    """Shares of frames with the right count of people (``truth``, per frame), fewer, more;
    and the people per frame."""
    n = len(counts)
    return (sum(c == t for c, t in zip(counts, truth)) / n, sum(c < t for c, t in zip(counts, truth)) / n,
            sum(c > t for c, t in zip(counts, truth)) / n, sum(counts) / n)


def video_spec(spec: str) -> tuple[str, int]:
    """An argparse type: ``PATH[=PEOPLE]``; without ``=PEOPLE``, :data:`VIDEOS`' count for a
    default video, else 1."""
    if "=" not in spec:
        return spec, VIDEOS.get(spec, 1)
    path, _, people = spec.rpartition("=")
    if not people.isdigit() or int(people) < 1:
        raise argparse.ArgumentTypeError(f"{spec!r}: give PATH[=PEOPLE] with PEOPLE at least 1")
    return path, int(people)


def second_video(src: str, out: Path, layers: int, seed: int = 0) -> Path:
    """``src`` through one film of the second model (noise per frame), as mp4v (made once)."""
    import numpy as np

    from shadowpose.film.second import render_second, sample_second
    from shadowpose.film.video import render_video

    if out.is_file():
        return out
    g = np.random.default_rng([seed, layers])
    film = sample_second(g, layers)
    render_video(src, out, lambda rgb, n, fps: render_second(rgb, film, g), progress=False)
    return out


def side_by_side(left: str, right: str, out: Path, height: int = 720, aspect: float = 9 / 16) -> Path:
    """A video of ``left`` and ``right`` next to each other, both ``height`` px high and cut to
    the centre ``aspect`` (width / height) when wider, as long as the shorter one (made once)."""
    import cv2
    import numpy as np

    if out.is_file():
        return out
    a, b = cv2.VideoCapture(left), cv2.VideoCapture(right)
    fps = a.get(cv2.CAP_PROP_FPS) or 30.0
    frames = []
    while True:
        ok_a, fa = a.read()
        ok_b, fb = b.read()
        if not (ok_a and ok_b):
            break
        halves = []
        for f in (fa, fb):
            h, w = f.shape[:2]
            cut = min(w, round(h * aspect))
            f = f[:, (w - cut) // 2:(w - cut) // 2 + cut]
            halves.append(cv2.resize(f, (round(cut * height / h), height), interpolation=cv2.INTER_AREA))
        frames.append(np.hstack(halves))
    a.release(), b.release()
    if not frames:
        raise SystemExit(f"{left} / {right}: no frames to put side by side")
    out.parent.mkdir(parents=True, exist_ok=True)
    w = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (frames[0].shape[1], height))
    for f in frames:
        w.write(f)
    w.release()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--videos", nargs="+", type=video_spec, default=list(VIDEOS.items()), metavar="PATH[=PEOPLE]")
    ap.add_argument("--out", default="bench_out/video_people")
    ap.add_argument("--layers", type=int, nargs="+", default=[0, 1, 2, 3], help="0: the camera alone (once)")
    ap.add_argument("--severities", type=float, nargs="+", default=[1.0, 1.6])
    ap.add_argument("--net-resolution", default="256x192", help="the network box (default 256x192: `run --quality fast`)")
    ap.add_argument("--zoom", type=float, default=1.0, help="the pipeline's zoom (default 1: off; shadowpose.stream.zoom)")
    ap.add_argument("--zoom-resolution", default=None,
                    help="the zoomed passes' box (default: --net-resolution scaled by 0.73, as `run`)")
    ap.add_argument("--box", choices=["oriented", "fixed"], default="fixed",
                    help="the network box: as given (default, as `run --quality fast`), or turned to each frame (`run`'s default)")
    ap.add_argument("--methods", nargs="*", default=list(METHODS), choices=list(METHODS),
                    help="which of the built-in methods run (none: only --method's)")
    ap.add_argument("--method", action="append", default=[], type=method_spec, metavar="NAME=BACKEND,ENHANCER",
                    help="a method beside paper (openpose, default) and openpose-film (openpose-film, none)")
    ap.add_argument("--film", choices=["first", "second"], default="first",
                    help="the simulator (first) or the second, independent film model (no network trained on it)")
    ap.add_argument("--two-people", action="store_true",
                    help="each video beside the last one given (by default indoor_1person.avi): several people per frame")
    args = ap.parse_args()
    methods = {**{k: METHODS[k] for k in args.methods}, **dict(args.method)}
    out = Path(args.out)
    videos = args.videos
    if args.two_people:
        if len(videos) < 2:
            ap.error("--two-people puts each video beside the last one: give at least two")
        (beside, n_beside), videos = videos[-1], []
        for left, n_left in args.videos[:-1]:
            both = out / "two_people" / f"{Path(left).stem}+{Path(beside).stem}.mp4"
            videos.append((str(side_by_side(left, beside, both)), n_left + n_beside))
    if args.film == "second":
        args.severities = [1.0]   # not used: the label of the table's rows
    conditions = [(sev, n) for sev in args.severities for n in args.layers if n > 0 or sev == args.severities[0]]
    films = {}
    for sev, n in conditions:
        for video, people in videos:
            if args.film == "second":
                path = second_video(video, out / f"films_second_v{SECOND_FILM_VERSION}" / f"{Path(video).stem}_L{n}.mp4", n)
            else:
                path = out / "films" / f"{Path(video).stem}_L{n}_s{sev:g}.mp4"
                if not path.is_file():
                    simulate_video(video, path, n, seed=0, ranges=severity_ranges(sev), progress=False)
            films.setdefault((sev, n), []).append((path, people))
    print(f"| film severity | layers | method | frames | right count | fewer | more | people / frame | "
          f"right count (min_hits {MIN_HITS}) | more (min_hits {MIN_HITS}) | track ids / person |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for sev, n in conditions:
        for name, (backend, enhancer) in methods.items():
            ids, kept, truth, per_person = [], [], [], []   # per frame; confirmation runs within each video
            for path, people in films[(sev, n)]:
                pipe = Pipeline(enhancer=enhancer, backend=backend, box=args.box, net_resolution=args.net_resolution,
                                zoom=args.zoom, zoom_resolution=args.zoom_resolution)
                video_ids = [list(r.ids) for r in pipe.stream(str(path))]
                ids += video_ids
                kept += confirmed(video_ids)
                truth += [people] * len(video_ids)
                per_person.append(len({i for frame in video_ids for i in frame}) / people)
            right, fewer, more, per = shares([len(i) for i in ids], truth)
            c_right, _, c_more, _ = shares(kept, truth)
            print(f"| {sev:g} | {n} | {name} | {len(ids)} | {right:.3f} | {fewer:.3f} | {more:.3f} | {per:.2f} | "
                  f"{c_right:.3f} | {c_more:.3f} | {sum(per_person) / len(per_person):.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
