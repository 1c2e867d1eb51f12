"""Image-quality metrics: SSEQ and BRISQUE (no reference), PSNR and SSIM (full reference).

- SSEQ: :mod:`shadowpose.metrics.sseq` (Liu et al. 2014; the paper's privacy metric).
- BRISQUE: Mittal, Moorthy & Bovik, "No-reference image quality assessment in the
  spatial domain", IEEE TIP 21(12), 2012 — by the ``brisque`` package and the LIVE-trained
  model it ships (the paper's released code used BRISQUE). Lower is better for both.
- PSNR and SSIM (Wang et al., IEEE TIP 13(4), 2004) by scikit-image, on uint8 RGB
  (``data_range=255``; SSIM with the 7x7 uniform window, channel-averaged).
"""

from __future__ import annotations

import math
import os
import warnings
from functools import lru_cache

import numpy as np

from ..checks import check_image, check_same_shape
from .sseq import sseq as _sseq

NO_REFERENCE = ("sseq", "brisque")
#: The smallest side BRISQUE and SSEQ can score (their local statistics and scales need it).
NO_REFERENCE_MIN_SIDE = 32


@lru_cache(maxsize=1)
def _brisque_model():
    from brisque import BRISQUE

    return BRISQUE(url=False)


def _scoreable(image: np.ndarray) -> np.ndarray:
    img = np.ascontiguousarray(image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return check_image(img, min_size=NO_REFERENCE_MIN_SIDE)


def _defined(score: float, metric: str, image: np.ndarray) -> float:
    """``score``, or ValueError when it is not a number (the statistics of a uniform image, or
    one without texture, are undefined; such a score is never a result)."""
    if not math.isfinite(score):
        raise ValueError(f"{metric} is undefined for this {image.shape[1]}x{image.shape[0]} image "
                         "(a uniform image, or one without texture, has no natural-scene statistics)")
    return float(score)


def brisque(image: np.ndarray) -> float:
    """BRISQUE score of an HxWx3 uint8 RGB image at least 32x32 (lower is better; roughly
    0–100); ValueError for a smaller image or one whose score is undefined (uniform)."""
    img = _scoreable(image)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the package's own numpy idioms, and its NaN warnings
        return _defined(float(_brisque_model().score(img)), "BRISQUE", img)


def sseq(image: np.ndarray, model_path: str | os.PathLike | None = None) -> float:
    """SSEQ score (:mod:`shadowpose.metrics.sseq`) of an image at least 32x32; ValueError for a
    smaller image or one whose score is undefined (uniform)."""
    img = _scoreable(image)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # the entropies of a flat block
        return _defined(_sseq(img, model_path), "SSEQ", img)


def psnr(reference: np.ndarray, test: np.ndarray) -> float:
    """PSNR in dB of ``test`` against ``reference`` (uint8 RGB images of one shape); inf if equal."""
    check_same_shape(reference, test)
    mse = float(np.mean((reference.astype(np.float64) - test.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))


#: The side of SSIM's sliding window (scikit-image's default, 7): images need at least this size.
SSIM_WINDOW = 7


def ssim(reference: np.ndarray, test: np.ndarray) -> float:
    """SSIM of ``test`` against ``reference`` (uint8 RGB of one shape, at least 7x7: the
    window of Wang et al. 2004), channel-averaged."""
    from skimage.metrics import structural_similarity

    check_same_shape(reference, test, min_size=SSIM_WINDOW)

    return float(structural_similarity(reference, test, data_range=255, channel_axis=-1))


def no_reference_score(image: np.ndarray, metric: str, sseq_model: str | os.PathLike | None = None) -> float:
    """``metric`` ("sseq" or "brisque") of an HxWx3 uint8 image at least 32x32."""
    if metric == "sseq":
        return sseq(image, sseq_model)
    if metric == "brisque":
        return brisque(image)
    raise ValueError(f"unknown quality metric {metric!r} (choose from {', '.join(NO_REFERENCE)})")


#: The Shadow Ratio range the paper recommends for a film: hides identity, keeps poses.
RECOMMENDED_SR = (0.36, 0.45)


def shadow_ratio(sseq_shadow_mean: float, sseq_clear_mean: float) -> float:
    """The paper's Shadow Ratio SR = (mean SSEQ_shadow − mean SSEQ_clear) / mean SSEQ_clear;
    ValueError when the clear mean is not a positive number (SR is then undefined)."""
    if not (math.isfinite(sseq_clear_mean) and sseq_clear_mean > 0 and math.isfinite(sseq_shadow_mean)):
        raise ValueError(f"the Shadow Ratio is undefined for SSEQ {sseq_shadow_mean:g} against a clear "
                         f"SSEQ of {sseq_clear_mean:g}")
    return (sseq_shadow_mean - sseq_clear_mean) / sseq_clear_mean
