"""The film-adapted pose network: its training data, loss, trainer and weights files."""

from __future__ import annotations

import math
import os

import cv2
import numpy as np
import pytest
import torch

from shadowpose.errors import ModelError
from shadowpose.film import DEFAULT_RANGES, severity_ranges, simulate_film
from shadowpose.pose.keypoints import COCO18_NAMES, FLIP_COCO18_INDEX
from shadowpose.pose.trainset import PoseFilmSamples, Sample, gt_heatmaps, lspet_people


def test_severity_scale_is_the_default_at_one_and_heavier_above():
    assert severity_ranges(1.0) == DEFAULT_RANGES
    heavy = severity_ranges(1.6)
    assert heavy.haze[1] > DEFAULT_RANGES.haze[1] and heavy.read_noise[1] > DEFAULT_RANGES.read_noise[1]
    assert heavy.exposure[0] < DEFAULT_RANGES.exposure[0] and heavy.severity == 1.6
    with pytest.raises(ValueError, match="severity"):
        severity_ranges(0)
    film = simulate_film(np.full((32, 32, 3), 120, np.uint8), 2, 0, ranges=heavy)
    assert film.params.severity == 1.6 and film.params.to_row()["severity"] == 1.6   # recorded in meta.csv
    light = simulate_film(np.full((32, 32, 3), 120, np.uint8), 2, 0, ranges=severity_ranges(1.0))
    assert light.params.ballistic_fraction() > film.params.ballistic_fraction()


def test_every_severity_of_the_scale_gives_valid_ranges():
    from dataclasses import astuple

    for s in (0.25, 0.5, 0.9, 1.0, 1.6, 2.5, 4.0):
        r = severity_ranges(s)
        assert all(v[0] <= v[1] for v in astuple(r) if isinstance(v, tuple)), s
        simulate_film(np.zeros((32, 32, 3), np.uint8), 2, np.random.default_rng(0), ranges=r)


def test_flip_swaps_left_and_right():
    names = [COCO18_NAMES[i] for i in FLIP_COCO18_INDEX]
    assert names[2] == "LShoulder" and names[5] == "RShoulder" and names[0] == "Nose" and names[14] == "LEye"
    assert [FLIP_COCO18_INDEX[i] for i in FLIP_COCO18_INDEX] == list(range(18))


def test_lsp_joints_map_to_coco18():
    joints = [[float(k), 10.0 * k, 1] for k in range(14)]
    joints[3][2] = 0   # an occluded left hip is left out
    kp = lspet_people(joints)[0]
    assert kp[COCO18_NAMES.index("RAnkle")].tolist() == [0.0, 0.0, 1.0]
    assert kp[COCO18_NAMES.index("Neck")].tolist() == [12.0, 120.0, 1.0]
    assert kp[COCO18_NAMES.index("LHip"), 2] == 0 and kp[COCO18_NAMES.index("Nose"), 2] == 0


def test_ground_truth_heatmap_peaks_at_the_keypoint():
    kp = np.zeros((1, 18, 3), np.float32)
    kp[0, 4] = (8 * 5 + 3.5, 8 * 2 + 3.5, 1)     # the centre of map cell (x 5, y 2)
    maps = gt_heatmaps(kp, 64, 96)
    assert maps.shape == (18, 8, 12) and np.unravel_index(maps[4].argmax(), maps[4].shape) == (2, 5)
    assert maps[4].max() == pytest.approx(1.0) and maps[3].max() == 0


def test_samples_are_deterministic_and_keep_labels_in_the_crop():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (200, 300, 3), dtype=np.uint8)
    people = np.zeros((1, 18, 3), np.float32)
    people[0, :, :2] = (150, 100)
    people[0, :, 2] = 1
    data = PoseFilmSamples([Sample(image, people, "a")], crop=64, long_side=(120, 160), severity=(1.0, 1.5))
    film, clear, gt, has_gt, covered, empty = data[(0, 0)]
    again = data[(0, 0)]
    assert film.shape == clear.shape == (3, 64, 64) and gt.shape == (18, 8, 8) and bool(has_gt) and not bool(covered)
    assert torch.equal(film, again[0]) and torch.equal(gt, again[2])
    assert not torch.equal(film, data[(1, 0)][0])


def test_camera_degradation_changes_only_the_film_image_and_is_deterministic(astronaut):
    from shadowpose.pose.trainset import degrade_camera

    img = cv2.resize(astronaut, (160, 120), interpolation=cv2.INTER_AREA)
    out = degrade_camera(img, np.random.default_rng(1))
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.array_equal(out, degrade_camera(img, np.random.default_rng(1)))
    assert np.abs(out.astype(int) - img).mean() > 1   # it degrades
    people = np.zeros((0, 18, 3), np.float32)
    plain = PoseFilmSamples([Sample(img, people, "a")], crop=64, long_side=(120, 160))
    always = PoseFilmSamples([Sample(img, people, "a")], crop=64, long_side=(120, 160), camera_degrade=1.0)
    (f0, c0, g0, *_), (f1, c1, g1, *_) = plain[(0, 0)], always[(0, 0)]
    assert torch.equal(c0, c1) and torch.equal(g0, g1) and not torch.equal(f0, f1)


def test_negatives_are_labelled_empty_repeated_and_keep_the_held_out_ids_out(tmp_path):
    from shadowpose.io import write_image
    from shadowpose.pose.trainset import negative_samples

    room = np.random.default_rng(1).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    for name in ("1400.jpg", "1401.jpg", "1402.png", "kitchen.jpg"):   # 1400: a held-out id
        write_image(tmp_path / name, room)
    samples = negative_samples([tmp_path], long_side=100, repeat=3)
    assert sorted({s.name for s in samples}) == ["1401.jpg", "1402.png", "kitchen.jpg"] and len(samples) == 9
    assert max(samples[0].image.shape[:2]) == 100
    film, clear, gt, has_gt, *_ = PoseFilmSamples(samples, crop=64, long_side=(80, 100))[(0, 0)]
    assert bool(has_gt) and float(gt.max()) == 0.0   # labelled: nobody there


@pytest.fixture(scope="module")
def teacher(openpose_model_path):
    from shadowpose.pose.torch_openpose import MobilenetThin

    return MobilenetThin.from_graph(openpose_model_path)


def test_weights_files_round_trip_and_refuse_other_files(teacher, tmp_path, astronaut, openpose):
    from shadowpose.enhance.nets import create_model
    from shadowpose.enhance.weights import save_weights as save_enhancer
    from shadowpose.pose.openpose import OpenPoseEstimator
    from shadowpose.pose.torch_openpose import load_weights, save_weights

    path = save_weights(tmp_path / "student.safetensors", teacher, half=True, steps=0)
    student, meta = load_weights(path)
    assert meta["steps"] == 0 and meta["arch"] == "mobilenet-thin" and student.num_stages == 6
    x = torch.rand(1, 3, 64, 64) * 255
    with torch.no_grad():
        assert (student(x) - teacher(x)).abs().max() < 2e-2   # float16 storage
    # an untrained student (stored as float32) finds the people the original network finds
    exact = save_weights(tmp_path / "student32.safetensors", teacher)
    people, original = OpenPoseEstimator(weights=exact).predict(astronaut), openpose.predict(astronaut)
    assert len(people) == len(original) == 1 and people[0].num_parts == original[0].num_parts >= 8
    found = original[0].present
    assert np.abs(people[0].keypoints[found, :2] - original[0].keypoints[found, :2]).max() < 1.0
    (tmp_path / "garbage.safetensors").write_bytes(b"not a weights file")
    with pytest.raises(ModelError, match="garbage.safetensors: not a safetensors weights file"):
        load_weights(tmp_path / "garbage.safetensors")
    save_enhancer(tmp_path / "fast.safetensors", create_model("fast"), "fast")
    with pytest.raises(ModelError, match="not a shadowpose pose network .*'fast'"):
        load_weights(tmp_path / "fast.safetensors")


def test_the_grouping_a_weights_file_records_is_the_estimators_unless_told_otherwise(teacher, tmp_path, astronaut):
    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    from shadowpose.cli import main
    from shadowpose.io import write_image
    from shadowpose.pose.openpose import OpenPoseEstimator
    from shadowpose.pose.paf import PafConfig
    from shadowpose.pose.torch_openpose import load_weights, save_weights

    strict = save_weights(tmp_path / "strict.safetensors", teacher, grouping={"min_mean_score": 10.0})
    plain = save_weights(tmp_path / "plain.safetensors", teacher)
    for engine in ("torch", "onnx"):
        est = OpenPoseEstimator(weights=strict, engine=engine)
        assert est.paf.min_mean_score == 10.0 and not est.predict(astronaut)   # no one scores 10 per part
        assert OpenPoseEstimator(weights=plain, engine=engine).paf == PafConfig()
    told = OpenPoseEstimator(weights=strict, engine="torch", paf=PafConfig())
    assert told.paf == PafConfig() and len(told.predict(astronaut)) == 1
    # a file whose grouping metadata names no PafConfig field: one line naming the file
    bad = tmp_path / "bad_grouping.safetensors"
    with safe_open(str(plain), framework="pt") as f:
        meta = f.metadata()
    save_file(load_file(str(plain)), str(bad), metadata={**meta, "grouping": '{"min_score": 0.5}'})
    with pytest.raises(ModelError, match="bad_grouping.safetensors: bad grouping metadata .*unknown grouping field"):
        load_weights(bad)
    photo = write_image(tmp_path / "a.png", astronaut)
    assert main(["pose", str(photo), "--out", str(tmp_path / "kp"), "--backend", f"openpose-film:{bad}"]) == 2


def test_an_exported_onnx_file_keeps_its_weights_grouping(teacher, tmp_path, astronaut, capsys):
    import onnx

    from shadowpose.cli import main
    from shadowpose.io import write_image
    from shadowpose.pose import create_estimator, shipped_weights
    from shadowpose.pose.openpose import OpenPoseEstimator
    from shadowpose.pose.paf import PafConfig
    from shadowpose.pose.onnx_runtime import OnnxNetwork
    from shadowpose.pose.torch_openpose import export_onnx, save_weights

    strict = save_weights(tmp_path / "strict.safetensors", teacher, grouping={"min_mean_score": 10.0})
    exported = tmp_path / "strict.onnx"
    assert main(["export", "--backend", f"openpose-film:{strict}", "--onnx", str(exported)]) == 0
    assert OnnxNetwork(exported).metadata == {"grouping": {"min_mean_score": 10.0}}
    est = create_estimator(f"openpose-film:{exported}")
    assert est.engine == "onnx" and est.paf.min_mean_score == 10.0 and not est.predict(astronaut)
    plain = export_onnx(teacher, tmp_path / "plain.onnx")
    assert OnnxNetwork(plain).metadata == {} and OpenPoseEstimator(weights=plain).paf == PafConfig()
    # the shipped network's export groups as the shipped network does
    assert main(["export", "--backend", "openpose-film", "--onnx", str(tmp_path / "film.onnx")]) == 0
    assert create_estimator(f"openpose-film:{tmp_path / 'film.onnx'}").paf.min_mean_score == 0.55
    # the cut backend exports its first stages: the same maps as it runs; a file with fewer stages refused
    assert main(["export", "--backend", "openpose-film-4", "--onnx", str(tmp_path / "film4.onnx")]) == 0
    exported4, cut = create_estimator(f"openpose-film:{tmp_path / 'film4.onnx'}"), create_estimator("openpose-film-4")
    blob, _ = cut._network_input(astronaut)
    np.testing.assert_allclose(exported4._forward(blob), cut._forward(blob), atol=1e-4)
    capsys.readouterr()
    assert main(["export", "--backend", f"openpose-film-4:{shipped_weights('openpose-film-fast')}", "--onnx",
                 str(tmp_path / "x4.onnx")]) == 2
    assert "has 2 refinement stages, fewer than the 4 asked for" in capsys.readouterr().err
    assert not (tmp_path / "x4.onnx").exists()
    # a pose backend with no trained weights, and an ONNX file whose grouping is bad: one line, exit 2
    capsys.readouterr()
    assert main(["export", "--backend", "openpose", "--onnx", str(tmp_path / "x.onnx")]) == 2
    assert "no trained weights to export" in capsys.readouterr().err and not (tmp_path / "x.onnx").exists()
    assert main(["export", "--backend", "openpose-film", "--onnx", str(tmp_path / "film.bin")]) == 2
    assert "must end in .onnx" in capsys.readouterr().err and not (tmp_path / "film.bin").exists()
    # thresholds a file would refuse are never written; a file that holds them is refused in one line
    with pytest.raises(ModelError, match="unknown grouping field"):
        export_onnx(teacher, tmp_path / "never.onnx", grouping={"min_score": 0.5})
    assert not (tmp_path / "never.onnx").exists()
    bad = tmp_path / "bad.onnx"
    for recorded, message in [('{"min_score": 0.5}', "unknown grouping field"), ("{", "not JSON"),
                              ("[1]", "must be an object")]:
        model = onnx.load(str(plain))
        onnx.helper.set_model_props(model, {"grouping": recorded})
        onnx.save(model, str(bad))
        with pytest.raises(ModelError, match=f"bad.onnx: bad grouping metadata .*{message}"):
            OnnxNetwork(bad)
    photo = write_image(tmp_path / "a.png", astronaut)
    assert main(["pose", str(photo), "--out", str(tmp_path / "kp"), "--backend", f"openpose-film:{bad}"]) == 2


def test_missing_shipped_pose_weights_are_one_line_naming_the_training_config(monkeypatch, tmp_path, capsys):
    import dataclasses

    from shadowpose.cli import main
    from shadowpose.pose import SHIPPED, create_estimator

    gone = dataclasses.replace(SHIPPED["openpose-film"], file=tmp_path / "absent.safetensors")
    monkeypatch.setitem(SHIPPED, "openpose-film", gone)
    with pytest.raises(ModelError, match=r"'openpose-film' has no weights installed.*configs/openpose-film.toml"):
        create_estimator("openpose-film")
    assert main(["export", "--backend", "openpose-film", "--onnx", str(tmp_path / "film.onnx")]) == 2
    assert "has no weights installed" in capsys.readouterr().err and not (tmp_path / "film.onnx").exists()
    # the cut backend names itself: the way out is its own NAME:PATH, not the whole network's
    with pytest.raises(ModelError, match=r"'openpose-film-4' has no weights installed with the package "
                                         r"\(openpose-film's\): --backend openpose-film-4:PATH"):
        create_estimator("openpose-film-4")


def test_weight_space_ensemble_runs_from_the_original_to_the_tuned_network(teacher):
    from shadowpose.pose.torch_openpose import MobilenetThin, interpolate_with_original

    torch.manual_seed(0)
    tuned = MobilenetThin(num_stages=2)   # a "fine-tuned" 2-stage student: random weights
    x = torch.rand(1, 3, 64, 48) * 255
    with torch.no_grad():
        original = MobilenetThin.from_graph(num_stages=2)(x)
        ends = [interpolate_with_original(tuned, a)(x) for a in (0.0, 1.0)]
        mid = interpolate_with_original(tuned, 0.5).state_dict()
    assert torch.allclose(ends[0], original, atol=1e-5) and torch.allclose(ends[1], tuned(x), atol=1e-5)
    w0, w1 = teacher.state_dict()["conv0.weight"], tuned.state_dict()["conv0.weight"]
    assert torch.allclose(mid["conv0.weight"], (w0 + w1) / 2)
    with pytest.raises(ValueError, match="alpha must be in"):
        interpolate_with_original(tuned, 1.5)


def test_a_weight_soup_averages_networks_with_the_original(teacher):
    from shadowpose.pose.torch_openpose import MobilenetThin, interpolate_with_original, weight_soup

    torch.manual_seed(0)
    a, b = MobilenetThin(num_stages=2), MobilenetThin(num_stages=2)
    soup = weight_soup([a, b], [0.25, 0.25]).state_dict()
    w0 = MobilenetThin.from_graph(num_stages=2).state_dict()["conv0.weight"]
    wa, wb = a.state_dict()["conv0.weight"], b.state_dict()["conv0.weight"]
    assert torch.allclose(soup["conv0.weight"], 0.5 * w0 + 0.25 * wa + 0.25 * wb, atol=1e-6)
    one = weight_soup([a], [0.3]).state_dict()   # one network: WiSE-FT's α-mix
    assert all(torch.equal(one[k], v) for k, v in interpolate_with_original(a, 0.3).state_dict().items())
    with pytest.raises(ValueError, match="sum to at most 1"):
        weight_soup([a, b], [0.6, 0.6])
    with pytest.raises(ValueError, match="different numbers of stages"):
        weight_soup([a, MobilenetThin(num_stages=1)], [0.2, 0.2])


def test_before_training_the_student_is_the_original_and_a_step_lowers_the_loss(teacher, astronaut):
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import DistillLoss, targets

    from shadowpose.film import simulate

    student = MobilenetThin.from_graph()
    for p in student.parameters():
        p.requires_grad_(True)
    photo = cv2.resize(astronaut, (128, 128), interpolation=cv2.INTER_AREA)
    as_tensor = lambda im: torch.from_numpy(im.transpose(2, 0, 1).copy()).float()[None] / 255  # noqa: E731
    clear = as_tensor(photo)
    film = as_tensor(simulate(photo, 3, 0))
    gt = torch.zeros(1, 18, 16, 16)
    target = targets(teacher, clear, gt, torch.tensor([False]), True)
    with torch.no_grad():
        assert torch.allclose(student(clear.flip(1) * 255), target, atol=1e-5)
    criterion = DistillLoss(student, foreground=20, intermediate=1, anchor=0.02)
    opt = torch.optim.Adam(student.parameters(), lr=1e-5)
    losses = []
    for _ in range(3):
        loss, parts = criterion(student(film.flip(1) * 255, all_stages=True), target, student)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < losses[0] and parts["anchor"] > 0
    assert all(not p.requires_grad for p in teacher.parameters())


def test_false_peaks_cost_everywhere_or_only_away_from_people():
    """A peak the target does not have costs more under the symmetric weighting; with
    false_peaks = "background" only where no person is near in the target."""
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import PERSON_MARGIN, DistillLoss

    student = MobilenetThin.from_graph(num_stages=1)
    target = torch.zeros(1, 57, 32, 32)
    target[0, 0, 5, 5] = 1.0                         # a person's nose at the top left
    near, far = (5, 5 + PERSON_MARGIN - 1), (28, 28)
    for where in (near, far):
        out = target.clone()
        out[0, 0, where[0], where[1]] = 0.8          # the student's extra peak
        cost = {mode if sym else False: float(DistillLoss(student, 20, 1, 0, sym, mode)([out], target, student)[0])
                for sym, mode in ((False, "everywhere"), (True, "everywhere"), (True, "background"))}
        plain = cost[False]
        assert cost["everywhere"] == pytest.approx(17 * plain, rel=1e-4)   # 1 + 20 × the false peak's 0.8
        assert cost["background"] == pytest.approx(plain if where == near else 17 * plain, rel=1e-4)


def tiny_pose_config(path, coco_person, max_steps: int, num_stages: int = 2, model: str = "", train: str = "",
                     loss: str = ""):
    """A pose training config of a few 64² crops of ``coco_person``, one thread, a checkpoint
    every step; ``model`` / ``train`` / ``loss``: more lines of those sections."""
    path.write_text(f'''[model]
arch = "mobilenet-thin"
num_stages = {num_stages}
{model}
[data]
coco_dirs = ["{coco_person}"]
crop = 64
long_side = [96, 128]
[train]
batch_size = 2
max_steps = {max_steps}
checkpoint_every = 1
log_every = 1
val_every = 0
num_workers = 0
threads = 1
{train}
[loss]
{loss}
''')
    return path


def test_train_and_resume_a_tiny_run(tmp_path, coco_person, openpose_model_path):
    from shadowpose.cli import main

    config = tiny_pose_config(tmp_path / "tiny.toml", coco_person, max_steps=2)
    run = tmp_path / "run"
    assert main(["train", "--config", str(config), "--out", str(run), "-q"]) == 0
    assert (run / "model.safetensors").is_file() and (run / "ckpt" / "latest.json").is_file()
    assert main(["train", "--config", str(config), "--out", str(run), "-q"]) == 2   # refuses to overwrite
    tiny_pose_config(config, coco_person, max_steps=3)
    assert main(["train", "--config", str(config), "--out", str(run), "--resume", "-q"]) == 0
    rows = (run / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1", "2", "3"]
    from shadowpose.pose.torch_openpose import load_weights

    _, meta = load_weights(run / "model.safetensors")
    assert meta["steps"] == 3 and meta["stopped"] is False


def test_a_surgical_run_changes_only_the_first_layers(tmp_path, coco_person, openpose_model_path, capsys):
    """trainable = "trunk:K": the first convolution and K trunk blocks learn, the rest stay
    the original's bit for bit; a K past the trunk is one line."""
    from shadowpose.cli import main
    from shadowpose.pose.torch_openpose import MobilenetThin, load_weights

    config = tiny_pose_config(tmp_path / "tiny.toml", coco_person, max_steps=2, model='trainable = "trunk:2"')
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "run"), "-q"]) == 0
    tuned = load_weights(tmp_path / "run" / "model.safetensors")[0].state_dict()
    original = MobilenetThin.from_graph(num_stages=2).state_dict()
    changed = {k for k in original if not torch.equal(tuned[k], original[k].to(tuned[k]))}
    assert changed and changed <= {k for k in original if k.startswith(("conv0.", "trunk.0.", "trunk.1."))}, changed
    assert "conv0.weight" in changed
    capsys.readouterr()
    bad = tiny_pose_config(tmp_path / "bad.toml", coco_person, max_steps=2, model='trainable = "trunk:12"')
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "bad"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "trainable" in err and "11 blocks" in err, err


def test_a_run_from_init_resumes_to_the_weights_of_an_uninterrupted_run(tmp_path, coco_person, openpose_model_path,
                                                                       monkeypatch, capsys):
    """The anchor's θ₀ is ``init``'s weights after a resume too, and another init is refused."""
    import json

    from shadowpose.cli import main
    from shadowpose.pose.torch_openpose import MobilenetThin, load_weights, save_weights

    start = MobilenetThin.from_graph(num_stages=1)
    with torch.no_grad():
        for q in start.parameters():
            q.add_(torch.randn_like(q) * 0.05)   # far from the original: a wrong anchor would pull hard
    init = save_weights(tmp_path / "init.safetensors", start)
    config = tmp_path / "tiny.toml"

    def steps(n: int):
        return tiny_pose_config(config, coco_person, max_steps=n, num_stages=1, model=f'init = "{init}"',
                                train="lr = 1e-3", loss="anchor = 1.0")
    # Adam's moments are kept in bfloat16 in a checkpoint (exact only without that rounding)
    monkeypatch.setattr("shadowpose.runs.compact_state", lambda state: state)
    steps(3)
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "whole"), "-q"]) == 0
    steps(2)
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "parts"), "-q"]) == 0
    steps(3)
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "parts"), "--resume", "-q"]) == 0
    whole, _ = load_weights(tmp_path / "whole" / "model.safetensors")
    parts, _ = load_weights(tmp_path / "parts" / "model.safetensors")
    for a, b in zip(whole.state_dict().values(), parts.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)   # Adam moves each weight ~1e-3 a step
    with torch.no_grad():
        next(start.parameters()).add_(0.01)
    save_weights(init, start)   # the same path, other weights: another anchor
    steps(4)
    capsys.readouterr()
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "parts"), "--resume", "-q"]) == 2
    assert "SHA-256 differs" in capsys.readouterr().err
    saved = tmp_path / "parts" / "config.json"   # a run from before the checksum: its init's path, a warning
    saved.write_text(json.dumps({k: v for k, v in json.loads(saved.read_text()).items() if k != "init_sha256"}))
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "parts"), "--resume", "-q"]) == 0
    assert "checksum was recorded" in capsys.readouterr().err


def test_onnx_export_equals_pytorch_at_any_input_size(teacher, tmp_path):
    import onnx as onnx_format

    from shadowpose.pose.onnx_runtime import OnnxNetwork
    from shadowpose.pose.torch_openpose import export_onnx

    path = export_onnx(teacher, tmp_path / "pose.onnx")
    ops = [n.op_type for n in onnx_format.load(str(path)).graph.node]
    convs = sum(isinstance(m, torch.nn.Conv2d) for m in teacher.modules())
    # each "SAME" padding is its convolution's pads attribute: a Pad node would be run apart
    # from the convolution and out of ONNX Runtime's blocked layout (EXPORT_VERSION 2)
    assert "Pad" not in ops and ops.count("Conv") == convs
    onnx = OnnxNetwork(path)
    for shape in ((1, 3, 192, 256), (2, 3, 240, 320)):
        x = torch.rand(*shape) * 255
        with torch.no_grad():
            expected = teacher(x).numpy()
        assert np.abs(onnx(x.numpy()) - expected).max() < 1e-3, shape
    (tmp_path / "bad.onnx").write_bytes(b"garbage")
    with pytest.raises(ModelError, match="bad.onnx: not an ONNX model"):
        OnnxNetwork(tmp_path / "bad.onnx")


def test_same_padding_pads_as_tensorflow_at_every_stride_and_size():
    import torch.nn.functional as F

    from shadowpose.pose.torch_openpose import SameConv

    torch.manual_seed(0)
    for k, stride in ((3, 1), (3, 2), (1, 1), (1, 2)):
        conv = SameConv(4, 5, k, stride)
        for h, w in ((16, 16), (17, 15), (9, 12)):
            x = torch.rand(1, 4, h, w)
            pads = []
            for size in (w, h):   # TensorFlow's SAME: out = ceil(size / stride), the extra pixel at the end
                total = max((math.ceil(size / stride) - 1) * stride + k - size, 0)
                pads += [total // 2, total - total // 2]
            expected = F.conv2d(F.pad(x, pads), conv.weight, conv.bias, stride)
            with torch.no_grad():
                assert torch.allclose(conv(x), expected, atol=1e-6), (k, stride, h, w)


def test_the_shipped_film_network_loads_through_every_entry_point(tmp_path, astronaut, capsys):
    from shadowpose import Pipeline, create_estimator
    from shadowpose.cli import main
    from shadowpose.io import write_image
    from shadowpose.pose import SHIPPED

    assert SHIPPED["openpose-film"].verified().stat().st_size < 8e6
    est = create_estimator("openpose-film")
    assert est.name == "openpose-film" and est.engine == "onnx" and est.predict(astronaut)
    assert est.paf.min_mean_score == 0.55   # recorded in its weights: the soup's threshold against false people
    photo = write_image(tmp_path / "a.png", astronaut)
    assert main(["pose", str(photo), "--out", str(tmp_path / "kp"), "--backend", "openpose-film"]) == 0
    assert (tmp_path / "kp" / "a_keypoints.json").is_file()
    pipe = Pipeline(enhancer="none", backend="openpose-film", onnx=False)
    results = list(pipe.stream([astronaut, astronaut]))
    assert len(results) == 2 and results[0].people
    (tmp_path / "garbage.safetensors").write_bytes(b"nonsense")
    capsys.readouterr()
    assert main(["pose", str(photo), "--out", str(tmp_path / "kp2"), "--backend",
                 f"openpose-film:{tmp_path / 'garbage.safetensors'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "garbage.safetensors: not a safetensors weights file" in err[0]
    assert main(["pose", str(photo), "--out", str(tmp_path / "kp3"), "--backend",
                 f"openpose-film:{photo}"]) == 2
    assert "not a safetensors weights file" in capsys.readouterr().err


def test_run_defaults_to_the_fast_film_network_and_no_enhanced_image(astronaut):
    from shadowpose import create_estimator
    from shadowpose.film import simulate
    from shadowpose.pose import SHIPPED
    from shadowpose.pose.torch_openpose import load_weights
    from shadowpose.stream.pipeline import RUN_BACKEND, RUN_ENHANCER, Pipeline

    assert (RUN_BACKEND, RUN_ENHANCER) == ("openpose-film-fast", "none")
    net, meta = load_weights(SHIPPED["openpose-film-fast"].verified())
    assert len(net.stages) == 2 and SHIPPED["openpose-film-fast"].file.stat().st_size < 4e6
    est = create_estimator("openpose-film-fast", net_resolution="256x192")
    assert est.name == "openpose-film-fast" and est.predict(simulate(astronaut, 2, rng=0))
    pipe = Pipeline()
    assert pipe.enhancer.name == "none" and pipe.estimator.name == "openpose-film-fast"
    if (os.cpu_count() or 1) <= 2:   # no enhancer: the pose network gets every core, one frame on each
        assert pipe.threads == 1 and pipe.pose_workers == os.cpu_count()
        assert Pipeline(pose_workers=1).threads == os.cpu_count()   # one frame at a time: all the cores for it
        assert Pipeline(enhancer="clahe", backend="openpose").threads == 1


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine (a GPU run is one "
                    "`shadowpose train` with device = \"cuda\")")
def test_a_training_step_on_the_gpu(tmp_path, coco_person, openpose_model_path):
    from shadowpose.pose.train import PoseTrainConfig, train_pose

    cfg = PoseTrainConfig(num_stages=2, coco_dirs=[str(coco_person)], crop=64, long_side=[96, 128], batch_size=2,
                          max_steps=2, checkpoint_every=2, val_every=0, num_workers=0, device="cuda")
    assert train_pose(cfg, tmp_path / "run", progress=False).is_file()


def test_a_missing_photo_folder_is_one_line_and_leaves_no_run_folder(tmp_path, coco_person, openpose_model_path, capsys):
    from shadowpose.cli import main

    config = tiny_pose_config(tmp_path / "tiny.toml", tmp_path / "no_such_photos", max_steps=2)
    run = tmp_path / "run"
    assert main(["train", "--config", str(config), "--out", str(run), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no_such_photos" in err, err
    assert not run.exists(), "nothing written before the photos load"
