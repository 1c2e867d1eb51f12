"""The film model: determinism, physics bookkeeping, degradation with layers, numpy = torch."""

from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch

from shadowpose.film import (
    DEFAULT_RANGES, FILM_VERSION, FilmRanges, render, sample_fields, sample_params, simulate, simulate_film,
)
from shadowpose.film import forward as F
from shadowpose.film.forward_torch import render_torch

OPTICS_ONLY = replace(DEFAULT_RANGES, shot_noise=(0.0, 0.0), read_noise=(0.0, 0.0), jpeg_probability=0.0,
                      exposure=(1.0, 1.0), gamma=(1.0, 1.0))
NO_VEIL_FLAT = replace(OPTICS_ONLY, stray_light=(0.0, 0.0), wrinkle_haze=(0.0, 0.0), wrinkle_transmission=(0.0, 0.0))


@pytest.fixture(scope="module")
def photos(astronaut):
    """Three different scenes at 320x240 and 257x193 (odd sizes on purpose)."""
    a = cv2.resize(astronaut, (320, 240), interpolation=cv2.INTER_AREA)
    from skimage import data

    return [a, cv2.resize(data.coffee(), (257, 193), interpolation=cv2.INTER_AREA),
            cv2.resize(data.chelsea(), (320, 240), interpolation=cv2.INTER_AREA)]


def luminance(rgb):
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64)


def test_seed_determinism(photos):
    img = photos[0]
    a = simulate(img, 2, 7)
    assert np.array_equal(a, simulate(img, 2, 7))
    assert not np.array_equal(a, simulate(img, 2, 8))
    assert a.shape == img.shape and a.dtype == np.uint8
    assert simulate_film(img, 2, 7).params.version == FILM_VERSION


def test_layers_are_added_to_the_same_film():
    g1, g3 = np.random.default_rng(3), np.random.default_rng(3)
    one, three = sample_params(g1, 1), sample_params(g3, 3)
    assert one.layers[0] == three.layers[0] and one.hfov_deg == three.hfov_deg
    assert three.with_layers(1) == one
    with pytest.raises(ValueError):
        sample_params(g1, 4)
    with pytest.raises(ValueError):
        one.with_layers(2)


def test_sampled_parameters_stay_in_their_ranges():
    g = np.random.default_rng(0)
    for _ in range(200):
        p = sample_params(g, 3)
        for layer in p.layers:
            assert 0.15 <= layer.haze <= 0.40 and 0.86 <= layer.transmittance <= 0.92
            # ≥ 75 % of the lobe's light beyond 2.5°, as ASTM D1003 haze requires
            beyond = layer.near_weight * np.exp(-2.5**2 / (2 * layer.near_lobe_deg**2)) + \
                (1 - layer.near_weight) * np.exp(-2.5**2 / (2 * layer.far_lobe_deg**2))
            assert beyond >= 0.75
        assert p.jpeg_quality == 0 or 70 <= p.jpeg_quality <= 95


def test_degradation_grows_with_layers(photos):
    """Contrast and high-frequency energy fall with every added layer (same film)."""
    for img in photos:
        for seed in range(4):
            contrast, hf = [], []
            for n in range(4):
                out = luminance(simulate(img, n, seed)) if n else luminance(img)
                contrast.append(out.std())
                # band-pass (difference of Gaussians) energy: fine detail, little pixel noise
                hf.append(np.var(cv2.GaussianBlur(out, (0, 0), 1.0) - cv2.GaussianBlur(out, (0, 0), 3.0)))
            assert all(a > b for a, b in zip(contrast, contrast[1:])), contrast
            assert all(a > b for a, b in zip(hf, hf[1:])), hf


def test_one_layer_energy_bookkeeping(photos):
    """Before exposure, mean transmitted light = transmittance × mean incident light."""
    lin = F.decode(photos[1])
    g = np.random.default_rng(11)
    for n in (1, 2, 3):
        p = sample_params(g, n, NO_VEIL_FLAT)
        f = sample_fields(g, p, *lin.shape[:2])
        out = F.transmit(lin, p, f)
        expected = np.prod([l.transmittance for l in p.layers]) * lin.mean()
        assert out.mean() == pytest.approx(expected, rel=0.01)


def test_unscattered_share_follows_the_stacking_law():
    """A pattern finer than any lobe keeps Π t_i(1 − h_i) of its amplitude: 1 − H = Π(1 − h_i)."""
    ranges = replace(NO_VEIL_FLAT, roughness_deg=(0.0, 0.0))
    h, w = 240, 320
    lin = np.full((h, w, 3), 0.25, np.float32)
    lin[(np.add.outer(np.arange(h), np.arange(w)) % 2).astype(bool)] = 0.75   # 1-px checkerboard
    g = np.random.default_rng(5)
    for n in (1, 2, 3):
        p = sample_params(g, n, ranges)
        out = F.transmit(lin, p, sample_fields(g, p, h, w))
        inner = out[40:-40, 40:-40, 1]
        amplitude = (inner[::2, ::2].mean() - inner[::2, 1::2].mean()) / (0.25 - 0.75)
        expected = np.prod([l.transmittance * (1 - l.haze) for l in p.layers])
        assert amplitude == pytest.approx(expected, rel=0.01)
        assert p.ballistic_fraction() == pytest.approx(np.prod([1 - l.haze for l in p.layers]))


def test_scattering_widens_with_layers():
    """The scattered part of a point source's image spreads wider with every layer."""
    h, w = 241, 321
    lin = np.zeros((h, w, 3), np.float32)
    lin[120, 160] = 1000.0
    p3 = sample_params(np.random.default_rng(2), 3, NO_VEIL_FLAT)
    fields = sample_fields(np.random.default_rng(2), p3, h, w)
    ys, xs = np.mgrid[0:h, 0:w]
    r2 = (ys - 120.0) ** 2 + (xs - 160.0) ** 2
    spread = []
    for n in (1, 2, 3):
        out = F.transmit(lin, p3.with_layers(n), fields)[..., 0].astype(np.float64)
        out[118:123, 158:163] = 0  # drop the sharp, unscattered peak
        spread.append(np.sqrt((out * r2).sum() / out.sum()))
    assert spread[0] < spread[1] < spread[2], spread


def test_veil_lifts_blacks_and_follows_the_gradient():
    ranges = replace(OPTICS_ONLY, veil_gradient=(0.7, 0.7), stray_light=(0.3, 0.3))
    img = np.zeros((120, 160, 3), np.uint8)
    img[:, 80:] = 255                               # half black, half white
    p = sample_params(np.random.default_rng(1), 3, ranges)
    p = replace(p, veil_direction=np.pi / 2)        # brighter toward the bottom
    out = render(img, p, sample_fields(np.random.default_rng(1), p, 120, 160)).astype(float)
    assert out[:, :40].mean() > 20                  # the black half is lifted by the veil
    assert out[100:, :40].mean() > out[:20, :40].mean() + 3


@pytest.mark.parametrize("size", [(240, 320), (193, 257)])
def test_numpy_and_torch_agree_within_one_level(photos, size):
    img = cv2.resize(photos[2], size[::-1])
    rgb_t = torch.from_numpy(img).permute(2, 0, 1).contiguous()
    for seed in range(5):
        g = np.random.default_rng(100 + seed)
        for n in (0, 1, 2, 3):
            p = sample_params(g, n)
            f = sample_fields(g, p, *size)
            a = render(img, p, f, compress=False).astype(int)
            b = (render_torch(rgb_t, p, f).permute(1, 2, 0).numpy() * 255).round().astype(int)
            assert np.abs(a - b).max() <= 1


def test_torch_rejects_wrong_input():
    p = sample_params(np.random.default_rng(0), 1)
    f = sample_fields(np.random.default_rng(0), p, 8, 8)
    with pytest.raises(ValueError, match="uint8"):
        render_torch(torch.zeros(3, 8, 8), p, f)


def test_ranges_are_frozen():
    """The default severity is versioned: changing a range must come with a new FILM_VERSION."""
    assert FILM_VERSION == "1.0"
    assert DEFAULT_RANGES == FilmRanges()
    assert DEFAULT_RANGES.haze == (0.15, 0.40) and DEFAULT_RANGES.transmittance == (0.86, 0.92)


def test_second_film_model(photos):
    """The second, independent model (evaluation only): deterministic, nested layers, and
    fine detail and contrast fall with every layer."""
    from shadowpose.film.second import sample_second, simulate_second

    img = photos[0]
    a, film = simulate_second(img, 2, seed=5)
    assert a.shape == img.shape and a.dtype == np.uint8
    assert np.array_equal(a, simulate_second(img, 2, seed=5)[0])
    assert not np.array_equal(a, simulate_second(img, 2, seed=6)[0])
    assert simulate_second(img, 3, seed=5)[1].scatter[:2] == film.scatter   # layers added to one film
    assert set(film.to_row()) >= {"scatter", "glow_width", "jpeg_quality"}
    with pytest.raises(ValueError):
        sample_second(np.random.default_rng(0), 4)
    for img in photos:
        for seed in range(3):
            hf, contrast = [], []
            for n in range(4):
                out = luminance(simulate_second(img, n, seed)[0])
                contrast.append(out.std())
                hf.append(np.var(cv2.GaussianBlur(out, (0, 0), 1.0) - cv2.GaussianBlur(out, (0, 0), 3.0)))
            assert all(x > y for x, y in zip(hf, hf[1:])), hf
            assert contrast[0] > contrast[3], contrast
