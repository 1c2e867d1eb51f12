"""Enhancement networks: shapes, sizes, the authors' weights, safetensors, ONNX, losses."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from conftest import SHARED
from shadowpose.enhance.losses import edge_loss, sobel, ssim_loss
from shadowpose.enhance.nets import (MBLLEN, AODNet, FastEnhancer, MiniRes, MiniResRef, count_macs, count_parameters,
                                    create_model)

REF_WEIGHTS = SHARED / "models" / "reference_minires" / "200_.h5"


def test_parameter_counts_and_macs():
    assert count_parameters(MiniResRef()) == 508_233
    assert count_parameters(MiniRes()) == 173_481
    assert count_parameters(AODNet()) == 1_761          # as in Li et al. 2017
    assert count_parameters(MBLLEN()) == 450_171        # Lv et al. 2018's Keras model
    fast = FastEnhancer()
    assert count_parameters(fast) < 250_000
    # the real-time design: at least 25x fewer multiply-accumulates than MiniRes at 256x256
    assert count_macs(MiniRes()) >= 25 * count_macs(fast)


@pytest.mark.parametrize("arch", ["fast", "minires", "minires-ref", "aodnet", "mbllen"])
def test_fully_convolutional_any_size(arch):
    net = create_model(arch).eval()
    with torch.no_grad():
        out = net(torch.rand(2, 3, 67, 45))
        tiny = net(torch.rand(1, 3, 7, 9))
    assert out.shape == (2, 3, 67, 45) and tiny.shape == (1, 3, 7, 9)


def test_aodnet_is_the_atmospheric_model():
    # J = K·I − K + 1 with K from the net: a constant K = 1 leaves the image unchanged
    net = AODNet()
    for conv in (net.c1, net.c2, net.c3, net.c4, net.c5):
        torch.nn.init.zeros_(conv.weight)
        torch.nn.init.zeros_(conv.bias)
    torch.nn.init.constant_(net.c5.bias, 1.0)
    x = torch.rand(1, 3, 16, 16)
    torch.testing.assert_close(net(x), x)


def test_three_module_outputs():
    outs = MiniRes()(torch.rand(1, 3, 32, 32), all_outputs=True)
    assert len(outs) == 3 and all(o.shape == (1, 3, 32, 32) for o in outs)


def test_fast_starts_as_identity():
    x = torch.rand(1, 3, 50, 70)
    with torch.no_grad():
        assert torch.allclose(FastEnhancer()(x), x, atol=1e-6)


# --- an independent plain-numpy forward pass of the authors' network -------------------

def np_conv(x, kernel, bias):
    """'same' 3x3 conv, x (H, W, Cin), kernel HWIO."""
    p = np.pad(x, ((1, 1), (1, 1), (0, 0)))
    win = np.lib.stride_tricks.sliding_window_view(p, (3, 3), axis=(0, 1))   # (H, W, Cin, 3, 3)
    return np.einsum("hwcij,ijco->hwo", win, kernel, optimize=True) + bias


def np_maxpool3(x):
    p = np.pad(x, ((1, 1), (1, 1), (0, 0)), constant_values=-np.inf)
    return np.lib.stride_tricks.sliding_window_view(p, (3, 3), axis=(0, 1)).max(axis=(3, 4))


def np_reference(image, layers):
    relu = lambda v: np.maximum(v, 0)  # noqa: E731
    inp, x = image, image
    for s in range(3):
        L = layers[9 * s: 9 * s + 9]
        a = np_maxpool3(relu(np_conv(x, *L[0])))
        r1 = relu(a + np_conv(relu(np_conv(a, *L[1])), *L[2]))
        r2 = relu(r1 + np_conv(relu(np_conv(r1, *L[3])), *L[4]))
        r3 = relu(np.concatenate([r2, r1, np_conv(relu(np_conv(r2, *L[5])), *L[6])], axis=2))
        out = np_conv(np_conv(r3, *L[7]), *L[8])
        x = np.concatenate([out, inp], axis=2)
    return out


def test_reference_weights_match_a_numpy_forward_pass(astronaut):
    if not REF_WEIGHTS.is_file():
        pytest.skip(f"{REF_WEIGHTS} is absent (the authors' weights)")
    import cv2

    from shadowpose.enhance.reference import load_reference, read_keras_kernels

    layers = [(k.astype(np.float64), b.astype(np.float64)) for k, b in read_keras_kernels(REF_WEIGHTS)]
    img = cv2.resize(astronaut, (48, 40))[:, :, ::-1].astype(np.float64) / 127.5 - 1.0
    expected = np_reference(img, layers)
    net = load_reference(REF_WEIGHTS)
    with torch.no_grad():
        got = net(torch.from_numpy(img.astype(np.float32)).permute(2, 0, 1)[None])[0].permute(1, 2, 0).numpy()
    assert np.abs(got - expected).max() < 1e-3 * max(1.0, np.abs(expected).max())


def test_reference_enhancer_keeps_size(astronaut):
    if not REF_WEIGHTS.is_file():
        pytest.skip(f"{REF_WEIGHTS} is absent")
    from shadowpose.enhance import create_enhancer

    import cv2

    img = cv2.resize(astronaut, (200, 120))
    out = create_enhancer(f"minires-ref:{REF_WEIGHTS}").enhance(img)
    assert out.shape == img.shape and out.dtype == np.uint8 and out.std() > 10


# --- weights files and ONNX ---------------------------------------------------------------

def _perturbed_fast():
    net = FastEnhancer()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    return net.eval()


def test_safetensors_round_trip(tmp_path):
    from shadowpose.enhance.weights import load_model, read_metadata, save_weights
    from shadowpose.errors import ModelError

    net = _perturbed_fast()
    path = save_weights(tmp_path / "w.safetensors", net, "fast", {"width": 24, "stride": 4, "detail": 8}, steps=7)
    back, meta = load_model(path, expected_arch="fast")
    x = torch.rand(1, 3, 40, 36)
    with torch.no_grad():
        assert torch.equal(back(x), net(x))
    assert meta["steps"] == 7 and read_metadata(path)["arch"] == "fast"
    with pytest.raises(ModelError, match="not 'minires'"):
        load_model(path, expected_arch="minires")
    (tmp_path / "junk.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(ModelError, match="not a safetensors"):
        load_model(tmp_path / "junk.safetensors")


def test_onnx_equals_pytorch(tmp_path):
    from shadowpose.enhance.inference import NetworkEnhancer, OnnxEnhancer, export_onnx

    net = _perturbed_fast()
    path = export_onnx(net, tmp_path / "fast.onnx")
    rng = np.random.default_rng(0)
    for shape in [(96, 128, 3), (101, 77, 3)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        a = NetworkEnhancer(net, "fast").enhance(img).astype(int)
        b = OnnxEnhancer(path).enhance(img).astype(int)
        assert np.abs(a - b).max() <= 1


# --- losses ---------------------------------------------------------------------------------

def test_losses_vanish_on_identical_images():
    x = torch.rand(2, 3, 48, 48)
    assert float(ssim_loss(x, x)) == pytest.approx(0.0, abs=1e-5)
    assert float(edge_loss(x, x)) == 0.0
    assert float(ssim_loss(x, torch.rand(2, 3, 48, 48))) > 0.5


def test_sobel_of_a_ramp():
    ramp = torch.arange(20.0).repeat(1, 1, 10, 1) * 0.01        # (1, 1, 10, 20), slope 0.01 along x
    g = sobel(ramp)
    assert torch.allclose(g[0, 0, 2:-2, 2:-2], torch.full((6, 16), 0.08), atol=1e-6)   # (1+2+1)·2·slope
    assert torch.allclose(g[0, 1, 2:-2, 2:-2], torch.zeros(6, 16), atol=1e-6)


def test_perceptual_loss(astronaut):
    from shadowpose.enhance.losses import LossWeights, PaperLoss

    x = torch.from_numpy(astronaut[::4, ::4].copy()).permute(2, 0, 1)[None].float() / 255
    loss = PaperLoss(LossWeights(0, 1, 0))
    same, _ = loss(x, x)
    blurred = torch.nn.functional.avg_pool2d(x, 5, 1, 2)
    worse, parts = loss(blurred, x)
    assert float(same) == pytest.approx(0.0, abs=1e-6) and float(worse) > 0.01 and "perceptual" in parts
    # feature_net "none": the fidelity objective of a reconstruction attacker, MSE + 2·MAE only
    pixels = PaperLoss(LossWeights(0, 1, 0), feature_net="none")
    assert pixels.features is None
    expected = F.mse_loss(blurred, x) + 2 * F.l1_loss(blurred, x)
    assert float(pixels(blurred, x)[0]) == pytest.approx(float(expected), rel=1e-6)
    assert float(expected) < float(worse)


def test_network_enhancers_use_packaged_weights_or_say_what_is_missing(monkeypatch, tmp_path):
    from dataclasses import replace

    from shadowpose.enhance import ENHANCERS, create_enhancer
    from shadowpose.enhance.weights import save_weights
    from shadowpose.errors import ModelError
    from shadowpose.io.files import sha256_of

    entry = ENHANCERS.get("aodnet")
    shipped = replace(entry.weights, file=tmp_path / "aodnet.safetensors")
    monkeypatch.setitem(ENHANCERS._entries, "aodnet", replace(entry, weights=shipped))
    with pytest.raises(ModelError, match=r"'aodnet' has no weights installed.*--enhancer aodnet:PATH"):
        create_enhancer("aodnet")
    save_weights(tmp_path / "aodnet.safetensors", AODNet(), "aodnet")
    with pytest.raises(ModelError, match="checksum .* is not the shipped"):   # a damaged install
        create_enhancer("aodnet")
    shipped = replace(shipped, sha256=sha256_of(shipped.file))
    monkeypatch.setitem(ENHANCERS._entries, "aodnet", replace(entry, weights=shipped))
    assert create_enhancer("aodnet").name == "aodnet"
    with pytest.raises(ModelError, match="holds a 'aodnet' network, not 'mbllen'"):
        create_enhancer(f"mbllen:{tmp_path / 'aodnet.safetensors'}")


@pytest.mark.parametrize("name", ["default", "minires", "aodnet", "mbllen", "attacker"])
def test_every_trained_network_ships_with_weights(name):
    """`--enhancer NAME` works for a new user without a weights path."""
    from shadowpose.enhance import ENHANCERS, create_enhancer, shipped_weights
    from shadowpose.enhance.weights import read_metadata

    path = shipped_weights(name)
    assert ENHANCERS.get(name).weights.verified() == path   # the registry's checksum is the file's
    assert path is not None, f"{name}: no weights in the package"
    meta = read_metadata(path)
    assert meta["arch"] == ("fast" if name in ("default", "attacker") else name) and meta["steps"] > 0 \
        and meta["film_version"]
    img = np.random.default_rng(0).integers(0, 255, (48, 64, 3)).astype(np.uint8)
    out = create_enhancer(name).enhance(img)
    assert out.shape == img.shape and out.dtype == np.uint8 and not np.array_equal(out, img)
