"""Pose estimation: backends behind one interface, keypoint layouts and file formats.

>>> from shadowpose.pose import BACKENDS
>>> BACKENDS.names()[:2]
['openpose', 'openpose-film']
>>> from shadowpose.pose import create_estimator
>>> est = create_estimator("openpose")            # doctest: +SKIP
>>> people = est.predict(rgb)                     # doctest: +SKIP
>>> people[0].keypoints.shape                     # doctest: +SKIP
(18, 3)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError, ModelError
from ..registry import Registry, ShippedWeights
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


#: SHA-256 of the shipped film-adapted network (float32): a weight soup, 0.6 x the original + 0.2 x the final
#: weights of ``training/openpose-film-r1`` + 0.1 x each of ``training/openpose-film-camera`` and
#: ``training/openpose-film-camera-negatives``, grouped with min_mean_score 0.55 (in its metadata; docs/POSE.md).
FILM_SHA256 = "43f6d65650dca5a1583f3c7bf96886f0da84d04116ec8017443489e14ad7660f"
#: SHA-256 of the shipped 2-stage film-adapted network (``openpose-film-fast``, `shadowpose run`'s default):
#: a weight soup, 0.5 x the original's first two stages + 1/6 x each of ``training/openpose-film-2stage``,
#: ``training/openpose-film-2stage-r3`` and ``training/openpose-film-2stage-camera`` (docs/POSE.md).
FILM_FAST_SHA256 = "4df3a968338f55ca3f957f8f0c281fb7f613cad0e5a34d9294a5a5261e509667"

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

    if "scales" in kwargs or "flip" in kwargs:
        raise InputError("pose backend 'mediapipe': --scales and --flip (test-time augmentation) apply to the "
                         "openpose networks")

    box = kwargs.pop("box", None)   # the openpose networks' box: the person detector's, if any
    if multi_person and "person_detector" not in kwargs:
        # BlazePose finds one person: run it on each box the openpose backend finds
        kwargs["person_detector"] = _openpose(net_resolution, threads, engine=engine,
                                              **({"box": box} if box else {}))
    return MediaPipeEstimator(video_mode=video_mode, **kwargs)


MODELS_DIR = Path(__file__).resolve().parent / "models"
#: The film-adapted weights are the downloaded mobilenet_thin graph's, fine-tuned: its licence holds.
FILM_LICENCE = "Apache-2.0 (fine-tuned from tf-pose-estimation's mobilenet_thin)"
#: The trained pose networks that ship in the package (their runs are in the repository's training/).
SHIPPED = {
    "openpose-film": ShippedWeights(MODELS_DIR / "openpose-film.safetensors", FILM_SHA256,
                                    "training/openpose-film-r1 + training/openpose-film-camera + "
                                    "training/openpose-film-camera-negatives", FILM_LICENCE),
    "openpose-film-fast": ShippedWeights(MODELS_DIR / "openpose-film-fast.safetensors", FILM_FAST_SHA256,
                                         "training/openpose-film-2stage + training/openpose-film-2stage-r3 + "
                                         "training/openpose-film-2stage-camera", FILM_LICENCE),
}


#: Backends that run a shipped network's first refinement stages only (no weights of their own):
#: name → (the shipped network, the stages kept). Each of OpenPose's stages is trained to output
#: the final maps, so the first 4 of ``openpose-film``'s 6 are within 0.01 KR of all 6 on the test
#: photos and on covered video, for 17 % fewer multiply-adds (docs/STREAM.md "Cut short").
FIRST_STAGES = {"openpose-film-4": ("openpose-film", 4)}

#: The training configuration of each shipped network (named when its weights are missing).
TRAIN_CONFIGS = {"openpose-film": "configs/openpose-film.toml", "openpose-film-fast": "configs/openpose-film-2stage.toml"}


def shipped_weights(backend: str, asked: str | None = None) -> Path:
    """The checksum-verified shipped weights of a film-adapted backend (one of :data:`SHIPPED`);
    ``asked``: the backend the user named, if it runs ``backend``'s weights (:data:`FIRST_STAGES`).

    Raises:
        ModelError: not installed with the package, or damaged.
    """
    shipped, asked = SHIPPED[backend], asked or backend
    if not shipped.file.is_file():
        raise ModelError(f"pose backend {asked!r} has no weights installed with the package ({backend}'s): --backend "
                         f"{asked}:PATH (train them with `shadowpose train --config {TRAIN_CONFIGS[backend]}`)")
    return shipped.verified()


def _film_backend(backend: str):
    """The factory of a film-adapted backend: the shipped weights ``SHIPPED[backend]``, or the
    first stages of another shipped network's (:data:`FIRST_STAGES`; of the NAME:WEIGHTS file too)."""
    shipped, stages = FIRST_STAGES.get(backend, (backend, None))

    def factory(net_resolution=None, threads=None, multi_person=False, video_mode=False, engine=None,
                weights=None, **kwargs):
        if weights is None:
            weights = shipped_weights(shipped, backend)
        if engine is None:
            from .onnx_runtime import onnx_available

            engine = "onnx" if onnx_available() else "torch"
        if stages is not None:
            kwargs["stages"] = stages
        return _openpose(net_resolution, threads, engine=engine, weights=weights, name=backend, **kwargs)

    return factory


BACKENDS.add("openpose", _openpose, "mobilenet_thin OpenPose (the paper's estimator; multi-person)")
BACKENDS.add("openpose-film", _film_backend("openpose-film"),
             "mobilenet_thin OpenPose trained on film images, distilled from the original on the clear twin "
             "(docs/POSE.md); NAME:WEIGHTS for other weights", weights=SHIPPED["openpose-film"])
BACKENDS.add("openpose-film-4", _film_backend("openpose-film-4"),
             "the film-adapted network's first 4 stages of 6 (its weights, no training): 17 % fewer "
             "multiply-adds, within 0.01 KR of all 6 on covered video (docs/STREAM.md)",
             weights=SHIPPED["openpose-film"])
BACKENDS.add("openpose-film-fast", _film_backend("openpose-film-fast"),
             "the film-adapted network with 2 stages instead of 6: 2x faster, `shadowpose run`'s default "
             "(docs/POSE.md)", weights=SHIPPED["openpose-film-fast"])
BACKENDS.add("mediapipe", _mediapipe, "MediaPipe BlazePose (one person per image; per OpenPose box with "
             "--multi-person)")


def augmentation_options(scales=None, flip: bool = False) -> dict:
    """create_estimator's test-time augmentation keywords (``scales``, ``flip``), none when
    they are off: a one-pass estimator is built (and cached results are keyed) as before."""
    out: dict[str, Any] = {}
    if scales:
        out["scales"] = tuple(float(x) for x in scales)
    if flip:
        out["flip"] = True
    return out


def backend_weights(spec: str) -> Path | None:
    """The weights file a backend spec runs (its own path, else the shipped one), or None
    for backends with weights of their own (openpose's graph, mediapipe)."""
    name, weights = parse_backend(spec)
    if weights is not None:
        return Path(weights)
    shipped = BACKENDS.get(name).weights
    return shipped.file if shipped is not None and shipped.file.is_file() else None


def parse_backend(spec: str) -> tuple[str, str | None]:
    """``"NAME[:WEIGHTS]"`` → (name, weights or None), checked against :data:`BACKENDS`."""
    name, sep, weights = str(spec).partition(":")
    entry = BACKENDS.get(name)
    if sep and not entry.takes_weights:
        raise InputError(f"pose backend {name!r} takes no weights (got {spec!r})")
    return name, (weights if sep else None)


def create_estimator(backend: str = "openpose", *, net_resolution: str | tuple[int, int] | None = None,
                     threads: int | None = None, multi_person: bool = False, video_mode: bool = False,
                     engine: str | None = None, **kwargs: Any) -> PoseEstimator:
    """Create a pose estimator by backend name — the one place estimators are built.

    Args:
        backend: a name of :data:`BACKENDS` (``"openpose"``, the default; ``"openpose-film"``,
            ``"mediapipe"``), ``NAME:WEIGHTS`` for a network's other weights.
        net_resolution: the network input box ``"WxH"`` of the OpenPose networks (default
            :data:`~shadowpose.pose.openpose.DEFAULT_NET_RESOLUTION`).
        threads: CPU threads of the backend's inference.
        multi_person: for one-person backends (mediapipe): run once per box of the openpose
            backend.
        video_mode: frames of one video, in order (mediapipe tracks the person).
        engine: how the OpenPose networks run: ``"cv2"`` (cv2.dnn) or ``"torch"``.
        scales, flip: the OpenPose networks' test-time augmentation (maps averaged over input
            scales and the mirror image: :class:`~shadowpose.pose.openpose.OpenPoseEstimator`).
        **kwargs: passed on to the backend's class (:class:`~shadowpose.pose.openpose.OpenPoseEstimator`,
            :class:`~shadowpose.pose.blazepose.MediaPipeEstimator`).
    """
    name, weights = parse_backend(backend)
    if weights is not None:
        kwargs["weights"] = weights
    return BACKENDS.create(name, net_resolution=net_resolution, threads=threads, multi_person=multi_person,
                           video_mode=video_mode, engine=engine, **kwargs)


__all__ = ["BACKENDS", "COCO17_NAMES", "COCO18_NAMES", "FIRST_STAGES", "SHIPPED", "Person", "PoseEstimator",
           "create_estimator", "augmentation_options", "backend_weights", "parse_backend", "shipped_weights"]
