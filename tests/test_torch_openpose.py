"""The PyTorch port of mobilenet_thin against cv2.dnn, and the pose-consistency loss."""

import numpy as np
import pytest
import torch

from shadowpose.io import load_image


@pytest.fixture(scope="module")
def port(openpose_model_path):
    from shadowpose.pose.torch_openpose import MobilenetThin

    return MobilenetThin.from_graph(openpose_model_path)


def test_port_equals_cv2_dnn_on_a_real_photo(port, openpose, coco_person):
    import cv2

    rgb = load_image(sorted((coco_person / "images").glob("*.jpg"))[3])
    rgb = cv2.resize(rgb, (432, 368), interpolation=cv2.INTER_AREA)
    heat, pafs, size = openpose.infer_maps(rgb)
    assert size == (432, 368)
    x = torch.from_numpy(np.ascontiguousarray(rgb[:, :, ::-1].transpose(2, 0, 1)).astype(np.float32))[None]
    with torch.no_grad():
        out = port(x)[0].numpy()
    assert out.shape == (57, 46, 54)
    np.testing.assert_allclose(out[:18], heat, atol=1e-4)
    np.testing.assert_allclose(out[19:], pafs, atol=1e-4)
    assert heat.max() > 0.5  # a real person's parts, not an all-zero comparison


def test_rgb_entry_and_batching_agree(port, astronaut):
    import cv2

    rgb = cv2.resize(astronaut, (128, 128), interpolation=cv2.INTER_AREA)
    x01 = torch.from_numpy(rgb.transpose(2, 0, 1).astype(np.float32) / 255)[None]
    bgr = torch.from_numpy(np.ascontiguousarray(rgb[:, :, ::-1].transpose(2, 0, 1)).astype(np.float32))[None]
    with torch.no_grad():
        a = port.forward_rgb(torch.cat([x01, x01.flip(3)]))
        b = port(bgr)
    torch.testing.assert_close(a[:1], b, atol=1e-4, rtol=1e-4)
    assert not torch.allclose(a[0], a[1])  # the flipped image gives other maps


def test_pose_consistency_loss(openpose_model_path, astronaut):
    import cv2

    from shadowpose.enhance.losses import LossWeights, PaperLoss, PoseConsistencyLoss

    rgb = cv2.resize(astronaut, (128, 128), interpolation=cv2.INTER_AREA)
    clear = torch.from_numpy(rgb.transpose(2, 0, 1).astype(np.float32) / 255)[None]
    loss = PoseConsistencyLoss(str(openpose_model_path))
    assert float(loss(clear, clear)) < 1e-8
    hazy = (0.3 * clear + 0.6).requires_grad_(True)
    value = loss(hazy, clear)
    # more haze, larger loss: the term measures what the pose network loses
    with torch.no_grad():
        assert float(loss(0.8 * clear + 0.15, clear)) < float(value.detach())
    assert float(value.detach()) > 5e-3
    value.backward()
    assert hazy.grad is not None and float(hazy.grad.abs().sum()) > 0
    assert all(p.grad is None for p in loss.parameters())  # the pose network stays frozen
    # in the full loss it is one more logged part, off by default
    assert "pose" not in PaperLoss(LossWeights(perceptual=0))(clear, clear)[1]
    total, parts = PaperLoss(LossWeights(perceptual=0, pose=2.0), pose_graph=str(openpose_model_path))(hazy, clear)
    assert parts["pose"] == pytest.approx(float(value.detach()), rel=1e-4) and float(total.detach()) >= 2 * parts["pose"]


def test_pose_consistency_loss_for_another_pose_network(openpose_model_path, astronaut, tmp_path):
    """pose_weights: the enhanced image is read by that network, the clear one by the original."""
    import cv2

    from shadowpose.enhance.losses import PoseConsistencyLoss
    from shadowpose.pose.torch_openpose import MobilenetThin, save_weights

    rgb = cv2.resize(astronaut, (128, 128), interpolation=cv2.INTER_AREA)
    clear = torch.from_numpy(rgb.transpose(2, 0, 1).astype(np.float32) / 255)[None]
    other = MobilenetThin.from_graph(str(openpose_model_path))
    with torch.no_grad():
        for p in other.parameters():
            p.mul_(1.05)
    save_weights(tmp_path / "other.safetensors", other)
    same = PoseConsistencyLoss(str(openpose_model_path))
    loss = PoseConsistencyLoss(str(openpose_model_path), str(tmp_path / "other.safetensors"))
    assert float(same(clear, clear)) < 1e-8 < float(loss(clear, clear))   # the readers differ
    pred = clear.clone().requires_grad_(True)
    loss(pred, clear).backward()
    assert float(pred.grad.abs().sum()) > 0 and all(p.grad is None for p in loss.parameters())


def test_enhancer_film_pairs_cover_a_severity_range(coco_person):
    from shadowpose.enhance.trainset import FilmPairs
    from shadowpose.io import iter_image_paths

    paths = iter_image_paths([coco_person / "images"])[:2]
    default = FilmPairs(paths, 160, 64, [2], seed=0)
    same = FilmPairs(paths, 160, 64, [2], seed=0, severity=(1.0, 1.0))
    light = FilmPairs(paths, 160, 64, [2], seed=0, severity=(0.5, 0.5))
    heavy = FilmPairs(paths, 160, 64, [2], seed=0, severity=(2.0, 2.0))
    assert torch.equal(default[(0, 0)][0], same[(0, 0)][0])               # severity 1 is the old default
    (light_film, clear), (heavy_film, clear_too) = light[(0, 0)], heavy[(0, 0)]
    assert torch.equal(clear, clear_too)                                  # the same crop …
    assert float((heavy_film - clear).abs().mean()) > float((light_film - clear).abs().mean())  # … heavier film


def test_torch_engine_finds_the_same_people_in_batches(openpose, openpose_model_path, coco_person):
    from shadowpose.pose.openpose import OpenPoseEstimator

    est = OpenPoseEstimator(model_path=openpose_model_path, engine="torch")
    images = [load_image(p) for p in sorted((coco_person / "images").glob("*.jpg"))[:4]]
    batched = est.predict_batch(images, batch_size=3)
    assert len(batched) == 4
    found = 0
    for im, people in zip(images, batched):
        ref = openpose.predict(im)
        assert len(people) == len(ref)
        for a, b in zip(people, ref):
            np.testing.assert_allclose(a.keypoints, b.keypoints, atol=0.05)
            found += int((a.keypoints[:, 2] > 0).sum())
    assert found >= 20
    with pytest.raises(ValueError, match="engine"):
        OpenPoseEstimator(model_path=openpose_model_path, engine="tensorrt")   # cv2, torch and onnx are the engines


def test_first_stages_is_the_networks_own_stage_and_refuses_stages_it_does_not_have(port, astronaut):
    import cv2

    from shadowpose.pose.torch_openpose import first_stages

    rgb = cv2.resize(astronaut, (128, 96), interpolation=cv2.INTER_AREA)
    bgr = torch.from_numpy(np.ascontiguousarray(rgb[:, :, ::-1].transpose(2, 0, 1)).astype(np.float32))[None]
    cut = first_stages(port, 3)
    assert cut.num_stages == 3 and not any(p.requires_grad for p in cut.parameters())
    with torch.no_grad():
        torch.testing.assert_close(cut(bgr), port(bgr, all_stages=True)[2])
    for bad in (0, 7, 2.0, True):
        with pytest.raises(ValueError, match="keeps 1..6 of them"):
            first_stages(port, bad)
