"""The paper's conditions as pair folders: two distances and a background-clutter label.

Each photo of a COCO-style folder at two *distances*: ``2m`` as taken and ``4m`` with the
scene shrunk to half its size in the middle of a canvas of the original size (padded with the
photo's mean colour; keypoints, boxes and areas transformed with it), and a *background
clutter* label: the edge density (Canny edges per pixel) outside the people's boxes,
``cluttered`` above the median of the photos, ``plain`` at or below it — a proxy for the
paper's public vs private spaces. Both variants of a photo share one simulated film;
``distance``, ``clutter`` and ``edge_density`` are meta.csv columns, so
``shadowpose evaluate PAIRS --group-by distance clutter`` gives the paper's tables.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from ..data import in_split
from ..errors import InputError
from ..film.dataset import simulate_folder
from ..io import iter_image_paths, load_image, write_image, write_json
from ..pose.formats import CocoGroundTruth

DISTANCES = {"2m": 1.0, "4m": 0.5}   # the paper's distances; 4 m = half the size of 2 m


def shrink_on_canvas(rgb: np.ndarray, scale: float) -> tuple[np.ndarray, tuple[float, float, int, int]]:
    """The image shrunk by ``scale`` in the middle of a canvas of its size, padded with its mean
    colour. Returns (canvas, (sx, sy, ox, oy)): a point (x, y) moves to (x·sx + ox, y·sy + oy)."""
    h, w = rgb.shape[:2]
    nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
    small = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA)
    canvas = np.empty_like(rgb)
    canvas[:] = rgb.reshape(-1, 3).mean(axis=0).round().astype(np.uint8)
    oy, ox = (h - nh) // 2, (w - nw) // 2
    canvas[oy:oy + nh, ox:ox + nw] = small
    return canvas, (nw / w, nh / h, ox, oy)


def transform_annotation(ann: dict, sx: float, sy: float, ox: float, oy: float) -> dict:
    """A COCO person annotation moved with :func:`shrink_on_canvas` (segmentation dropped)."""
    out = {k: v for k, v in ann.items() if k != "segmentation"}
    kp = np.asarray(ann["keypoints"], np.float64).reshape(-1, 3)
    seen = kp[:, 2] > 0
    kp[seen, 0] = kp[seen, 0] * sx + ox
    kp[seen, 1] = kp[seen, 1] * sy + oy
    out["keypoints"] = [round(float(v), 2) if i % 3 < 2 else int(v) for i, v in enumerate(kp.ravel())]
    if "bbox" in ann:
        x, y, bw, bh = ann["bbox"]
        out["bbox"] = [x * sx + ox, y * sy + oy, bw * sx, bh * sy]
    if "area" in ann:
        out["area"] = float(ann["area"]) * sx * sy
    return out


def edge_density_outside_people(rgb: np.ndarray, boxes: list) -> float:
    """Canny edges per pixel outside the people's boxes (COCO [x, y, w, h]): the clutter proxy."""
    gray = cv2.GaussianBlur(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), (5, 5), 1.0)
    edges = cv2.Canny(gray, 50, 150) > 0
    outside = np.ones(edges.shape, bool)
    for x, y, w, h in boxes:
        outside[max(0, int(y)):int(np.ceil(y + h)), max(0, int(x)):int(np.ceil(x + w))] = False
    n = int(outside.sum())
    return float(edges[outside].sum() / n) if n else 0.0


def build_condition_pairs(data: str | Path, out: str | Path, split: str = "test", limit: int | None = None,
                          seed: int = 0, progress: bool = True) -> Path:
    """The distance × clutter pair folder OUT/pairs of the photos of a COCO-style folder's
    ``split`` (the first ``limit``), films seeded by ``seed`` (see the module docstring)."""
    data, out = Path(data), Path(out)
    gt_path = data / "person_keypoints.json"
    if not (data / "images").is_dir() or not gt_path.is_file():
        raise InputError(f"{data}: not a COCO-style folder (needs images/ and person_keypoints.json)")
    gt = CocoGroundTruth(gt_path)
    every = list(iter_image_paths([data / "images"]))
    photos = [p for p in every if in_split(gt.image_id(p), split)]
    photos = photos[:limit] if limit else photos
    if not photos:
        raise InputError(f"{data / 'images'}: no photo of the {split} split (COCO ids divisible by 5 are "
                         f"the test split; --split all uses every photo)")
    if progress:
        # a folder of one's own photos silently shrinking to its test split would surprise
        print(f"reproduce: {len(photos)} of the {len(every)} photos in {data / 'images'} "
              f"({split} split{f', first {limit}' if limit else ''})", file=sys.stderr)
    src = out / "source"
    src.mkdir(parents=True, exist_ok=True)
    images, annotations, density, sources, film_key = [], [], {}, [], {}
    for photo in photos:
        image_id = gt.image_id(photo)
        anns = gt.annotations(image_id)
        rgb = load_image(photo)
        h, w = rgb.shape[:2]
        density[photo.stem] = edge_density_outside_people(rgb, [a["bbox"] for a in anns if "bbox" in a])
        for k, (dist, scale) in enumerate(DISTANCES.items()):
            target = src / f"{photo.stem}_{dist}.png"
            canvas, (sx, sy, ox, oy) = (rgb, (1.0, 1.0, 0, 0)) if scale == 1.0 else shrink_on_canvas(rgb, scale)
            if not target.exists():
                write_image(target, canvas)
            new_id = image_id * 10 + k + 1
            images.append(dict(gt.images[image_id], id=new_id, file_name=target.name, width=w, height=h))
            annotations += [dict(transform_annotation(a, sx, sy, ox, oy), image_id=new_id, id=int(a["id"]) * 10 + k + 1)
                            for a in anns]
            sources.append(target)
            film_key[target.stem] = photo.stem
    median = float(np.median(list(density.values())))
    columns = {}
    for t in sources:
        stem, dist = t.stem.rsplit("_", 1)
        d = density[stem]
        columns[t.stem] = {"distance": dist, "clutter": "cluttered" if d > median else "plain",
                           "edge_density": round(d, 5)}
    doc = {k: v for k, v in gt.data.items() if k not in ("images", "annotations")}
    doc.update(images=images, annotations=annotations)
    write_json(src / "person_keypoints.json", doc)
    pairs = out / "pairs"
    simulate_folder(sources, pairs, seed=seed, gt=CocoGroundTruth(src / "person_keypoints.json"),
                    progress=progress, extra_columns=columns, film_key=film_key)
    write_json(pairs / "clutter.json", {"proxy": "Canny(50, 150) edges per pixel outside the person boxes, "
                                                 "5x5 Gaussian blur first", "median": median,
                                        "photos": {k: round(v, 5) for k, v in density.items()}}, indent=1)
    return pairs
