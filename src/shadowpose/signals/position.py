"""Where a person is, from keypoints alone: depth from body-size priors and the floor.

A body segment of length L metres at depth Z, seen at right angles to the camera, spans
ℓ = L / Z in normalised image coordinates ((u - cx) / fx, (v - cy) / fy), wherever it is in
the image. So each segment gives a depth Z_c = L_c / ℓ_c. A segment turned away from the
image plane is foreshortened: it looks shorter, never longer, so its Z_c is too far, never
too near. :func:`estimate_depth` therefore works in log depth, finds the nearest cue
allowing for its noise, keeps the cues that agree with it within their noise, and takes
their inverse-variance mean. With the camera's height known, the ankles on the floor give a
cue without a size prior (the ray through the ankle meets the plane ``ANKLE_HEIGHT_M``
above the floor).

The stature's spread is common to every size cue of a person: it is added to the
uncertainty once, after the mean, and smoothing over time does not reduce it.

>>> import numpy as np
>>> from shadowpose.signals.camera import Camera
>>> cam = Camera.from_fov(90.0).for_size(640, 480)
>>> kp = np.zeros((18, 3), np.float32)
>>> kp[[2, 5, 8, 11]] = [[288, 200, 1], [352, 200, 1], [293, 287, 1], [347, 287, 1]]   # shoulders, hips
>>> depth = estimate_depth(kp, cam)
>>> round(depth.z, 2), sorted(depth.cues)
(1.79, ['shoulders', 'torso'])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import priors
from .body import any_point, point, torso_length
from .camera import Camera

#: keypoint position noise assumed for a cue's measurement error: a few pixels, and the share of
#: the torso's length a film adds (:data:`~shadowpose.signals.priors.KEYPOINT_SD_TORSO`)
PIXEL_SD = 2.0
#: a cue is kept when its log depth is within this many sds of the nearest cue's (see the module's text)
KEEP_SD = 2.0
#: the floor cue's extra error: the camera's height and tilt known to about this (m, degrees)
HEIGHT_SD_M, TILT_SD_DEG = 0.03, 1.5
#: a person whose depth is less certain than this (sd of log depth: about ±35 %) gets no position
MAX_LOG_SD = 0.3


@dataclass(frozen=True)
class Depth:
    """A person's depth (m, along the optical axis) with ``log_sd``, the sd of log depth
    (the stature's part included), and the cues that were kept."""

    z: float
    log_sd: float
    cues: tuple[str, ...]


def size_cues(kp: np.ndarray, cam: Camera) -> dict[str, tuple[float, float]]:
    """Each body segment whose ends were found → (log depth, its sd without the stature's part)."""
    out = {}
    norm = _normalised(kp, cam)
    f = math.sqrt(cam.fx * cam.fy)
    unit = torso_length(kp)
    point_sd = math.hypot(PIXEL_SD, priors.KEYPOINT_SD_TORSO * unit) if unit is not None else PIXEL_SD
    for name, (a, b, share) in priors.SEGMENTS.items():
        pa, pb = point(norm, *a), point(norm, *b)
        if pa is None or pb is None:
            continue
        length = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
        if length * f < 3 * PIXEL_SD:   # a few pixels long: no measurement
            continue
        meas_sd = math.sqrt(2) * point_sd / (length * f)
        out[name] = (math.log(share * priors.STATURE_M / length), math.hypot(priors.PROPORTION_SD, meas_sd))
    return out


_PERTURBED: dict[int, tuple[Camera, Camera, Camera]] = {}


def _perturbed(cam: Camera) -> tuple[Camera, Camera]:
    """``cam`` a height sd higher and a tilt sd more tilted (made once per camera: a frame
    would otherwise build two cameras per person)."""
    entry = _PERTURBED.get(id(cam))
    if entry is None or entry[0] is not cam:
        if len(_PERTURBED) > 32:
            _PERTURBED.clear()
        entry = _PERTURBED[id(cam)] = (cam, replace(cam, height_m=cam.height_m + HEIGHT_SD_M),
                                       replace(cam, tilt_deg=cam.tilt_deg + TILT_SD_DEG))
    return entry[1], entry[2]


def floor_cue(kp: np.ndarray, cam: Camera) -> tuple[float, float] | None:
    """The ankles on the floor (needs the camera's height) → (log depth of the body's anchor
    (:func:`anchor_pixel`), sd), or None. The anchor stands above the ankles: its depth is
    where its ray meets the vertical through them (not the ankles' own depth, which a tilted
    camera sees larger)."""
    if cam.height_m is None:
        return None
    ankles = [i for i in (priors.R_ANKLE, priors.L_ANKLE) if kp.item(i, 2) > 0]
    anchor = anchor_pixel(kp)
    if not ankles or anchor is None:
        return None
    (u, v), (au, av) = cam.undistort(kp[ankles, :2]).mean(axis=0), cam.undistort(anchor[None])[0]
    ray = cam.ray(au, av)

    def depth(camera: Camera, dv: float = 0.0) -> float | None:
        foot = camera.on_plane(u, v + dv, priors.ANKLE_HEIGHT_M)
        if foot is None or foot[2] <= 0:
            return None
        d = camera.down
        pr, pa = ray - d * (d @ ray), foot - d * (d @ foot)   # both seen from above
        z = float(pr @ pa / max(pr @ pr, 1e-12))
        return z if z > 0 else None

    z = depth(cam)
    if z is None:
        return None
    # the sd from a pixel's error and from the height's and tilt's: each perturbed once
    higher, tilted = _perturbed(cam)
    errors = [depth(cam, PIXEL_SD), depth(higher), depth(tilted)]
    sd = math.sqrt(sum((z - e) ** 2 if e is not None else z ** 2 for e in errors)) / z
    return math.log(z), sd


def estimate_depth(kp: np.ndarray, cam: Camera, use_floor: bool = True) -> Depth | None:
    """A person's depth from their (18, 3) keypoints in pixels of ``cam``'s frames; None
    without a usable cue or when it is too uncertain (:data:`MAX_LOG_SD`). ``use_floor``:
    the ankles count as on the floor (not for a person lying or held up)."""
    cues = size_cues(kp, cam)
    stature = priors.STATURE_SD_M / priors.STATURE_M
    floor = floor_cue(kp, cam) if use_floor else None
    if not cues and floor is None:
        return None
    # the nearest a cue could be, allowing for its noise (the floor's error is its own)
    bounds = [y + math.hypot(sd, stature) for y, sd in cues.values()]
    if floor is not None:
        bounds.append(floor[0] + floor[1])
    ref = min(bounds)
    kept = {n: c for n, c in cues.items() if c[0] - KEEP_SD * math.hypot(c[1], stature) <= ref}
    ys, ws, names = [], [], []
    if kept:
        w = np.array([1 / sd ** 2 for _, sd in kept.values()])
        y = float(np.dot(w, [y for y, _ in kept.values()]) / w.sum())
        # the cues share the stature: its variance is added once, after the mean
        ys.append(y)
        ws.append(1 / (1 / w.sum() + stature ** 2))
        names += list(kept)
    if floor is not None:
        ys.append(floor[0])
        ws.append(1 / floor[1] ** 2)
        names.append("floor")
    y = float(np.dot(ws, ys) / np.sum(ws))
    sd = float(1 / math.sqrt(np.sum(ws)))
    if sd > MAX_LOG_SD:
        return None
    return Depth(math.exp(y), sd, tuple(names))


def anchor_pixel(kp: np.ndarray) -> np.ndarray | None:
    """The pixel a person's position is given at: the middle of the found shoulders and hips
    (the torso's centre), else of the head's points; None without them."""
    for group in ((priors.R_SHOULDER, priors.L_SHOULDER, priors.R_HIP, priors.L_HIP),
                  (priors.NECK,), priors.HEAD_POINTS):
        p = any_point(kp, *group)
        if p is not None:
            return p
    return None


def locate(kp: np.ndarray, cam: Camera, use_floor: bool = True) -> tuple[np.ndarray, float] | None:
    """One frame's position of a person: ((x, y, z) metres in the optical frame, sd of the
    distance in metres), or None. The torso's centre, at the estimated depth."""
    depth = estimate_depth(kp, cam, use_floor)
    anchor = anchor_pixel(kp)
    if depth is None or anchor is None:
        return None
    u, v = cam.undistort(anchor[None])[0]
    p = cam.ray(u, v) * depth.z
    return p, float(np.linalg.norm(p)) * depth.log_sd


def _normalised(kp: np.ndarray, cam: Camera) -> np.ndarray:
    """(18, 3) pixel keypoints → the same with x, y in normalised, undistorted coordinates."""
    out = kp.astype(np.float64).copy()
    found = out[:, 2] > 0
    if found.any():
        uv = cam.undistort(out[found, :2])
        out[found, 0] = (uv[:, 0] - cam.cx) / cam.fx
        out[found, 1] = (uv[:, 1] - cam.cy) / cam.fy
    return out


_EYE3, _EYE6 = np.eye(3), np.eye(6)
_POS, _VEL = np.arange(3), np.arange(3, 6)
# the process noise's three blocks (position, position-velocity, velocity), scaled per step
# (np.kron per frame cost more than the filter's arithmetic)
_Q_PP, _Q_PV, _Q_VV = (np.kron(np.array(m, float), _EYE3) for m in ([[1, 0], [0, 0]], [[0, 1], [1, 0]], [[0, 0], [0, 1]]))


class PositionFilter:
    """A constant-velocity Kalman filter of one person's 3D position: smoothed position,
    velocity (m/s) and the distance's sd. ``accel_sd``: how fast a walking person's velocity
    changes (m/s²). The stature's part of the error is common to all frames of a person:
    the measurements are filtered without it and it is added back to the reported sd."""

    def __init__(self, accel_sd: float = 2.0) -> None:
        self.accel_sd = float(accel_sd)
        self.x: np.ndarray | None = None   # (6,) position, velocity
        self.P: np.ndarray | None = None
        self.t = 0.0
        self.stature_part = 0.0

    def update(self, t: float, measured: np.ndarray, distance_sd: float) -> None:
        dist = float(np.linalg.norm(measured))
        stature = priors.STATURE_SD_M / priors.STATURE_M
        rel = max(distance_sd / max(dist, 1e-6), 1e-3)
        own = math.sqrt(max(rel ** 2 - stature ** 2, (0.02) ** 2))
        # the error is along the line of sight (the depth); across it a few pixels' worth
        los = measured / max(dist, 1e-6)
        along, across = (own * dist) ** 2, (0.01 * dist) ** 2
        R = across * np.eye(3) + (along - across) * np.outer(los, los)
        self.stature_part = stature * dist
        if self.x is None:
            self.x = np.concatenate([measured, np.zeros(3)])
            self.P = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), np.eye(3) * 1.0]])
            self.t = t
            return
        dt = max(0.0, t - self.t)
        self.t = t
        F = _EYE6.copy()
        F[_POS, _VEL] = dt
        q = self.accel_sd ** 2
        Q = (dt ** 4 / 4 * q) * _Q_PP + (dt ** 3 / 2 * q) * _Q_PV + (dt ** 2 * q) * _Q_VV
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        # H = [I 0]: its products are the top-left block and the left columns
        S = self.P[:3, :3] + R
        K = np.linalg.solve(S, self.P[:3, :]).T      # P Hᵀ S⁻¹ (S and P symmetric)
        self.x = self.x + K @ (measured - self.x[:3])
        self.P = self.P - K @ self.P[:3, :]

    @property
    def position(self) -> np.ndarray | None:
        return None if self.x is None else self.x[:3]

    @property
    def velocity(self) -> np.ndarray | None:
        return None if self.x is None else self.x[3:]

    @property
    def distance_sd(self) -> float | None:
        if self.x is None:
            return None
        los = self.x[:3] / max(float(np.linalg.norm(self.x[:3])), 1e-6)
        return float(math.sqrt(max(los @ self.P[:3, :3] @ los, 0.0) + self.stature_part ** 2))
