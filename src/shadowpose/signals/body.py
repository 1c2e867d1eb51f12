"""Image measures of one body that the gesture and posture rules share, in units of the
body's own size (so that they hold at every distance).

The unit is the torso's length in pixels (the shoulders' middle to the hips' middle), which
turning about the vertical axis does not shorten; without the hips, the shoulders' width
stands in for it (the two in the proportions of :mod:`.priors`).
"""

from __future__ import annotations

import math

import numpy as np

from . import priors

SHOULDERS_PER_TORSO = priors.SEGMENTS["shoulders"][2] / priors.SEGMENTS["torso"][2]
#: a body whose torso is shorter than this in the frame (pixels) is too small to read: no unit,
#: so no gesture or posture (UNKNOWN, never a guess)
MIN_TORSO_PX = 8.0


# (scalar reads with ndarray.item: a frame calls these hundreds of times on tiny arrays, where
# numpy's vector calls cost more than the arithmetic; the layer's budget is 1 ms for 3 people)
def point(kp: np.ndarray, *idx: int) -> np.ndarray | None:
    """The middle of keypoints ``idx`` when all were found, else None."""
    sx = sy = 0.0
    for i in idx:
        if kp.item(i, 2) <= 0:
            return None
        sx += kp.item(i, 0)
        sy += kp.item(i, 1)
    return np.array((sx / len(idx), sy / len(idx)))


def any_point(kp: np.ndarray, *idx: int) -> np.ndarray | None:
    """The middle of those of keypoints ``idx`` that were found, None if none was."""
    sx = sy = 0.0
    n = 0
    for i in idx:
        if kp.item(i, 2) > 0:
            sx += kp.item(i, 0)
            sy += kp.item(i, 1)
            n += 1
    return np.array((sx / n, sy / n)) if n else None


def torso_length(kp: np.ndarray) -> float | None:
    """The body's unit in pixels: the torso's length, else the shoulders' width scaled; None."""
    sh = any_point(kp, priors.R_SHOULDER, priors.L_SHOULDER)
    hp = any_point(kp, priors.R_HIP, priors.L_HIP)
    if sh is not None and hp is not None:
        length = float(np.hypot(*(sh - hp)))
        if length >= MIN_TORSO_PX:
            return length
    r, l = point(kp, priors.R_SHOULDER), point(kp, priors.L_SHOULDER)
    if r is not None and l is not None:
        width = float(np.hypot(*(r - l)))
        if width / SHOULDERS_PER_TORSO >= MIN_TORSO_PX:
            return width / SHOULDERS_PER_TORSO
    return None


def torso_angle(kp: np.ndarray) -> float | None:
    """The torso's angle from the image's vertical (degrees, 0..90): the neck (or shoulders'
    middle) to the hips' middle; None without them."""
    top = any_point(kp, priors.NECK) if kp.item(priors.NECK, 2) > 0 else any_point(kp, priors.R_SHOULDER, priors.L_SHOULDER)
    hp = any_point(kp, priors.R_HIP, priors.L_HIP)
    if top is None or hp is None:
        return None
    dx, dy = hp - top
    if math.hypot(dx, dy) < 4:
        return None
    return math.degrees(math.atan2(abs(dx), abs(dy)))


def thigh_drop(kp: np.ndarray, unit: float) -> float | None:
    """The thighs' vertical extent (hip to knee, downward) in body units, the larger side's;
    None without a hip and its knee. Standing: about 0.85; sitting: near 0."""
    drops = []
    for hip, knee in ((priors.R_HIP, priors.R_KNEE), (priors.L_HIP, priors.L_KNEE)):
        if kp.item(hip, 2) > 0 and kp.item(knee, 2) > 0:
            drops.append((kp.item(knee, 1) - kp.item(hip, 1)) / unit)
    return max(drops) if drops else None


def extent(kp: np.ndarray) -> tuple[float, float] | None:
    """The found keypoints' (width, height) in pixels; None with fewer than 6."""
    pts = kp[kp[:, 2] > 0]
    if len(pts) < 6:
        return None
    span = pts[:, :2].max(axis=0) - pts[:, :2].min(axis=0)
    return float(span[0]), float(span[1])


def confidence(kp: np.ndarray, *idx: int) -> float:
    """The mean confidence of keypoints ``idx`` (0 for a missing one)."""
    return sum(kp.item(i, 2) for i in idx) / len(idx)
