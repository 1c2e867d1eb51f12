"""Warm-started refinement on video: the 6-stage network at the cost of fewer stages (issue 40, item 1).

Usage (about 10 minutes on 2 cores; accuracy and multiply-adds, not timings):
    .venv/bin/python benchmarks/stream/warm_start.py [--backend openpose-film] [--net-resolution 320x240]
        [--layers 2 3] [--out bench_out/warm_start]

OpenPose's refinement stages each take the trunk's features and the previous stage's maps. On
video the previous *frame*'s final maps are close to this frame's: a warm-started frame runs the
trunk and only the last ``k`` stages, the first of them fed the previous frame's final maps
instead of stage 6 − k's; every ``K``-th frame (a keyframe) runs all the stages. Measured on
covered video at 30 frames/s (the portrait lab views ``cam2`` and ``cam4`` every second frame of
their 60 — 50 frames each —, and the first 150 frames of the Sports2D walking and exercising
clips at 640x360; one ``VideoFilm`` per layer count, seed 0), each frame's people grouped from
the maps as the estimator groups them (no tracking), KR against the original network on the
clear frames at 432x368 turned (the paper's threshold). The gate (issue 40): within 0.01 KR of
the network it replaces (all its stages on every frame). Cost: the network's multiply-adds per
frame at the box (keyframes included), counted layer by layer, beside the 2-stage
``openpose-film-fast`` at the same box. Prints a Markdown table; writes OUT/warm_start.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from box_orientation import read_frames  # noqa: E402

CLIPS = {  # name → (video, size, frame step, frames)
    "lab_cam2": ("../shared/data/videos/lab_1person_cam2.mp4", (362, 640), 2, 50),
    "lab_cam4": ("../shared/data/videos/lab_1person_cam4.mp4", (362, 640), 2, 50),
    "walk": ("../shared/data/videos/indoor_walk_1person.mp4", (640, 360), 1, 150),
    "fitness": ("../shared/data/videos/indoor_fitness_1person.mp4", (640, 360), 1, 150),
}
ARMS = [  # (label, stages run on a warm frame (0: every stage, every frame; -n: the first n stages
    #          on every frame, no warm start), keyframe every K frames)
    ("every stage, every frame (the gate's reference)", 0, 1),
    ("the first 4 stages, every frame (no warm start)", -4, 1),
    ("the first 3 stages, every frame (no warm start)", -3, 1),
    ("last 2 stages, keyframe every 10", 2, 10),
    ("last 2 stages, keyframe every 30", 2, 30),
    ("last 1 stage, keyframe every 10", 1, 10),
    ("last 1 stage, keyframe every 30", 1, 30),
]


def stage_macs(net, size: tuple[int, int]) -> tuple[float, list[float]]:
    """Multiply-adds (millions) of the trunk and of each stage at network input ``size`` (w, h)."""
    import torch

    counts: dict[str, float] = {}

    def hook(name):
        def count(module, inputs, output):
            k = module.kernel_size[0] * module.kernel_size[1]
            macs = output.numel() * module.in_channels // module.groups * k
            counts[name] = counts.get(name, 0.0) + macs / 1e6
        return count

    handles = []
    for name, module in net.named_modules():
        if isinstance(module, torch.nn.Conv2d):
            part = name.split(".")[0] if not name.startswith("stages.") else ".".join(name.split(".")[:2])
            handles.append(module.register_forward_hook(hook(part)))
    with torch.no_grad():
        net(torch.zeros(1, 3, size[1], size[0]))
    for h in handles:
        h.remove()
    stages = [counts[f"stages.{i}"] for i in range(net.num_stages)]
    return sum(v for k, v in counts.items() if not k.startswith("stages.")), stages


class WarmStarted:
    """The maps of a 6-stage network frame by frame, warm-starting ``k`` stages from the previous
    frame's final maps between keyframes (``k`` = 0: every stage on every frame; ``k`` = −n: the
    first n stages on every frame, the network cut short)."""

    def __init__(self, net, k: int, every: int) -> None:
        self.net, self.k, self.every = net, k, every
        self.prev = None
        self.n = 0

    def __call__(self, blob: np.ndarray) -> np.ndarray:
        import torch

        net = self.net
        with torch.no_grad():
            feat = net.features(torch.from_numpy(blob))
            warm = self.k > 0 and self.prev is not None and self.n % self.every
            stages = (net.stages[len(net.stages) - self.k:] if warm else
                      net.stages[:-self.k] if self.k < 0 else net.stages)
            x = torch.cat([self.prev[0], self.prev[1], feat], 1) if warm else feat
            for st in stages:
                l1, l2 = st["L1"](x), st["L2"](x)
                x = torch.cat([l1, l2, feat], 1)
        self.prev, self.n = (l1, l2), self.n + 1
        return torch.cat([l2, l1], 1).numpy()


def main() -> int:
    from shadowpose.film.video import VideoFilm
    from shadowpose.metrics.pose import keypoint_threshold, twin_counts
    from shadowpose.pose import create_estimator
    from shadowpose.pose.keypoints import NUM_COCO18

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", default="openpose-film")
    ap.add_argument("--net-resolution", default="320x240")
    ap.add_argument("--layers", nargs="+", type=int, default=[2, 3])
    ap.add_argument("--arms", nargs="+", type=int, default=None, metavar="I",
                    help="only these rows of ARMS (0: the reference, always run)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/warm_start"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    clips = {}
    for name, (video, size, step, n) in CLIPS.items():
        clips[name] = read_frames(Path(video), size)[::step][:n]
    reference = create_estimator("openpose", net_resolution="432x368", box="oriented")
    clear = {name: [reference.predict(f) for f in frames] for name, frames in clips.items()}
    covered = {layers: {name: [VideoFilm(layers, seed=0)(f, i, 30.0) for i, f in enumerate(frames)]
                        for name, frames in clips.items()} for layers in args.layers}
    est = create_estimator(args.backend, engine="torch", net_resolution=args.net_resolution, box="oriented")
    fast = create_estimator("openpose-film-fast", engine="torch", net_resolution=args.net_resolution, box="oriented")
    box = tuple(int(v) for v in args.net_resolution.split("x"))
    trunk, stages = stage_macs(est._torch, box)
    fast_trunk, fast_stages = stage_macs(fast._torch, box)
    rows = []
    arms = ARMS if args.arms is None else [ARMS[0]] + [ARMS[i] for i in args.arms if i]
    for label, k, every in arms:
        warm_macs = (trunk + sum(stages[len(stages) - k:]) if k > 0 else
                     trunk + sum(stages[:-k]) if k < 0 else trunk + sum(stages))
        macs = ((trunk + sum(stages)) + (every - 1) * warm_macs) / every if k > 0 else warm_macs
        row = {"arm": label, "stages": k, "keyframe_every": every, "mmacs": round(macs), "kr": {}, "kr_by_clip": {}}
        for layers in args.layers:
            n_c = n_te = 0
            for name, frames in covered[layers].items():
                maps_of = WarmStarted(est._torch, k, every)
                c_c = c_te = 0
                for f, ref in zip(frames, clear[name]):
                    blob, size = est._network_input(f)
                    m = maps_of(blob)[0]
                    people = est.people_from_maps(m[:NUM_COCO18], m[NUM_COCO18 + 1:], size, f.shape[:2])
                    c = twin_counts(ref, people, keypoint_threshold(f.shape[:2]))
                    c_c, c_te = c_c + c.n_c, c_te + c.n_te
                row["kr_by_clip"].setdefault(name, {})[layers] = round(c_te / max(1, c_c), 3)
                n_c, n_te = n_c + c_c, n_te + c_te
            row["kr"][layers] = round(n_te / max(1, n_c), 4)
        rows.append(row)
        print(f"{label}: KR {row['kr']} {row['kr_by_clip']}, {row['mmacs']} M multiply-adds", file=sys.stderr, flush=True)
    # the 2-stage network at the same box, every frame: the default `run` has today
    row = {"arm": f"openpose-film-fast (2 stages, every frame) at {args.net_resolution}", "mmacs":
           round(fast_trunk + sum(fast_stages)), "kr": {}, "kr_by_clip": {}}
    for layers in args.layers:
        n_c = n_te = 0
        for name, frames in covered[layers].items():
            for f, ref in zip(frames, clear[name]):
                c = twin_counts(ref, fast.predict(f), keypoint_threshold(f.shape[:2]))
                n_c, n_te = n_c + c.n_c, n_te + c.n_te
        row["kr"][layers] = round(n_te / max(1, n_c), 4)
    rows.append(row)
    (args.out / "warm_start.json").write_text(json.dumps({"backend": args.backend, "net_resolution": args.net_resolution,
                                                         "trunk_mmacs": trunk, "stage_mmacs": stages, "rows": rows},
                                                        indent=1))
    print(f"trunk {trunk:.0f} M, stages {', '.join(f'{s:.0f}' for s in stages)} M multiply-adds at {args.net_resolution}")
    print("| arm | " + " | ".join(f"KR {n} layers" for n in args.layers) + " | M multiply-adds / frame |")
    print("|---|" + "---|" * len(args.layers) + "---|")
    for r in rows:
        print(f"| {r['arm']} | " + " | ".join(f"{r['kr'][n]:.3f}" for n in args.layers) + f" | {r['mmacs']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
