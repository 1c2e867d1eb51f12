"""Writing pair folders: ``shadowpose simulate INPUT_DIR --layers 1 2 3 --seed S --out OUT``.

Each input image gets one film of :data:`~shadowpose.film.params.MAX_LAYERS` layers,
sampled from a generator seeded by (seed, CRC-32 of the image's stem); its first n layers
make shadow_L{n}. So an image's 1-, 2- and 3-layer versions are the same film with layers
added, results do not depend on which other images are in the folder, and a re-run —
or a resumed one — reproduces every file. Files that already exist are not rendered
again (an interrupted run continues where it stopped); meta.csv and annotations.json are
rewritten at the end.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..data import coco_id_from_name, in_split
from ..errors import InputError
from ..io import atomic_path, load_image, write_image, write_json
from ..pose.formats import CocoGroundTruth
from . import FILM_VERSION, MAX_LAYERS, render, sample_fields, sample_params
from .params import DEFAULT_RANGES, FilmRanges


def image_rng(seed: int, stem: str) -> np.random.Generator:
    """The generator of one image's film: seeded by (seed, CRC-32 of the stem)."""
    return np.random.default_rng([int(seed), zlib.crc32(stem.encode("utf-8"))])


def image_film(seed: int, stem: str, ranges: FilmRanges = DEFAULT_RANGES):
    """The film of one image (all MAX_LAYERS layers) and the generator to draw its noise fields from."""
    g = image_rng(seed, stem)
    return sample_params(g, MAX_LAYERS, ranges), g


@dataclass
class SimulateResult:
    n_images: int
    n_rendered: int
    n_skipped_existing: int
    out: Path


def _select(paths: Sequence[Path], gt: CocoGroundTruth | None, split: str) -> list[Path]:
    if split == "all":
        return list(paths)
    chosen = []
    for p in paths:
        image_id = gt.image_id(p) if gt is not None else coco_id_from_name(p)
        if image_id is None:
            raise InputError(f"{p}: cannot tell its COCO image id for --split {split} (give --gt, or use --split all)")
        if in_split(image_id, split):
            chosen.append(p)
    if not chosen:
        raise InputError(f"no input image is in the {split} split")
    return chosen


def rekey_annotations(gt: CocoGroundTruth, paths: Sequence[Path]) -> dict:
    """The ground truth of ``paths`` only, with file names changed to ``<stem>.png``."""
    ids = {gt.image_id(p): p for p in paths}
    doc = {k: v for k, v in gt.data.items() if k not in ("images", "annotations")}
    doc["images"] = [dict(im, file_name=f"{ids[im['id']].stem}.png") for im in gt.data["images"] if im["id"] in ids]
    doc["annotations"] = [a for a in gt.data["annotations"] if a["image_id"] in ids]
    return doc


def simulate_folder(
    paths: Sequence[Path],
    out: str | os.PathLike,
    layers: Sequence[int] = (1, 2, 3),
    seed: int = 0,
    gt: CocoGroundTruth | None = None,
    split: str = "all",
    ranges: FilmRanges = DEFAULT_RANGES,
    progress: bool = True,
    extra_columns: Mapping[str, Mapping] | None = None,
    film_key: Mapping[str, str] | None = None,
) -> SimulateResult:
    """Write a pair folder for ``paths`` (see :mod:`shadowpose.data` for the layout).

    Args:
        extra_columns: stem → further meta.csv columns of that image (e.g. distance, clutter).
        film_key: stem → the name whose film is drawn (default: the stem itself), so that
            variants of one photo can share one film.

    Raises:
        InputError: a bad image, stems that collide, a layer count out of 1..3, or an
            image missing from ``gt``.
    """
    layers = sorted(set(int(n) for n in layers))
    if not layers or layers[0] < 1 or layers[-1] > MAX_LAYERS:
        raise InputError(f"--layers must be between 1 and {MAX_LAYERS}, got {layers}")
    seen: dict[str, Path] = {}
    for p in paths:
        if p.stem in seen:
            raise InputError(f"{p}: has the same stem as {seen[p.stem]}; pair folders are keyed by stem")
        seen[p.stem] = p
    if gt is not None:
        for p in paths:
            gt.image_id(p)  # fail before any work if an image is not in the ground truth
    paths = _select(paths, gt, split)
    out = Path(out)
    layers = _check_manifest(out, seed, ranges, layers)
    dirs = {0: out / "clear", **{n: out / f"shadow_L{n}" for n in layers}}
    for d in dirs.values():
        d.mkdir(parents=True, exist_ok=True)

    rows: list[dict] = []
    rendered = skipped = 0
    for path in tqdm(paths, desc="simulate", unit="img", disable=not progress or None, file=sys.stderr):
        stem = path.stem
        targets = {n: d / f"{stem}.png" for n, d in dirs.items()}
        film, g = image_film(seed, (film_key or {}).get(stem, stem), ranges)
        todo = [n for n, t in targets.items() if not t.exists()]
        if todo:
            clear = load_image(path)
            fields = sample_fields(g, film, clear.shape[0], clear.shape[1])
            if 0 in todo:
                write_image(targets[0], clear)
            for n in layers:
                if n in todo:
                    write_image(targets[n], render(clear, film.with_layers(n), fields))
            rendered += 1
        else:
            skipped += 1
        for n in layers:
            row = {"name": f"{stem}.png", "layers": n, "seed": seed}
            row.update({k: v for k, v in film.with_layers(n).to_row().items() if k != "n_layers"})
            row.update((extra_columns or {}).get(stem, {}))
            rows.append(row)

    _write_meta(out / "meta.csv", rows)
    if gt is not None:
        write_json(out / "annotations.json", rekey_annotations(gt, paths))
    return SimulateResult(len(paths), rendered, skipped, out)


MANIFEST = "simulate.json"


def _check_manifest(out: Path, seed: int, ranges: FilmRanges, layers: list[int]) -> list[int]:
    """Refuse to add to a pair folder made with another seed, film version or ranges; returns
    the layer counts the folder will hold (those made before and those asked for now)."""
    from dataclasses import asdict

    path = out / MANIFEST
    want = {"film_version": FILM_VERSION, "seed": int(seed), "ranges": asdict(ranges)}
    if path.exists():
        try:
            have = json.loads(path.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            have = None
        if not isinstance(have, dict) or not isinstance(have.get("ranges", {}), dict) \
                or not isinstance(have.get("layers", []), list) \
                or not all(type(n) is int for n in have.get("layers", [])):
            raise InputError(f"{path}: damaged (not the settings a pair folder was made with); delete the folder "
                             "or choose another --out")
        # folders made before the severity scale existed were made at severity 1
        have_ranges = {"severity": 1.0,
                       **{k: tuple(v) if isinstance(v, list) else v for k, v in have.get("ranges", {}).items()}}
        if have.get("film_version") != want["film_version"] or have.get("seed") != want["seed"] \
                or have_ranges != want["ranges"]:
            # (repr: the manifest's values are whatever the file holds; the message stays one line)
            raise InputError(f"{out}: was made with film {have.get('film_version')!r}, seed {have.get('seed')!r} "
                             f"(and its ranges); use the same settings to add to it, or another --out")
        layers = sorted(set(layers) | set(have.get("layers", [])))
    write_json(path, {**want, "layers": layers}, indent=1)
    return layers


def _write_meta(path: Path, rows: list[dict]) -> None:
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")


def film_figure(images: Sequence[np.ndarray], out: str | os.PathLike, seed: int = 0,
                names: Sequence[str] | None = None, dpi: int = 110, ranges: FilmRanges = DEFAULT_RANGES) -> Path:
    """A grid figure: one row per image, columns clear / 1 / 2 / 3 layers (PNG).

    Each image's film is drawn as in :func:`simulate_folder` (same seed and stem → same
    film), so the figure shows images of the pair folder.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(names) if names is not None else [f"image{i}" for i in range(len(images))]
    rows = len(images)
    aspect = float(np.mean([im.shape[0] / im.shape[1] for im in images])) if images else 0.75
    fig, axes = plt.subplots(rows, 4, figsize=(12, rows * (3.0 * aspect + 0.45) + 0.5), squeeze=False)
    for r, (img, name) in enumerate(zip(images, names)):
        film, g = image_film(seed, Path(name).stem, ranges)
        fields = sample_fields(g, film, img.shape[0], img.shape[1])
        for c in range(4):
            ax = axes[r, c]
            shown = img if c == 0 else render(img, film.with_layers(c), fields)
            ax.imshow(shown)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title("clear" if c == 0 else f"{c} layer{'s' if c > 1 else ''}")
            if c > 0:
                f = film.with_layers(c)
                ax.set_xlabel(f"unscattered {f.ballistic_fraction():.2f}, haze/layer "
                              + "/".join(f"{l.haze:.2f}" for l in f.layers), fontsize=7)
    fig.suptitle(f"shadowpose film model {FILM_VERSION} (seed {seed})", fontsize=10)
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return out
