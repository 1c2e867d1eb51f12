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
