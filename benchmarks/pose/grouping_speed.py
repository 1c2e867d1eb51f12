"""The grouping's speed (maps → people) against an earlier revision's, on the same real maps.

Usage (nothing else running; from the repository root, a git checkout):
    .venv/bin/python benchmarks/pose/grouping_speed.py [--before 3beef98] [--video bench_out/stream/film_640x480_L2.mp4]
        [--data ../shared/data/coco_person] [--photos 60]

Maps: openpose-film-fast's on every frame of a covered 640x480 video fitted into `run`'s 256x192
box (what `shadowpose run` groups), and openpose-film's on 2-layer film versions of COCO photos
at 432x368 (many people). The grouping of revision --before (its `pose/paf.py` and the upsampling
of `pose/openpose.py`, read with `git show`) and this checkout's run on the same maps: ms per
frame (best of 3 passes, one thread of Python) and whether they find the same people (every
keypoint and score equal).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from pathlib import Path

import cv2
import numpy as np

from shadowpose.film import simulate
from shadowpose.io import load_image
from shadowpose.pose import create_estimator
from shadowpose.pose.keypoints import NUM_COCO18
from shadowpose.pose.openpose import _resize_stack
from shadowpose.pose.paf import PafConfig, group_people


def module_at(revision: str, path: str, name: str, replace: dict[str, str]) -> types.ModuleType:
    """A module of the package as it was at ``revision`` (its relative imports made absolute)."""
    source = subprocess.run(["git", "show", f"{revision}:{path}"], capture_output=True, text=True, check=True).stdout
    for old, new in replace.items():
        source = source.replace(old, new)
    module = types.ModuleType(name)
    sys.modules[name] = module   # dataclasses look their module up there
    exec(compile(source, f"{revision}:{path}", "exec"), module.__dict__)
    return module


def video_maps(video: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    est = create_estimator("openpose-film-fast", net_resolution="256x192", threads=2)
    cap = cv2.VideoCapture(str(video))
    maps = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        rgb = np.ascontiguousarray(bgr[:, :, ::-1])
        h, w = rgb.shape[:2]
        s = min(256 / w, 192 / h)
        heat, pafs, _ = est.infer_maps(cv2.resize(rgb, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA))
        maps.append((heat, pafs))
    return maps


def photo_maps(folder: Path, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    est = create_estimator("openpose-film", threads=2)
    maps = []
    for k, p in enumerate(sorted((folder / "images").glob("*.jpg"))[:n]):
        heat, pafs, _ = est.infer_maps(simulate(load_image(p), 2, rng=k))
        maps.append((heat, pafs))
    return maps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default="3beef98", help="the revision to compare with (default 3beef98: before the "
                                                        "vectorised grouping)")
    ap.add_argument("--video", default="bench_out/stream/film_640x480_L2.mp4",
                    help="a covered video (benchmarks/stream/stream_speed.py makes this one)")
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--photos", type=int, default=60)
    args = ap.parse_args()
    old_paf = module_at(args.before, "src/shadowpose/pose/paf.py", "paf_before",
                        {"from .keypoints import": "from shadowpose.pose.keypoints import"})
    old_openpose = module_at(args.before, "src/shadowpose/pose/openpose.py", "openpose_before",
                             {"from ..": "from shadowpose.", "from .": "from shadowpose.pose."})

    def before(heat, pafs, cfg):
        mh, mw = heat.shape[1] * 4, heat.shape[2] * 4
        return old_paf.group_people(old_openpose._resize_stack(heat, mw, mh), old_openpose._resize_stack(pafs, mw, mh),
                                    old_paf.PafConfig(**vars(cfg)))

    def now(heat, pafs, cfg):
        mh, mw = heat.shape[1] * 4, heat.shape[2] * 4
        both = _resize_stack(np.concatenate([heat, pafs]), mw, mh)
        return group_people(both[:NUM_COCO18], both[NUM_COCO18:], cfg)

    sets = [("covered video, openpose-film-fast, 256x192 (`run`)", video_maps(Path(args.video)))]
    if (Path(args.data) / "images").is_dir():
        sets.append((f"{args.photos} COCO photos through 2 layers, openpose-film, 432x368", photo_maps(Path(args.data),
                                                                                                      args.photos)))
    print(f"grouping (maps → people), revision {args.before} against this checkout, ms per frame (best of 3)\n")
    print("| maps | frames | people | before ms | now ms | speed-up | same people |")
    print("|---|---|---|---|---|---|---|")
    for label, maps in sets:
        cfg = PafConfig()
        same, people = True, 0
        for heat, pafs in maps:
            a, b = before(heat, pafs, cfg), now(heat, pafs, cfg)
            people += len(b)
            same &= len(a) == len(b) and all(np.array_equal(ka, kb) and sa == sb for (ka, sa), (kb, sb) in zip(a, b))
        times = {}
        for name, fn in (("before", before), ("now", now)):
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                for heat, pafs in maps:
                    fn(heat, pafs, cfg)
                best = min(best, (time.perf_counter() - t0) / len(maps) * 1e3)
            times[name] = best
        print(f"| {label} | {len(maps)} | {people} | {times['before']:.2f} | {times['now']:.2f} | "
              f"{times['before'] / times['now']:.1f}x | {'yes' if same else 'NO'} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
