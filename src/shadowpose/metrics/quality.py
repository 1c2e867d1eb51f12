"""Image-quality metrics: SSEQ and BRISQUE (no reference), PSNR and SSIM (full reference).

- SSEQ: :mod:`shadowpose.metrics.sseq` (Liu et al. 2014; the paper's privacy metric).
- BRISQUE: Mittal, Moorthy & Bovik, "No-reference image quality assessment in the
  spatial domain", IEEE TIP 21(12), 2012 — by the ``brisque`` package and the LIVE-trained
  model it ships (the paper's released code used BRISQUE). Lower is better for both.
- PSNR and SSIM (Wang et al., IEEE TIP 13(4), 2004) by scikit-image, on uint8 RGB
  (``data_range=255``; SSIM with the 7x7 uniform window, channel-averaged).
"""

from __future__ import annotations

import os
import warnings
from functools import lru_cache

import numpy as np

from ..checks import check_image, check_same_shape
from .sseq import sseq

NO_REFERENCE = ("sseq", "brisque")


@lru_cache(maxsize=1)
def _brisque_model():
    from brisque import BRISQUE

    return BRISQUE(url=False)


def brisque(image: np.ndarray) -> float:
    """BRISQUE score of an HxWx3 uint8 RGB image (lower is better; roughly 0–100)."""
    img = np.ascontiguousarray(image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the package's own numpy idioms
        return float(_brisque_model().score(img))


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


#: The smallest side BRISQUE and SSEQ can score (their local statistics and scales need it).
NO_REFERENCE_MIN_SIDE = 32


def no_reference_score(image: np.ndarray, metric: str, sseq_model: str | os.PathLike | None = None) -> float:
    """``metric`` ("sseq" or "brisque") of an HxWx3 uint8 image at least 32x32."""
    check_image(image, min_size=NO_REFERENCE_MIN_SIDE)
    if metric == "sseq":
        return sseq(image, sseq_model)
    if metric == "brisque":
        return brisque(image)
    raise ValueError(f"unknown quality metric {metric!r} (choose from {', '.join(NO_REFERENCE)})")


#: The Shadow Ratio range the paper recommends for a film: hides identity, keeps poses.
RECOMMENDED_SR = (0.36, 0.45)


def shadow_ratio(sseq_shadow_mean: float, sseq_clear_mean: float) -> float:
    """The paper's Shadow Ratio SR = (mean SSEQ_shadow − mean SSEQ_clear) / mean SSEQ_clear."""
    return (sseq_shadow_mean - sseq_clear_mean) / sseq_clear_mean
