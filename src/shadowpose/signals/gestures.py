"""Gestures from keypoint tracks: a hand raised (left, right, both), waving, arms crossed, pointing.

Rules in body units (:mod:`.body`: the torso's length), so that they hold at any distance;
"left" and "right" are the person's own (COCO's), as in REP-155's ``hri_msgs/Gesture``.
Each gesture is :class:`~.hysteresis.Debounced`: it turns on after its condition held
``ON_S`` and off after it failed ``OFF_S`` (the latency it adds), and the rules use two
thresholds (on, off) so that noise at a border does not flicker it.

- **hand raised**: the wrist above the shoulder by :data:`RAISED_ON` (off under
  :data:`RAISED_OFF`); both raised is ``both_hands_raised`` alone;
- **waving**: a hand held above its elbow whose wrist swings sideways (relative to the
  elbow, averaged over :data:`WAVE_SMOOTH_S`) with at least :data:`WAVE_REVERSALS` reversals
  of at least :data:`WAVE_SWING` body units in the last :data:`WAVE_WINDOW_S`;
- **arms crossed**: each wrist past the body's middle toward the other side (along the
  shoulders' axis) by :data:`CROSS_ON`, between the shoulders' and the hips' height;
- **pointing**: one arm (the other seen hanging down, under :data:`OTHER_ARM_DOWN_DEG`: both
  up is a stretch or a lateral raise) held straight (elbow angle above :data:`STRAIGHT_ON_DEG`) and raised
  :data:`POINT_ELEVATION_DEG` from the body's down direction, the hand not above the head;
  its ray runs from the shoulder through the wrist (2D), and in 3D from the shoulder's
  position with the arm's length prior (:func:`pointing_ray_3d`).

All gestures are off while the person is lying (the image's up is not theirs).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from . import body, priors
from .hysteresis import Debounced, schmitt

RAISED_ON, RAISED_OFF = 0.30, 0.15
#: waving: reversals of the wrist's sideways swing (relative to the elbow; each at least WAVE_SWING
#: torso lengths from the last extreme) within the window, on the swing averaged over WAVE_SMOOTH_S
#: — a still raised hand through 2 layers of film made 2 reversals of 0.2 in most clips
#: (benchmarks/signals/events_synthetic.py), a wave at 1-3 Hz makes 3 within 1.5 s
WAVE_WINDOW_S, WAVE_REVERSALS, WAVE_SWING, WAVE_SMOOTH_S = 1.5, 3, 0.25, 0.1
CROSS_ON, CROSS_OFF = 0.10, 0.0
STRAIGHT_ON_DEG, STRAIGHT_OFF_DEG = 150.0, 135.0
POINT_ELEVATION_DEG = (60.0, 45.0)      # on, off: the arm's angle from the body's down direction
POINT_MAX_ELEVATION_DEG = 135.0
#: the other arm hangs below this (degrees from down), seen within OTHER_ARM_MEMORY_S: a lateral
#: raise lifts both arms together, one a moment ahead of the other, and through the film the other
#: arm is often lost for a frame (both read as pointing on the shared fitness clip)
OTHER_ARM_DOWN_DEG, OTHER_ARM_MEMORY_S = 30.0, 1.0
ON_S, OFF_S = 0.2, 0.3
POINT_ON_S = 0.5
WAVE_ON_S, WAVE_OFF_S = 0.0, 0.5        # the oscillation itself is the wait
#: the names, as REP-155's hri_msgs/Gesture (and the codes of those it has)
GESTURES = ("left_hand_raised", "right_hand_raised", "both_hands_raised", "waving", "arms_crossed", "pointing")
GESTURE_CODES = {"arms_crossed": 2, "left_hand_raised": 3, "right_hand_raised": 4, "both_hands_raised": 5,
                 "waving": 6, "pointing": 0}
SIDES = {"right": (priors.R_SHOULDER, priors.R_ELBOW, priors.R_WRIST),
         "left": (priors.L_SHOULDER, priors.L_ELBOW, priors.L_WRIST)}


def elbow_angle(kp: np.ndarray, side: str) -> float | None:
    """The angle at the elbow (degrees; 180 = straight), None without the three joints."""
    s, e, w = (body.point(kp, i) for i in SIDES[side])
    if s is None or e is None or w is None:
        return None
    a, b = s - e, w - e
    na, nb = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
    if na < 1 or nb < 1:
        return None
    return math.degrees(math.acos(max(-1.0, min(1.0, (a[0] * b[0] + a[1] * b[1]) / (na * nb)))))


def arm_elevation(kp: np.ndarray, side: str) -> float | None:
    """The shoulder→wrist direction's angle from the body's down direction (neck → hips,
    else the image's down), degrees 0..180; None without shoulder and wrist."""
    s, _, w = (body.point(kp, i) for i in SIDES[side])
    if s is None or w is None:
        return None
    top = body.any_point(kp, priors.NECK)
    hips = body.any_point(kp, priors.R_HIP, priors.L_HIP)
    down = (hips - top) if top is not None and hips is not None else np.array([0.0, 1.0])
    arm = w - s
    na, nd = math.hypot(arm[0], arm[1]), math.hypot(down[0], down[1])
    if na < 1 or nd < 1:
        return None
    c = (arm[0] * down[0] + arm[1] * down[1]) / (na * nd)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def pointing_ray_3d(shoulder_px, wrist_px, cam, shoulder_xyz: np.ndarray, toward_camera: bool,
                    arm_m: float = priors.ARM_M) -> tuple[np.ndarray, np.ndarray]:
    """The pointing ray in the optical frame: (origin = the shoulder's position, unit
    direction to the wrist). The wrist lies on the ray through its pixel at ``arm_m`` from
    the shoulder: of the two such points, the nearer to the camera when the person faces it
    (``toward_camera``), else the farther; when the arm looks longer than the prior, the
    point of the ray nearest the shoulder."""
    u, v = cam.undistort(np.asarray([wrist_px], np.float64))[0]
    r = cam.ray(u, v)
    r = r / np.linalg.norm(r)
    # |t r - S|^2 = L^2  →  t^2 - 2 t (r·S) + |S|^2 - L^2 = 0
    b = float(r @ shoulder_xyz)
    disc = b * b - float(shoulder_xyz @ shoulder_xyz) + arm_m ** 2
    t = b if disc <= 0 else (b - math.sqrt(disc) if toward_camera else b + math.sqrt(disc))
    wrist = r * max(t, 1e-3)
    d = wrist - shoulder_xyz
    return shoulder_xyz, d / max(float(np.linalg.norm(d)), 1e-9)


class Gestures:
    """One person's gestures over time: :meth:`update` → the active gesture names and the
    onsets of this frame; :attr:`pointing` the pointing side or None."""

    def __init__(self) -> None:
        self._raised_raw = {"left": False, "right": False}
        self._raised = {s: Debounced(ON_S, OFF_S) for s in SIDES}
        self._crossed_raw = False
        self._crossed = Debounced(0.5, OFF_S)
        self._wave = Debounced(WAVE_ON_S, WAVE_OFF_S)
        self._swing: dict[str, deque] = {s: deque() for s in SIDES}
        self._straight = {"left": False, "right": False}
        self._elevated = {"left": False, "right": False}
        # held half a second: an arm passing through on its way up or down is not a point
        self._point = {s: Debounced(POINT_ON_S, OFF_S) for s in SIDES}
        self.confidence: dict[str, float] = {}
        self.pointing: str | None = None
        self._last_elevation = {s: (-math.inf, None) for s in SIDES}   # when each arm's elevation was last seen
        self.active: list[str] = []

    def update(self, t: float, kp: np.ndarray, unit: float | None, lying: bool) -> tuple[list[str], list[str]]:
        before = set(self.active)
        usable = unit is not None and not lying
        raised = {}
        for side, (s, e, w) in SIDES.items():
            height = None
            if usable and kp.item(s, 2) > 0 and kp.item(w, 2) > 0:
                height = (kp.item(s, 1) - kp.item(w, 1)) / unit      # up is positive
            elif usable and kp.item(w, 2) <= 0:
                height = -1.0                                    # a lost wrist counts as down
            self._raised_raw[side] = schmitt(height, self._raised_raw[side], RAISED_ON, RAISED_OFF) if usable else False
            raised[side] = self._raised[side].update(t, self._raised_raw[side])
        both = raised["left"] and raised["right"]   # (each side has waited its dwell already)
        waving = self._wave.update(t, usable and any(self._waving(t, kp, unit, side) for side in SIDES))
        crossed = self._crossed.update(t, usable and self._arms_crossed(kp, unit))
        self.pointing = None
        pointing, elevations = [], {}
        for side in SIDES:
            ang, elev = (elbow_angle(kp, side), arm_elevation(kp, side)) if usable else (None, None)
            if elev is not None:
                self._last_elevation[side] = (t, elev)
            seen_t, seen = self._last_elevation[side]
            elevations[side] = seen if t - seen_t <= OTHER_ARM_MEMORY_S else None
            # a frame that lost a joint keeps the arm's state (one keypoint in ten is lost through
            # the film: a point must survive that); an arm above the head is not pointing
            if not usable:
                self._straight[side] = self._elevated[side] = False
            else:
                self._straight[side] = schmitt(ang, self._straight[side], STRAIGHT_ON_DEG, STRAIGHT_OFF_DEG)
                self._elevated[side] = schmitt(elev, self._elevated[side], *POINT_ELEVATION_DEG) \
                    and (elev is None or elev < POINT_MAX_ELEVATION_DEG)
            now = self._straight[side] and self._elevated[side] and not raised[side]
            # on after its dwell, off at once: an arm lowered from a stretch must not linger as a point
            if self._point[side].update(t, now) and now:
                pointing.append(side)
        if len(pointing) == 1:   # both arms out straight is a stretch (a T-pose), not a point
            other = elevations["left" if pointing[0] == "right" else "right"]
            if other is not None and other < OTHER_ARM_DOWN_DEG:   # the other arm seen, and down
                self.pointing = pointing[0]
        active = []
        if both:
            active.append("both_hands_raised")
        else:
            active += [f"{side}_hand_raised" for side in ("left", "right") if raised[side]]
        if waving:
            active.append("waving")
        if crossed:
            active.append("arms_crossed")
        if self.pointing and not waving:
            active.append("pointing")
        self.active = active
        self.confidence = {name: self._confidence(kp, name) for name in active}
        return active, [g for g in active if g not in before]

    def _waving(self, t: float, kp: np.ndarray, unit: float, side: str) -> bool:
        _, e, w = SIDES[side]
        track = self._swing[side]
        if kp.item(e, 2) > 0 and kp.item(w, 2) > 0:
            if kp.item(w, 1) < kp.item(e, 1):
                track.append((t, (kp.item(w, 0) - kp.item(e, 0)) / unit))
            else:
                track.clear()   # the hand came down: a new wave starts from scratch
        # (a frame that lost the wrist or the elbow leaves the swing as it was: the film loses one
        # keypoint in ten, and a wave must survive that)
        while track and track[0][0] < t - WAVE_WINDOW_S:
            track.popleft()
        if len(track) < 4:
            return False
        # reversals of the swing, each at least WAVE_SWING from the last extreme (a noise-proof zigzag)
        # a causal average over the last WAVE_SMOOTH_S: the film's frame-to-frame jitter is faster than a wave
        times = [s for s, _ in track]
        raw = [x for _, x in track]
        xs, lo_k = [], 0
        for k, s in enumerate(times):
            while times[lo_k] < s - WAVE_SMOOTH_S:
                lo_k += 1
            xs.append(sum(raw[lo_k:k + 1]) / (k + 1 - lo_k))
        reversals, direction, lo, hi = 0, 0, xs[0], xs[0]
        for x in xs[1:]:
            lo, hi = min(lo, x), max(hi, x)
            if direction <= 0 and x >= lo + WAVE_SWING:     # rising from a low
                reversals += direction < 0
                direction, hi = 1, x
            elif direction >= 0 and x <= hi - WAVE_SWING:   # falling from a high
                reversals += direction > 0
                direction, lo = -1, x
        return reversals >= WAVE_REVERSALS

    def _arms_crossed(self, kp: np.ndarray, unit: float) -> bool:
        r_s, l_s = body.point(kp, priors.R_SHOULDER), body.point(kp, priors.L_SHOULDER)
        r_w, l_w = body.point(kp, priors.R_WRIST), body.point(kp, priors.L_WRIST)
        if r_s is None or l_s is None or r_w is None or l_w is None:
            return self._crossed_raw   # a lost joint keeps the state (as for pointing)
        axis = l_s - r_s
        width2 = float(axis @ axis)
        if width2 < 1:
            return self._crossed_raw
        mid = (l_s + r_s) / 2
        # along the shoulders' axis, in half-widths: the right wrist toward the left (+), the left toward the right (−)
        a_r = float((r_w - mid) @ axis) / width2 * 2
        a_l = float((l_w - mid) @ axis) / width2 * 2
        low = max(r_s[1], l_s[1]) - 0.1 * unit
        level = all(low < w[1] < low + 1.2 * unit for w in (r_w, l_w))
        past = min(a_r, -a_l)
        self._crossed_raw = bool(schmitt(past if level else None, self._crossed_raw, CROSS_ON, CROSS_OFF)) and level
        return self._crossed_raw

    @staticmethod
    def _confidence(kp: np.ndarray, name: str) -> float:
        if name.startswith(("left", "right")):
            return body.confidence(kp, *SIDES[name.split("_")[0]])
        return body.confidence(kp, *SIDES["left"], *SIDES["right"])
