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
    # Full-set PCK@0.1 is about 0.79 (docs/benchmarks/pose.md); a broken mapping or grouping falls far below.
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


def _render_maps(people: np.ndarray, h: int, w: int) -> np.ndarray:
    """(1, 57, h, w) maps drawn from (N, 18, 3) keypoints in map pixels: a Gaussian per part
    (background: 1 - their maximum) and each limb's unit vector on the pixels within 1.5 of it."""
    from shadowpose.pose.keypoints import LIMB_PAF_CHANNELS, LIMBS

    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    maps = np.zeros((57, h, w), np.float32)
    for kp in people:
        for i, (x, y, c) in enumerate(kp):
            if c > 0:
                maps[i] = np.maximum(maps[i], np.exp(-((xs - x) ** 2 + (ys - y) ** 2) / 2))
        for (a, b), (cx, cy) in zip(LIMBS, LIMB_PAF_CHANNELS):
            if kp[a, 2] > 0 and kp[b, 2] > 0:
                d = kp[b, :2] - kp[a, :2]
                length = float(np.hypot(*d))
                u = d / length
                t = (xs - kp[a, 0]) * u[0] + (ys - kp[a, 1]) * u[1]
                off = np.abs((xs - kp[a, 0]) * u[1] - (ys - kp[a, 1]) * u[0])
                on = (t >= 0) & (t <= length) & (off <= 1.5)
                maps[19 + cx][on], maps[19 + cy][on] = u[0], u[1]
    maps[18] = 1 - maps[:18].max(axis=0)
    return maps[None]


def test_mirror_maps_turns_a_mirrored_persons_maps_into_the_persons():
    from shadowpose.pose.keypoints import FLIP_COCO18_INDEX
    from shadowpose.pose.openpose import mirror_maps

    rng = np.random.default_rng(0)
    h, w = 30, 40
    people = np.concatenate([rng.uniform(3, [w - 4, h - 4], (2, 18, 2)), np.ones((2, 18, 1))], axis=2).astype(np.float32)
    mirrored = people[:, list(FLIP_COCO18_INDEX)].copy()   # the mirror's right shoulder is the left one
    mirrored[..., 0] = w - 1 - mirrored[..., 0]
    direct, of_mirror = _render_maps(people, h, w), _render_maps(mirrored, h, w)
    assert np.abs(of_mirror - direct).max() > 0.5   # mirroring changes the maps
    np.testing.assert_allclose(mirror_maps(of_mirror), direct, atol=1e-5)
    np.testing.assert_allclose(mirror_maps(mirror_maps(direct)), direct, atol=1e-6)
    with pytest.raises(ValueError, match="57"):
        mirror_maps(direct[:, :19])


def test_mirror_maps_in_torch_equals_numpy():
    import torch

    from shadowpose.pose.openpose import mirror_maps, mirror_maps_torch

    maps = np.random.default_rng(1).normal(size=(2, 57, 6, 9)).astype(np.float32)
    np.testing.assert_allclose(mirror_maps_torch(torch.from_numpy(maps)).numpy(), mirror_maps(maps), atol=1e-7)
    with pytest.raises(ValueError, match="57"):
        mirror_maps_torch(torch.zeros(1, 19, 4, 4))


def test_flip_augmentation_gives_mirrored_people_on_the_mirrored_image(openpose_model_path, astronaut):
    from shadowpose.pose.keypoints import FLIP_COCO18_INDEX
    from shadowpose.pose.openpose import OpenPoseEstimator

    est = OpenPoseEstimator(model_path=openpose_model_path, flip=True, scales=(1.0, 1.5))
    a = est.predict(astronaut)
    b = est.predict(np.ascontiguousarray(astronaut[:, ::-1]))
    assert len(a) == len(b) == 1
    kb = b[0].keypoints[list(FLIP_COCO18_INDEX)]
    kb[:, 0] = np.where(kb[:, 2] > 0, astronaut.shape[1] - 1 - kb[:, 0], 0)
    ka = a[0].keypoints
    np.testing.assert_array_equal(ka[:, 2] > 0, kb[:, 2] > 0)
    np.testing.assert_allclose(kb[ka[:, 2] > 0, :2], ka[ka[:, 2] > 0, :2], atol=0.5)
    # the augmented keypoints are where one pass puts them, but for the odd ambiguous part
    one = OpenPoseEstimator(model_path=openpose_model_path).predict(astronaut)[0].keypoints
    both = (one[:, 2] > 0) & (ka[:, 2] > 0)
    near = np.hypot(*(ka[both, :2] - one[both, :2]).T) < 6
    assert both.sum() >= 6 and near.sum() >= both.sum() - 1, near


def test_augmented_maps_keep_the_one_pass_size_and_batches_agree(openpose_model_path, astronaut):
    from shadowpose.pose.openpose import OpenPoseEstimator

    est = OpenPoseEstimator(model_path=openpose_model_path, net_resolution="256x192", scales=(0.75, 1.25),
                            flip=True, engine="torch")
    heat, pafs, size = est.infer_maps(astronaut)
    assert size == (192, 192) and heat.shape == (18, 24, 24) and pafs.shape == (38, 24, 24)
    images = [astronaut, astronaut[:, ::-1].copy(), astronaut[:400]]   # two of one size: batched together
    batch = est.predict_batch(images)
    for image, people in zip(images, batch):
        one = est.predict(image)
        assert len(people) == len(one) >= 1
        np.testing.assert_allclose(people[0].keypoints, one[0].keypoints, atol=1e-3)
    for bad in ((), (0.1,), (1.0, 5.0)):
        with pytest.raises(ValueError, match="scales"):
            OpenPoseEstimator(model_path=openpose_model_path, scales=bad)


def test_an_oriented_box_turns_to_the_image_and_nothing_else():
    from shadowpose.pose.openpose import oriented_box

    assert oriented_box((362, 640), (256, 192)) == (192, 256)      # portrait frame, landscape box: turned
    assert oriented_box((640, 480), (256, 192)) == (256, 192)      # same orientation: as given
    assert oriented_box((1080, 1920), (192, 256)) == (192, 256)
    assert oriented_box((500, 500), (256, 192)) == (256, 192)      # a square image has no orientation
    assert oriented_box((362, 640), (256, 256)) == (256, 256)      # nor a square box
    assert oriented_box((362, 640), (-1, 368)) == (-1, 368)        # a -1 side follows the image already
    # the portrait frame of issue 40 in run's 256x192 box: 112x192 fixed (44 % of the box), 144x256 turned
    assert network_input_size((362, 640), (256, 192)) == (112, 192)
    assert network_input_size((362, 640), (256, 192), box="oriented") == (144, 256)
    assert network_input_size((640, 362), (256, 192), box="oriented") == network_input_size((640, 362), (256, 192))
    with pytest.raises(ValueError, match="box must be one of"):
        network_input_size((362, 640), (256, 192), box="sideways")


def test_a_portrait_frame_reaches_runs_network_in_a_portrait_box(astronaut):
    """Issue 40: `run` fitted a portrait camera's frames into its landscape 256x192 box — people
    at 44 % of the box's pixels. With ``box="oriented"`` (the default since) its pipeline turns the
    box, and the work box before it, to the frame; ``box="fixed"`` keeps it as given."""
    from shadowpose.stream.pipeline import Pipeline

    portrait = np.ascontiguousarray(np.resize(astronaut, (640, 362, 3)))
    seen = {}
    for box in ("oriented", "fixed"):
        pipe = Pipeline(box=box, smooth=False, net_resolution="256x192")
        forward = pipe.estimator._forward
        shapes = []
        pipe.estimator._forward = lambda blob, f=forward, s=shapes: (s.append(blob.shape[2:]), f(blob))[1]
        results = list(pipe.stream([portrait] * 2))
        assert len(results) == 2
        seen[box] = set(shapes)
    assert seen == {"oriented": {(256, 144)}, "fixed": {(192, 112)}}   # (h, w) of the network's input
    assert Pipeline(smooth=False).box == "oriented"   # run's default
    with pytest.raises(Exception, match="--box must be one of"):
        Pipeline(box="sideways")
