"""Frames of a covered camera's footage (images, folders of images, videos) for film identification.

Frames are read, sampled evenly over all the footage, resized to the fitting size and kept in
memory only: nothing here writes a frame anywhere.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..io import is_image_path, iter_image_paths, load_image
from .unfiltered import FIT_LONG_SIDE, fit_size
from .video import is_video_path

#: Fewer frames than this give statistics too noisy to fit a film to.
MIN_FRAMES = 20
#: At most this many frames are used (spread evenly over the footage).
MAX_FRAMES = 120


def _video_frame_count(path: Path) -> int:
    """Decodable frames of a video (counted by grabbing them: containers' counts lie)."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open as a video")
    n = 0
    try:
        while cap.grab():
            n += 1
    finally:
        cap.release()
    if n == 0:
        raise InputError(f"{path}: no decodable frame")
    return n


def footage_index(inputs: Sequence[str | os.PathLike]) -> list[tuple[Path, int | None]]:
    """Every frame of the footage as (path, frame index of a video or None for an image).

    Raises:
        InputError: an input that does not exist, a folder without images, a video that
            cannot be opened or holds no decodable frame, an unsupported file.
    """
    refs: list[tuple[Path, int | None]] = []
    for raw in inputs:
        p = Path(raw)
        if not p.exists():
            raise InputError(f"{p}: no such file or folder")
        if p.is_file() and is_video_path(p):
            refs += [(p, k) for k in range(_video_frame_count(p))]
        elif p.is_dir() or is_image_path(p):
            refs += [(q, None) for q in iter_image_paths([p])]
        else:
            raise InputError(f"{p}: neither an image, a folder of images nor a video")
    return refs


def read_frames(inputs: Sequence[str | os.PathLike], max_frames: int = MAX_FRAMES,
                long_side: int = FIT_LONG_SIDE, min_frames: int = MIN_FRAMES) -> list[np.ndarray]:
    """Up to ``max_frames`` frames spread evenly over the footage, at ``long_side`` (RGB uint8).

    Raises:
        InputError: as :func:`footage_index`, an image that cannot be decoded, or fewer than
            ``min_frames`` frames in all.
    """
    return [frame for _, frame in read_named_frames(inputs, max_frames, long_side, min_frames)]


def read_named_frames(inputs: Sequence[str | os.PathLike], max_frames: int = MAX_FRAMES,
                      long_side: int = FIT_LONG_SIDE, min_frames: int = MIN_FRAMES) -> list[tuple[str, np.ndarray]]:
    """:func:`read_frames`' frames, in its order, each with its name for a message: the image's
    path, or the video's path and ``frame K`` (from 0)."""
    refs = footage_index(inputs)
    if len(refs) < min_frames:
        raise InputError(f"{', '.join(map(str, inputs))}: {len(refs)} frame{'s' if len(refs) != 1 else ''}; "
                         f"adapt needs at least {min_frames} frames of covered footage")
    picked = [refs[i] for i in np.unique(np.linspace(0, len(refs) - 1, min(max_frames, len(refs))).round().astype(int))]
    frames: list[tuple[str, np.ndarray]] = []
    by_video: dict[Path, list[int]] = {}
    for path, k in picked:
        if k is None:
            frames.append((str(path), fit_size(load_image(path), long_side)))
        else:
            by_video.setdefault(path, []).append(k)
    for path, wanted in by_video.items():
        cap = cv2.VideoCapture(str(path))
        want, k = set(wanted), 0
        try:
            while want and cap.grab():
                if k in want:
                    ok, bgr = cap.retrieve()
                    if ok:
                        frames.append((f"{path} frame {k}", fit_size(np.ascontiguousarray(bgr[:, :, ::-1]), long_side)))
                    want.discard(k)
                k += 1
        finally:
            cap.release()
    if len(frames) < min_frames:
        raise InputError(f"{', '.join(map(str, inputs))}: {len(frames)} decodable frames; adapt needs at least "
                         f"{min_frames}")
    return frames
