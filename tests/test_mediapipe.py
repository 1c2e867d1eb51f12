"""The mediapipe (BlazePose) backend."""

import numpy as np
import pytest

from shadowpose.io import load_image
from shadowpose.pose import create_estimator
from shadowpose.pose.blazepose import _square_box
from shadowpose.pose.formats import CocoGroundTruth
from shadowpose.pose.keypoints import COCO18_NAMES, NECK


@pytest.fixture(scope="module")
def blazepose():
    est = create_estimator("mediapipe")
    yield est
    est.close()


def test_astronaut(blazepose, astronaut):
    (p,) = blazepose.predict(astronaut)
    kp = p.keypoints
    nose = kp[COCO18_NAMES.index("Nose")]
    assert nose[2] > 0 and abs(nose[0] - 225) < 12 and abs(nose[1] - 125) < 12
    ls, rs = kp[COCO18_NAMES.index("LShoulder")], kp[COCO18_NAMES.index("RShoulder")]
    np.testing.assert_allclose(kp[NECK, :2], (ls[:2] + rs[:2]) / 2, atol=1e-3)
    # legs are out of the frame: reported missing, not guessed
    assert kp[COCO18_NAMES.index("RAnkle"), 2] == 0 and kp[COCO18_NAMES.index("LAnkle"), 2] == 0


def test_blank_image(blazepose):
    assert blazepose.predict(np.full((200, 300, 3), 90, np.uint8)) == []


def test_square_box_is_clipped():
    assert _square_box((10, 10, 30, 50), 0.25, 100, 100) == (0, 0, 50, 60)


def test_multi_person_mode_finds_several(openpose, coco_person):
    gt = CocoGroundTruth(coco_person / "person_keypoints.json")
    # the image with the most well-visible people
    best = max(gt.images, key=lambda i: sum(1 for a in gt.annotations(i) if a["num_keypoints"] >= 10))
    rgb = load_image(coco_person / "images" / gt.images[best]["file_name"])
    multi = create_estimator("mediapipe", person_detector=openpose)
    try:
        people = multi.predict(rgb)
    finally:
        multi.close()
    assert len(people) >= 2
    assert len(create_estimator("mediapipe").predict(rgb)) == 1
