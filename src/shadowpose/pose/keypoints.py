"""Keypoint layouts and conversions between them.

shadowpose's internal layout is OpenPose's COCO-18 (the layout of the OpenPose model the
paper used): COCO's 17 keypoints plus a Neck, in OpenPose's order. Conversions to COCO-17
(COCO's own order, for ground truth and OKS AP) and from MediaPipe BlazePose's 33
landmarks are defined here as index tables, so they can be read and tested.

A person's keypoints are an array of shape (18, 3): x, y in pixels of the input image and
a confidence in [0, 1]; a missing part has confidence 0 (and x = y = 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

COCO18_NAMES: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
)
NUM_COCO18 = 18

COCO17_NAMES: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip",
    "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
)

#: The COCO-18 index of each COCO-17 keypoint, in COCO-17 order.
COCO17_TO_COCO18_INDEX: tuple[int, ...] = (0, 15, 14, 17, 16, 5, 2, 6, 3, 7, 4, 11, 8, 12, 9, 13, 10)
NECK = 1
R_SHOULDER, L_SHOULDER = 2, 5

#: Limbs of the COCO-18 skeleton (pairs of keypoint indices), in the order of the OpenPose
#: model's part-affinity fields: limb k's PAF is channels LIMB_PAF_CHANNELS[k] (x, y) of
#: the PAF block. The last two (shoulder–ear) are redundant links OpenPose uses only to
#: help grouping; they are not drawn.
LIMBS: tuple[tuple[int, int], ...] = (
    (1, 2), (1, 5), (2, 3), (3, 4), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10), (1, 11),
    (11, 12), (12, 13), (1, 0), (0, 14), (14, 16), (0, 15), (15, 17), (2, 16), (5, 17),
)
LIMB_PAF_CHANNELS: tuple[tuple[int, int], ...] = (
    (12, 13), (20, 21), (14, 15), (16, 17), (22, 23), (24, 25), (0, 1), (2, 3), (4, 5),
    (6, 7), (8, 9), (10, 11), (28, 29), (30, 31), (34, 35), (32, 33), (36, 37), (18, 19),
    (26, 27),
)
DRAWN_LIMBS = LIMBS[:17]

#: COCO-18 index of each part's mirror image (left ↔ right; Nose and Neck are their own).
FLIP_COCO18_INDEX: tuple[int, ...] = tuple(
    COCO18_NAMES.index(n.replace("R", "#").replace("L", "R").replace("#", "L")) if n[0] in "RL" else i
    for i, n in enumerate(COCO18_NAMES))

#: Limb k's mirror image is limb FLIP_LIMB_INDEX[k], drawn the same way (each limb runs from
#: the part nearer the neck, on either side; a limb without a mirror fails here, at import).
FLIP_LIMB_INDEX: tuple[int, ...] = tuple(LIMBS.index((FLIP_COCO18_INDEX[a], FLIP_COCO18_INDEX[b])) for a, b in LIMBS)

#: The BlazePose landmark index of each COCO-18 keypoint (-1: Neck, the shoulders' midpoint).
BLAZEPOSE_TO_COCO18_INDEX: tuple[int, ...] = (
    0,   # Nose         <- nose
    -1,  # Neck         <- midpoint of left_shoulder (11) and right_shoulder (12)
    12,  # RShoulder    <- right_shoulder
    14,  # RElbow       <- right_elbow
    16,  # RWrist       <- right_wrist
    11,  # LShoulder    <- left_shoulder
    13,  # LElbow       <- left_elbow
    15,  # LWrist       <- left_wrist
    24,  # RHip         <- right_hip
    26,  # RKnee        <- right_knee
    28,  # RAnkle       <- right_ankle
    23,  # LHip         <- left_hip
    25,  # LKnee        <- left_knee
    27,  # LAnkle       <- left_ankle
    5,   # REye         <- right_eye
    2,   # LEye         <- left_eye
    8,   # REar         <- right_ear
    7,   # LEar         <- left_ear
)
BLAZEPOSE_L_SHOULDER, BLAZEPOSE_R_SHOULDER = 11, 12
NUM_BLAZEPOSE = 33

#: ROS4HRI's joint names (REP-155, ``hri_msgs/Skeleton2D``'s constants), in their order. It is
#: OpenPose's COCO layout except that the eyes and ears come left before right.
REP155_NAMES: tuple[str, ...] = (
    "NOSE", "NECK", "RIGHT_SHOULDER", "RIGHT_ELBOW", "RIGHT_WRIST", "LEFT_SHOULDER", "LEFT_ELBOW",
    "LEFT_WRIST", "RIGHT_HIP", "RIGHT_KNEE", "RIGHT_ANKLE", "LEFT_HIP", "LEFT_KNEE", "LEFT_ANKLE",
    "LEFT_EYE", "RIGHT_EYE", "LEFT_EAR", "RIGHT_EAR",
)
#: The COCO-18 index of each REP-155 joint, in REP-155 order (eyes and ears swapped).
REP155_TO_COCO18_INDEX: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 15, 14, 17, 16)


@dataclass
class Person:
    """One detected person.

    Attributes:
        keypoints: float32 array (18, 3) in COCO-18 order: x, y (pixels of the input
            image) and confidence in [0, 1]; confidence 0 marks a missing part.
        score: the detector's confidence in this person (higher is better; used to rank
            detections for COCO AP).
    """

    keypoints: np.ndarray
    score: float = 0.0
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        kp = np.asarray(self.keypoints, dtype=np.float32)
        if kp.shape != (NUM_COCO18, 3):
            raise ValueError(f"keypoints must have shape (18, 3), got {kp.shape}")
        self.keypoints = kp

    @property
    def present(self) -> np.ndarray:
        """Boolean mask (18,) of the parts that were found."""
        return self.keypoints[:, 2] > 0

    @property
    def num_parts(self) -> int:
        return int(self.present.sum())

    def bbox(self) -> tuple[float, float, float, float] | None:
        """(x0, y0, x1, y1) around the present keypoints, or None if there are none."""
        kp = self.keypoints[self.present]
        if len(kp) == 0:
            return None
        return (float(kp[:, 0].min()), float(kp[:, 1].min()),
                float(kp[:, 0].max()), float(kp[:, 1].max()))


def _midpoint(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Midpoint of two (x, y, c) keypoints; missing (c = 0) unless both are present."""
    if a[2] > 0 and b[2] > 0:
        return np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, min(a[2], b[2])], np.float32)
    return np.zeros(3, np.float32)


def coco18_to_coco17(kp18: np.ndarray) -> np.ndarray:
    """(18, 3) COCO-18 keypoints → (17, 3) COCO-17 keypoints (the Neck is dropped)."""
    kp18 = np.asarray(kp18, np.float32)
    return kp18[list(COCO17_TO_COCO18_INDEX)].copy()


def coco17_to_coco18(kp17: np.ndarray) -> np.ndarray:
    """(17, 3) COCO-17 keypoints → (18, 3) COCO-18; Neck = midpoint of the shoulders.

    The third column is used as a presence/confidence value: COCO ground-truth
    visibility flags (0 unlabelled, 1 occluded, 2 visible) become 0 / 1 / 1.
    """
    kp17 = np.asarray(kp17, np.float32).reshape(17, 3)
    out = np.zeros((NUM_COCO18, 3), np.float32)
    out[list(COCO17_TO_COCO18_INDEX)] = kp17
    out[:, 2] = np.minimum(out[:, 2], 1.0)
    out[out[:, 2] <= 0] = 0.0
    out[NECK] = _midpoint(out[R_SHOULDER], out[L_SHOULDER])
    return out


def blazepose_to_coco18(landmarks: np.ndarray) -> np.ndarray:
    """(33, 3) BlazePose landmarks (x, y pixels, confidence) → (18, 3) COCO-18.

    Landmarks whose confidence is 0 stay missing; the Neck is the midpoint of the
    shoulders when both are present.
    """
    lm = np.asarray(landmarks, np.float32).reshape(NUM_BLAZEPOSE, 3)
    out = np.zeros((NUM_COCO18, 3), np.float32)
    for i, j in enumerate(BLAZEPOSE_TO_COCO18_INDEX):
        if j >= 0:
            out[i] = lm[j]
    out[out[:, 2] <= 0] = 0.0
    out[NECK] = _midpoint(lm[BLAZEPOSE_R_SHOULDER], lm[BLAZEPOSE_L_SHOULDER])
    return out


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two (x0, y0, x1, y1) boxes (0 when both are empty)."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union) if union > 0 else 0.0
