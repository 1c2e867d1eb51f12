"""Which way a person faces, from the nose, eyes and ears — and the shoulders when the head is not found.

The head seen from the camera is a rigid template (:data:`~shadowpose.signals.priors.HEAD_TEMPLATE_M`)
turned by the yaw ψ about the vertical axis and projected along the line of sight
(orthographic: a head is small beside its distance). For each ψ on a 3° grid,
:func:`head_yaw` fits the points' image x = s·x'(ψ) + o by weighted least squares and adds
penalties for a point found where the template says it is hidden (an ear behind the head,
the nose of a head turned away) and for a point missing where it should be in plain view;
the scale s is held near its prior (pixels per metre at the person's depth, or from the
torso's length in pixels). The cost over the grid is read as a likelihood: the best ψ, and
the circular sd of exp(-cost / 2) as its uncertainty.

Yaw is relative to the line of sight: 0 = facing the camera (looking at it, for the
engagement), positive = the nose toward the image's right (the person turning to their
left), ±180 = the back of the head. Pitch is not estimated.

Without the head, the shoulders give |ψ| only: their image width is cos ψ times their
width at ψ = 0, and their left-right order tells front from back; the sign of a turn is
then unknown (``yaw`` None, ``abs_yaw`` set) — enough for the engagement, which needs |ψ|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import priors

GRID_DEG = np.arange(-180.0, 180.0, 3.0)
_PSI = np.radians(GRID_DEG)
_TEMPLATE = np.array(priors.HEAD_TEMPLATE_M)
_NORMALS = np.array(priors.HEAD_NORMALS)
#: x' and the normals' z' of each template point at each yaw of the grid: (angles, points)
_X = _TEMPLATE[:, 0][None] * np.cos(_PSI)[:, None] - _TEMPLATE[:, 1][None] * np.sin(_PSI)[:, None]
_NZ = _NORMALS[:, 0][None] * np.sin(_PSI)[:, None] + _NORMALS[:, 1][None] * np.cos(_PSI)[:, None]
#: a point whose surface faces away more than this (z' of its normal) cannot be seen; one facing the
#: camera more than HIDDEN_MISSING_NZ should have been found (ears are found up to about 100° off)
HIDDEN_FOUND_NZ, VISIBLE_MISSING_NZ = 0.35, -0.6
FOUND_HIDDEN_COST, MISSING_VISIBLE_COST = 6.0, 2.0
#: the scale prior's spread (log): a head is 15 % bigger or smaller than the template's
SCALE_LOG_SD = 0.15
#: a keypoint's x error in metres at the head (× pixels per metre): a sharp keypoint's 1.2 cm, and
#: the share of the torso's length that a film adds (:data:`~shadowpose.signals.priors.KEYPOINT_SD_TORSO`)
POINT_SD_M = math.hypot(0.012, priors.KEYPOINT_SD_TORSO * priors.TORSO_M)
#: a yaw less certain than this (degrees, circular sd) is not reported
MAX_YAW_SD = 35.0


@dataclass(frozen=True)
class Heading:
    """``yaw`` (degrees, None when its sign is unknown), ``abs_yaw`` (|yaw|, degrees),
    ``sd`` (degrees) and ``source`` ("head" or "shoulders")."""

    yaw: float | None
    abs_yaw: float
    sd: float
    source: str


def head_yaw(kp: np.ndarray, scale_px_per_m: float) -> Heading | None:
    """The head's yaw from the found head points of (18, 3) pixel keypoints; ``scale_px_per_m``:
    the prior of pixels per metre at the head. None with fewer than two head points or when
    the yaw is too uncertain (:data:`MAX_YAW_SD`)."""
    idx = list(priors.HEAD_POINTS)
    found = kp[idx, 2] > 0
    if found.sum() < 2 or not scale_px_per_m > 0:
        return None
    u = kp[idx, 0].astype(np.float64)[found]
    X = _X[:, found]                                         # (angles, n)
    sigma = POINT_SD_M * scale_px_per_m
    # weighted LS of u = s X + o with a Gaussian prior on log s, linearised as a prior on s
    s0, s_sd = scale_px_per_m, scale_px_per_m * SCALE_LOG_SD
    xm = X.mean(axis=1, keepdims=True)
    um = u.mean()
    sxx = ((X - xm) ** 2).sum(axis=1)
    sxu = ((X - xm) * (u - um)[None]).sum(axis=1)
    ratio = sigma ** 2 / s_sd ** 2
    s = (sxu + ratio * s0) / (sxx + ratio)
    resid = ((u - um)[None] - s[:, None] * (X - xm)) ** 2
    cost = resid.sum(axis=1) / sigma ** 2 + ((s - s0) / s_sd) ** 2
    cost = cost + FOUND_HIDDEN_COST * (_NZ[:, found] > HIDDEN_FOUND_NZ).sum(axis=1)
    cost = cost + MISSING_VISIBLE_COST * (_NZ[:, ~found] < VISIBLE_MISSING_NZ).sum(axis=1)
    cost = cost + 1e3 * (s <= 0)
    w = np.exp(-(cost - cost.min()) / 2)
    w /= w.sum()
    c = complex(np.dot(w, np.exp(1j * _PSI)))
    best = float(GRID_DEG[int(np.argmin(cost))])
    r = min(abs(c), 1.0)
    sd = max(1.5, math.degrees(math.sqrt(-2 * math.log(max(r, 1e-9)))))   # (the grid's step)
    if sd > MAX_YAW_SD:
        return None
    return Heading(best, abs(best), sd, "head")


def shoulder_yaw(kp: np.ndarray, scale_px_per_m: float) -> Heading | None:
    """|yaw| from the shoulders' image width against their width facing the camera; None
    without both shoulders. The sign is unknown (``yaw`` None)."""
    r, l = kp[priors.R_SHOULDER], kp[priors.L_SHOULDER]
    if r[2] <= 0 or l[2] <= 0 or not scale_px_per_m > 0:
        return None
    expected = scale_px_per_m * priors.SHOULDERS_M
    ratio = float(np.hypot(l[0] - r[0], l[1] - r[1])) / expected
    a = math.degrees(math.acos(min(1.0, ratio)))
    facing = l[0] > r[0]   # facing the camera, the right shoulder is on the image's left
    abs_yaw = a if facing else 180.0 - a
    # a 20 % error in the expected width: the sd where the curve is steep, more near 0
    sd = min(60.0, math.degrees(0.2 * min(1.0, ratio) / max(math.sqrt(max(1 - min(1.0, ratio) ** 2, 0)), 0.3)))
    return Heading(None, abs_yaw, sd, "shoulders")


def estimate_heading(kp: np.ndarray, scale_px_per_m: float | None) -> Heading | None:
    """The head's yaw, else the shoulders' |yaw|, else None. ``scale_px_per_m``: pixels per
    metre at the person (from the depth: f / Z), or None to take it from the torso's length."""
    scale = scale_px_per_m or torso_scale(kp)
    if scale is None:
        return None
    return head_yaw(kp, scale) or shoulder_yaw(kp, scale)


def torso_scale(kp: np.ndarray) -> float | None:
    """Pixels per metre from the torso's length (shoulders' middle to hips' middle), which a
    turn about the vertical axis does not shorten; None without a shoulder and a hip."""
    sh = kp[[priors.R_SHOULDER, priors.L_SHOULDER]]
    hp = kp[[priors.R_HIP, priors.L_HIP]]
    sh, hp = sh[sh[:, 2] > 0], hp[hp[:, 2] > 0]
    if not len(sh) or not len(hp):
        return None
    length = float(np.hypot(*(sh[:, :2].mean(0) - hp[:, :2].mean(0))))
    return length / priors.TORSO_M if length > 4 else None
