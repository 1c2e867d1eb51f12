"""Pose estimation: backends behind one interface, keypoint layouts and file formats.

>>> from shadowpose.pose import BACKENDS
>>> BACKENDS.names()[:2]
['openpose', 'mediapipe']
>>> from shadowpose.pose import create_estimator
>>> est = create_estimator("openpose")            # doctest: +SKIP
>>> people = est.predict(rgb)                     # doctest: +SKIP
>>> people[0].keypoints.shape                     # doctest: +SKIP
(18, 3)
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..registry import Registry
from .keypoints import COCO17_NAMES, COCO18_NAMES, Person


@runtime_checkable
class PoseEstimator(Protocol):
    """What every backend provides.

    ``predict(rgb)`` takes an HxWx3 uint8 RGB array and returns the people found, each
    with 18 keypoints (x, y, confidence) in OpenPose COCO-18 order, in pixels of the input
    image; a missing part has confidence 0.
    """

    name: str

    def predict(self, rgb: np.ndarray) -> list[Person]: ...


#: Every pose backend by name: ``factory(net_resolution, threads, multi_person, video_mode, engine, **kwargs)``.
BACKENDS = Registry("pose backend")


def _openpose(net_resolution=None, threads=None, multi_person=False, video_mode=False, engine=None, **kwargs):
    from .openpose import OpenPoseEstimator

    if net_resolution is not None:
        kwargs["net_resolution"] = net_resolution
    if engine is not None:
        kwargs["engine"] = engine
    return OpenPoseEstimator(threads=threads, **kwargs)


def _mediapipe(net_resolution=None, threads=None, multi_person=False, video_mode=False, engine=None, **kwargs):
    from .blazepose import MediaPipeEstimator

    if multi_person and "person_detector" not in kwargs:
        # BlazePose finds one person: run it on each box the openpose backend finds
        kwargs["person_detector"] = _openpose(net_resolution, threads, engine=engine)
    return MediaPipeEstimator(video_mode=video_mode, **kwargs)


BACKENDS.add("openpose", _openpose, "mobilenet_thin OpenPose (the paper's estimator; multi-person)")
BACKENDS.add("mediapipe", _mediapipe, "MediaPipe BlazePose (one person per image; per OpenPose box with "
             "--multi-person)")


def create_estimator(backend: str = "openpose", *, net_resolution: str | tuple[int, int] | None = None,
                     threads: int | None = None, multi_person: bool = False, video_mode: bool = False,
                     engine: str | None = None, **kwargs: Any) -> PoseEstimator:
    """Create a pose estimator by backend name — the one place estimators are built.

    Args:
        backend: a name of :data:`BACKENDS` (``"openpose"``, the default; ``"mediapipe"``; …).
        net_resolution: the network input box ``"WxH"`` of the OpenPose networks (default
            :data:`~shadowpose.pose.openpose.DEFAULT_NET_RESOLUTION`).
        threads: CPU threads of the backend's inference.
        multi_person: for one-person backends (mediapipe): run once per box of the openpose
            backend.
        video_mode: frames of one video, in order (mediapipe tracks the person).
        engine: how the OpenPose networks run: ``"cv2"`` (cv2.dnn) or ``"torch"``.
        **kwargs: passed on to the backend's class (:class:`~shadowpose.pose.openpose.OpenPoseEstimator`,
            :class:`~shadowpose.pose.blazepose.MediaPipeEstimator`).
    """
    return BACKENDS.create(backend, net_resolution=net_resolution, threads=threads, multi_person=multi_person,
                           video_mode=video_mode, engine=engine, **kwargs)


__all__ = ["BACKENDS", "COCO17_NAMES", "COCO18_NAMES", "Person", "PoseEstimator", "create_estimator"]
