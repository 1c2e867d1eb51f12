"""How the film moves and loses keypoints: the noise model the signals' geometry benchmark draws from.

Usage (nothing else running; about 2 minutes on 2 cores):
    .venv/bin/python benchmarks/signals/keypoint_noise.py [--data ../shared/data/coco_person]
        [--lspet ../shared/data/lspet] [--videos V ...] [--backend openpose-film-fast]
        [--out benchmarks/signals/noise_model.json]

Images no pose network here trained on: the COCO test-split photos (image id divisible by
5), LSPET's held-out photos (every 25th: the trainer's validation part) and every 5th frame
of the three shared videos no training run saw (two lab views and the NTU indoor clip, as
benchmarks/stream/video_people.py). Each goes through `run`'s default network (`openpose-film-fast` at 256x192, as the pipeline fits a
frame into its work box) clear and through one film of the default simulator at 1, 2 and 3
layers (severity 1, seed per photo). Each person the network finds on the clear photo is
matched to the covered photo's person nearest it (mean distance of their common keypoints,
in torso lengths, below 0.5); then, per keypoint and layer count:

- ``dropout``: the share of keypoints found on the clear photo and not on the covered one
  (a person not matched at all counts for all their keypoints: ``person_missed``);
- ``sd``: the robust standard deviation (1.4826 x the median absolute deviation) of the
  displacement in x and in y, in units of the clear person's torso length (shoulders' middle
  to hips' middle), so that it applies at any distance;

binned by the clear person's torso length in the network's input pixels (below 20, 20-40,
above 40: the size the blur of the film acts on). The network on clear photos against itself
is the reference, as the signals compare a covered camera with its clear twin. Writes the
model as JSON (committed: benchmarks/signals/noise_model.json) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shadowpose.data.split import coco_id_from_name, split_of
from shadowpose.film import simulate
from shadowpose.io.images import load_image as read_image
from shadowpose.io.images import iter_image_paths
from shadowpose.pose import create_estimator
from shadowpose.signals.body import torso_length
from shadowpose.stream.pipeline import RUN_BACKEND, RUN_NET_RESOLUTION

LAYERS = (1, 2, 3)
#: torso length in the network's input pixels: the bins' upper edges
SIZE_BINS = (20.0, 40.0, float("inf"))
MATCH_TORSOS = 0.5
VIDEOS = ("../shared/data/videos/lab_1person_cam2.mp4", "../shared/data/videos/lab_1person_cam4.mp4",
          "../shared/data/videos/indoor_1person.avi")
FRAME_STEP = 5


def held_out_images(coco: str, lspet: str, videos) -> list:
    """(name, loader) of every held-out image (see the module's text)."""
    import cv2

    out = [(p.name, lambda p=p: read_image(p)) for p in iter_image_paths([Path(coco) / "images"])
           if (i := coco_id_from_name(p)) is not None and split_of(i) == "test"]
    if lspet:
        doc = json.loads((Path(lspet) / "joints.json").read_text())
        for k, entry in enumerate(doc["images"]):
            if k % 25 == 24:
                path = Path(lspet) / "images" / entry["file_name"]
                out.append((path.name, lambda p=path: read_image(p)))
    for v in videos:
        cap = cv2.VideoCapture(v)
        k = 0
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            if k % FRAME_STEP == 0:
                out.append((f"{Path(v).stem}#{k}", lambda f=bgr[:, :, ::-1].copy(): f))
            k += 1
        cap.release()
    return out


def size_bin(torso_net_px: float) -> int:
    return next(k for k, edge in enumerate(SIZE_BINS) if torso_net_px < edge)


def match(clear, covered, unit: float):
    """The covered person nearest a clear one (mean distance of common keypoints, torso units), or None."""
    best, best_d = None, MATCH_TORSOS
    a = clear.keypoints
    for p in covered:
        b = p.keypoints
        both = (a[:, 2] > 0) & (b[:, 2] > 0)
        if both.sum() < 3:
            continue
        d = float(np.mean(np.hypot(*(a[both, :2] - b[both, :2]).T))) / unit
        if d < best_d:
            best, best_d = p, d
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="../shared/data/coco_person")
    ap.add_argument("--backend", default=RUN_BACKEND)
    ap.add_argument("--lspet", default="../shared/data/lspet", help="'' to leave LSPET out")
    ap.add_argument("--videos", nargs="*", default=list(VIDEOS), help="videos whose every 5th frame is used")
    ap.add_argument("--out", default="benchmarks/signals/noise_model.json")
    args = ap.parse_args()
    photos = held_out_images(args.data, args.lspet, args.videos)
    if not photos:
        raise SystemExit(f"{args.data}: no held-out photos")
    w, h = (int(v) for v in RUN_NET_RESOLUTION.split("x"))
    est = create_estimator(args.backend, net_resolution=RUN_NET_RESOLUTION)
    # per layer count, size bin: displacements (n, 18, 2) with nan where not both found; found flags
    disp = {(n, b): [] for n in LAYERS for b in range(len(SIZE_BINS))}
    found = {(n, b): [] for n in LAYERS for b in range(len(SIZE_BINS))}
    missed = {(n, b): [0, 0] for n in LAYERS for b in range(len(SIZE_BINS))}
    for k, (name, load) in enumerate(tqdm(photos, desc="images", unit="image", file=sys.stderr)):
        rgb = load()
        scale = min(w / rgb.shape[1], h / rgb.shape[0], 1.0)
        clear = est.predict(rgb)
        covered = {n: est.predict(simulate(rgb, n, rng=[k, n])) for n in LAYERS}
        for person in clear:
            unit = torso_length(person.keypoints.astype(np.float64))
            if unit is None or (person.keypoints[:, 2] > 0).sum() < 6:
                continue
            b = size_bin(unit * scale)
            for n in LAYERS:
                missed[(n, b)][1] += 1
                other = match(person, covered[n], unit)
                if other is None:
                    missed[(n, b)][0] += 1
                    continue
                a, c = person.keypoints, other.keypoints
                d = np.full((18, 2), np.nan)
                both = (a[:, 2] > 0) & (c[:, 2] > 0)
                d[both] = (c[both, :2] - a[both, :2]) / unit
                disp[(n, b)].append(d)
                found[(n, b)].append(np.stack([a[:, 2] > 0, c[:, 2] > 0], axis=1))
    model = {"backend": args.backend, "net_resolution": RUN_NET_RESOLUTION, "images": len(photos),
             "size_bins_net_px": [e if np.isfinite(e) else None for e in SIZE_BINS], "film": "default simulator, severity 1",
             "command": "benchmarks/signals/keypoint_noise.py " + " ".join(sys.argv[1:]), "layers": {}}
    print("| layers | torso in net px | people | person missed | keypoint dropout (median over keypoints) | "
          "displacement sd (torso units, median over keypoints) |")
    print("|---|---|---|---|---|---|")
    for n in LAYERS:
        model["layers"][str(n)] = []
        for b, edge in enumerate(SIZE_BINS):
            people = missed[(n, b)][1]
            entry = {"people": people, "person_missed": missed[(n, b)][0] / people if people else None,
                     "dropout": None, "sd": None}
            if disp[(n, b)]:
                D = np.stack(disp[(n, b)])
                F = np.stack(found[(n, b)])
                clear_found = F[:, :, 0].sum(axis=0)
                lost = (F[:, :, 0] & ~F[:, :, 1]).sum(axis=0)
                entry["dropout"] = [round(float(x), 4) for x in np.where(clear_found > 0, lost / np.maximum(clear_found, 1), np.nan)]
                med = np.nanmedian(D, axis=0)
                mad = np.nanmedian(np.abs(D - med), axis=0) * 1.4826
                entry["sd"] = [[round(float(v), 4) for v in row] for row in mad]
            model["layers"][str(n)].append(entry)
            lo = 0 if b == 0 else SIZE_BINS[b - 1]
            label = f"{lo:g}-{edge:g}" if np.isfinite(edge) else f"{lo:g}+"
            drop = np.nanmedian(entry["dropout"]) if entry["dropout"] else float("nan")
            sd = np.nanmedian(np.array(entry["sd"], float)) if entry["sd"] else float("nan")
            pm = entry["person_missed"]
            print(f"| {n} | {label} | {people} | {pm if pm is None else round(pm, 3)} | {drop:.3f} | {sd:.3f} |")
    Path(args.out).write_text(json.dumps(model, indent=1) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
