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


def blank_canvas(height: int, width: int, value: int = 0) -> np.ndarray:
    """An HxWx3 uint8 canvas of one grey level, to draw skeletons without the image."""
    return np.full((height, width, 3), value, np.uint8)


def draw_people(rgb: np.ndarray, people: Iterable[Person], thickness: int | None = None) -> np.ndarray:
    """Draw people's skeletons on a copy of an HxWx3 uint8 RGB image.

    Line width and dot size scale with the image (about 1/200 of its longer side) unless
    ``thickness`` is given. Returns the annotated copy.
    """
    out = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
    t = thickness or max(2, round(max(out.shape[:2]) / 200))
    for p in people:
        kp = p.keypoints
        for k, (a, b) in enumerate(DRAWN_LIMBS):
            if kp[a, 2] > 0 and kp[b, 2] > 0:
                colour = tuple(int(c) for c in PART_COLOURS[b])
                pa = (int(round(kp[a, 0])), int(round(kp[a, 1])))
                pb = (int(round(kp[b, 0])), int(round(kp[b, 1])))
                cv2.line(out, pa, pb, colour, t, cv2.LINE_AA)
        for i in range(NUM_COCO18):
            if kp[i, 2] > 0:
                centre = (int(round(kp[i, 0])), int(round(kp[i, 1])))
                cv2.circle(out, centre, t + 1, tuple(int(c) for c in PART_COLOURS[i]), -1, cv2.LINE_AA)
    return out
