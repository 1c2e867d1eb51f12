"""The project's fixed COCO split: a photo whose COCO image id is divisible by 5 is a
**test** photo, never used in training; evaluations and reports default to the test photos."""

from __future__ import annotations

import os
from pathlib import Path


TEST_SPLIT_MODULUS = 5
SPLITS = ("test", "train", "all")


def split_of(image_id: int) -> str:
    """``"test"`` if the COCO image id is divisible by 5, else ``"train"``."""
    return "test" if int(image_id) % TEST_SPLIT_MODULUS == 0 else "train"


def in_split(image_id: int, split: str) -> bool:
    """Whether a COCO image id belongs to ``split`` (``"test"``, ``"train"`` or ``"all"``)."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r} (choose from {', '.join(SPLITS)})")
    return split == "all" or split_of(image_id) == split


def coco_id_from_name(path: str | os.PathLike) -> int | None:
    """The COCO image id in a COCO file name (``000000000036.jpg`` → 36), or None."""
    stem = Path(path).stem
    return int(stem) if stem.isdigit() else None
