"""Pose estimation over many image files, writing OpenPose JSON or COCO results."""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from ..errors import InputError
from ..io import load_image, write_image, write_json
from . import PoseEstimator
from .draw import draw_people
from .formats import CocoGroundTruth, openpose_json_name, write_coco_results, write_openpose_json
from .keypoints import Person

FORMATS = ("openpose", "coco")


@dataclass
class BatchResult:
    """What :func:`estimate_files` did."""

    n_images: int = 0
    n_people: int = 0
    failed: list[tuple[Path, str]] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)


def image_id_map_path(results_path: Path) -> Path:
    """Where the name → image id map is written beside a COCO results file without --gt."""
    return results_path.with_name(results_path.stem + ".image_ids.json")


def _check_unique_stems(paths: Sequence[Path], what: str) -> None:
    seen: dict[str, Path] = {}
    for p in paths:
        if p.stem in seen:
            raise InputError(f"{p}: has the same name stem as {seen[p.stem]}; {what} are named by stem")
        seen[p.stem] = p


def estimate_files(
    paths: Sequence[Path],
    estimator: PoseEstimator,
    out: str | os.PathLike,
    fmt: str = "openpose",
    gt: CocoGroundTruth | None = None,
    draw_dir: str | os.PathLike | None = None,
    keep_going: bool = False,
    progress: bool = True,
) -> BatchResult:
    """Estimate poses on image files and write them.

    Args:
        paths: image files (see :func:`shadowpose.io.iter_image_paths`).
        estimator: any :class:`~shadowpose.pose.PoseEstimator`.
        out: with ``fmt="openpose"`` a folder that receives ``<stem>_keypoints.json`` per
            image; with ``fmt="coco"`` the results file.
        gt: COCO ground truth to take image ids from (by file name); without it ids are
            1..N in input order and a name → id map is written beside the results.
        draw_dir: if given, a folder that receives ``<stem>.png`` with the skeletons drawn
            on the image (this writes images of people: only when asked).
        keep_going: report a bad image and continue instead of stopping at it.

    Raises:
        InputError: a bad image (unless ``keep_going``), an image missing from ``gt``, or
            two inputs with the same stem where outputs are named by stem.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    out = Path(out)
    if fmt == "openpose":
        _check_unique_stems(paths, "OpenPose JSON files")
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: exists and is not a folder (--format openpose writes one file per image into a folder)")
        out.mkdir(parents=True, exist_ok=True)
    else:
        if out.is_dir():
            raise InputError(f"{out}: is a folder (--format coco writes one results file, e.g. results.json)")
    if draw_dir is not None:
        _check_unique_stems(paths, "drawn images")
        Path(draw_dir).mkdir(parents=True, exist_ok=True)
    ids = [gt.image_id(p) for p in paths] if gt is not None else list(range(1, len(paths) + 1))

    result = BatchResult()
    coco_items: list[tuple[int, list[Person]]] = []
    bar = tqdm(list(zip(paths, ids)), desc="pose", unit="img", disable=not progress or None, file=sys.stderr)
    for path, image_id in bar:
        try:
            rgb = load_image(path)
        except InputError as exc:
            if not keep_going:
                raise
            result.failed.append((path, str(exc)))
            tqdm.write(f"shadowpose: skipped {exc}", file=sys.stderr)
            continue
        people = estimator.predict(rgb)
        result.n_images += 1
        result.n_people += len(people)
        if fmt == "openpose":
            result.outputs.append(write_openpose_json(out / openpose_json_name(path), people))
        else:
            coco_items.append((image_id, people))
        if draw_dir is not None:
            result.outputs.append(write_image(Path(draw_dir) / f"{path.stem}.png", draw_people(rgb, people)))
    if fmt == "coco":
        result.outputs.append(write_coco_results(out, coco_items))
        if gt is None:
            ok = {p for p, _ in result.failed}
            images = [{"id": i, "file_name": p.name} for p, i in zip(paths, ids) if p not in ok]
            result.outputs.append(write_json(image_id_map_path(out), {"images": images}, indent=1))
    return result
