"""One registry type for enhancers, pose backends, architectures, attacks and feature
networks; one input check at every public entry point that takes images; configs that
inherit."""

from __future__ import annotations

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.registry import Registry

BAD_IMAGES = [
    np.zeros((32, 32), np.uint8),              # no channels
    np.zeros((32, 32, 4), np.uint8),           # RGBA
    np.zeros((32, 32, 3), np.float32),         # float
]


def test_registry_refuses_unknown_and_duplicate_names():
    r = Registry("thing")
    r.add("a", lambda: 1, "the first")
    assert r.create("a") == 1 and "a" in r and r.names() == ["a"] and r.help() == "a: the first"
    with pytest.raises(InputError, match="unknown thing 'b' \\(available: a\\)"):
        r.create("b")
    with pytest.raises(ValueError, match="registered twice"):
        r.add("a", lambda: 2, "again")


def test_every_kind_of_choice_uses_the_one_registry_type():
    from shadowpose.enhance import ENHANCERS
    from shadowpose.enhance.losses import FEATURE_NETS
    from shadowpose.enhance.nets import ARCHITECTURES
    from shadowpose.pose import BACKENDS
    from shadowpose.privacy.attacks import ATTACKS

    for reg in (ENHANCERS, FEATURE_NETS, ARCHITECTURES, BACKENDS, ATTACKS):
        assert isinstance(reg, Registry) and reg.names()
    assert {"openpose", "mediapipe"} <= set(BACKENDS.names())
    assert "wiener" in ATTACKS and "none" in FEATURE_NETS and "fast" in ARCHITECTURES


def test_cli_choices_and_help_come_from_the_registries():
    from shadowpose.cli import build_parser
    from shadowpose.enhance import ENHANCERS
    from shadowpose.pose import BACKENDS

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    for command in ("pose", "run", "evaluate", "demo"):
        backend = next(a for a in sub[command]._actions if a.dest == "backend")
        assert all(f"{name}:" in backend.help for name in BACKENDS.names()), command
    assert parser.parse_args(["pose", "x.jpg", "--out", "o", "--backend", "openpose-film:w.safetensors"]).backend \
        == "openpose-film:w.safetensors"
    for command in ("evaluate", "run", "enhance", "privacy-audit"):
        help_text = next(a for a in sub[command]._actions if a.dest == "enhancer").help
        assert all(name in help_text for name in ENHANCERS.names()), command


def test_shipped_weights_are_named_entries_with_checksum_and_run():
    from pathlib import Path

    from shadowpose.enhance import ENHANCERS, SHIPPED

    repo = Path(__file__).resolve().parents[1]
    for name, shipped in SHIPPED.items():
        assert ENHANCERS.get(name).weights is shipped
        assert len(shipped.sha256) == 64 and shipped.verified() == shipped.file
        if (repo / "training").is_dir():
            assert (repo / shipped.run / "config.json").is_file(), shipped.run


def test_unknown_feature_network_and_missing_weights_are_one_line_errors():
    from shadowpose.enhance.losses import create_feature_net

    assert create_feature_net("none") is None
    with pytest.raises(InputError, match="unknown perceptual network 'vgg'"):
        create_feature_net("vgg")
    with pytest.raises(InputError, match="resnet50:PATH"):
        create_feature_net("resnet50")


@pytest.mark.parametrize("bad", BAD_IMAGES, ids=["grey", "rgba", "float"])
def test_enhancers_check_their_input(bad):
    from shadowpose.enhance import create_enhancer

    for spec in ("none", "clahe", "dcp", "default"):
        with pytest.raises(ValueError, match="expected an HxWx3 uint8 RGB image"):
            create_enhancer(spec).enhance(bad)


@pytest.mark.parametrize("bad", BAD_IMAGES, ids=["grey", "rgba", "float"])
def test_film_checks_its_input(bad):
    from shadowpose.film import simulate

    with pytest.raises(ValueError, match="expected an HxWx3 uint8 RGB image"):
        simulate(bad, 2, 0)


def test_image_metrics_refuse_different_shapes_and_tiny_images():
    from shadowpose.metrics.quality import psnr, ssim

    a = np.zeros((16, 16, 3), np.uint8)
    b = np.zeros((16, 15, 3), np.uint8)
    for metric in (psnr, ssim):
        with pytest.raises(ValueError, match="differ in shape"):
            metric(a, b)
    with pytest.raises(ValueError, match="too small"):
        ssim(np.zeros((3, 3, 3), np.uint8), np.zeros((3, 3, 3), np.uint8))
    assert psnr(a, a) == float("inf")


def test_estimators_check_their_input(openpose):
    from shadowpose.pose.blazepose import MediaPipeEstimator

    for est in (openpose, MediaPipeEstimator()):
        for bad in BAD_IMAGES:
            with pytest.raises(ValueError, match="expected an HxWx3 uint8 RGB image"):
                est.predict(bad)


def test_frames_a_program_passes_are_checked():
    from shadowpose.stream.sources import ArraySource

    with pytest.raises(InputError, match="frame 1: expected an HxWx3 uint8 RGB image"):
        list(ArraySource([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.uint8)]))


def test_configs_inherit_and_the_experiments_are_what_they_change(tmp_path):
    from dataclasses import asdict
    from pathlib import Path

    from shadowpose.enhance.train import TrainConfig
    from shadowpose.runs import read_toml

    (tmp_path / "base.toml").write_text('[model]\narch = "fast"\n[train]\nlr = 0.5\nseed = 3\n')
    (tmp_path / "child.toml").write_text('base = "base.toml"\n[train]\nseed = 4\n')
    assert read_toml(tmp_path / "child.toml") == {"model": {"arch": "fast"}, "train": {"lr": 0.5, "seed": 4}}
    (tmp_path / "loop.toml").write_text('base = "loop.toml"\n')
    with pytest.raises(InputError, match="inherits from itself"):
        read_toml(tmp_path / "loop.toml")
    repo = Path(__file__).resolve().parents[1]
    edge = asdict(TrainConfig.from_toml(repo / "configs/experiments/fast-20min-no-edge.toml"))
    fast = asdict(TrainConfig.from_toml(repo / "configs/fast.toml"))
    assert {k for k in fast if fast[k] != edge[k]} == {"max_minutes", "edge"}
