"""The trainer: loss goes down, resume equals an uninterrupted run, 2 processes on gloo,
and shadowpose enhance keeps stems and sizes."""

import os
import subprocess
import sys
from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from shadowpose.cli import main
from shadowpose.enhance.train import TrainConfig, train
from shadowpose.errors import InputError

import procs


@pytest.fixture(scope="module")
def photos(tmp_path_factory, astronaut):
    d = tmp_path_factory.mktemp("clear")
    rng = np.random.default_rng(0)
    for i in range(8):
        y, x = rng.integers(0, 256, 2)
        cv2.imwrite(str(d / f"p{i}.png"), cv2.resize(astronaut[y:y + 256, x:x + 256], (96, 80))[:, :, ::-1])
    return d


def tiny(photos, **kw):
    base = TrainConfig(arch="fast", clear_dirs=[str(photos)], long_side=96, crop=64, batch_size=2, lr=1e-3,
                       max_steps=6, checkpoint_every=3, log_every=1, num_workers=0, threads=1, seed=3)
    return replace(base, **kw)


def write_config(path, photos, **train_settings):
    """A TOML config for the tiny data set; ``train_settings`` go into [train]."""
    settings = {"batch_size": 2, "num_workers": 0, "threads": 1, **train_settings}
    path.write_text(f"""
[model]
arch = "fast"
[data]
clear_dirs = ["{photos}"]
long_side = 96
crop = 64
[train]
""" + "".join(f"{k} = {v}\n" for k, v in settings.items()))
    return path


def test_a_few_steps_lower_the_loss(photos, tmp_path):
    cfg = tiny(photos, max_steps=40, checkpoint_every=40, perceptual=0.0)
    train(cfg, tmp_path / "run", progress=False)
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[1:]
    losses = [float(r.split(",")[2]) for r in rows]
    assert np.mean(losses[-8:]) < 0.8 * np.mean(losses[:8])


def test_resume_reproduces_an_uninterrupted_run(photos, tmp_path):
    train(tiny(photos), tmp_path / "straight", progress=False)
    train(tiny(photos, max_steps=3), tmp_path / "split", progress=False)       # "killed" after 3 steps
    train(tiny(photos), tmp_path / "split", resume=True, progress=False)
    a = load_file(str(tmp_path / "straight" / "model.safetensors"))
    b = load_file(str(tmp_path / "split" / "model.safetensors"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    log = (tmp_path / "split" / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in log[1:]] == ["1", "2", "3", "4", "5", "6"]


def test_refuses_to_overwrite_or_resume_nothing(photos, tmp_path):
    train(tiny(photos, max_steps=2), tmp_path / "r", progress=False)
    with pytest.raises(InputError, match="already holds a run"):
        train(tiny(photos), tmp_path / "r", progress=False)
    with pytest.raises(InputError, match="no checkpoint"):
        train(tiny(photos), tmp_path / "empty", resume=True, progress=False)


def test_resume_refuses_other_settings(photos, tmp_path):
    train(tiny(photos, max_steps=2), tmp_path / "r", progress=False)
    with pytest.raises(InputError, match="other settings.*lr"):
        train(tiny(photos, max_steps=4, lr=1e-2), tmp_path / "r", resume=True, progress=False)
    train(tiny(photos, max_steps=4, threads=2), tmp_path / "r", resume=True, progress=False)  # allowed


def test_two_processes_on_gloo(photos, tmp_path):
    cfg = write_config(tmp_path / "cfg.toml", photos, max_steps=4, checkpoint_every=2)
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    proc = procs.run([sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
                      "--master-port", "29617", "-m", "shadowpose.cli", "train", "--config", cfg,
                      "--out", tmp_path / "ddp", "-q"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    from shadowpose.enhance.weights import read_metadata

    meta = read_metadata(tmp_path / "ddp" / "model.safetensors")
    assert meta["steps"] == 4 and meta["batch_size"] == 4     # 2 processes x 2 images


def test_enhance_keeps_stems_and_sizes(tmp_path, astronaut):
    from shadowpose.enhance.nets import FastEnhancer
    from shadowpose.enhance.weights import save_weights
    from shadowpose.io import load_image

    net = FastEnhancer()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(torch.randn_like(p) * 0.02)
    w = save_weights(tmp_path / "w.safetensors", net, "fast", {})
    src = tmp_path / "in"
    src.mkdir()
    sizes = {"a": (64, 48), "b": (64, 48), "c": (33, 71)}
    for stem, (wd, ht) in sizes.items():
        cv2.imwrite(str(src / f"{stem}.jpg"), cv2.resize(astronaut, (wd, ht))[:, :, ::-1])
    for flag, out in (([], "onnx"), (["--no-onnx"], "torch")):
        assert main(["enhance", str(src), "--out", str(tmp_path / out), "--enhancer", f"fast:{w}", "-q", *flag]) == 0
        for stem, (wd, ht) in sizes.items():
            assert load_image(tmp_path / out / f"{stem}.png").shape == (ht, wd, 3)
    for stem in sizes:
        a = load_image(tmp_path / "onnx" / f"{stem}.png").astype(int)
        b = load_image(tmp_path / "torch" / f"{stem}.png").astype(int)
        assert np.abs(a - b).max() <= 1


def test_sigterm_saves_a_resumable_checkpoint(photos, tmp_path):
    """A run stopped by SIGTERM keeps its last step and resumes to the same weights."""
    import signal
    import time as _time

    cfg = write_config(tmp_path / "cfg.toml", photos, max_steps=100000, checkpoint_every=100000, log_every=1)
    with procs.started([sys.executable, "-m", "shadowpose.cli", "train", "--config", cfg,
                        "--out", tmp_path / "run", "-q"], stderr=subprocess.PIPE, text=True) as proc:
        log = tmp_path / "run" / "metrics.csv"
        deadline = _time.time() + 120
        while _time.time() < deadline and not (log.exists() and len(log.read_text().splitlines()) > 5):
            _time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err[-1000:]   # the exit status of SIGTERM
    import json

    state = json.loads((tmp_path / "run" / "ckpt" / "latest.json").read_text())
    assert state["step"] >= 5
    from shadowpose.enhance.weights import read_metadata

    meta = read_metadata(tmp_path / "run" / "stopped.safetensors")   # a stopped run is usable as it stands
    assert meta["stopped"] is True and meta["steps"] == state["step"]
    assert not (tmp_path / "run" / "model.safetensors").exists()   # which would say "finished"


def test_run_weights_say_finished_or_stopped(tmp_path):
    from shadowpose.runs import write_run_weights

    def write(path):
        path.write_text("weights")

    write_run_weights(tmp_path, {"step": 0}, True, write)   # stopped before the first step: nothing
    assert not list(tmp_path.iterdir())
    write_run_weights(tmp_path, {"step": 3}, True, write)
    assert [p.name for p in tmp_path.iterdir()] == ["stopped.safetensors"]
    write_run_weights(tmp_path, {"step": 9}, False, write)   # resumed and finished: the stopped file goes
    assert [p.name for p in tmp_path.iterdir()] == ["model.safetensors"]


@pytest.fixture(scope="module")
def haze_pairs(tmp_path_factory, astronaut):
    """A tiny RESIDE-layout folder: hazy/<scene>_<k>.png ↔ clear/<scene>.png."""
    d = tmp_path_factory.mktemp("reside")
    (d / "hazy").mkdir()
    (d / "clear").mkdir()
    for s in range(3):
        clear = cv2.resize(astronaut[60 * s:60 * s + 300, 40 * s:40 * s + 300], (90, 80))
        cv2.imwrite(str(d / "clear" / f"{s}.png"), clear[:, :, ::-1])
        for k in (1, 2):
            hazy = (clear * (0.9 - 0.2 * k) + 255 * (0.1 + 0.2 * k)).astype(np.uint8)
            cv2.imwrite(str(d / "hazy" / f"{s}_{k}.png"), hazy[:, :, ::-1])
    return d


def test_fixed_pairs_keep_the_twins_aligned(haze_pairs):
    from shadowpose.enhance.trainset import FixedPairs

    data = FixedPairs([haze_pairs], long_side=90, crop=48, seed=1)
    assert len(data) == 6
    for i in range(6):
        hazy, clear = data[(0, i)]
        assert hazy.shape == clear.shape == (3, 48, 48)
        # the hazy image is an affine function of its clear twin: aligned crops correlate
        a, b = hazy.flatten().numpy(), clear.flatten().numpy()
        assert np.corrcoef(a, b)[0, 1] > 0.99
    assert not torch.equal(data[(0, 0)][1], data[(1, 0)][1])  # a fresh crop each epoch


def test_haze_pretraining_then_film_from_its_weights(photos, haze_pairs, tmp_path):
    pre = train(tiny(photos, clear_dirs=[], pair_dirs=[str(haze_pairs)], perceptual=0.0, max_steps=20,
                     checkpoint_every=20), tmp_path / "haze", progress=False)
    rows = (tmp_path / "haze" / "metrics.csv").read_text().splitlines()[1:]
    losses = [float(r.split(",")[2]) for r in rows]
    assert np.mean(losses[-5:]) < np.mean(losses[:5])
    # the film run starts from the haze run's weights, not from the identity
    film = tiny(photos, init=str(pre), max_steps=1, checkpoint_every=1, lr=1e-12, perceptual=0.0)
    final = train(film, tmp_path / "film", progress=False)
    a, b = load_file(str(pre)), load_file(str(final))
    assert all(torch.allclose(a[k], b[k], rtol=0, atol=1e-9) for k in a)   # one tiny step leaves the haze weights
    with pytest.raises(InputError, match="not both"):
        train(tiny(photos, pair_dirs=[str(haze_pairs)]), tmp_path / "both", progress=False)


def test_a_severity_range_must_go_from_low_to_high(photos, tmp_path):
    with pytest.raises(InputError, match="severity: give \\[low, high\\] with low ≤ high"):
        train(tiny(photos, severity=[1.6, 1.0]), tmp_path / "bad", progress=False)
    assert not (tmp_path / "bad").exists()


def test_pose_consistency_term_is_logged(photos, tmp_path, openpose_model_path):
    train(tiny(photos, max_steps=2, checkpoint_every=2, perceptual=0.0, pose=1.0), tmp_path / "pose", progress=False)
    import csv

    rows = list(csv.DictReader(open(tmp_path / "pose" / "metrics.csv")))
    assert len(rows) == 2 and all(float(r["pose"]) > 0 for r in rows)


def test_resume_a_run_from_before_a_setting_existed(photos, tmp_path):
    import json

    train(tiny(photos, max_steps=2, checkpoint_every=1), tmp_path / "old", progress=False)
    cfg_path = tmp_path / "old" / "config.json"
    saved = json.loads(cfg_path.read_text())
    for newer in ("pair_dirs", "init", "pose"):    # settings later versions added
        saved.pop(newer)
    cfg_path.write_text(json.dumps(saved))
    train(tiny(photos, max_steps=3, checkpoint_every=1), tmp_path / "old", resume=True, progress=False)
    with pytest.raises(InputError, match="other settings"):
        train(tiny(photos, max_steps=4, pose=1.0), tmp_path / "old", resume=True, progress=False)
