"""`run` on a portrait covered camera: the network box as given (landscape) or turned to the frame (issue 40).

Usage (nothing else running):
    .venv/bin/python benchmarks/stream/box_orientation.py [--videos ../shared/data/videos/lab_1person_cam2.mp4 ...]
        [--layers 2 3] [--size 362x640] [--out bench_out/box_orientation]

The portrait lab views no pose training run saw (``lab_1person_cam2``, ``cam4``: 1080x1920,
100 frames each; ``cam2`` also shows a researcher in the background) are scaled to ``--size``
and covered by one film per layer count (:class:`shadowpose.film.video.VideoFilm`, seed 0: a
fixed film with drift, fresh sensor noise per frame). Each configuration runs `run`'s
pipeline (:class:`~shadowpose.stream.pipeline.Pipeline`: tracking and smoothing on, every
frame, no enhancer) over the covered frames. Keypoint recall KR = N_te / N_c (docs/METRICS.md)
against the original network on the clear frames with a large turned box (``openpose``,
432x368 oriented — the reference the issue names: a fixed strong one), the paper's threshold
(10/256 of the longer side). Frames/s: each configuration's pipeline over the same frames,
after its start-up (same run, side by side). Prints a Markdown table; writes OUT/box_orientation.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

CONFIGS = [  # (name, backend, net_resolution, box)
    ("run's default (box as given)", "openpose-film-fast", "256x192", "fixed"),
    ("run's default network, box turned (--box oriented)", "openpose-film-fast", "256x192", "oriented"),
    ("6 stages, box as given", "openpose-film", "256x192", "fixed"),
    ("6 stages, box turned", "openpose-film", "256x192", "oriented"),
    ("6 stages, 432x368 as given", "openpose-film", "432x368", "fixed"),
    ("6 stages, 432x368 turned", "openpose-film", "432x368", "oriented"),
]


def read_frames(path: Path, size: tuple[int, int]) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.resize(bgr, size, interpolation=cv2.INTER_AREA)[:, :, ::-1].copy())
    cap.release()
    if not frames:
        raise SystemExit(f"{path}: no frames")
    return frames


def portrait_args(ap: argparse.ArgumentParser, out_default: str) -> tuple[argparse.Namespace, tuple[int, int], Path]:
    """The portrait lab views' options (shared with quality_frontier.py): the parsed arguments,
    the frames' size and the output folder (made)."""
    ap.add_argument("--videos", nargs="+", type=Path,
                    default=[Path("../shared/data/videos/lab_1person_cam2.mp4"),
                             Path("../shared/data/videos/lab_1person_cam4.mp4")])
    ap.add_argument("--layers", nargs="+", type=int, default=[2, 3])
    ap.add_argument("--size", default="362x640", help="the frames' size WxH (default 362x640: portrait)")
    ap.add_argument("--out", default=out_default)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return args, tuple(int(v) for v in args.size.split("x")), out


def main() -> int:
    from shadowpose.film.video import VideoFilm
    from shadowpose.metrics.pose import keypoint_threshold, twin_counts
    from shadowpose.pose import create_estimator
    from shadowpose.stream.pipeline import Pipeline

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    args, size, out = portrait_args(ap, "bench_out/box_orientation")
    clips = {v.stem: read_frames(v, size) for v in args.videos}
    reference = create_estimator("openpose", net_resolution="432x368", box="oriented")
    clear_people = {name: [reference.predict(f) for f in frames] for name, frames in clips.items()}
    threshold = keypoint_threshold((size[1], size[0]))
    rows = []
    for layers in args.layers:
        covered = {}
        for name, frames in clips.items():
            film = VideoFilm(layers, seed=0)
            covered[name] = [film(f, n, 30.0) for n, f in enumerate(frames)]
        for label, backend, resolution, box in CONFIGS:
            pipe = Pipeline(backend=backend, net_resolution=resolution, box=box, zoom=1.0)   # the box alone
            n_c = n_te = frames_done = 0
            seconds = 0.0
            for name, frames in covered.items():
                t0 = time.perf_counter()
                results = list(pipe.stream(frames))
                seconds += time.perf_counter() - t0
                frames_done += len(results)
                for r, clear in zip(results, clear_people[name]):
                    c = twin_counts(clear, r.people, threshold)
                    n_c, n_te = n_c + c.n_c, n_te + c.n_te
            rows.append({"layers": layers, "config": label, "backend": backend, "net_resolution": resolution,
                         "box": box, "kr": round(n_te / max(1, n_c), 3), "frames_per_s": round(frames_done / seconds, 1),
                         "frames": frames_done})
            print(f"{layers} layers, {label}: KR {rows[-1]['kr']:.3f}, {rows[-1]['frames_per_s']:.1f} frames/s",
                  file=sys.stderr, flush=True)
    (out / "box_orientation.json").write_text(json.dumps({"videos": [str(v) for v in args.videos], "size": size,
                                                          "rows": rows}, indent=1))
    print("| configuration | " + " | ".join(f"KR {n} layers" for n in args.layers) + " | frames/s |")
    print("|---|" + "---|" * len(args.layers) + "---|")
    for label, *_ in CONFIGS:
        mine = [r for r in rows if r["config"] == label]
        print(f"| {label} | " + " | ".join(f"{r['kr']:.3f}" for r in mine)
              + f" | {np.mean([r['frames_per_s'] for r in mine]):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
