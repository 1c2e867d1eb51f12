"""Synthetic people with exact truth, for the signals' tests and benchmarks: a kinematic
skeleton of a given stature and proportions, posed, placed and turned in a room, seen by a
:class:`~.camera.Camera` as COCO-18 keypoints in pixels.

World frame: origin at the camera, X to the image's right, Y up, Z ahead along the floor.
A person stands at (x, z) on the floor ``camera.height_m`` below the camera (1.2 m when
unknown), facing ``body_yaw`` degrees from the camera (0: toward it; positive: turned so
that the nose moves to the image's right), the head a further ``head_yaw`` degrees.

>>> from shadowpose.signals.camera import Camera
>>> cam = Camera.from_fov(70.0, height_m=1.2).for_size(640, 480)
>>> kp = Body(stature=1.7).keypoints(cam, x=0.0, z=3.0)
>>> kp.shape, bool((kp[:, 2] > 0).all())
((18, 3), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import priors
from .camera import Camera

HIP_WIDTH, HEAD_ABOVE_NECK, SEAT_HEIGHT_M = 0.11, 0.10, 0.45
ARM_POSES = ("down", "raised", "wave_left", "wave_right", "crossed", "point")


@dataclass
class Body:
    """A skeleton: stature (m) and each segment's share of it (the priors', or perturbed)."""

    stature: float = priors.STATURE_M
    shares: dict[str, float] = field(default_factory=lambda: {n: s for n, (_, _, s) in priors.SEGMENTS.items()})

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "Body":
        """A random adult: stature and proportions from the priors' spread."""
        stature = float(rng.normal(priors.STATURE_M, priors.STATURE_SD_M))
        shares = {n: s * float(rng.normal(1, priors.PROPORTION_SD)) for n, (_, _, s) in priors.SEGMENTS.items()}
        return cls(stature, shares)

    def length(self, name: str) -> float:
        return self.shares[name] * self.stature

    def joints(self, posture: str = "standing", arms: str = "down", phase: float = 0.0,
               point_elevation_deg: float = 90.0, point_azimuth_deg: float = 0.0) -> np.ndarray:
        """(18, 3) joints in the body's frame: x the person's left, y up, z forward (where they
        face), metres from the floor under the hips. ``phase`` (radians) drives waving;
        pointing: the arm's elevation from down and its azimuth from forward (toward the left)."""
        L = self.length
        j = np.zeros((18, 3))
        shank, thigh = L("right_shank") + priors.ANKLE_HEIGHT_M, L("right_thigh")
        if posture == "sitting":
            hip_y = SEAT_HEIGHT_M
        else:
            hip_y = shank + thigh
        hips = {priors.R_HIP: -HIP_WIDTH / 2 * self.stature, priors.L_HIP: HIP_WIDTH / 2 * self.stature}
        for hip, knee, ankle in ((priors.R_HIP, priors.R_KNEE, priors.R_ANKLE), (priors.L_HIP, priors.L_KNEE, priors.L_ANKLE)):
            x = hips[hip]
            j[hip] = (x, hip_y, 0)
            if posture == "sitting":
                j[knee] = (x, hip_y, thigh)
                j[ankle] = (x, priors.ANKLE_HEIGHT_M, thigh)
            else:
                j[knee] = (x, hip_y - thigh, 0)
                j[ankle] = (x, priors.ANKLE_HEIGHT_M, 0)
        sh_y = hip_y + L("torso")
        half = L("shoulders") / 2
        j[priors.R_SHOULDER], j[priors.L_SHOULDER] = (-half, sh_y, 0), (half, sh_y, 0)
        j[priors.NECK] = (0, sh_y, 0)
        for side, (s, e, w) in (("right", (priors.R_SHOULDER, priors.R_ELBOW, priors.R_WRIST)),
                                ("left", (priors.L_SHOULDER, priors.L_ELBOW, priors.L_WRIST))):
            out = -1.0 if side == "right" else 1.0     # toward the person's own side
            up, fo = L(f"{side}_upper_arm"), L(f"{side}_forearm")
            base = j[s]
            if arms == "raised" or (arms == f"wave_{side}"):
                elbow = base + (out * 0.15 * up, 0.95 * up, 0.05)
                swing = math.sin(phase) * 0.5 if arms == f"wave_{side}" else 0.0
                wrist = elbow + (out * fo * math.sin(swing), fo * math.cos(swing), 0.0)
            elif arms == "crossed":
                elbow = base + (-0.2 * out * up, -0.75 * up, 0.5 * up)    # in front, a little inward
                wrist = elbow + (-out * 0.95 * fo, 0.2 * fo, 0.1 * fo)   # across to the other side
            elif arms == "point" and side == "right":
                el, az = math.radians(point_elevation_deg), math.radians(point_azimuth_deg)
                d = np.array([-math.sin(el) * math.sin(az), -math.cos(el), math.sin(el) * math.cos(az)])
                elbow, wrist = base + up * d, base + (up + fo) * d
            else:
                elbow = base + (0.05 * out * up, -up, 0.02)
                wrist = elbow + (0.03 * out * fo, -fo, 0.08 * fo)
            j[e], j[w] = elbow, wrist
        return j

    def head(self, neck: np.ndarray, head_yaw_deg: float) -> np.ndarray:
        """(5, 3) nose, eyes, ears (:data:`~.priors.HEAD_POINTS`) in the body's frame, the head
        turned ``head_yaw_deg`` (positive: toward the person's left)."""
        centre = neck + (0, HEAD_ABOVE_NECK * self.stature / 1.7 + 0.06, 0)
        a = math.radians(head_yaw_deg)
        out = []
        for x, z in priors.HEAD_TEMPLATE_M:
            # template: x to the image's right = the person's left; z away = the person's back
            lx, fz = x, -z
            out.append(centre + (lx * math.cos(a) + fz * math.sin(a), 0.0, -lx * math.sin(a) + fz * math.cos(a)))
        return np.array(out)

    def keypoints(self, cam: Camera, x: float, z: float, body_yaw: float = 0.0, head_yaw: float = 0.0,
                  posture: str = "standing", arms: str = "down", phase: float = 0.0,
                  point_elevation_deg: float = 90.0, point_azimuth_deg: float = 0.0,
                  world: bool = False, hidden_nz: tuple[float, float] = (0.35, 0.35)) -> np.ndarray:
        """The person at (x, z) on the floor, seen by ``cam``: (18, 3) pixels and confidence 1
        (0 for a joint behind the camera or outside the image, and for a face point or an ear
        whose surface faces away from the camera more than ``hidden_nz`` (face, ears): the z of
        its outward normal). ``world``: the (18, 3) joints in the optical frame instead."""
        j = self.joints("standing" if posture == "lying" else posture, arms, phase,
                        point_elevation_deg, point_azimuth_deg)
        head = self.head(j[priors.NECK], head_yaw)
        j[list(priors.HEAD_POINTS)] = head
        if posture == "lying":   # the body laid along its own x axis (to its left), on the floor
            j = np.stack([j[:, 1], np.full(len(j), 0.12) + 0.1 * j[:, 0], j[:, 2]], axis=1)
            j[:, 0] -= j[:, 0].mean()
        yaw = math.radians(body_yaw)
        # the body frame → world: forward f = toward the camera turned by the yaw, left l
        to_cam = -np.array([x, z]) / max(math.hypot(x, z), 1e-9)
        c, s = math.cos(yaw), math.sin(yaw)
        f = np.array([to_cam[0] * c - to_cam[1] * s, to_cam[0] * s + to_cam[1] * c])   # (X, Z)
        left = np.array([-f[1], f[0]])
        world_pts = np.stack([x + j[:, 0] * left[0] + j[:, 2] * f[0],
                              j[:, 1] - (cam.height_m if cam.height_m is not None else 1.2),
                              z + j[:, 0] * left[1] + j[:, 2] * f[1]], axis=1)
        t = math.radians(cam.tilt_deg)
        opt = np.stack([world_pts[:, 0],
                        -math.cos(t) * world_pts[:, 1] - math.sin(t) * world_pts[:, 2],
                        -math.sin(t) * world_pts[:, 1] + math.cos(t) * world_pts[:, 2]], axis=1)
        if world:
            return opt
        out = np.zeros((18, 3), np.float32)
        front = opt[:, 2] > 0.05
        uv = cam.project(opt[front])
        out[front, :2] = uv
        out[front, 2] = 1.0
        inside = (out[:, 0] >= 0) & (out[:, 0] < cam.width) & (out[:, 1] >= 0) & (out[:, 1] < cam.height)
        out[~inside] = 0
        # what the camera cannot see of the head: ears and the face turned away
        total = math.radians(body_yaw + head_yaw)
        for k, (nx, nz) in zip(priors.HEAD_POINTS, priors.HEAD_NORMALS):
            limit = hidden_nz[1] if k in (priors.R_EAR, priors.L_EAR) else hidden_nz[0]
            if nx * math.sin(total) + nz * math.cos(total) > limit:
                out[k] = 0
        return out


def line_of_sight_yaw(x: float, z: float, body_yaw: float, head_yaw: float) -> float:
    """The true yaw of the head relative to the line of sight (degrees, -180..180): by
    construction the body's yaw is already relative to it."""
    return (body_yaw + head_yaw + 180.0) % 360.0 - 180.0
