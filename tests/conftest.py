"""Shared fixtures. Tests that need the downloaded pose model or ../shared skip with a reason
when those are absent; CI sets SHADOWPOSE_REQUIRE_MODELS=1 so a missing model fails instead."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SHADOWPOSE_SHARED", REPO.parent / "shared"))


def _missing(reason: str):
    if os.environ.get("SHADOWPOSE_REQUIRE_MODELS"):
        pytest.fail(f"{reason} (SHADOWPOSE_REQUIRE_MODELS is set)")
    pytest.skip(reason)


@pytest.fixture
def ctrl_c():
    """Ctrl-C as a terminal gives it, for a test that sends SIGINT to pytest's own process:
    where pytest was started with SIGINT ignored (a script's background job; issue 38),
    Python's default handler (KeyboardInterrupt) while the test runs. Children are
    tests/procs.py's business."""
    import signal

    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        if ignored:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.fixture(scope="session")
def openpose_model_path() -> Path:
    from shadowpose.assets import OPENPOSE_MOBILENET_THIN, find_model

    path = find_model(OPENPOSE_MOBILENET_THIN)
    if path is None:
        _missing("the OpenPose model is not fetched (run `shadowpose models fetch`)")
    return path


@pytest.fixture(scope="session")
def openpose(openpose_model_path):
    from shadowpose.pose.openpose import OpenPoseEstimator

    return OpenPoseEstimator(model_path=openpose_model_path)


@pytest.fixture(scope="session")
def coco_person() -> Path:
    d = SHARED / "data" / "coco_person"
    if not (d / "person_keypoints.json").is_file():
        pytest.skip(f"{d} is absent (the shared COCO photos)")
    return d


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    from shadowpose.demo import demo_image

    return demo_image()


@pytest.fixture(scope="session")
def clear_video(tmp_path_factory, astronaut):
    """12 frames, 320x240, 10 fps: the astronaut panning slowly (test_stream, test_mqtt, test_mcap)."""
    import cv2

    path = tmp_path_factory.mktemp("video") / "clear.mp4"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 240))
    for i in range(12):
        crop = astronaut[20:500, 4 * i:4 * i + 440]
        w.write(cv2.resize(crop, (320, 240), interpolation=cv2.INTER_AREA)[:, :, ::-1].copy())
    w.release()
    return path


@pytest.fixture(scope="session")
def film_video(clear_video, tmp_path_factory):
    from shadowpose.cli import main

    out = tmp_path_factory.mktemp("film") / "covered.mp4"
    assert main(["simulate", str(clear_video), "--layers", "2", "--out", str(out), "-q"]) == 0
    return out


@pytest.fixture(scope="session")
def second_film_video(clear_video, tmp_path_factory):
    """The clear test video played backwards, through 2 layers: a second camera's footage (test_cameras, test_mqtt)."""
    import cv2

    from shadowpose.cli import main

    folder = tmp_path_factory.mktemp("second")
    cap, frames = cv2.VideoCapture(str(clear_video)), []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    clear = folder / "clear_backwards.mp4"
    w = cv2.VideoWriter(str(clear), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 240))
    for f in frames[::-1]:
        w.write(f)
    w.release()
    out = folder / "hall.mp4"
    assert main(["simulate", str(clear), "--layers", "2", "--out", str(out), "-q"]) == 0
    return out
