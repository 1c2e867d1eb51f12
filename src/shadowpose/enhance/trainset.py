"""Training pairs made on the fly: clear photos through freshly sampled film.

Every item is drawn from a generator seeded by (seed, epoch, index), so the data of a
step does not depend on worker processes, on where a run was resumed, or on how many
processes share the work — the basis of exact resumption.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from ..data import coco_id_from_name, in_split
from ..errors import InputError
from ..film import DEFAULT_RANGES, FilmRanges, severity_ranges, simulate
from ..io import iter_image_paths, load_image
from ..io.files import resolved
from .batch import MIN_SIDE


def training_images(dirs: Sequence[str | Path], exclude_test_split_of: Sequence[str | Path] = ()) -> list[Path]:
    """Image files of ``dirs``; photos of the COCO test split (id % 5 == 0) are dropped from
    the folders listed in ``exclude_test_split_of``."""
    paths = iter_image_paths(dirs)
    guarded = {resolved(d) for d in exclude_test_split_of}
    out = []
    for p in paths:
        if resolved(p.parent) in guarded:
            image_id = coco_id_from_name(p)
            if image_id is None or not in_split(image_id, "train"):
                continue
        out.append(p)
    if not out:
        raise InputError("no training images left after removing the test split")
    return out


def _report_small(small: Sequence[tuple[Path, np.ndarray]], what: str, any_left: bool) -> None:
    """Say that training ``what`` below the enhancers' minimum side were skipped (enlarged to
    the crop, a 3x3 photo is a few flat colours, nothing an enhancer learns from); none left
    to train on is an InputError."""
    if not small:
        return
    path, img = small[0]
    line = (f"{len(small)} training {what} smaller than {MIN_SIDE}x{MIN_SIDE} pixels (the enhancers' minimum), "
            f"e.g. {path} ({img.shape[1]}x{img.shape[0]})")
    if not any_left:
        raise InputError(f"no training {what} left: {line}")
    print(f"shadowpose: warning: skipped {line}", file=sys.stderr)


def _fit(img: np.ndarray, long_side: int) -> np.ndarray:
    h, w = img.shape[:2]
    s = long_side / max(h, w)
    if s >= 1:
        return img
    return cv2.resize(img, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)


def _prepare(img: np.ndarray, long_side: int, crop: int) -> np.ndarray:
    """At most ``long_side`` large; small photos enlarged so that the crop fits."""
    img = _fit(img, long_side)
    if min(img.shape[:2]) < crop:
        s = crop / min(img.shape[:2])
        img = cv2.resize(img, (int(np.ceil(img.shape[1] * s)), int(np.ceil(img.shape[0] * s))),
                         interpolation=cv2.INTER_CUBIC)
    return img


def _scale_and_flip(rng: np.random.Generator, images: Sequence[np.ndarray], crop: int) -> list[np.ndarray]:
    """The same random down-scale (the shorter side still covers ``crop``) and horizontal
    flip of equally sized images (draws two numbers from ``rng``)."""
    h, w = images[0].shape[:2]
    s = rng.uniform(crop / min(h, w), 1.0)
    if s < 1.0:
        size = (max(crop, round(w * s)), max(crop, round(h * s)))
        images = [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in images]
    if rng.uniform() < 0.5:
        images = [im[:, ::-1] for im in images]
    return [np.ascontiguousarray(im) for im in images]


def _crop_tensors(rng: np.random.Generator, images: Sequence[np.ndarray], crop: int) -> list[torch.Tensor]:
    """The same random ``crop`` x ``crop`` window of equally sized images, as (3, crop, crop)
    float tensors in [0, 1] (draws two numbers from ``rng``)."""
    h, w = images[0].shape[:2]
    y0 = int(rng.integers(0, h - crop + 1))
    x0 = int(rng.integers(0, w - crop + 1))
    return [torch.from_numpy(np.ascontiguousarray(im[y0:y0 + crop, x0:x0 + crop].transpose(2, 0, 1))).float() / 255.0
            for im in images]


class FilmPairs(torch.utils.data.Dataset):
    """(shadow, clear) crops: float tensors (3, crop, crop) in [0, 1].

    Images are kept in memory at ``long_side`` at most. An item: a random scale (so the
    shorter side still covers the crop), a random flip, a film of a random number of
    ``layers`` sampled within ``ranges`` — or, with ``severity`` (low, high), within the
    ranges of a severity drawn uniformly from it (:func:`shadowpose.film.severity_ranges`) —
    on the whole scaled image (the film acts on the camera's full frame), then the same
    random crop of both.

    Index with ``(epoch, i)`` (see :class:`shadowpose.runs.EpochBatchSampler`).
    """

    def __init__(self, paths: Sequence[Path], long_side: int = 480, crop: int = 256,
                 layers: Sequence[int] = (1, 2, 3), seed: int = 0, ranges: FilmRanges = DEFAULT_RANGES,
                 progress: bool = False, severity: tuple[float, float] | None = None) -> None:
        self.crop, self.layers, self.seed, self.ranges = int(crop), tuple(layers), int(seed), ranges
        # severity (1, 1) draws nothing extra, so existing configs keep their random streams
        self.severity = tuple(severity) if severity and tuple(severity) != (1.0, 1.0) else None
        self.images, small = [], []
        for p in tqdm(paths, desc="loading images", disable=not progress or None, file=sys.stderr):
            img = load_image(p)
            if min(img.shape[:2]) < MIN_SIDE:
                small.append((p, img))
                continue
            self.images.append(_prepare(img, long_side, crop))
        _report_small(small, "photos", bool(self.images))

    def __len__(self) -> int:
        return len(self.images)

    def __getitem__(self, key: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
        epoch, i = key
        rng = np.random.default_rng([self.seed, int(epoch), int(i)])
        (img,) = _scale_and_flip(rng, [self.images[i]], self.crop)
        layers = int(rng.choice(self.layers))
        ranges = severity_ranges(float(rng.uniform(*self.severity)), self.ranges) if self.severity else self.ranges
        shadow = simulate(img, layers, rng, ranges=ranges)
        shadow_t, clear_t = _crop_tensors(rng, [shadow, img], self.crop)
        return shadow_t, clear_t


class FixedPairs(torch.utils.data.Dataset):
    """(shadow, clear) crops of fixed image pairs — pair folders, RESIDE haze pairs (the
    paper's pre-training data) or rig pairs (:func:`shadowpose.data.open_pairs`).

    Both images of a pair get the same random scale, flip and crop (seeded by (seed, epoch,
    index), as :class:`FilmPairs`). Pairs whose name is a COCO id of the test split are
    dropped when ``exclude_test_split`` is set. Index with ``(epoch, i)``.
    """

    def __init__(self, roots: Sequence[str | Path], long_side: int = 480, crop: int = 256, seed: int = 0,
                 exclude_test_split: bool = True, progress: bool = False) -> None:
        from ..data import open_pairs

        self.crop, self.seed, self.long_side = int(crop), int(seed), int(long_side)
        pairs = []
        for root in roots:
            for pair in open_pairs(root):
                image_id = coco_id_from_name(pair.name)
                if exclude_test_split and image_id is not None and not in_split(image_id, "train"):
                    continue
                pairs.append(pair)
        if not pairs:
            raise InputError(f"no training pairs in {', '.join(map(str, roots))}")
        self.pairs = []
        cache: dict[Path, np.ndarray] = {}   # RESIDE: ten hazy images share one clear image
        small = []
        for pair in tqdm(pairs, desc="loading pairs", disable=not progress or None, file=sys.stderr):
            clear, shadow = pair.load()
            if min(clear.shape[:2]) < MIN_SIDE:
                small.append((pair.clear_path, clear))
                continue
            if pair.clear_path not in cache:
                cache[pair.clear_path] = _prepare(clear, self.long_side, self.crop)
            self.pairs.append((_prepare(shadow, self.long_side, self.crop), cache[pair.clear_path]))
        _report_small(small, "pairs", bool(self.pairs))

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, key: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
        epoch, i = key
        rng = np.random.default_rng([self.seed, int(epoch), int(i)])
        shadow, clear = _scale_and_flip(rng, self.pairs[i], self.crop)
        shadow_t, clear_t = _crop_tensors(rng, [shadow, clear], self.crop)
        return shadow_t, clear_t
