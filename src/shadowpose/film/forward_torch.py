"""The film forward model in PyTorch, step for step as :mod:`shadowpose.film.forward`.

For on-the-fly simulation inside a training pipeline (a DataLoader worker, or on the GPU
next to the network). Given the same :class:`~shadowpose.film.params.FilmParams` and
:class:`~shadowpose.film.params.NoiseFields`, :func:`render_torch` equals the numpy
:func:`~shadowpose.film.forward.render` with ``compress=False`` within 1/255 (a test checks
it). JPEG has no torch implementation here: apply :func:`shadowpose.film.forward.jpeg` on
the CPU if the camera compresses.

The film's numbers may also be 0-d tensors that require gradients (a ``FilmParams`` built
with tensors in place of floats): the render is then differentiable with respect to them,
which :mod:`shadowpose.film.fit` uses to identify a film from footage. Choices that cannot
be differentiated (kernel radii, the coarse grid's factor) are made from their values.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from . import forward as npf
from .params import FilmParams, LayerParams, NoiseFields

_LUMA = torch.tensor(npf.LUMA.tolist(), dtype=torch.float32)


def srgb_encode(v: torch.Tensor) -> torch.Tensor:
    """The sRGB encoding curve on linear values, clamped to [0, 1]."""
    v = v.clamp(0.0, 1.0)
    return torch.where(v <= 0.0031308, v * 12.92, 1.055 * v.clamp_min(1e-12) ** (1 / 2.4) - 0.055)


def decode(rgb: torch.Tensor) -> torch.Tensor:
    """(3, H, W) uint8 sRGB → linear float32 by the same table as numpy."""
    lut = torch.from_numpy(npf.DECODE_LUT).to(rgb.device)
    return lut[rgb.long()]


def mean_luminance(lin: torch.Tensor) -> torch.Tensor:
    """Mean Rec. 709 luminance of a (3, H, W) linear image (a 0-d tensor)."""
    return (lin.double().mean(dim=(1, 2)) * _LUMA.double().to(lin.device)).sum().float()


def _value(x) -> float:
    """A float of a number or a 0-d tensor (detached: for choices, not for gradients)."""
    return float(x.detach()) if torch.is_tensor(x) else float(x)


def gaussian_kernel(sigma, max_radius: int, device=None) -> torch.Tensor:
    """:func:`shadowpose.film.forward.gaussian_kernel` for a float or a (differentiable) tensor σ."""
    if not torch.is_tensor(sigma):
        return torch.from_numpy(npf.gaussian_kernel(sigma, max_radius)).to(device)
    r = max(1, min(int(math.ceil(3.0 * _value(sigma))), int(max_radius)))
    x = torch.arange(-r, r + 1, dtype=torch.float32, device=device)
    k = torch.exp(-0.5 * (x / sigma) ** 2)
    return k / k.sum()


def angle_to_pixels(angle_deg, focal_px: float):
    """:func:`shadowpose.film.forward.angle_to_pixels` for a float or a tensor angle."""
    if torch.is_tensor(angle_deg):
        return focal_px * torch.tan(torch.deg2rad(angle_deg))
    return npf.angle_to_pixels(angle_deg, focal_px)


def blur(img: torch.Tensor, sigma) -> torch.Tensor:
    """Separable Gaussian blur of (C, H, W) with reflect-101 borders (as cv2.sepFilter2D)."""
    c, h, w = img.shape
    kx = gaussian_kernel(sigma, w - 1, img.device)
    ky = gaussian_kernel(sigma, h - 1, img.device)
    x = img[None]
    rx, ry = (len(kx) - 1) // 2, (len(ky) - 1) // 2
    x = F.conv2d(F.pad(x, (rx, rx, 0, 0), mode="reflect"), kx.view(1, 1, 1, -1).expand(c, 1, 1, -1), groups=c)
    x = F.conv2d(F.pad(x, (0, 0, ry, ry), mode="reflect"), ky.view(1, 1, -1, 1).expand(c, 1, -1, 1), groups=c)
    return x[0]


def area_downsample(img: torch.Tensor, d: int) -> torch.Tensor:
    """d x d box average after reflect padding to multiples of d: (C, ceil(H/d), ceil(W/d))."""
    if d == 1:
        return img
    _, h, w = img.shape
    ph, pw = -h % d, -w % d
    x = F.pad(img[None], (0, pw, 0, ph), mode="reflect") if (ph or pw) else img[None]
    return F.avg_pool2d(x, d)[0]


def resize_bilinear(img: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Bilinear resize of (C, h, w) with half-pixel centres (cv2.INTER_LINEAR's mapping)."""
    return F.interpolate(img[None], size=(height, width), mode="bilinear", align_corners=False)[0]


def upsample(small: torch.Tensor, d: int, height: int, width: int) -> torch.Tensor:
    if d == 1:
        return small[:, :height, :width]
    _, hs, ws = small.shape
    return resize_bilinear(small, hs * d, ws * d)[:, :height, :width]


def veil_ramp(height: int, width: int, gradient: float, direction: float, device) -> torch.Tensor:
    xs = (torch.arange(width, dtype=torch.float64, device=device) - (width - 1) / 2) * math.cos(direction)
    ys = (torch.arange(height, dtype=torch.float64, device=device) - (height - 1) / 2) * math.sin(direction)
    half = max(abs(float(xs[0])) + abs(float(ys[0])), 1e-6)
    return (1.0 + (gradient / half) * (ys[:, None] + xs[None, :])).float()


def layer_weights(layer: LayerParams, wrinkles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    h = (layer.haze * (1.0 + layer.wrinkle_haze * wrinkles)).clamp(0.0, 0.95)
    t = layer.transmittance * (1.0 - layer.wrinkle_transmission * wrinkles)
    return t * (1.0 - h), t * h


def transmit(lin: torch.Tensor, params: FilmParams, fields: NoiseFields) -> torch.Tensor:
    """All layers with their veils (see :func:`shadowpose.film.forward.transmit`)."""
    _, h, w = lin.shape
    if tuple(fields.shape) != (h, w):
        raise ValueError(f"noise fields are {fields.shape}, image is {(h, w)}")
    if not params.layers:
        return lin
    dev = lin.device
    focal = npf.focal_pixels(w, _value(params.hfov_deg))
    d = npf.lobe_downsample_factor(min(npf.angle_to_pixels(_value(l.near_lobe_deg), focal) for l in params.layers))
    small0 = area_downsample(lin, d)
    _, hs, ws = small0.shape
    if any(torch.is_tensor(v) for v in params.veil_tint):
        tint = torch.stack([1.0 + torch.as_tensor(params.veil_tint[0]), torch.ones(()), 1.0 + torch.as_tensor(params.veil_tint[1])])
        tint = (tint / tint.mean()).float().to(dev)
    else:
        tint = torch.tensor(npf.veil_tint(params), dtype=torch.float32, device=dev)
    veil = veil_ramp(hs, ws, _value(params.veil_gradient), _value(params.veil_direction), dev)[None] \
        * (tint * mean_luminance(lin))[:, None, None]
    wrinkles = torch.from_numpy(np.ascontiguousarray(fields.wrinkles)).to(dev)
    ballistic = torch.ones((1, hs, ws), dtype=torch.float32, device=dev)
    smooth = torch.zeros((3, hs, ws), dtype=torch.float32, device=dev)
    var_blur = 0.0
    for k, layer in enumerate(params.layers):
        a, b = layer_weights(layer, resize_bilinear(wrinkles[k:k + 1], hs, ws))
        arriving = small0 * ballistic + smooth
        sn = angle_to_pixels(layer.near_lobe_deg, focal) / d
        sf = angle_to_pixels(layer.far_lobe_deg, focal) / d
        scattered = layer.near_weight * blur(arriving, sn) + (1.0 - layer.near_weight) * blur(arriving, sf)
        smooth = smooth * a + scattered * b + layer.veil * veil
        ballistic = ballistic * a
        var_blur = var_blur + angle_to_pixels(layer.roughness_deg, focal) ** 2
    sharp = blur(lin, var_blur ** 0.5) if _value(var_blur) >= npf.MIN_BLUR_SIGMA**2 else lin
    return sharp * upsample(ballistic, d, h, w) + upsample(smooth, d, h, w)


def expose(lin: torch.Tensor, clear_luminance: torch.Tensor, params: FilmParams, fields: NoiseFields) -> torch.Tensor:
    gain = params.exposure * clear_luminance / mean_luminance(lin).clamp_min(1e-6)
    sensor = torch.from_numpy(np.ascontiguousarray(fields.sensor.transpose(2, 0, 1))).to(lin.device)
    std = torch.sqrt(lin * params.shot_noise + params.read_noise**2)
    return ((lin + std * sensor) * gain).clamp(0.0, 1.0)


def render_torch(rgb: torch.Tensor, params: FilmParams, fields: NoiseFields) -> torch.Tensor:
    """The film-covered camera's image, in torch.

    Args:
        rgb: (3, H, W) uint8 sRGB tensor (any device).
        params, fields: as for :func:`shadowpose.film.forward.render`.

    Returns:
        (3, H, W) float32 sRGB in [0, 1] (not quantised; no JPEG).
    """
    if rgb.dtype != torch.uint8 or rgb.ndim != 3 or rgb.shape[0] != 3:
        raise ValueError(f"expected a (3, H, W) uint8 tensor, got {tuple(rgb.shape)} {rgb.dtype}")
    lin = decode(rgb)
    out = expose(transmit(lin, params, fields), mean_luminance(lin), params, fields)
    return srgb_encode(out) ** params.gamma
