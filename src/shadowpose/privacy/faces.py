"""Face detectability: does a face detector still find the faces of the clear image?

:class:`FaceDetector` is MediaPipe's BlazeFace (full range, bundled in mediapipe 0.10.21).
:func:`face_detection_rate` counts the clear image's faces that are found again in a film,
enhanced or attacked image (IoU ≥ 0.3 with a clear face): the share of faces a face
detector still finds — the first step of identifying someone. Nothing here writes images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assets import demo_image
from ..io import stderr_silenced
from ..pose.keypoints import box_iou


@dataclass
class Face:
    box: np.ndarray     # x0, y0, x1, y1 in pixels
    score: float


class FaceDetector:
    """MediaPipe face detection (BlazeFace full range, for faces up to about 5 m)."""

    def __init__(self, min_confidence: float = 0.5) -> None:
        with stderr_silenced():
            import mediapipe as mp

            self._fd = mp.solutions.face_detection.FaceDetection(model_selection=1,
                                                                 min_detection_confidence=min_confidence)
            # warm up on a photo with a face: the graph initialises (and logs) on its first face
            self._fd.process(np.ascontiguousarray(demo_image()))

    def detect(self, rgb: np.ndarray) -> list[Face]:
        """Faces in an HxWx3 uint8 RGB image."""
        h, w = rgb.shape[:2]
        res = self._fd.process(np.ascontiguousarray(rgb))
        faces = []
        for d in res.detections or []:
            b = d.location_data.relative_bounding_box
            box = np.array([b.xmin * w, b.ymin * h, (b.xmin + b.width) * w, (b.ymin + b.height) * h])
            faces.append(Face(box, float(d.score[0])))
        return faces

    def close(self) -> None:
        self._fd.close()


def matched_faces(clear: list[Face], test: list[Face], min_iou: float = 0.3) -> int:
    """How many clear faces have a test face with IoU ≥ ``min_iou`` (each used once)."""
    used, n = set(), 0
    for c in sorted(clear, key=lambda f: -f.score):
        best, best_j = 0.0, None
        for j, t in enumerate(test):
            if j not in used and (iou := box_iou(c.box, t.box)) > best:
                best, best_j = iou, j
        if best_j is not None and best >= min_iou:
            used.add(best_j)
            n += 1
    return n


def face_detection_rate(detector: FaceDetector, pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[int, int]:
    """(faces in the clear images, of them found again in the test images) over
    (clear, test) image pairs."""
    n_clear = n_found = 0
    for clear, test in pairs:
        c = detector.detect(clear)
        n_clear += len(c)
        if c:
            n_found += matched_faces(c, detector.detect(test))
    return n_clear, n_found
