"""The ``mediapipe`` backend: BlazePose (MediaPipe 0.10.21's legacy ``mp.solutions.pose``).

BlazePose predicts 33 landmarks for **one** person per call: on an image with several
people it returns the most prominent one. Two ways to use it here:

- ``MediaPipeEstimator()``: one person per image (the legacy solution's behaviour).
- ``MediaPipeEstimator(person_detector=OpenPoseEstimator())``: multi-person, by running
  BlazePose once per person box found by another estimator (boxes enlarged by
  ``crop_margin``); a crop in which BlazePose finds nobody yields no person.

Landmarks are mapped to COCO-18 (Neck = the shoulders' midpoint); a landmark whose
visibility is below ``min_visibility`` or that lies outside the image is reported missing.
Only ``model_complexity=1`` (pose_landmark_full) ships in the mediapipe wheel; other
complexities would try to download a model and are refused here.
"""

from __future__ import annotations

import threading

import cv2
import numpy as np

from ..assets import demo_image
from ..checks import check_image
from ..io import stderr_silenced
from .keypoints import NUM_BLAZEPOSE, Person, blazepose_to_coco18


class MediaPipeEstimator:
    """COCO-18 pose estimation with MediaPipe BlazePose (full model).

    Args:
        min_visibility: landmarks with a lower visibility score are reported missing.
        min_detection_confidence: BlazePose's person-detector threshold.
        person_detector: optional estimator whose people's boxes are cropped and passed to
            BlazePose one by one (multi-person mode).
        crop_margin: relative enlargement of each person box in multi-person mode.
        video_mode: consecutive calls are frames of one video: BlazePose tracks the person
            instead of detecting it anew (the pipeline's setting; single-person mode only).
    """

    name = "mediapipe"

    def __init__(
        self,
        min_visibility: float = 0.5,
        min_detection_confidence: float = 0.5,
        person_detector=None,
        crop_margin: float = 0.25,
        video_mode: bool = False,
    ) -> None:
        with stderr_silenced():
            import mediapipe as mp  # heavy import, only when this backend is used

        self.min_visibility = float(min_visibility)
        self.person_detector = person_detector
        self.crop_margin = float(crop_margin)
        self._lock = threading.Lock()
        with stderr_silenced():
            self._pose = mp.solutions.pose.Pose(
                # video mode tracks the person from frame to frame (faster, steadier); not
                # with per-box crops, whose content changes from call to call
                static_image_mode=not (video_mode and person_detector is None),
                model_complexity=1,
                enable_segmentation=False,
                min_detection_confidence=min_detection_confidence,
            )
            # Warm up on a photo of a person: the detector and landmark graphs initialise
            # (and log) on first use, and the first real call is then not slow.

            self._pose.process(cv2.resize(demo_image(), (256, 256), interpolation=cv2.INTER_AREA))

    def close(self) -> None:
        self._pose.close()

    def __enter__(self) -> "MediaPipeEstimator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _landmarks(self, rgb: np.ndarray) -> np.ndarray | None:
        """(33, 3) landmarks in pixels of ``rgb`` (x, y, visibility), or None."""
        with self._lock:
            result = self._pose.process(np.ascontiguousarray(rgb))
        if result.pose_landmarks is None:
            return None
        h, w = rgb.shape[:2]
        lm = np.array([(p.x * w, p.y * h, p.visibility) for p in result.pose_landmarks.landmark], np.float32)
        assert lm.shape == (NUM_BLAZEPOSE, 3)
        return lm

    def _to_person(self, lm: np.ndarray, offset: tuple[float, float], image_wh: tuple[int, int]) -> Person:
        lm = lm.copy()
        lm[:, 0] += offset[0]
        lm[:, 1] += offset[1]
        w, h = image_wh
        outside = (lm[:, 0] < 0) | (lm[:, 0] > w - 1) | (lm[:, 1] < 0) | (lm[:, 1] > h - 1)
        lm[(lm[:, 2] < self.min_visibility) | outside, 2] = 0.0
        kp = blazepose_to_coco18(lm)
        present = kp[:, 2] > 0
        score = float(kp[present, 2].mean()) * present.sum() / len(kp) if present.any() else 0.0
        return Person(kp, score)

    def predict(self, rgb: np.ndarray) -> list[Person]:
        """Detect people in an HxWx3 uint8 RGB image; keypoints in its pixels."""
        check_image(rgb)
        h, w = rgb.shape[:2]
        if self.person_detector is None:
            lm = self._landmarks(rgb)
            people = [] if lm is None else [self._to_person(lm, (0.0, 0.0), (w, h))]
        else:
            people = []
            for det in self.person_detector.predict(rgb):
                box = det.bbox()
                if box is None:
                    continue
                x0, y0, x1, y1 = _square_box(box, self.crop_margin, w, h)
                if x1 - x0 < 8 or y1 - y0 < 8:
                    continue
                lm = self._landmarks(rgb[y0:y1, x0:x1])
                if lm is not None:
                    people.append(self._to_person(lm, (float(x0), float(y0)), (w, h)))
        people = [p for p in people if p.num_parts > 0]
        people.sort(key=lambda p: -p.score)
        return people

    __call__ = predict


def _square_box(box: tuple[float, float, float, float], margin: float, w: int, h: int) -> tuple[int, int, int, int]:
    """Enlarge a keypoint box by ``margin`` per side, make it square, clip to the image."""
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    side = max(x1 - x0, y1 - y0) * (1 + 2 * margin)
    side = max(side, 32.0)
    return (int(max(0, cx - side / 2)), int(max(0, cy - side / 2)),
            int(min(w, cx + side / 2)), int(min(h, cy + side / 2)))
