"""Pose estimation: backends behind one interface, keypoint layouts and file formats.

>>> from shadowpose.pose import create_estimator
>>> est = create_estimator("openpose")            # doctest: +SKIP
>>> people = est.predict(rgb)                     # doctest: +SKIP
>>> people[0].keypoints.shape                     # doctest: +SKIP
(18, 3)
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from .keypoints import COCO17_NAMES, COCO18_NAMES, Person

BACKENDS = ("openpose", "mediapipe")


@runtime_checkable
class PoseEstimator(Protocol):
    """What every backend provides.

    ``predict(rgb)`` takes an HxWx3 uint8 RGB array and returns the people found, each
    with 18 keypoints (x, y, confidence) in OpenPose COCO-18 order, in pixels of the input
    image; a missing part has confidence 0.
    """

    name: str

    def predict(self, rgb: np.ndarray) -> list[Person]: ...


def create_estimator(backend: str = "openpose", **kwargs: Any) -> PoseEstimator:
    """Create a pose estimator by backend name.

    Args:
        backend: ``"openpose"`` (default; mobilenet_thin OpenPose, multi-person) or
            ``"mediapipe"`` (BlazePose; one person per image unless a
            ``person_detector`` is given).
        **kwargs: passed to :class:`~shadowpose.pose.openpose.OpenPoseEstimator` or
            :class:`~shadowpose.pose.blazepose.MediaPipeEstimator`.
    """
    if backend == "openpose":
        from .openpose import OpenPoseEstimator

        return OpenPoseEstimator(**kwargs)
    if backend == "mediapipe":
        from .blazepose import MediaPipeEstimator

        return MediaPipeEstimator(**kwargs)
    raise ValueError(f"unknown pose backend {backend!r} (choose from {', '.join(BACKENDS)})")


__all__ = ["BACKENDS", "COCO17_NAMES", "COCO18_NAMES", "Person", "PoseEstimator", "create_estimator"]
