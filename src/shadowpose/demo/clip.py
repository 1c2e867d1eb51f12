"""The demo's clip: a generated covered-camera clip through `run`'s pipeline.

Two people (the demo photo and its mirror image, scaled, on a plain wall) walk towards each
other and back, seen by a camera behind one film (:class:`shadowpose.film.video.VideoFilm`,
the film `shadowpose simulate VIDEO` renders). The frames go through the same
:class:`~shadowpose.stream.pipeline.Pipeline` as `shadowpose run`, with its defaults; the
records are written by `run --jsonl`'s writer, and the animation shows only what is kept:
the tracked skeletons on a blank canvas, one colour per id.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..io import atomic_path

CLIP_SIZE = (640, 480)   # (w, h): a webcam's frame
CLIP_FRAMES = 40
CLIP_FPS = 10.0
#: the animation's frame size (w, h): half the clip's, a small file
ANIMATION_SIZE = (320, 240)


#: the columns of the demo photo that hold the person (not the flag, nor the shuttle model beside her)
PERSON_COLUMNS = slice(96, 400)


def clip_frames(photo: np.ndarray, n: int = CLIP_FRAMES, size: tuple[int, int] = CLIP_SIZE) -> list[np.ndarray]:
    """``n`` clear HxWx3 uint8 frames of ``size``: the person of the demo ``photo`` and her mirror
    image, each 60 % of the frame's height, come from the sides towards the middle and go back
    (never closer than a sixth of the frame: two people side by side, not one crowd)."""
    w, h = size
    crop = photo[:, PERSON_COLUMNS]
    tile_h = int(0.6 * h)
    tile_w = round(crop.shape[1] * tile_h / crop.shape[0])
    person = cv2.resize(crop, (tile_w, tile_h), interpolation=cv2.INTER_AREA)
    mirrored = person[:, ::-1]
    wall = np.empty((h, w, 3), np.uint8)
    wall[:] = np.linspace(150, 110, h, dtype=np.float32)[:, None, None].astype(np.uint8) + np.array([8, 4, 0], np.uint8)
    top = h - tile_h - h // 12
    closest, farthest = w // 6, w - 2 * tile_w
    frames = []
    for k in range(n):
        t = 0.5 - 0.5 * np.cos(2 * np.pi * k / n)   # 0 → 1 → 0: towards each other and back
        gap = int(round(farthest - (farthest - closest) * t))
        left = (w - 2 * tile_w - gap) // 2
        frame = wall.copy()
        frame[top:top + tile_h, left:left + tile_w] = person
        frame[top:top + tile_h, left + tile_w + gap:left + 2 * tile_w + gap] = mirrored
        frames.append(frame)
    return frames


@dataclass
class ClipRun:
    frames: int
    ids: list[int]                      # every track id reported
    summary_line: str                   # `run`'s summary line
    records: Path
    animation: Path
    covered: Path | None


def skeleton_frame(result, size: tuple[int, int] = ANIMATION_SIZE) -> np.ndarray:
    """One animation frame: ``result``'s tracked skeletons on a blank canvas, coloured by id."""
    from ..pose.draw import blank_canvas, draw_people, id_colour
    from ..pose.keypoints import Person

    s = size[0] / result.width
    people = []
    for p in result.people:
        kp = p.keypoints.copy()
        kp[:, :2] *= s
        people.append(Person(kp, p.score))
    canvas = draw_people(blank_canvas(size[1], size[0]), people, colours=[id_colour(i) for i in result.ids])
    for i, p in zip(result.ids, people):
        found = p.keypoints[p.keypoints[:, 2] > 0]
        if i and len(found):
            x, y = found[:, 0].min(), found[:, 1].min()
            cv2.putText(canvas, f"id {i}", (int(x), max(12, int(y) - 6)), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        id_colour(i), 1, cv2.LINE_AA)
    cv2.putText(canvas, f"frame {result.frame}", (6, size[1] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (160, 160, 160), 1, cv2.LINE_AA)
    return canvas


def write_animation(path: Path, canvases: list[np.ndarray], fps: float = CLIP_FPS) -> Path:
    """``canvases`` as a looping GIF at ``fps`` (Pillow), written atomically."""
    from PIL import Image

    images = [Image.fromarray(c) for c in canvases]
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


def write_covered_video(path: Path, frames: list[np.ndarray], fps: float = CLIP_FPS) -> Path:
    """The covered frames as an MP4 (OpenCV's mp4v, as `shadowpose simulate VIDEO` writes), atomically:
    a source for `run --source` and the live viewer."""
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        try:
            for f in frames:
                writer.write(np.ascontiguousarray(f[:, :, ::-1]))
        finally:
            writer.release()
    return path


def run_clip(photo: np.ndarray, out: Path, layers: int, seed: int = 0, backend: str | None = None,
             net_resolution: str | None = None, save_covered: bool = True) -> ClipRun:
    """The generated clip through ``layers`` layers of film and `run`'s pipeline: writes
    ``out/clip.jsonl`` (the records), ``out/clip_skeletons.gif`` (keypoints only) and, with
    ``save_covered``, ``out/covered_clip.mp4`` (what the camera saw, for `run --source`)."""
    from ..film.video import VideoFilm
    from ..stream.pipeline import RUN_BACKEND, RUN_NET_RESOLUTION, Pipeline
    from ..stream.sinks import JsonlSink

    film = VideoFilm(layers, seed)
    covered = [film(f, k, CLIP_FPS) for k, f in enumerate(clip_frames(photo))]
    pipe = Pipeline(backend=backend or RUN_BACKEND, net_resolution=net_resolution or RUN_NET_RESOLUTION)
    records = out / "clip.jsonl"
    canvases, ids = [], set()
    with atomic_path(records) as tmp:   # a failed demo leaves no half file
        sink = JsonlSink(tmp)
        try:
            for r in pipe.stream(covered):
                sink.write(r, r.to_json())
                canvases.append(skeleton_frame(r))
                ids.update(i for i in r.ids if i)
        finally:
            sink.close()
    animation = write_animation(out / "clip_skeletons.gif", canvases)
    video = write_covered_video(out / "covered_clip.mp4", covered) if save_covered else None
    return ClipRun(pipe.stats.frames, sorted(ids), pipe.stats.line(), records, animation, video)
