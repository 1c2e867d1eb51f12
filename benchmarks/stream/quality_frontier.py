"""`run`'s accuracy against its speed, network by input size: the frontier `--quality` names (issue 40).

Usage (nothing else running; about 5 minutes):
    .venv/bin/python benchmarks/stream/quality_frontier.py [--videos ../shared/data/videos/lab_1person_cam2.mp4 ...]
        [--layers 2 3] [--size 362x640] [--out bench_out/quality_frontier] [--only BACKEND/WxH[/BOX] ...]

The portrait lab views no pose training run saw (``cam2`` with a researcher in the background,
``cam4``; 100 frames each at ``--size``), covered by one film per layer count as in
box_orientation.py (``VideoFilm``, seed 0), through `run`'s pipeline (tracking and smoothing on,
no enhancer) for each network and input box; KR = N_te / N_c against the original network on
the clear frames at 432x368 turned (docs/METRICS.md), frames/s of the pipeline over the
decoded frames after its start-up, side by side in one run. Marks the configurations no other
beats in both KR (mean over the layer counts) and frames/s — the frontier — and which one each
`--quality` preset is (:data:`shadowpose.stream.pipeline.QUALITY`). Prints a Markdown table;
writes OUT/quality_frontier.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from box_orientation import portrait_args, read_frames  # noqa: E402  (the same frames and options)

CONFIGS = [  # (backend, net_resolution, box[, zoom, zoom_resolution]: shadowpose.stream.zoom)
    ("openpose-film-fast", "256x192", "fixed"),
    ("openpose-film-fast", "256x192", "oriented"),
    ("openpose-film-fast", "320x240", "oriented"),
    ("openpose-film-fast", "352x272", "oriented"),
    ("openpose-film-fast", "384x288", "oriented"),
    ("openpose-film-fast", "432x368", "oriented"),
    ("openpose-film-4", "256x192", "oriented"),
    ("openpose-film-4", "288x224", "oriented"),
    ("openpose-film-4", "320x240", "oriented"),
    ("openpose-film-4", "432x368", "oriented"),
    ("openpose-film", "256x192", "oriented"),
    ("openpose-film", "320x240", "oriented"),
    ("openpose-film", "432x368", "oriented"),
    # the whole frame at the box, then each frame cropped to where its people were (issue 40's zoomed pass)
    ("openpose-film-fast", "352x272", "oriented", "1.25", "352x272"),
    ("openpose-film-fast", "352x272", "oriented", "1.75", "256x192"),
    ("openpose-film-fast", "352x272", "oriented", "2", "256x192"),
    ("openpose-film-fast", "352x272", "oriented", "1.75", "288x224"),
    ("openpose-film-4", "352x272", "oriented", "1.75", "256x192"),
    ("openpose-film-4", "352x272", "oriented", "1.75", "288x224"),
    ("openpose-film", "352x272", "oriented", "1.75", "256x192"),
    ("openpose-film", "352x272", "oriented", "1.75", "288x224"),
    ("openpose-film-4", "352x272", "oriented", "1.5", "256x192"),
    ("openpose-film-4", "352x272", "oriented", "1.5", "288x224"),
    ("openpose-film-4", "352x272", "oriented", "1.75", "320x240"),
    ("openpose-film-4", "320x240", "oriented", "1.75", "256x192"),
    ("openpose-film-fast", "320x240", "oriented", "1.75", "256x192"),
]


def config_name(config: tuple) -> str:
    """BACKEND/WxH/BOX, and /zoomZ@WxH for a zoomed configuration (what --only names)."""
    name = "/".join(config[:3])
    return name + (f"/zoom{config[3]}@{config[4]}" if len(config) > 3 else "")


def covered_clips(args: argparse.Namespace, size: tuple[int, int]) -> tuple[dict, dict, float, dict]:
    """The measured frames (shared with run_losses.py): the first 100 frames of each of
    ``args.videos`` at ``size``, the reference's people on them (the original network at 432x368
    turned), the keypoint match threshold (px), and the frames through one ``VideoFilm`` per
    layer count of ``args.layers`` (seed 0) — ``(clips, clear_people, threshold, covered)``."""
    from shadowpose.film.video import VideoFilm
    from shadowpose.metrics.pose import keypoint_threshold
    from shadowpose.pose import create_estimator

    clips = {v.stem: read_frames(v, size)[:100] for v in args.videos}
    reference = create_estimator("openpose", net_resolution="432x368", box="oriented")
    clear_people = {name: [reference.predict(f) for f in frames] for name, frames in clips.items()}
    covered = {layers: {name: [VideoFilm(layers, seed=0)(f, n, 30.0) for n, f in enumerate(frames)]
                        for name, frames in clips.items()} for layers in args.layers}
    return clips, clear_people, keypoint_threshold((size[1], size[0])), covered


def main() -> int:
    from shadowpose.metrics.pose import twin_counts
    from shadowpose.stream.pipeline import QUALITY, Pipeline, Quality

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", default=None, metavar="BACKEND/WxH[/BOX[/zoomZ@WxH]]",
                    help="only these configurations, side by side (e.g. openpose-film-4/320x240, the box oriented "
                         "unless /fixed is given; openpose-film-fast/352x272/oriented/zoom1.75@256x192; "
                         "give another --out)")
    args, size, out = portrait_args(ap, "bench_out/quality_frontier")
    named = {config_name(c) for c in CONFIGS}
    asked = {o if o.count("/") >= 2 else f"{o}/oriented" for o in args.only or ()}
    if asked - named:
        ap.error(f"--only: {', '.join(sorted(asked - named))} is not a configuration here ({', '.join(sorted(named))})")
    configs = [c for c in CONFIGS if args.only is None or config_name(c) in asked]
    _, clear_people, threshold, covered = covered_clips(args, size)
    rows = []
    for backend, resolution, box, *zoom in configs:
        pipe = Pipeline(backend=backend, net_resolution=resolution, box=box,
                        **({"zoom": float(zoom[0]), "zoom_resolution": zoom[1]} if zoom else {"zoom": 1.0}))
        row = {"backend": backend, "net_resolution": resolution, "box": box + (f", zoom {zoom[0]} at {zoom[1]}"
                                                                                if zoom else ""),
               "description": Quality(backend, resolution, box, *((float(zoom[0]), zoom[1]) if zoom else ())).describe(),
               "kr": {}, "frames": 0, "seconds": 0.0}
        for layers in args.layers:
            n_c = n_te = 0
            for name, frames in covered[layers].items():
                t0 = time.perf_counter()
                results = list(pipe.stream(frames))
                row["seconds"] += time.perf_counter() - t0
                row["frames"] += len(results)
                for r, clear in zip(results, clear_people[name]):
                    c = twin_counts(clear, r.people, threshold)
                    n_c, n_te = n_c + c.n_c, n_te + c.n_te
            row["kr"][layers] = round(n_te / max(1, n_c), 3)
        row["frames_per_s"] = round(row["frames"] / row["seconds"], 1)
        rows.append(row)
        print(f"{backend} {resolution} {box}: KR {row['kr']}, {row['frames_per_s']} frames/s", file=sys.stderr, flush=True)
    for r in rows:
        mean = np.mean(list(r["kr"].values()))
        r["frontier"] = not any(np.mean(list(o["kr"].values())) >= mean and o["frames_per_s"] >= r["frames_per_s"]
                                and o is not r for o in rows)
        r["quality"] = [q for q, point in QUALITY.items() if point.describe() == r["description"]]
    (out / "quality_frontier.json").write_text(json.dumps({"videos": [str(v) for v in args.videos], "size": size,
                                                           "rows": rows}, indent=1))
    print("| network | box | " + " | ".join(f"KR {n} layers" for n in args.layers)
          + " | frames/s | on the frontier | `--quality` |")
    print("|---|---|" + "---|" * len(args.layers) + "---|---|---|")
    for r in rows:
        print(f"| {r['backend']} | {r['net_resolution']} {r['box']} | "
              + " | ".join(f"{r['kr'][n]:.3f}" for n in args.layers)
              + f" | {r['frames_per_s']:.1f} | {'yes' if r['frontier'] else ''} | {', '.join(r['quality'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
