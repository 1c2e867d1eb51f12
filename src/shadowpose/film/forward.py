"""The film forward model in numpy/OpenCV: a clear image → what a film-covered camera sees.

Per layer, in linear light (Xia et al. covered the camera with 1–3 layers; the physics is
in docs/FILM.md):

    L_out = t(x) · [ (1 − h(x)) · B_σb ∗ L_in  +  h(x) · S ∗ L_in ]  +  v · V(x)

- ``B_σb``: the slight blur of the unscattered (ballistic) light by surface roughness;
- ``S``: the scattering lobe, a mixture of a near and a far Gaussian (angles mapped to
  pixels through the camera's focal length), computed at reduced resolution;
- ``h(x)``, ``t(x)``: haze and transmittance, modulated by smooth wrinkle fields;
- ``V(x)``: the veil of stray room light the layer scatters into the lens, tinted and
  brighter toward the light.

Layer after layer, the unscattered share is Π(1 − h_i) and light scattered twice spreads
wider, so scattering widens with each layer. Then the camera: auto-exposure brings the mean
brightness back, shot and read noise, the sRGB curve with a gamma jitter, JPEG.

The torch version (:mod:`shadowpose.film.forward_torch`) follows this step by step.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from ..checks import check_image
from .params import FilmParams, LayerParams, NoiseFields

LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)  # Rec. 709 luminance of linear RGB
MIN_BLUR_SIGMA = 0.2       # below this (pixels) a blur is skipped
LOBE_PIXELS_PER_SIGMA = 3  # the lobe is blurred at a resolution where σ_near ≥ this many pixels
MAX_DOWNSAMPLE = 16
ENCODE_LEVELS = 65535


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB decoding curve (IEC 61966-2-1) on values in [0, 1]."""
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    """The sRGB encoding curve on linear values in [0, 1]."""
    v = np.clip(np.asarray(v, np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * v ** (1 / 2.4) - 0.055)


#: uint8 sRGB code → linear value (float32), shared with the torch version.
DECODE_LUT = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)


@lru_cache(maxsize=128)
def encode_lut(gamma: float) -> np.ndarray:
    """uint16-quantised linear value → uint8 code of ``srgb(v) ** gamma``."""
    v = np.arange(ENCODE_LEVELS + 1) / ENCODE_LEVELS
    return np.clip(np.rint(255.0 * linear_to_srgb(v) ** gamma), 0, 255).astype(np.uint8)


def decode(rgb: np.ndarray) -> np.ndarray:
    """HxWx3 uint8 sRGB → linear float32 (a table look-up)."""
    return cv2.LUT(np.ascontiguousarray(rgb), DECODE_LUT)


def encode(lin: np.ndarray, gamma: float) -> np.ndarray:
    """Linear [0, 1] → uint8 sRGB codes with the camera's gamma jitter."""
    idx = np.rint(lin * ENCODE_LEVELS).astype(np.uint16)
    return encode_lut(round(float(gamma), 6))[idx]


def focal_pixels(width: int, hfov_deg: float) -> float:
    """Focal length in pixels of a camera ``width`` px wide with horizontal FOV ``hfov_deg``."""
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


def angle_to_pixels(angle_deg: float, focal_px: float) -> float:
    """Image-plane distance (pixels) of a ray deviated by ``angle_deg`` at the lens."""
    return focal_px * math.tan(math.radians(angle_deg))


def gaussian_kernel(sigma: float, max_radius: int) -> np.ndarray:
    """Normalised 1-D Gaussian, radius ceil(3σ) capped at ``max_radius`` (float32)."""
    r = max(1, min(int(math.ceil(3.0 * sigma)), int(max_radius)))
    x = np.arange(-r, r + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return (k / k.sum()).astype(np.float32)


def lobe_downsample_factor(sigma_near_px: float) -> int:
    """Integer factor by which the lobe is computed at reduced resolution."""
    return int(min(MAX_DOWNSAMPLE, max(1, math.floor(sigma_near_px / LOBE_PIXELS_PER_SIGMA))))


def veil_ramp(height: int, width: int, gradient: float, direction: float) -> np.ndarray:
    """(H, W) float32: 1 + gradient · r, r ∈ [−1, 1] rising linearly along ``direction``."""
    xs = (np.arange(width, dtype=np.float64) - (width - 1) / 2) * math.cos(direction)
    ys = (np.arange(height, dtype=np.float64) - (height - 1) / 2) * math.sin(direction)
    half = max(abs(float(xs[0])) + abs(float(ys[0])), 1e-6)  # the corners are the extremes
    return (1.0 + (gradient / half) * (ys[:, None] + xs[None, :])).astype(np.float32)


def veil_tint(params: FilmParams) -> np.ndarray:
    """(3,) RGB tint of the veil, normalised to mean 1."""
    t = np.array([1.0 + params.veil_tint[0], 1.0, 1.0 + params.veil_tint[1]], np.float64)
    return t / t.mean()


def mean_luminance(lin: np.ndarray) -> float:
    """Mean Rec. 709 luminance of an (H, W, 3) linear image."""
    return float(np.asarray(cv2.mean(lin)[:3]) @ LUMA)


def blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur of an (H, W, C) float32 image, reflect-101 borders."""
    h, w = img.shape[:2]
    kx = gaussian_kernel(sigma, w - 1)
    ky = gaussian_kernel(sigma, h - 1)
    return cv2.sepFilter2D(img, -1, kx, ky, borderType=cv2.BORDER_REFLECT_101)


def area_downsample(img: np.ndarray, d: int) -> np.ndarray:
    """d x d box average of an (H, W, C) float32 image, padded by reflection to multiples of d.

    Returns an array of shape (ceil(H/d), ceil(W/d), C) (torch: reflect pad + avg_pool2d).
    """
    if d == 1:
        return img
    h, w = img.shape[:2]
    ph, pw = -h % d, -w % d
    padded = cv2.copyMakeBorder(img, 0, ph, 0, pw, cv2.BORDER_REFLECT_101) if (ph or pw) else img
    # INTER_AREA with an integer factor is the exact box average.
    return cv2.resize(padded, ((w + pw) // d, (h + ph) // d), interpolation=cv2.INTER_AREA)


def upsample(small: np.ndarray, d: int, height: int, width: int) -> np.ndarray:
    """Inverse of :func:`area_downsample`'s grid: bilinear to (ceil(H/d)·d, …), cropped to H x W."""
    if d == 1:
        return small[:height, :width]
    hs, ws = small.shape[:2]
    return cv2.resize(small, (ws * d, hs * d), interpolation=cv2.INTER_LINEAR)[:height, :width]


def scatter_lobe(small: np.ndarray, sigma_near: float, sigma_far: float, near_weight: float) -> np.ndarray:
    """The scattering lobe S ∗ L on a low-resolution image: a mixture of two Gaussians.

    Args:
        small: (h, w, 3) float32 linear image on the low-resolution grid.
        sigma_near, sigma_far: σ of the lobe's parts in pixels of that grid.
        near_weight: weight of the near part.
    """
    return cv2.addWeighted(blur(small, sigma_near), near_weight, blur(small, sigma_far), 1.0 - near_weight, 0.0)


def layer_weights(layer: LayerParams, wrinkles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel weights (a, b) of the ballistic and scattered light: t(1 − h) and t·h."""
    h = np.clip(layer.haze * (1.0 + layer.wrinkle_haze * wrinkles), 0.0, 0.95)
    t = layer.transmittance * (1.0 - layer.wrinkle_transmission * wrinkles)
    return (t * (1.0 - h)).astype(np.float32), (t * h).astype(np.float32)


def grid_factor(params: FilmParams, width: int) -> int:
    """Downsampling factor of the grid on which the smooth light (lobes, veils) is computed."""
    focal = focal_pixels(width, params.hfov_deg)
    return lobe_downsample_factor(min(angle_to_pixels(l.near_lobe_deg, focal) for l in params.layers))


def veil_image(params: FilmParams, height: int, width: int, ambient: float) -> np.ndarray:
    """(H, W, 3) float32 veil pattern of unit strength: ambient · tint · ramp."""
    ramp = veil_ramp(height, width, params.veil_gradient, params.veil_direction)
    return cv2.merge([ramp * np.float32(c * ambient) for c in veil_tint(params)])


def smooth_and_ballistic(lin: np.ndarray, params: FilmParams, fields: NoiseFields
                         ) -> tuple[np.ndarray, np.ndarray, float]:
    """The film's smooth light R (scattered light and veils, (H, W, 3)), its ballistic
    weight A ((H, W)) and the combined roughness-blur variance σ² (pixels²) — everything
    :func:`transmit` needs but the sharp image; computed on the coarse grid, upsampled."""
    h, w = lin.shape[:2]
    focal = focal_pixels(w, params.hfov_deg)
    d = grid_factor(params, w)
    small0 = area_downsample(lin, d)
    hs, ws = small0.shape[:2]
    veil = veil_image(params, hs, ws, mean_luminance(lin))
    ballistic = np.ones((hs, ws), np.float32)           # A_k on the grid
    smooth = np.zeros((hs, ws, 3), np.float32)          # R_k on the grid
    var_blur = 0.0
    for k, layer in enumerate(params.layers):
        a, b = layer_weights(layer, fields.wrinkle(k, hs, ws))
        arriving = cv2.add(cv2.multiply(small0, cv2.merge([ballistic] * 3)), smooth)
        scattered = scatter_lobe(arriving, angle_to_pixels(layer.near_lobe_deg, focal) / d,
                                 angle_to_pixels(layer.far_lobe_deg, focal) / d, layer.near_weight)
        smooth = cv2.add(cv2.multiply(smooth, cv2.merge([a] * 3)), cv2.multiply(scattered, cv2.merge([b] * 3)))
        smooth = cv2.scaleAdd(veil, layer.veil, smooth)
        ballistic = cv2.multiply(ballistic, a)
        var_blur += angle_to_pixels(layer.roughness_deg, focal) ** 2
    return upsample(smooth, d, h, w), upsample(ballistic, d, h, w), var_blur


def transmit(lin: np.ndarray, params: FilmParams, fields: NoiseFields) -> np.ndarray:
    """All layers with their veils: the linear light reaching the sensor, (H, W, 3) float32.

    The light after k layers is kept as A_k · (B ∗ L) + R_k: the sharp, unscattered image
    (B: the layers' roughness blurs combined, σ² = Σ σ_i²) times the product A_k of the
    layers' ballistic weights, plus the smooth light R_k (scattered light and veils). A_k
    and R_k are smooth, so they are computed on a grid d times coarser than the image,
    where every lobe is at least 3 grid pixels wide; only the final sharp image is
    computed at full resolution. (Exact but for commuting the sub-pixel roughness blur
    with the smooth weights.)
    """
    h, w = lin.shape[:2]
    if fields.shape != (h, w):
        raise ValueError(f"noise fields are {fields.shape}, image is {(h, w)}")
    if not params.layers:
        return lin
    smooth, weight, var_blur = smooth_and_ballistic(lin, params, fields)
    sharp = blur(lin, math.sqrt(var_blur)) if var_blur >= MIN_BLUR_SIGMA**2 else lin
    return cv2.add(cv2.multiply(sharp, cv2.merge([weight] * 3)), smooth)


def expose(lin: np.ndarray, clear_luminance: float, params: FilmParams, fields: NoiseFields) -> np.ndarray:
    """Camera: auto-exposure gain, shot and read noise → linear values in [0, 1]."""
    gain = params.exposure * clear_luminance / max(mean_luminance(lin), 1e-6)
    # lin is non-negative (blurs and weights are), so the variance needs no clamp.
    var = lin * np.float32(params.shot_noise)
    var += np.float32(params.read_noise**2)
    noisy = cv2.multiply(cv2.sqrt(var), fields.sensor)
    noisy += lin
    noisy *= np.float32(gain)
    return np.clip(noisy, 0.0, 1.0, out=noisy)


def jpeg(rgb: np.ndarray, quality: int) -> np.ndarray:
    """JPEG round trip of an HxWx3 uint8 RGB image at ``quality`` (0: unchanged)."""
    if quality <= 0:
        return rgb
    ok, buf = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    assert ok
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1].copy()


def render(rgb: np.ndarray, params: FilmParams, fields: NoiseFields, compress: bool = True) -> np.ndarray:
    """The film-covered camera's image of a clear HxWx3 uint8 RGB image.

    Args:
        rgb: clear image, HxWx3 uint8 sRGB.
        params: the film and camera (:func:`~shadowpose.film.params.sample_params`).
        fields: noise fields of the image's size (:func:`~shadowpose.film.params.sample_fields`).
        compress: apply the camera's JPEG (``params.jpeg_quality``; 0 means none).

    Returns:
        HxWx3 uint8 RGB.
    """
    check_image(rgb, "rgb")
    lin = decode(rgb)
    out = encode(expose(transmit(lin, params, fields), mean_luminance(lin), params, fields), params.gamma)
    return jpeg(out, params.jpeg_quality) if compress else out
