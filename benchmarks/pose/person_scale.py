"""How large a person the film networks see best: accuracy against the person's size in the network input (issue 40, item 2).

Usage (about 10 minutes on 2 cores):
    .venv/bin/python benchmarks/pose/person_scale.py [--coco ../shared/data/coco_person] [--lspet ../shared/data/lspet]
        [--sizes 48 64 ... 288] [--layers 0 2] [--backends openpose-film-fast openpose-film openpose]
        [--out bench_out/person_scale]

The people no pose training run saw with their labelled joints: every person of the COCO test
split with at least 10 labelled keypoints, and LSPET's held-out photos (every 25th, the trainers'
validation part). Each photo goes through ``--layers`` of the default film family at its own
resolution (seed: the photo's index; 0 layers: the clear photo), then is scaled so that the
person's *body extent* — the larger side of the box of their labelled body joints, shoulders to
ankles — is S pixels, and a window of a 320x240 box (turned to the person's box) centred on the
person is cut out (grey where it leaves the photo) and given to the network at exactly that box,
so the network sees the person at S px. Only people at least S px in the photo are used at S (the
photo is never enlarged: an upscaled small person is a blurred one, another question).

PCK@0.1 over the 12 body joints (shoulders, elbows, wrists, hips, knees, ankles; 0.1 × the
body extent) of the detection that finds most of them. Prints a Markdown table (rows: sizes,
columns: backend × layers, with the number of people at each size) and writes
OUT/person_scale.json and the figure OUT/person_scale.png.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

#: COCO-17 indices of the body joints LSP labels too (shoulders … ankles)
BODY = tuple(range(5, 17))
BOX = (320, 240)   # (long side, short side) of the network input: --quality balanced's box
GREY = 128


def people(coco: Path, lspet: Path) -> list[tuple[str, Path, np.ndarray]]:
    """(name, photo, (12, 3) body joints x, y, labelled) of every held-out person."""
    from shadowpose.data import in_split
    from shadowpose.pose.formats import CocoGroundTruth
    from shadowpose.pose.keypoints import coco18_to_coco17
    from shadowpose.pose.trainset import lspet_people

    out = []
    gt = CocoGroundTruth(coco / "person_keypoints.json")
    for path in sorted((coco / "images").glob("*.jpg")):
        image_id = gt.image_id(path)
        if image_id is None or not in_split(image_id, "test"):
            continue
        for k, a in enumerate(gt.annotations(image_id)):
            kp = np.asarray(a["keypoints"], np.float32).reshape(17, 3)
            if a.get("iscrowd", 0) or (kp[:, 2] > 0).sum() < 10:
                continue
            out.append((f"{path.stem}#{k}", path, kp[list(BODY)]))
    doc = json.loads((lspet / "joints.json").read_text())
    for k, entry in enumerate(doc["images"]):
        if k % 25 == 24:
            kp = coco18_to_coco17(lspet_people(entry["joints_xyv"])[0])
            out.append((entry["file_name"], lspet / "images" / entry["file_name"], kp[list(BODY)]))
    return [(n, p, kp) for n, p, kp in out if (kp[:, 2] > 0).sum() >= 6]


def extent(kp: np.ndarray) -> float:
    """The larger side (px) of the box of the labelled joints."""
    xy = kp[kp[:, 2] > 0, :2]
    return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1])))


def window(img: np.ndarray, kp: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The photo scaled so the person's extent is ``size`` px, cut to the box around them
    (turned to the person's box), and the joints in the window's pixels."""
    f = size / extent(kp)
    small = cv2.resize(img, (max(1, round(img.shape[1] * f)), max(1, round(img.shape[0] * f))),
                       interpolation=cv2.INTER_AREA)
    xy = kp[kp[:, 2] > 0, :2] * f
    tall = np.ptp(xy[:, 1]) >= np.ptp(xy[:, 0])
    w, h = (BOX[1], BOX[0]) if tall else BOX
    cx, cy = (xy.min(axis=0) + xy.max(axis=0)) / 2
    x0, y0 = int(round(cx - w / 2)), int(round(cy - h / 2))
    canvas = np.full((h, w, 3), GREY, np.uint8)
    sx0, sy0 = max(0, x0), max(0, y0)
    sx1, sy1 = min(small.shape[1], x0 + w), min(small.shape[0], y0 + h)
    if sx1 > sx0 and sy1 > sy0:
        canvas[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = small[sy0:sy1, sx0:sx1]
    moved = kp.copy()
    moved[:, :2] = kp[:, :2] * f - (x0, y0)
    return canvas, moved


def body_pck(kp: np.ndarray, found, alpha: float = 0.1) -> tuple[int, int]:
    """(correct, labelled) body joints of the detection that gets most of them right."""
    from shadowpose.pose.keypoints import coco18_to_coco17

    labelled = kp[:, 2] > 0
    thr = alpha * extent(kp)
    best = 0
    for person in found:
        d = coco18_to_coco17(person.keypoints)[list(BODY)]
        ok = labelled & (d[:, 2] > 0) & (np.hypot(d[:, 0] - kp[:, 0], d[:, 1] - kp[:, 1]) <= thr)
        best = max(best, int(ok.sum()))
    return best, int(labelled.sum())


def figure(path: Path, sizes, table, counts) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from shadowpose.io.reports import save_figure

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for key, curve in table.items():
        ax.plot(sizes, [curve[s] for s in sizes], marker="o", label=key)
    ax.set_xlabel("the person's body extent in the network input (px)")
    ax.set_ylabel("PCK@0.1, body joints")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax2 = ax.twiny()
    ax2.set_xlim(ax.get_xlim())
    ax2.set_xticks(sizes, [str(counts[s]) for s in sizes], fontsize=6)
    ax2.set_xlabel("people measured at that size", fontsize=7)
    return save_figure(fig, path, "Accuracy against the person's size in the network input")


def main() -> int:
    from tqdm import tqdm

    from shadowpose.film.families import render_family
    from shadowpose.io import load_image
    from shadowpose.pose import create_estimator

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--coco", type=Path, default=Path("../shared/data/coco_person"))
    ap.add_argument("--lspet", type=Path, default=Path("../shared/data/lspet"))
    ap.add_argument("--sizes", nargs="+", type=int, default=[48, 64, 80, 96, 128, 160, 192, 224, 256, 288])
    ap.add_argument("--layers", nargs="+", type=int, default=[0, 2])
    ap.add_argument("--backends", nargs="+", default=["openpose-film-fast", "openpose-film", "openpose"])
    ap.add_argument("--paired", type=int, default=192, metavar="PX",
                    help="also the curve of the same people at every size: those at least PX in their photo (default 192)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/person_scale"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    held_out = people(args.coco, args.lspet)
    nets = {b: {shape: create_estimator(b, net_resolution=f"{shape[0]}x{shape[1]}", box="fixed")
                for shape in ((BOX[0], BOX[1]), (BOX[1], BOX[0]))} for b in args.backends}
    hits = {(b, n, s): [0, 0] for b in args.backends for n in args.layers for s in args.sizes}
    paired = {(b, n, s): [0, 0] for b in args.backends for n in args.layers for s in args.sizes if s <= args.paired}
    n_paired = 0
    counts = {s: 0 for s in args.sizes}
    photos: dict[tuple[Path, int], np.ndarray] = {}
    for i, (name, path, kp) in enumerate(tqdm(held_out, desc="people", unit="person")):
        for n in args.layers:
            if (path, n) not in photos:
                clear = load_image(path)
                photos[(path, n)] = clear if n == 0 else render_family("default", clear, n, np.random.default_rng(i))
        n_paired += extent(kp) >= args.paired
        for s in args.sizes:
            if extent(kp) < s:
                continue
            counts[s] += 1
            for n in args.layers:
                img, moved = window(photos[(path, n)], kp, s)
                for b in args.backends:
                    found = nets[b][(img.shape[1], img.shape[0])].predict(img)
                    c, m = body_pck(moved, found)
                    hits[(b, n, s)][0] += c
                    hits[(b, n, s)][1] += m
                    if extent(kp) >= args.paired and s <= args.paired:
                        paired[(b, n, s)][0] += c
                        paired[(b, n, s)][1] += m
        photos = {k: v for k, v in photos.items() if k[0] == path}   # one photo's films at a time
    table = {f"{b}, {'clear' if n == 0 else f'{n} layers'}": {s: round(hits[(b, n, s)][0] / max(1, hits[(b, n, s)][1]), 3)
                                                               for s in args.sizes}
             for b in args.backends for n in args.layers}
    same = {key: {s: round(paired[(b, n, s)][0] / max(1, paired[(b, n, s)][1]), 3) for s in args.sizes if s <= args.paired}
            for key, (b, n) in zip(table, [(b, n) for b in args.backends for n in args.layers])}
    (args.out / "person_scale.json").write_text(json.dumps({"people": len(held_out), "counts": counts,
                                                            "pck": table, "paired_people": n_paired,
                                                            "paired_pck": same}, indent=1))
    figure(args.out / "person_scale.png", args.sizes, table, counts)
    print("| body extent (px) | people | " + " | ".join(table) + " |")
    print("|---|---|" + "---|" * len(table))
    for s in args.sizes:
        print(f"| {s} | {counts[s]} | " + " | ".join(f"{curve[s]:.3f}" for curve in table.values()) + " |")
    print(f"\nThe same {n_paired} people (at least {args.paired} px in their photo) at every size:\n")
    print("| body extent (px) | " + " | ".join(same) + " |")
    print("|---|" + "---|" * len(same))
    for s in [s for s in args.sizes if s <= args.paired]:
        print(f"| {s} | " + " | ".join(f"{curve[s]:.3f}" for curve in same.values()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
