"""Does a zoomed pass on the region that holds people buy the large box's accuracy for less?

Usage (nothing else running; about 6 minutes):
    .venv/bin/python benchmarks/stream/zoom_pass.py [--videos ...] [--layers 2 3] [--out bench_out/zoom_pass]

Issue 40 asks whether a second pass, on the part of the frame that holds people, buys the
accuracy of a large network input at less cost. On the portrait lab views of
quality_frontier.py (the same covered frames, the same reference: the original network at
432x368 on the clear frames), frame by frame (no tracking or smoothing, so the KRs sit a
little below the pipeline's), ``openpose-film-fast`` with the box turned to the frame:

- ``plain WxH``: the whole frame at a WxH box (what `run` does);
- ``two-pass A -> B``: the whole frame at box A finds the people; the region that holds them
  (the box around every keypoint found, widened by ``margin`` x its longer side, at least
  1/``max zoom`` of the frame each way, moved inside the frame) goes through the network
  again at box B; a region over 80 % of the frame, or no person, keeps the first pass;
- ``previous frame -> B``: the region comes from the previous frame's people (this pass's own
  output; `run`'s zoom also keeps everyone seen since the last whole frame), so each frame costs one pass at B; every ``every``-th frame, and any frame after one
  where nobody was found, is a whole-frame pass at 352x272, which finds people entering;
- ``oracle -> B``: the region from the reference's people on the clear frame: the most a
  region can give.

frames/s: the passes alone (network and grouping, 2 threads), over every frame of every film,
side by side in one run. Prints a Markdown table; writes OUT/zoom_pass.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from box_orientation import portrait_args  # noqa: E402  (the same frames and options)
from quality_frontier import covered_clips  # noqa: E402

from shadowpose.stream.zoom import people_region, predict_region  # noqa: E402  (the pipeline's region)

NETWORK = "openpose-film-fast"
#: (label, kind, first box, zoomed box, margin, max zoom, every)
CONFIGS = [
    ("plain 256x192", "plain", None, "256x192", 0, 1, 0),
    ("plain 320x240", "plain", None, "320x240", 0, 1, 0),
    ("plain 352x272 (the default)", "plain", None, "352x272", 0, 1, 0),
    ("plain 432x368", "plain", None, "432x368", 0, 1, 0),
    ("two-pass 256x192 -> 256x192", "two-pass", "256x192", "256x192", 0.25, 2.0, 0),
    ("two-pass 256x192 -> 320x240", "two-pass", "256x192", "320x240", 0.25, 1.5, 0),
    ("two-pass 256x192 -> 320x240, margin 0.4, zoom ≤ 2", "two-pass", "256x192", "320x240", 0.4, 2.0, 0),
    ("previous frame -> 256x192, zoom ≤ 2", "previous", "352x272", "256x192", 0.25, 2.0, 10),
    ("previous frame -> 256x192, zoom ≤ 1.75", "previous", "352x272", "256x192", 0.25, 1.75, 10),
    ("previous frame -> 320x240, zoom ≤ 1.5", "previous", "352x272", "320x240", 0.25, 1.5, 10),
    ("previous frame -> 256x192, zoom ≤ 1.75, whole frame every 30th", "previous", "352x272", "256x192", 0.25, 1.75, 30),
    ("previous frame -> 352x272, zoom ≤ 1.25", "previous", "352x272", "352x272", 0.25, 1.25, 10),
    ("previous frame -> 352x272, zoom ≤ 1.5", "previous", "352x272", "352x272", 0.25, 1.5, 10),
    ("previous frame -> 320x240, zoom ≤ 1.4 (whole frame 320x240)", "previous", "320x240", "320x240", 0.25, 1.4, 10),
    ("oracle -> 256x192, zoom ≤ 2", "oracle", None, "256x192", 0.25, 2.0, 0),
    ("oracle -> 320x240, zoom ≤ 2", "oracle", None, "320x240", 0.25, 2.0, 0),
]


def main() -> int:
    from shadowpose.metrics.pose import twin_counts
    from shadowpose.pose import create_estimator

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", default=None, metavar="LABEL", help="only the configurations of these labels")
    args, size, out = portrait_args(ap, "bench_out/zoom_pass")
    _, clear_people, threshold, covered = covered_clips(args, size)
    estimators = {}

    def estimator(box):
        if box not in estimators:
            estimators[box] = create_estimator(NETWORK, net_resolution=box, box="oriented", threads=2)
        return estimators[box]

    rows = []
    for label, kind, first, zoomed, margin, max_zoom, every in CONFIGS:
        if args.only and label not in args.only:
            continue
        row = {"configuration": label, "kr": {}, "frames": 0, "seconds": 0.0, "zoomed": 0}
        for layers in args.layers:
            n_c = n_te = 0
            for name, frames in covered[layers].items():
                previous = None
                for n, (frame, clear) in enumerate(zip(frames, clear_people[name])):
                    h, w = frame.shape[:2]
                    t0 = time.perf_counter()
                    region = None
                    if kind == "two-pass":
                        previous = estimator(first).predict(frame)
                        region = people_region(previous, w, h, max_zoom, margin)
                    elif kind == "previous" and previous and n % every:
                        region = people_region(previous, w, h, max_zoom, margin)
                    elif kind == "oracle":
                        region = people_region(clear, w, h, max_zoom, margin)
                    if region is not None:
                        people = predict_region(estimator(zoomed), frame, region)
                        row["zoomed"] += 1
                    elif kind == "two-pass":
                        people = previous
                    else:
                        people = estimator(first if kind == "previous" else zoomed).predict(frame)
                    previous = people
                    row["seconds"] += time.perf_counter() - t0
                    row["frames"] += 1
                    c = twin_counts(clear, people, threshold)
                    n_c, n_te = n_c + c.n_c, n_te + c.n_te
            row["kr"][layers] = round(n_te / max(1, n_c), 3)
        row["frames_per_s"] = round(row["frames"] / row["seconds"], 1)
        rows.append(row)
        print(f"{label}: KR {row['kr']}, {row['frames_per_s']} frames/s, zoomed {row['zoomed']} of {row['frames']}",
              file=sys.stderr, flush=True)
    (out / "zoom_pass.json").write_text(json.dumps({"videos": [str(v) for v in args.videos], "size": size,
                                                    "rows": rows}, indent=1))
    print("| configuration | " + " | ".join(f"KR {n} layers" for n in args.layers) + " | frames/s | frames zoomed |")
    print("|---|" + "---|" * len(args.layers) + "---|---|")
    for r in rows:
        print(f"| {r['configuration']} | " + " | ".join(f"{r['kr'][n]:.3f}" for n in args.layers)
              + f" | {r['frames_per_s']:.1f} | {r['zoomed']} of {r['frames']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
