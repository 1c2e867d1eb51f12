"""The film families' registry, the randomised family, and training across families (issue 42)."""

from __future__ import annotations

import re
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import pytest

from shadowpose.film import severity_ranges, simulate
from shadowpose.film.families import (
    FILM_FAMILIES, FamilySampler, check_family_options, check_family_weights, render_family,
)
from shadowpose.film.randomised import RandomisedOptions, sample_randomised

REPO = Path(__file__).resolve().parents[1]


def rms_contrast(rgb: np.ndarray) -> float:
    return float(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64).std())


@pytest.mark.parametrize("name", FILM_FAMILIES.names())
def test_every_family_renders_the_same_image_from_the_same_seed_and_layers_take_contrast(name, astronaut):
    clear = cv2.resize(astronaut, (160, 120), interpolation=cv2.INTER_AREA)
    a = render_family(name, clear, 2, np.random.default_rng(5))
    b = render_family(name, clear, 2, np.random.default_rng(5))
    assert a.shape == clear.shape and a.dtype == np.uint8 and np.array_equal(a, b)
    # over a few films, three layers keep less of the clear image's contrast than one
    kept = {n: np.mean([rms_contrast(render_family(name, clear, n, np.random.default_rng(s))) for s in range(4)])
            for n in (1, 3)}
    assert kept[3] < kept[1] < 1.25 * rms_contrast(clear)


def test_one_family_draws_nothing_of_its_own(astronaut):
    """A run on the default family alone draws what runs drew before families existed: the
    severity, then the film, from the sample's stream."""
    sampler = FamilySampler({"default": 1.0}, {"default": {"severity": [1.0, 1.6]}})
    pick = np.random.default_rng(0)
    assert sampler.pick(pick) == "default" and pick.bit_generator.state == np.random.default_rng(0).bit_generator.state
    legacy_rng = np.random.default_rng(9)
    legacy = simulate(astronaut, 2, legacy_rng, ranges=severity_ranges(float(legacy_rng.uniform(1.0, 1.6))))
    assert np.array_equal(sampler.render("default", astronaut, 2, np.random.default_rng(9)), legacy)


def test_families_are_drawn_with_their_weights():
    sampler = FamilySampler({"default": 3, "second": 1, "third": 0})
    rng = np.random.default_rng(1)
    picks = [sampler.pick(rng) for _ in range(2000)]
    assert set(picks) == {"default", "second"} and 0.70 < picks.count("default") / len(picks) < 0.80


@pytest.mark.parametrize("weights, message", [
    ({"fourth": 1.0}, "fourth: unknown film family"),
    ({"default": -1.0, "second": 1.0}, "default: a family's weight must be a number >= 0"),
    ({"default": 0.0, "second": 0}, "sum to zero"),
    ({"default": float("nan")}, "default: a family's weight"),
    ({}, "no film family named"),
])
def test_bad_family_weights_are_refused(weights, message):
    with pytest.raises(ValueError, match=message):
        check_family_weights(weights)


@pytest.mark.parametrize("name, options, message", [
    ("randomised", {"noise": 5.0}, r"randomised.noise: must lie in \[0, 2\]"),
    ("randomised", {"nois": 1.0}, "randomised.nois: unknown option"),
    ("default", {"severity": [1.6, 1.0]}, "low <= high"),
    ("default", {"severity": 1.0}, r"give \[low, high\]"),
    ("second", {"blur": 1.0}, "its options: none"),
])
def test_bad_family_options_are_refused(name, options, message):
    with pytest.raises(ValueError, match=message):
        check_family_options(name, options)


def test_a_randomised_component_at_zero_strength_is_off():
    off = RandomisedOptions(glare=0.0, noise=0.0, colour=0.0, camera=0.0)
    for seed in range(20):
        film = sample_randomised(np.random.default_rng(seed), 3, off)
        assert film.glare == () and film.shot_noise == film.read_noise == film.banding == 0.0
        assert film.cast == (1.0, 1.0, 1.0) and film.wb_gain == (1.0, 1.0) and film.saturation == 1.0
        assert film.downscale == 1.0 and film.jpeg_quality == 0
    # one seed, one film with layers added
    three, one = (sample_randomised(np.random.default_rng(4), n) for n in (3, 1))
    assert three.scatter[:1] == one.scatter and three.glow_width[:1] == one.glow_width
    with pytest.raises(ValueError, match=r"haze: a strength in \[0, 2\]"):
        RandomisedOptions(haze=3.0)


def test_a_training_sample_draws_a_family_and_a_single_family_run_is_unchanged(astronaut):
    from shadowpose.pose.trainset import PoseFilmSamples, Sample

    samples = [Sample(astronaut, None, "a")]
    plain = PoseFilmSamples(samples, crop=64, long_side=(120, 160), severity=(1.0, 1.6), seed=3)
    explicit = PoseFilmSamples(samples, crop=64, long_side=(120, 160), severity=(1.0, 1.6), seed=3,
                               families=FamilySampler({"default": 1}, {"default": {"severity": [1.0, 1.6]}}))
    mixed = PoseFilmSamples(samples, crop=64, long_side=(120, 160), severity=(1.0, 1.6), seed=3,
                            families=FamilySampler({"default": 1, "second": 1, "third": 1, "randomised": 1}))
    differ = 0
    for epoch in range(6):
        a, b, c = plain[(epoch, 0)], explicit[(epoch, 0)], mixed[(epoch, 0)]
        assert all(np.array_equal(x.numpy(), y.numpy()) for x, y in zip(a, b))
        assert c[0].shape == a[0].shape and c[1].shape == a[1].shape
        differ += not np.array_equal(a[0].numpy(), c[0].numpy())
    assert differ >= 3


def test_a_training_config_with_bad_families_is_one_line_before_the_run_folder(tmp_path, capsys):
    from shadowpose.cli import main

    cases = {   # the line of the config → a regular expression of the error
        'film_families = {fourth = 1.0}': r"film_families = \{'fourth': 1.0\}: fourth: unknown film family",
        'film_families = {default = -1.0, second = 1.0}': r"default: a family's weight must be a number >= 0",
        'film_families = {default = 0.0}': r"sum to zero",
        'film_options = {randomised = {noise = 5.0}}': r"film_options = .*randomised.noise: must lie in \[0, 2\]",
        'film_options = {default = {severity = [1.0, 1.2]}}': r"the default family's severity is \[data\] severity",
        'film = "spec.json"\nfilm_families = {second = 1.0}': r"film_families must then be the default alone",
    }
    for line, message in cases.items():
        config = tmp_path / "c.toml"
        config.write_text(f'[model]\narch = "mobilenet-thin"\n[data]\nclear_dirs = ["{tmp_path}"]\n{line}\n')
        assert main(["train", "--config", str(config), "--out", str(tmp_path / "run"), "-q"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and str(config) in err and "[data]" in err, err
        assert re.search(message, err), err
        assert not (tmp_path / "run").exists()


def test_the_family_configs_differ_from_the_control_only_in_their_families():
    from shadowpose.pose.train import PoseTrainConfig
    from shadowpose.runs import read_toml

    def settings(name):
        path = REPO / "configs" / "families" / f"{name}.toml"
        cfg = PoseTrainConfig.from_dict(read_toml(path), path)
        cfg.check()
        return asdict(cfg)

    control = settings("default-only")
    assert control["film_families"] == {"default": 1.0} and control["num_stages"] == 2 and control["init"] == ""
    names = sorted(p.stem for p in (REPO / "configs" / "families").glob("*.toml") if p.stem not in ("base", "default-only"))
    assert "all" in names and "all-but-second" in names
    for name in names:
        run = settings(name)
        assert {k for k in run if run[k] != control[k]} == {"film_families"}, name
        left_out = name.removeprefix("all-but-") if name != "all" else None
        assert set(run["film_families"]) == set(FILM_FAMILIES.names()) - {left_out}, name
