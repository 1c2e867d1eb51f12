"""End-to-end frames/s and per-stage latency of `shadowpose run` on 640x480 film video.

Usage (nothing else running: the stages share the machine's cores):
    .venv/bin/python benchmarks/stream/stream_speed.py [--video ../shared/data/videos/indoor_1person.avi]
        [--out bench_out/stream] [--passes 2]

Makes a 640x480 covered-camera video (2 layers, seed 0) from the clear video once, then
runs the pipeline over it (decode → enhance → pose → track, threads overlapping) for each
configuration: enhancer (default, none) × pose backend and input size × threads per stage.
Prints a Markdown table: end-to-end frames/s, the mean per-stage latency, and the mean
frame latency (decode to result). The first 5 frames of each run (warm-up) are not timed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2

from shadowpose.film.video import simulate_video
from shadowpose.stream.pipeline import STAGES, Pipeline

CONFIGS = [
    # (enhancer, backend, net resolution, threads per stage)
    ("default", "openpose", "320x240", 1),
    ("default", "openpose", "320x240", 2),
    ("default", "openpose", "256x192", 1),
    ("default", "openpose", "256x192", 2),
    ("default", "openpose", "432x368", 2),
    ("none", "openpose", "320x240", 1),
    ("default", "mediapipe", "-", 1),
    ("none", "mediapipe", "-", 1),
    # the film-adapted network (ONNX Runtime), no enhancement
    ("none", "openpose-film", "256x192", 1),
    ("none", "openpose-film", "256x192", 2),
    ("none", "openpose-film", "320x240", 1),
]


def film_video_640(video: Path, out: Path, frames: int | None = None) -> Path:
    """``video`` (its first ``frames`` frames, or all) centre-cropped to 4:3 at 640x480 through 2 layers
    of film (seed 0), made once in ``out``."""
    tag = "" if frames is None else f"_{video.stem}_{frames}"
    film = out / f"film_640x480_L2{tag}.mp4"
    if film.exists():
        return film
    clear = out / f"clear_640x480{tag}.mp4"
    cap = cv2.VideoCapture(str(video))
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    w = cv2.VideoWriter(str(clear), cv2.VideoWriter_fourcc(*"mp4v"), fps, (640, 480))
    while frames is None or frames > 0:
        ok, f = cap.read()
        if not ok:
            break
        frames = None if frames is None else frames - 1
        h0, w0 = f.shape[:2]           # centre crop to 4:3, then 640x480
        cw = min(w0, h0 * 4 // 3)
        x0 = (w0 - cw) // 2
        w.write(cv2.resize(f[:, x0:x0 + cw], (640, 480), interpolation=cv2.INTER_AREA))
    w.release()
    simulate_video(clear, film, layers=2, seed=0, progress=False)
    return film


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default="../shared/data/videos/indoor_1person.avi")
    ap.add_argument("--out", default="bench_out/stream")
    ap.add_argument("--passes", type=int, default=2, help="runs over the video per configuration (best is kept)")
    ap.add_argument("--backends", nargs="+", help="only the configurations of these backends")
    ap.add_argument("--config", action="append", default=[], metavar="ENHANCER,BACKEND,WxH,THREADS",
                    help="one more configuration, e.g. none,openpose-film:training/openpose-film-2stage/"
                         "model.safetensors,256x192,1 (run even when --backends leaves it out)")
    args = ap.parse_args()
    extra = []
    for spec in args.config:
        parts = spec.split(",")
        if len(parts) != 4 or not parts[3].isdigit():
            ap.error(f"--config {spec!r}: give ENHANCER,BACKEND,WxH,THREADS")
        extra.append((parts[0], parts[1], parts[2], int(parts[3])))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    film = film_video_640(Path(args.video), out)
    print(f"input: {film} (640x480, 2 layers)\n")
    print("| enhancer | backend | pose input | threads/stage | frames/s | decode ms | enhance ms | pose ms | "
          "track ms | frame latency ms | people found |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for enhancer, backend, res, threads in CONFIGS + [c for c in extra if c not in CONFIGS]:
        if args.backends and backend not in args.backends and (enhancer, backend, res, threads) not in extra:
            continue
        best = None
        for _ in range(args.passes):
            kw = {"net_resolution": res} if backend.startswith("openpose") else {}
            pipe = Pipeline(enhancer=enhancer, backend=backend, threads=threads, **kw)
            stamps, rows = [], []
            for r in pipe.stream(str(film)):
                stamps.append(time.perf_counter())
                rows.append(r)
            timed = rows[5:]
            fps = (len(stamps) - 6) / (stamps[-1] - stamps[5])
            if best is None or fps > best[0]:
                best = (fps, timed, sum(1 for r in rows if r.people) / len(rows))
        fps, timed, found = best
        stage = {k: statistics.mean(r.latency_ms[k] for r in timed) for k in STAGES}
        total = statistics.mean(r.latency_ms["total"] for r in timed)
        print(f"| {enhancer} | {backend} | {res} | {threads} | {fps:.1f} | {stage['decode']:.1f} | "
              f"{stage['enhance']:.1f} | {stage['pose']:.1f} | {stage['track']:.2f} | {total:.0f} | {found:.0%} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
