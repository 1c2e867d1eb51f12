"""The openpose backend on real images (needs the fetched model)."""

import numpy as np
import pytest

from shadowpose.io import load_image
from shadowpose.metrics import pck
from shadowpose.pose.formats import CocoGroundTruth
from shadowpose.pose.keypoints import COCO18_NAMES
from shadowpose.pose.openpose import network_input_size, parse_resolution


def test_network_input_size_keeps_aspect_ratio():
    assert network_input_size((640, 480), (432, 368)) == (432, 320)
    assert network_input_size((480, 640), (432, 368)) == (272, 368)
    assert network_input_size((640, 480), (-1, 368)) == (496, 368)
    assert network_input_size((256, 256), (256, 256)) == (256, 256)
    assert parse_resolution("-1x368") == (-1, 368)
    for bad in ("432", "0x368", "-1x-1", "axb"):
        with pytest.raises(ValueError):
            parse_resolution(bad)


def test_astronaut_one_person_with_face_and_shoulders(openpose, astronaut):
    people = openpose.predict(astronaut)
    assert len(people) == 1
    kp = people[0].keypoints
    for part in ("Nose", "Neck", "REye", "LEye", "RShoulder", "LShoulder"):
        assert kp[COCO18_NAMES.index(part), 2] > 0, part
    # Her nose is at about (225, 125) in the 512x512 photo, her right eye left of her left eye.
    nose = kp[COCO18_NAMES.index("Nose")]
    assert abs(nose[0] - 225) < 12 and abs(nose[1] - 125) < 12
    assert kp[COCO18_NAMES.index("REye"), 0] < kp[COCO18_NAMES.index("LEye"), 0]


def test_keypoints_scale_with_the_image(openpose, astronaut):
    import cv2

    big = cv2.resize(astronaut, (1024, 1024), interpolation=cv2.INTER_CUBIC)
    a, b = openpose.predict(astronaut)[0].keypoints, openpose.predict(big)[0].keypoints
    both = (a[:, 2] > 0) & (b[:, 2] > 0)
    assert both.sum() >= 6
    np.testing.assert_allclose(b[both, :2] / 2, a[both, :2], atol=4)


def test_blank_image_has_no_people(openpose):
    assert openpose.predict(np.full((240, 320, 3), 127, np.uint8)) == []


def test_rejects_wrong_array(openpose):
    with pytest.raises(ValueError, match="uint8 RGB"):
        openpose.predict(np.zeros((10, 10), np.float32))


def test_pck_on_coco_sample(openpose, coco_person):
    gt = CocoGroundTruth(coco_person / "person_keypoints.json")
    ids = sorted(gt.images)[:25]
    preds = {i: openpose.predict(load_image(coco_person / "images" / gt.images[i]["file_name"])) for i in ids}
    res = pck(gt, preds)
    assert res.n_people >= 15
    # Full-set PCK@0.1 is about 0.79 (docs/BENCHMARKS.md); a broken mapping or grouping falls far below.
    assert res.pck > 0.65
    assert abs(res.mean_offset[0]) < 3 and abs(res.mean_offset[1]) < 3


def test_pck_precision_counts_the_wrong_reports_of_matched_people():
    from shadowpose.metrics.groundtruth import PckGroundTruth
    from shadowpose.pose.keypoints import Person

    labelled = np.zeros((18, 3), np.float32)
    for part, xy in {0: (100, 40), 2: (80, 80), 5: (120, 80), 8: (85, 160), 11: (115, 160), 9: (85, 220)}.items():
        labelled[part] = (*xy, 2)
    gt = PckGroundTruth({0: labelled[None]})
    found = labelled.copy()
    found[:, 2] = (labelled[:, 2] > 0).astype(np.float32)
    found[9, :2] = (160, 100)          # a knee reported far from the labelled one
    found[0, 2] = 0                    # the nose not reported
    found[14] = (95, 35, 1.0)          # an eye: not labelled, so neither right nor wrong
    res = pck(gt, {0: [Person(found, 1.0)]}, min_keypoints=1, min_box_height=10)
    assert (res.n_correct, res.n_labelled, res.n_reported) == (4, 6, 5)
    assert res.pck == pytest.approx(4 / 6) and res.precision == pytest.approx(4 / 5)
