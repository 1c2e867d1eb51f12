"""Engagement without a face: Webb & Lemaignan's visual social engagement, the head's yaw
from keypoints in place of the face's gaze.

Webb, Lemaignan, "Measuring Visual Social Engagement from Proxemics and Gaze", RO-MAN 2022,
as ROS4HRI's ``hri_engagement`` computes it (A the person, B the robot's camera):

- gaze_AB = max(0, 1 - tan θ_AB / tan(fov)): θ_AB the angle between the person's gaze and
  the direction to the camera — here |yaw| of :mod:`.heading` (pitch is not estimated);
- gaze_BA, the same for the camera's optical axis and the direction to the person;
- a distance factor log(max_d + 1 - d) / log(max_d + 1), 1 at the camera and 0 at
  ``max_d`` (4 m); beyond it the sample is −1;
- S_AB = min(1, gaze_AB · gaze_BA · factor); each sample is +1 above the threshold (0.5), else −1;
- the mean of the samples over the observation window drives the state machine of
  ``hri_msgs/EngagementLevel`` with hri_engagement's thresholds (:data:`TRANSITIONS`);
  the first state comes once the window is half full.

How this differs from hri_engagement: the gaze is the head's yaw from nose, eyes and ears
(or the shoulders' |yaw|); without the camera's intrinsics gaze_BA and the distance factor
are 1 (only the person's gaze counts; the run says so once at its start); the window is
:data:`WINDOW_S` (hri_engagement: 10 s at 10 Hz), so that a state follows a turn of the head
in about a second; with no usable heading for :data:`UNKNOWN_AFTER_S` the state is UNKNOWN.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

FIELD_OF_VIEW_DEG = 60.0
MAX_DISTANCE_M = 4.0
THRESHOLD = 0.5
WINDOW_S = 2.0
UNKNOWN_AFTER_S = 2.0
#: hri_msgs/EngagementLevel's levels (their message codes: UNKNOWN 0 … DISENGAGING 4)
LEVELS = ("unknown", "disengaged", "engaging", "engaged", "disengaging")
#: from a state: [(mean below (<) or above (>) a value, the next state)], in hri_engagement's order
TRANSITIONS = {
    "disengaged": [(">", -0.4, "engaging")],
    "engaging": [("<", -0.6, "disengaged"), (">", 0.5, "engaged")],
    "engaged": [("<", 0.4, "disengaging")],
    "disengaging": [(">", 0.6, "engaged"), ("<", -0.5, "disengaged")],
}


def gaze_factor(angle_deg: float, fov_deg: float = FIELD_OF_VIEW_DEG) -> float:
    """max(0, 1 - tan θ / tan(fov)) for an angle θ (degrees) off the axis; 0 at 90° or more."""
    a = abs(angle_deg)
    if a >= 90:
        return 0.0
    return max(0.0, 1 - math.tan(math.radians(a)) / math.tan(math.radians(fov_deg)))


def distance_factor(distance: float, max_distance: float = MAX_DISTANCE_M) -> float:
    """1 at the camera, 0 at ``max_distance`` (m), logarithmic between."""
    if distance >= max_distance:
        return 0.0
    return math.log(max_distance + 1 - distance) / math.log(max_distance + 1)


def visual_engagement(abs_yaw: float, position: np.ndarray | None = None) -> float:
    """S_AB for a person whose head is turned ``abs_yaw`` degrees from the camera, at
    ``position`` (metres, optical frame) when known."""
    m = gaze_factor(abs_yaw)
    if position is not None:
        x, y, z = (float(v) for v in position)
        off_axis = math.degrees(math.atan2(math.hypot(x, y), z)) if z > 0 else 90.0
        m *= gaze_factor(off_axis) * distance_factor(math.sqrt(x * x + y * y + z * z))
    return min(1.0, m)


class Engagement:
    """One person's engagement state over time (:attr:`level`, one of :data:`LEVELS`)."""

    def __init__(self, window_s: float = WINDOW_S, threshold: float = THRESHOLD) -> None:
        self.window_s, self.threshold = float(window_s), float(threshold)
        self.samples: deque[tuple[float, int]] = deque()
        self.level = "unknown"
        self._last_sample = -math.inf
        self._first_t: float | None = None
        self.onset = False   # True on the update the person became engaged

    def update(self, t: float, abs_yaw: float | None, position: np.ndarray | None) -> str:
        """One frame: the person's |yaw| (None: unknown) and position (None: unknown)."""
        self.onset = False
        if self._first_t is None:
            self._first_t = t
        if abs_yaw is not None:
            far = position is not None and float(np.linalg.norm(position)) > MAX_DISTANCE_M
            s = -1 if far or visual_engagement(abs_yaw, position) <= self.threshold else 1
            self.samples.append((t, s))
            self._last_sample = t
        while self.samples and self.samples[0][0] <= t - self.window_s:
            self.samples.popleft()
        if t - self._last_sample >= UNKNOWN_AFTER_S and t - self._first_t >= UNKNOWN_AFTER_S:
            self.level = "unknown"
            self.samples.clear()
            return self.level
        covered = (self.samples[-1][0] - self.samples[0][0]) if self.samples else 0.0
        if not self.samples or covered < 0.5 * self.window_s - 1e-9:
            return self.level   # half a window first, as hri_engagement's min_samples
        mean = sum(s for _, s in self.samples) / len(self.samples)
        if self.level == "unknown":
            nxt = "disengaged"
        else:
            nxt = self.level
            for op, value, state in TRANSITIONS[self.level]:
                if (mean < value) if op == "<" else (mean > value):
                    nxt = state
                    break
        self.onset = nxt == "engaged" and self.level != "engaged"
        self.level = nxt
        return self.level
