"""Self-training on the user's covered footage: confident pseudo-labels, the labels file (no
frame in it, the footage checked on reading), covered samples without simulated film, and the
targets the trainer gives them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from shadowpose.errors import InputError
from shadowpose.film.fit import fit_size
from shadowpose.assets import bundled_photos
from shadowpose.io import write_image
from shadowpose.pose.keypoints import NECK, Person
from shadowpose.pose.pseudo import (
    HELD_OUT_EVERY, PSEUDO_PARTS, PSEUDO_SCORE, confident_people, footage_samples, frame_digest, label_footage,
    write_labels,
)
from shadowpose.pose.trainset import PoseFilmSamples, Sample


def person(scores) -> Person:
    kp = np.zeros((18, 3), np.float32)
    kp[:, 0], kp[:, 1] = np.arange(18) * 3 + 10, np.arange(18) * 2 + 20
    kp[:, 2] = scores
    return Person(kp)


def test_only_confident_parts_of_confident_people_are_labels():
    sure, weak = PSEUDO_SCORE + 0.1, PSEUDO_SCORE - 0.1
    enough = np.full(18, weak)
    enough[[0, 2, 3, 5, 6, 8, 11]] = sure                 # seven parts besides the neck
    neck_counts = np.full(18, weak)
    neck_counts[[NECK, 0, 2, 3, 5, 6]] = sure             # five besides the neck: not enough
    labels = confident_people([person(enough), person(neck_counts), person(np.full(18, weak))])
    assert labels.shape == (1, 18, 3)
    assert (labels[0, :, 2] > 0).sum() == 7 and set(np.nonzero(labels[0, :, 2])[0]) == {0, 2, 3, 5, 6, 8, 11}
    assert np.allclose(labels[0, 2, :2], [16, 24]) and not labels[0, 1].any()   # unsure parts: unlabelled
    assert confident_people([person(np.full(18, sure))], min_parts=18).shape == (0, 18, 3)
    assert PSEUDO_PARTS == 6


class FixedEstimator:
    """Finds one sure person in frames whose mean is above 100, no one in the others."""

    def predict(self, frame):
        return [person(np.full(18, 0.9))] if frame.mean() > 100 else []


def footage(folder, n: int = 10):
    photo = fit_size(bundled_photos()[0], 96)
    frames = []
    for i in range(n):
        frame = np.clip(photo.astype(int) + (60 if i != 2 else -120), 0, 255).astype(np.uint8)   # frame 2: dark
        frame[0, 0] = i   # each frame its own
        write_image(folder / f"f{i:02d}.png", frame)
        frames.append(frame)
    return frames


def test_the_labels_file_holds_keypoints_and_checksums_and_splits_the_footage(tmp_path):
    from shadowpose.film.footage import read_frames

    footage(tmp_path / "footage")
    frames = read_frames([tmp_path / "footage"], 20, long_side=96, min_frames=1)
    labels = label_footage(frames, FixedEstimator())
    path = tmp_path / "labels.json"
    write_labels(path, [str(tmp_path / "footage")], 20, 96, labels)
    doc = json.loads(path.read_text())
    assert [e["sha256"] for e in doc["frames"]] == [frame_digest(f) for f in frames]
    assert path.stat().st_size < 20_000   # numbers, not pixels (a frame alone is 96 x 72 x 3 bytes)
    train, held = footage_samples(path), footage_samples(path, part="held_out")
    held_ids = {i for i in range(10) if i % HELD_OUT_EVERY == HELD_OUT_EVERY - 1}
    assert {s.name for s in held} == {f"footage{i}" for i in held_ids}
    assert {s.name for s in train} == {f"footage{i}" for i in set(range(10)) - held_ids - {2}}   # 2: no one sure
    assert all(s.covered and s.people.shape == (1, 18, 3) for s in train + held)
    assert np.array_equal(train[0].image, frames[0])

    changed = frames[3].copy()
    changed[5, 5] ^= 1
    write_image(tmp_path / "footage" / "f03.png", changed)
    with pytest.raises(InputError, match="frame 3 .* changed since it was labelled"):
        footage_samples(path)
    doc["frames"][3]["people"] = [[1, 2]]
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="frame entry 3 is malformed"):
        footage_samples(path)
    path.write_text('{"frames": []}')
    with pytest.raises(InputError, match="not a footage labels file"):
        footage_samples(path)


def test_a_covered_frame_gets_no_simulated_film():
    image = fit_size(bundled_photos()[0], 96)
    people = np.zeros((1, 18, 3), np.float32)
    covered = PoseFilmSamples([Sample(image, people, "f", covered=True)], crop=64, long_side=(80, 96),
                              camera_degrade=1.0)
    film, clear, _, has_gt, is_covered, is_empty = covered[(0, 0)]
    assert torch.equal(film, clear) and bool(is_covered) and bool(has_gt) and not bool(is_empty)
    photo = PoseFilmSamples([Sample(image, people, "p")], crop=64, long_side=(80, 96))
    film, clear, _, _, is_covered, _ = photo[(0, 0)]
    assert not bool(is_covered) and (film - clear).abs().mean() > 0.02   # a photo: the film is simulated


def test_covered_frames_take_their_targets_from_the_starting_network():
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import batch_targets, targets

    torch.manual_seed(0)
    teacher, self_teacher = MobilenetThin(2).eval(), MobilenetThin(2).eval()
    film, clear = torch.rand(3, 3, 32, 32), torch.rand(3, 3, 32, 32)
    gt, has_gt = torch.zeros(3, 18, 4, 4), torch.ones(3, dtype=torch.bool)
    gt[1, 4, 2, 2] = 1.0
    covered = torch.tensor([False, True, False])
    out = batch_targets(teacher, self_teacher, film, clear, gt, has_gt, covered, True)
    photos = targets(teacher, clear, gt, has_gt, True)
    frames = targets(self_teacher, film, gt, has_gt, True)
    assert torch.allclose(out[[0, 2]], photos[[0, 2]], atol=1e-5)
    assert torch.allclose(out[1], frames[1], atol=1e-5) and float(out[1, 4, 2, 2]) == 1.0   # the label raised it
    assert torch.equal(batch_targets(teacher, None, film, clear, gt, has_gt, covered, True), photos)


def test_the_mean_teacher_averages_the_learning_weights_and_reads_the_mirror_too():
    from shadowpose.pose.openpose import mirror_maps_torch
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import MeanTeacher, trainable_parameters

    torch.manual_seed(0)
    student = MobilenetThin(2).eval()
    learning = trainable_parameters(student, "trunk:1")
    mean = MeanTeacher(student, learning, decay=0.75)
    start = {k: v.clone() for k, v in mean.net.state_dict().items()}
    with torch.no_grad():
        for p in student.parameters():
            p.add_(1.0)
    mean.update()
    after = mean.net.state_dict()
    moved = {k for k in after if not torch.equal(after[k], start[k])}
    assert moved and "conv0.weight" in moved and len(moved) < len(after)   # only what learns is averaged
    assert torch.allclose(after["conv0.weight"], start["conv0.weight"] + 0.25)   # a quarter of the way
    assert not any(p.requires_grad for p in mean.net.parameters())
    x = torch.rand(1, 3, 32, 48)
    with torch.no_grad():
        expected = 0.5 * (mean.net.forward_rgb(x) + mirror_maps_torch(mean.net.forward_rgb(x.flip(-1))))
        assert torch.allclose(mean.forward_rgb(x), expected, atol=1e-6)
        assert torch.allclose(mean.forward_rgb(x.flip(-1)), mirror_maps_torch(mean.forward_rgb(x)), atol=1e-5)


@pytest.mark.parametrize("teacher", ["start", "mean"])
def test_a_run_on_labelled_footage_alone_learns_from_it(tmp_path, openpose_model_path, teacher):
    """The trainer takes footage labels as its only data: frames read again from the footage,
    no film simulated on them, the starting network (or the mean teacher) as their teacher;
    the input layers move."""
    from shadowpose.film.footage import read_frames
    from shadowpose.pose.torch_openpose import MobilenetThin, load_weights
    from shadowpose.pose.train import PoseTrainConfig, train_pose

    footage(tmp_path / "footage")
    frames = read_frames([tmp_path / "footage"], 20, long_side=96, min_frames=1)
    write_labels(tmp_path / "labels.json", [str(tmp_path / "footage")], 20, 96, label_footage(frames, FixedEstimator()))
    cfg = PoseTrainConfig(num_stages=2, footage_labels=str(tmp_path / "labels.json"), footage_repeat=2, crop=64,
                          long_side=[80, 96], batch_size=2, max_steps=2, checkpoint_every=2, log_every=1, val_every=0,
                          num_workers=0, trainable="trunk:1", lr=1e-3, footage_teacher=teacher)
    final = train_pose(cfg, tmp_path / "run", progress=False)
    tuned = load_weights(final)[0].state_dict()
    original = MobilenetThin.from_graph(num_stages=2).state_dict()
    assert not torch.equal(tuned["conv0.weight"], original["conv0.weight"].to(tuned["conv0.weight"]))
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and all(float(r.split(",")[3]) > 0 for r in rows[1:])   # maps loss: the labels raise it


def test_the_held_out_footage_is_scored_label_free_agreement_and_keypoints_per_frame():
    """adapt's footage report: agreement with the frames' pseudo-labels, and the keypoints the
    network finds per frame, from one pass over the frames."""
    from shadowpose.pose.adapt import footage_counts

    tall = person(np.full(18, 0.9))
    tall.keypoints[:, 1] = np.arange(18) * 6 + 10           # 102 px high: PCK scores people ≥ 60 px
    bright, dark = np.full((128, 128, 3), 200, np.uint8), np.zeros((128, 128, 3), np.uint8)
    labelled = confident_people([tall])
    samples = [Sample(bright, labelled, "a"), Sample(dark, labelled, "b"), Sample(bright, labelled, "c")]
    calls = []

    class Counting:
        def predict(self, frame):
            calls.append(1)
            return [tall] if frame.mean() > 100 else []

    agree, keypoints = footage_counts(samples, Counting())
    assert len(calls) == 3                                      # one pass
    assert agree.shape == (3, 2) and agree[1, 0] == 0 and agree[0, 0] == agree[0, 1] > 0   # the dark frame: missed
    assert keypoints == pytest.approx(2 * 18 / 3)               # 18 parts in each bright frame
