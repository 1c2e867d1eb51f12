"""Classical enhancers: CLAHE on lightness, and dark-channel-prior dehazing.

- ``clahe``: contrast-limited adaptive histogram equalisation (Zuiderveld, Graphics Gems
  IV, 1994) of the L channel of CIELAB, so colours keep their hue.
- ``dcp``: He, Sun & Tang, "Single image haze removal using dark channel prior", CVPR 2009
  (TPAMI 2011), with the transmission refined by the guided filter (He, Sun & Tang, ECCV
  2010) instead of soft matting.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..checks import check_image

@dataclass
class Clahe:
    """CLAHE on the lightness channel.

    Args:
        clip_limit: contrast limit per tile (OpenCV's units; 2.0 is a common default).
        tiles: tiles per image side.
    """

    clip_limit: float = 2.0
    tiles: int = 8
    name: str = "clahe"

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 RGB → enhanced HxWx3 uint8 RGB of the same size."""
        check_image(rgb)
        lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)
        clahe = cv2.createCLAHE(clipLimit=self.clip_limit, tileGridSize=(self.tiles, self.tiles))
        lab[:, :, 0] = clahe.apply(np.ascontiguousarray(lab[:, :, 0]))
        return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)


def dark_channel(img: np.ndarray, patch: int) -> np.ndarray:
    """min over colour channels and a patch x patch window: (H, W) from (H, W, 3) floats."""
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (patch, patch))
    return cv2.erode(img.min(axis=2), kernel)


def atmospheric_light(img: np.ndarray, dark: np.ndarray, top: float = 0.001) -> np.ndarray:
    """A: among the brightest ``top`` share of dark-channel pixels, the brightest pixel (RGB)."""
    flat = dark.ravel()
    n = max(1, int(round(flat.size * top)))
    idx = np.argpartition(flat, -n)[-n:]
    pixels = img.reshape(-1, 3)[idx]
    return pixels[np.argmax(pixels.sum(axis=1))]


@dataclass
class DarkChannelPrior:
    """Dark-channel-prior dehazing with a guided-filter refinement.

    Args:
        patch: dark-channel window at 600 px (scaled with the image's longer side; He et
            al. use 15).
        omega: share of the haze removed (0.95 keeps a little, for depth perception).
        t_min: lower bound of the transmission (0.1).
        guided_radius: guided-filter radius at 600 px (scaled like ``patch``).
        guided_eps: guided-filter regularisation (images in [0, 1]).
    """

    patch: int = 15
    omega: float = 0.95
    t_min: float = 0.1
    guided_radius: int = 40
    guided_eps: float = 1e-3
    name: str = "dcp"

    def transmission(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(refined transmission (H, W), atmospheric light (3,)) of an [0, 1] float image."""
        scale = max(img.shape[:2]) / 600.0
        patch = max(3, int(round(self.patch * scale)) | 1)
        A = atmospheric_light(img, dark_channel(img, patch))
        A = np.maximum(A, 1e-3)
        t = 1.0 - self.omega * dark_channel(img / A, patch)
        guide = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        radius = max(2, int(round(self.guided_radius * scale)))
        t = cv2.ximgproc.guidedFilter(guide, t.astype(np.float32), radius, self.guided_eps)
        return np.clip(t, self.t_min, 1.0), A

    def enhance(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 RGB → dehazed HxWx3 uint8 RGB of the same size."""
        check_image(rgb)
        img = rgb.astype(np.float32) / 255.0
        t, A = self.transmission(img)
        out = (img - A) / t[..., None] + A
        return np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)
