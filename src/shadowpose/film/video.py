"""A covered-camera video from a clear one: the film fixed over time, with slow drift.

A real film on a camera does not change between frames: its layers, wrinkles and the
camera behind it are sampled once (:func:`shadowpose.film.sample_params`,
:func:`~shadowpose.film.sample_fields`). What does change is the light around it and the
sensor: the stray light of each layer and the veil's direction drift slowly (sinusoids with
periods of tens of seconds and random phases, ±``drift``), the exposure follows the
scene, and the sensor noise is fresh in every frame. The output is written with OpenCV's
``mp4v`` codec at the source's frame rate (atomically), with a JSON sidecar
``<out>.film.json`` holding the seed and the sampled film.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ..errors import InputError
from ..io import atomic_path, write_json
from ..io.files import not_there
from .forward import render
from .params import DEFAULT_RANGES, FilmParams, FilmRanges, sample_fields, sample_params, sample_sensor_noise

VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv"})


def is_video_path(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


@dataclass
class VideoResult:
    out: Path
    frames: int
    fps: float
    size: tuple[int, int]
    params: FilmParams


def drifted(params: FilmParams, t: float, phases: np.ndarray, drift: float = 0.15) -> FilmParams:
    """The film at time ``t`` (seconds): stray light ×(1 ± drift) with a 23 s period per
    layer, veil direction ± drift·2 rad over 37 s; ``phases`` (4 values in [0, 2π))."""
    layers = tuple(replace(l, stray_light=l.stray_light * (1 + drift * math.sin(2 * math.pi * t / 23.0 + phases[k])))
                   for k, l in enumerate(params.layers))
    return replace(params, layers=layers,
                   veil_direction=params.veil_direction + 2 * drift * math.sin(2 * math.pi * t / 37.0 + phases[3]))


def render_video(src: str | os.PathLike, out: str | os.PathLike, render_frame: Callable[[np.ndarray, int, float], np.ndarray],
                 desc: str = "film video", max_frames: int | None = None, progress: bool = True
                 ) -> tuple[int, float, tuple[int, int]]:
    """Write ``render_frame(rgb, index, fps)`` of every frame of the video ``src`` to ``out``
    (mp4v at the source's rate, atomically; RGB uint8 HxWx3 in and out, the same size);
    returns (frames, fps, (width, height)). Any film model's video goes through this loop.

    Raises:
        InputError: ``src`` cannot be opened or decoded as a video, has no frames, or changes
            size; ``out`` is not *.mp4 or cannot be written.
    """
    src, out = Path(src), Path(out)
    if not src.is_file():
        raise InputError(not_there(src, "file"))
    if out.suffix.lower() != ".mp4":
        raise InputError(f"{out}: the film video is written as MP4 (mp4v); name it *.mp4")
    cap = cv2.VideoCapture(str(src))
    if not cap.isOpened():
        raise InputError(f"{src}: cannot open as a video")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    size = None
    n = 0
    try:
        with atomic_path(out) as tmp:
            writer = None
            bar = tqdm(total=min(total or 0, max_frames or 1 << 30) or None, desc=desc,
                       unit="frame", disable=not progress or None, file=sys.stderr)
            try:
                while max_frames is None or n < max_frames:
                    ok, bgr = cap.read()
                    if not ok:
                        break
                    h, w = bgr.shape[:2]
                    if writer is None:
                        size = (w, h)
                        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
                        if not writer.isOpened():
                            raise InputError(f"{out}: OpenCV cannot write an mp4v video here")
                    elif (w, h) != size:
                        raise InputError(f"{src}: frame {n} is {w}x{h}, the first was {size[0]}x{size[1]}")
                    film = render_frame(np.ascontiguousarray(bgr[:, :, ::-1]), n, fps)
                    if film.shape != (h, w, 3) or film.dtype != np.uint8:   # OpenCV would drop it silently
                        raise InputError(f"{out}: frame {n} rendered as {film.dtype} {film.shape}, not uint8 {(h, w, 3)}")
                    writer.write(np.ascontiguousarray(film[:, :, ::-1]))
                    n += 1
                    bar.update(1)
            finally:
                bar.close()
                if writer is not None:
                    writer.release()
            if n == 0:
                raise InputError(f"{src}: no decodable frames")
    finally:
        cap.release()
    if total and n < total and (max_frames is None or n < max_frames):
        # a cut or damaged file: say so, the film video is shorter than the source claims
        print(f"shadowpose: warning: {src}: decoded {n} of the {total} frames its header declares "
              "(a truncated or damaged video)", file=sys.stderr)
    return n, fps, size


class VideoFilm:
    """One film of ``layers`` layers over a sequence of frames (the module docstring):
    ``film(rgb, n, fps)`` is frame ``n`` (HxWx3 uint8 RGB, every frame of one size) through it.

    The film and its drift are sampled from ``seed`` at construction, its wrinkles at the
    first frame's size; the sensor noise is fresh per call, so call it once per frame, in order.
    """

    def __init__(self, layers: int, seed: int = 0, ranges: FilmRanges = DEFAULT_RANGES, drift: float = 0.15) -> None:
        self._rng = np.random.default_rng(seed)
        self.params = sample_params(self._rng, layers, ranges)
        self.phases = self._rng.uniform(0, 2 * math.pi, 4)
        self.drift = drift
        self._fields = None

    def __call__(self, rgb: np.ndarray, n: int, fps: float) -> np.ndarray:
        if self._fields is None:   # the film's wrinkles are drawn once, at the video's size
            self._fields = sample_fields(self._rng, self.params, *rgb.shape[:2])
        self._fields.sensor = sample_sensor_noise(self._rng, *rgb.shape[:2])
        return render(rgb, drifted(self.params, n / fps, self.phases, self.drift), self._fields)


def simulate_video(src: str | os.PathLike, out: str | os.PathLike, layers: int, seed: int = 0,
                   ranges: FilmRanges = DEFAULT_RANGES, drift: float = 0.15, max_frames: int | None = None,
                   progress: bool = True) -> VideoResult:
    """Render every frame of the video ``src`` through one film of ``layers`` layers.

    Raises:
        InputError: ``src`` cannot be opened or decoded as a video, or has no frames.
    """
    film = VideoFilm(layers, seed, ranges, drift)
    n, fps, size = render_video(src, out, film, f"film video {layers}L", max_frames, progress)
    write_json(Path(str(out) + ".film.json"), {
        "source": str(src), "layers": layers, "seed": seed, "fps": fps, "frames": n, "drift": drift,
        "drift_phases": [round(float(p), 6) for p in film.phases], "film": film.params.to_row()}, indent=1)
    return VideoResult(Path(out), n, fps, size, film.params)
