"""Where `run` loses keypoints its network found (issue 40, item 4), and what its smoothing buys.

Usage (nothing else running for the frames/s; about 6 minutes):
    .venv/bin/python benchmarks/stream/run_losses.py [--videos ../shared/data/videos/lab_1person_cam2.mp4 ...]
        [--layers 2 3] [--size 362x640] [--quality balanced] [--out bench_out/run_losses]

The frames of quality_frontier.py (the portrait lab views no pose training run saw, 100 frames
each, one ``VideoFilm`` per layer count, seed 0) go through the default network of
``--quality`` step by step, each arm adding one of `run`'s stages to the one before:

1. the network on each decoded frame alone (``estimator.predict``: the "frame-by-frame maps");
2. `run` without tracking (``Pipeline(track=False)``: the frame fitted into the work box first);
3. `run` with tracking, no smoothing (``smooth=False``);
4. `run` as shipped (tracking and the One-Euro smoothing, :class:`~shadowpose.stream.tracking.KeypointSmoother`);
5. the smoothing with other (min_cutoff, beta) settings (``--smoothers``).

KR = N_te / N_c against the original network on the clear frames at 432x368 turned, the paper's
threshold (as quality_frontier.py). **Jitter on a standing person**: a still frame (``--still``:
the first frame of the last video, one person standing) repeated ``--still-frames`` times
through the same film (its drift and fresh sensor noise per frame are the only change): the
RMS distance of each keypoint from its mean position over the clip, in frame pixels,
averaged over the keypoints found in at least 90 % of the frames — the person does not move, so
all of it is noise the smoothing is there to remove. Prints a Markdown table; writes OUT/run_losses.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from box_orientation import portrait_args  # noqa: E402  (the same frames and options)
from quality_frontier import covered_clips  # noqa: E402


def smoother_spec(text: str) -> tuple[float, float]:
    """An argparse type: ``MIN_CUTOFF,BETA`` → (min_cutoff, beta)."""
    try:
        cutoff, beta = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give MIN_CUTOFF,BETA, e.g. 1,0.05") from None
    return cutoff, beta


def jitter(tracks: list[np.ndarray]) -> float:
    """RMS distance (px) of each keypoint from its mean over the clip, averaged over the
    keypoints present in ≥ 90 % of the frames. ``tracks``: per frame the (18, 3) keypoints of
    the still person (confidence 0: missing), or None when no person was reported."""
    found = [k for k in tracks if k is not None]
    if len(found) < 2:
        return float("nan")
    stack = np.stack(found)                                   # (F, 18, 3)
    present = stack[:, :, 2] > 0
    steady = present.mean(axis=0) >= 0.9 * len(tracks) / len(found)
    rms = []
    for j in np.flatnonzero(steady):
        xy = stack[present[:, j], j, :2]
        rms.append(np.sqrt(((xy - xy.mean(axis=0)) ** 2).sum(axis=1).mean()))
    return float(np.mean(rms)) if rms else float("nan")


def main_person(people) -> np.ndarray | None:
    """The keypoints of the person with the most parts (the still clip holds one person)."""
    return max(people, key=lambda p: p.num_parts).keypoints if people else None


def main() -> int:
    from shadowpose.film.video import VideoFilm
    from shadowpose.metrics.pose import twin_counts
    from shadowpose.pose import create_estimator
    from shadowpose.stream.pipeline import QUALITY, Pipeline

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quality", choices=sorted(QUALITY), default="balanced")
    ap.add_argument("--smoothers", nargs="*", type=smoother_spec, default=[(1.0, 0.3), (1.0, 1.0), (2.0, 0.3)],
                    metavar="MIN_CUTOFF,BETA", help="other One-Euro settings to measure (default: 1,0.3 1,1 2,0.3)")
    ap.add_argument("--still-frames", type=int, default=90)
    args, size, out = portrait_args(ap, "bench_out/run_losses")
    point = QUALITY[args.quality]
    backend, resolution, box = point.backend, point.net_resolution, point.box
    clips, clear_people, threshold, covered = covered_clips(args, size)
    still = clips[args.videos[-1].stem][0]
    still_covered = {layers: [VideoFilm(layers, seed=1)(still, n, 30.0) for n in range(args.still_frames)]
                     for layers in args.layers}

    network = create_estimator(backend, net_resolution=resolution, box=box)
    # every arm sees each frame whole (zoom 1): what tracking and smoothing cost, not what a crop gains
    same = {"backend": backend, "net_resolution": resolution, "box": box, "zoom": 1.0}
    arms = [("1. the network, frame by frame", lambda frames: [network.predict(f) for f in frames]),
            ("2. run without tracking", Pipeline(**same, track=False)),
            ("3. run, tracking, no smoothing", Pipeline(**same, smooth=False)),
            ("4. run as shipped (One-Euro 1 Hz, beta 0.05)", Pipeline(**same))]
    arms += [(f"5. smoothing min_cutoff {c:g} Hz, beta {b:g}", Pipeline(**same, min_cutoff=c, beta=b))
             for c, b in args.smoothers]

    def people_of(arm, frames):
        return arm(frames) if callable(arm) and not isinstance(arm, Pipeline) else [r.people for r in arm.stream(frames)]

    rows = []
    for label, arm in arms:
        row = {"arm": label, "kr": {}, "jitter_px": {}}
        for layers in args.layers:
            n_c = n_te = 0
            for name, frames in covered[layers].items():
                for people, clear in zip(people_of(arm, frames), clear_people[name]):
                    c = twin_counts(clear, people, threshold)
                    n_c, n_te = n_c + c.n_c, n_te + c.n_te
            row["kr"][layers] = round(n_te / max(1, n_c), 4)
            row["jitter_px"][layers] = round(jitter([main_person(p) for p in people_of(arm, still_covered[layers])]), 2)
        rows.append(row)
        print(f"{label}: KR {row['kr']}, jitter {row['jitter_px']} px", file=sys.stderr, flush=True)
    (out / "run_losses.json").write_text(json.dumps({"videos": [str(v) for v in args.videos], "size": size,
                                                     "quality": args.quality, "rows": rows}, indent=1))
    print("| arm | " + " | ".join(f"KR {n} layers" for n in args.layers)
          + " | " + " | ".join(f"jitter {n} layers (px)" for n in args.layers) + " |")
    print("|---|" + "---|" * (2 * len(args.layers)))
    for r in rows:
        print(f"| {r['arm']} | " + " | ".join(f"{r['kr'][n]:.3f}" for n in args.layers) + " | "
              + " | ".join(f"{r['jitter_px'][n]:.2f}" for n in args.layers) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
