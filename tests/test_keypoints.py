import numpy as np
import pytest

from shadowpose.pose.keypoints import (
    BLAZEPOSE_TO_COCO18_INDEX, COCO17_NAMES, COCO17_TO_COCO18_INDEX, COCO18_NAMES, LIMB_PAF_CHANNELS,
    LIMBS, NECK, Person, blazepose_to_coco18, coco17_to_coco18, coco18_to_coco17,
)

# MediaPipe's own landmark names (mp.solutions.pose.PoseLandmark), in index order.
BLAZEPOSE_NAMES = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index",
)


def _coco18_to_snake(name: str) -> str:
    side = {"L": "left_", "R": "right_"}
    if name in ("Nose", "Neck"):
        return name.lower()
    return side[name[0]] + name[1:].lower()


def test_coco17_mapping_matches_names():
    for i17, i18 in enumerate(COCO17_TO_COCO18_INDEX):
        assert COCO17_NAMES[i17] == _coco18_to_snake(COCO18_NAMES[i18])
    assert sorted(COCO17_TO_COCO18_INDEX) == [i for i in range(18) if i != NECK]


def test_blazepose_mapping_matches_names():
    import mediapipe as mp

    assert tuple(l.name.lower() for l in mp.solutions.pose.PoseLandmark) == BLAZEPOSE_NAMES
    for i18, ib in enumerate(BLAZEPOSE_TO_COCO18_INDEX):
        if i18 == NECK:
            assert ib == -1
        else:
            assert BLAZEPOSE_NAMES[ib] == _coco18_to_snake(COCO18_NAMES[i18])


def test_coco17_round_trip_and_neck():
    rng = np.random.default_rng(0)
    kp17 = np.concatenate([rng.uniform(0, 500, (17, 2)), np.ones((17, 1))], axis=1).astype(np.float32)
    kp18 = coco17_to_coco18(kp17)
    np.testing.assert_allclose(coco18_to_coco17(kp18), kp17)
    ls, rs = kp17[COCO17_NAMES.index("left_shoulder")], kp17[COCO17_NAMES.index("right_shoulder")]
    np.testing.assert_allclose(kp18[NECK, :2], (ls[:2] + rs[:2]) / 2)


def test_coco17_visibility_flags_and_missing_neck():
    kp17 = np.zeros((17, 3), np.float32)
    kp17[COCO17_NAMES.index("left_shoulder")] = (10, 20, 2)   # visible
    kp17[COCO17_NAMES.index("nose")] = (5, 6, 1)              # labelled, occluded
    kp18 = coco17_to_coco18(kp17)
    assert kp18[COCO18_NAMES.index("LShoulder"), 2] == 1.0
    assert kp18[COCO18_NAMES.index("Nose"), 2] == 1.0
    assert kp18[NECK, 2] == 0.0  # one shoulder missing: no neck
    assert kp18[COCO18_NAMES.index("RShoulder")].tolist() == [0, 0, 0]


def test_blazepose_to_coco18():
    lm = np.zeros((33, 3), np.float32)
    lm[:, 0] = np.arange(33) * 10
    lm[:, 1] = np.arange(33) * 10 + 1
    lm[:, 2] = 0.9
    lm[BLAZEPOSE_NAMES.index("left_knee"), 2] = 0.0
    kp = blazepose_to_coco18(lm)
    assert kp[COCO18_NAMES.index("RWrist")].tolist() == pytest.approx([160, 161, 0.9])
    assert kp[COCO18_NAMES.index("LKnee")].tolist() == [0, 0, 0]
    assert kp[NECK].tolist() == pytest.approx([115, 116, 0.9])  # shoulders 11 and 12


def test_limbs_cover_skeleton_and_pafs_are_a_partition():
    chans = [c for pair in LIMB_PAF_CHANNELS for c in pair]
    assert sorted(chans) == list(range(38))
    assert len(LIMBS) == len(LIMB_PAF_CHANNELS) == 19
    assert {p for limb in LIMBS for p in limb} == set(range(18))


def test_person_validates_shape_and_bbox():
    with pytest.raises(ValueError):
        Person(np.zeros((17, 3)))
    kp = np.zeros((18, 3), np.float32)
    assert Person(kp).bbox() is None
    kp[0] = (10, 20, 0.5)
    kp[4] = (30, 5, 0.7)
    p = Person(kp)
    assert p.num_parts == 2 and p.bbox() == (10, 5, 30, 20)
