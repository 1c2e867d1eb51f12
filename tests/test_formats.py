import json

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.pose.formats import (
    CocoGroundTruth, openpose_json_name, read_coco_results, read_openpose_json, to_coco_results,
    write_coco_results, write_openpose_json,
)
from shadowpose.pose.keypoints import NECK, Person, coco18_to_coco17


def _person(seed, missing=(3, 10)):
    rng = np.random.default_rng(seed)
    kp = np.concatenate([rng.uniform(0, 640, (18, 2)), rng.uniform(0.1, 1, (18, 1))], axis=1)
    kp[list(missing)] = 0
    return Person(kp.astype(np.float32), score=float(rng.uniform()))


def test_openpose_json_round_trip(tmp_path):
    people = [_person(1), _person(2, missing=())]
    path = write_openpose_json(tmp_path / openpose_json_name("dir/photo.jpg"), people)
    assert path.name == "photo_keypoints.json"
    doc = json.loads(path.read_text())
    assert doc["version"] == 1.3 and len(doc["people"][0]["pose_keypoints_2d"]) == 54
    back = read_openpose_json(path)
    assert len(back) == 2
    for a, b in zip(people, back):
        np.testing.assert_allclose(a.keypoints, b.keypoints, atol=1e-3)


def test_openpose_reader_accepts_body25(tmp_path):
    body25 = np.arange(75, dtype=np.float32).reshape(25, 3)
    body25[:, 2] = 0.5
    (tmp_path / "x_keypoints.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": body25.ravel().tolist()}]}))
    (p,) = read_openpose_json(tmp_path / "x_keypoints.json")
    assert p.keypoints[8, 0] == body25[9, 0]  # RHip comes after BODY_25's MidHip
    assert p.keypoints[17, 0] == body25[18, 0]


@pytest.mark.parametrize("content, message", [
    ("{", "not valid JSON"),
    ('{"foo": 1}', "no 'people' list"),
    ('{"people": [{"pose_keypoints_2d": [1, 2, 3]}]}', "has 3 pose_keypoints_2d numbers"),
])
def test_openpose_reader_errors(tmp_path, content, message):
    p = tmp_path / "bad_keypoints.json"
    p.write_text(content)
    with pytest.raises(InputError, match=message):
        read_openpose_json(p)


def test_coco_results_round_trip(tmp_path):
    people = {7: [_person(3), _person(4)], 9: [_person(5, missing=(NECK, 0))]}
    path = write_coco_results(tmp_path / "res.json", people.items())
    doc = json.loads(path.read_text())
    assert len(doc) == 3 and all(len(r["keypoints"]) == 51 and r["category_id"] == 1 for r in doc)
    back = read_coco_results(path)
    assert sorted(back) == [7, 9]
    for image_id, ps in people.items():
        for a, b in zip(ps, back[image_id]):
            k17a, k17b = coco18_to_coco17(a.keypoints), coco18_to_coco17(b.keypoints)
            present = k17a[:, 2] > 0
            np.testing.assert_allclose(k17a[present, :2], k17b[present, :2], atol=0.01)
            assert ((k17b[:, 2] > 0) == present).all()
            assert b.score == pytest.approx(a.score, abs=1e-5)


def test_coco_results_missing_parts_have_zero_visibility():
    (r,) = to_coco_results([(1, [_person(6, missing=(0,))])])
    assert r["keypoints"][2] == 0  # nose (COCO-17 index 0) missing
    assert r["keypoints"][5] == 1


def test_ground_truth_reader(tmp_path):
    kp = [0] * 51
    kp[15:18] = [100, 50, 2]   # left_shoulder
    kp[18:21] = [60, 52, 1]    # right_shoulder
    doc = {"images": [{"id": 42, "file_name": "a/b/000042.jpg", "width": 200, "height": 100}],
           "annotations": [{"id": 1, "image_id": 42, "category_id": 1, "keypoints": kp, "bbox": [0, 0, 10, 10],
                            "num_keypoints": 2, "iscrowd": 0}],
           "categories": [{"id": 1, "name": "person"}]}
    (tmp_path / "gt.json").write_text(json.dumps(doc))
    gt = CocoGroundTruth(tmp_path / "gt.json")
    assert gt.image_id("elsewhere/000042.jpg") == 42
    (p,) = gt.people(42)
    assert p.keypoints[NECK].tolist() == [80, 51, 1]
    with pytest.raises(InputError, match="no image named nope.jpg"):
        gt.image_id("nope.jpg")
    (tmp_path / "bad.json").write_text("[]")
    with pytest.raises(InputError, match="not a COCO annotation file"):
        CocoGroundTruth(tmp_path / "bad.json")
