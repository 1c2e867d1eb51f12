"""Drawing skeletons on images (or on a blank canvas, which shows no one's appearance)."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

from .keypoints import DRAWN_LIMBS, NUM_COCO18, Person

# OpenPose's COCO-18 part colours (RGB), so figures look like the ones people know.
PART_COLOURS = np.array([
    (255, 0, 0), (255, 85, 0), (255, 170, 0), (255, 255, 0), (170, 255, 0), (85, 255, 0),
    (0, 255, 0), (0, 255, 85), (0, 255, 170), (0, 255, 255), (0, 170, 255), (0, 85, 255),
    (0, 0, 255), (85, 0, 255), (170, 0, 255), (255, 0, 255), (255, 0, 170), (255, 0, 85),
], np.uint8)
assert len(PART_COLOURS) == NUM_COCO18
#: one colour per tracked person (RGB; matplotlib's tab10), cycled by id: a person keeps a colour
ID_COLOURS = np.array([
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
], np.uint8)


def id_colour(track_id: int) -> tuple[int, int, int]:
    """The RGB colour of tracked person ``track_id`` (ids from 1; 0, untracked, is white)."""
    if track_id <= 0:
        return (255, 255, 255)
    return tuple(int(c) for c in ID_COLOURS[(track_id - 1) % len(ID_COLOURS)])


def blank_canvas(height: int, width: int, value: int = 0) -> np.ndarray:
    """An HxWx3 uint8 canvas of one grey level, to draw skeletons without the image."""
    return np.full((height, width, 3), value, np.uint8)


def draw_people(rgb: np.ndarray, people: Iterable[Person], thickness: int | None = None,
                colours: Iterable[tuple[int, int, int]] | None = None) -> np.ndarray:
    """Draw people's skeletons on a copy of an HxWx3 uint8 RGB image.

    Line width and dot size scale with the image (about 1/200 of its longer side) unless
    ``thickness`` is given. Each part has OpenPose's colour unless ``colours`` gives one RGB
    colour per person (e.g. :func:`id_colour` of their track ids). Returns the annotated copy.
    """
    out = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
    t = thickness or max(2, round(max(out.shape[:2]) / 200))
    people = list(people)
    per_person = list(colours) if colours is not None else [None] * len(people)
    if len(per_person) != len(people):
        raise ValueError(f"{len(per_person)} colours for {len(people)} people")
    for p, own in zip(people, per_person):
        kp = p.keypoints
        for k, (a, b) in enumerate(DRAWN_LIMBS):
            if kp[a, 2] > 0 and kp[b, 2] > 0:
                colour = own or tuple(int(c) for c in PART_COLOURS[b])
                pa = (int(round(kp[a, 0])), int(round(kp[a, 1])))
                pb = (int(round(kp[b, 0])), int(round(kp[b, 1])))
                cv2.line(out, pa, pb, colour, t, cv2.LINE_AA)
        for i in range(NUM_COCO18):
            if kp[i, 2] > 0:
                centre = (int(round(kp[i, 0])), int(round(kp[i, 1])))
                cv2.circle(out, centre, t + 1, own or tuple(int(c) for c in PART_COLOURS[i]), -1, cv2.LINE_AA)
    return out
