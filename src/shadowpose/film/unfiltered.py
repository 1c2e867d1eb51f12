"""Does footage look unfiltered? The test of a camera without film, in numpy (no torch).

``shadowpose adapt`` refuses footage, and labelled frames, that look like a clear camera's
before it reads the footage or imports torch (issue 41: every bad input refused within 3 s;
importing torch alone takes 2 s on two CPU cores). The film fit (:mod:`.fit`) works at the same
size, :data:`FIT_LONG_SIDE`, with the same dark-channel window, :data:`DARK_WINDOW`: both are
written here, and :mod:`.fit` takes them from here.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

#: Frames and clear photos are fitted at this longer side (the film's lobes scale with the
#: width; its noise and roughness are per pixel, at this size).
FIT_LONG_SIDE = 256
#: The dark channel's window (pixels at FIT_LONG_SIDE).
DARK_WINDOW = 9
#: A frame "looks unfiltered" when its dark channel is near black (the dark channel prior of
#: haze-free images: He et al. 2009; film's scattered light lifts it) and its edges are sharp
#: (the 90th percentile of the luminance gradient). Measured on COCO photos at the fitting
#: size: clear median 0.20 / −1.99 (the bundled photos: 0.11–0.22 / −1.5 to −2.7); every film model's
#: 1 layer of median dark channel above 0.29.
UNFILTERED_DARK = 0.25
UNFILTERED_GRADIENT = -2.8
#: Footage looks unfiltered when this share of its frames does.
UNFILTERED_SHARE = 0.7


def fit_size(rgb: np.ndarray, long_side: int = FIT_LONG_SIDE) -> np.ndarray:
    """An HxWx3 uint8 image resized (area) so that its longer side is ``long_side``."""
    s = long_side / max(rgb.shape[:2])
    if abs(s - 1) < 1e-3:
        return np.ascontiguousarray(rgb)
    return cv2.resize(rgb, (max(8, round(rgb.shape[1] * s)), max(8, round(rgb.shape[0] * s))),
                      interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def dark_and_gradient(rgb: np.ndarray) -> tuple[float, float]:
    """``dark_mean`` and ``grad_p90`` of :func:`shadowpose.film.fit.statistics` (the mean dark
    channel over a :data:`DARK_WINDOW`-px window, the log 90th percentile of the luminance
    gradient) of an HxWx3 uint8 image at the fitting size, in numpy: the same numbers to 1e-5
    (tests/test_adapt.py), a tenth of the time."""
    img = rgb.astype(np.float32) / 255.0
    dark = cv2.erode(img.min(axis=2), np.ones((DARK_WINDOW, DARK_WINDOW), np.uint8))   # the border: a partial window
    y = 0.299 * img[..., 0] + 0.587 * img[..., 1] + 0.114 * img[..., 2]
    gx, gy = y[:, 1:] - y[:, :-1], y[1:, :] - y[:-1, :]
    grad = np.sqrt(gx[:-1] ** 2 + gy[:, :-1] ** 2 + 1e-8)
    return float(dark.mean()), float(np.log(np.quantile(grad, 0.9) + 1e-3))


def unfiltered_share(frames: Sequence[np.ndarray]) -> float:
    """The share of ``frames`` (at the fitting size) that look like a camera without film: the
    dark channel near black and the edges sharp."""
    looks = [d < UNFILTERED_DARK and g > UNFILTERED_GRADIENT for d, g in map(dark_and_gradient, frames)]
    return float(np.mean(looks)) if looks else 0.0


__all__ = ["DARK_WINDOW", "FIT_LONG_SIDE", "UNFILTERED_DARK", "UNFILTERED_GRADIENT", "UNFILTERED_SHARE",
           "dark_and_gradient", "fit_size", "unfiltered_share"]
