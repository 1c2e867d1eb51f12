"""Standing, sitting, lying; a fall (a fast drop to lying) and a long lie.

Rules, in body units (:mod:`.body`), each with hysteresis:

- **lying**: the torso more than :data:`LYING_ON_DEG` from the image's vertical (back under
  :data:`LYING_OFF_DEG`), or the found keypoints spread much wider than tall (a body lying
  along the line of sight has a short, upright-looking torso; its feet and head still
  spread sideways less, so that case is not caught — docs/SIGNALS.md);
- **sitting / standing** (not lying): the thighs' vertical extent below :data:`SITTING_BELOW`
  → sitting, above :data:`STANDING_ABOVE` → standing, between: unchanged. A thigh turned
  toward the camera looks short too: a standing person seen from well above (a tilted
  ceiling camera) reads as standing still, since the thigh runs down the image;
- **fall**: lying begins while, within the :data:`FALL_WINDOW_S` before (and the dwell), the
  neck was at least :data:`FALL_DROP` body units higher in a frame that was not lying — fast;
  lying down, however quickly one does it on purpose, drops it more slowly;
- **long lie**: lying without a break for ``long_lie_s`` seconds (default 30).

Each state needs :data:`DWELL_S` of agreeing frames to change (the latency it adds); sitting
down :data:`SIT_DWELL_S`.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from . import body, priors
from .hysteresis import Debounced, schmitt

LYING_ON_DEG, LYING_OFF_DEG = 60.0, 45.0
WIDE_ON, WIDE_OFF = 1.6, 1.1            # width / height of the found keypoints
#: the thighs' vertical extent (torso lengths) below which a person sits, above which they stand.
#: 0.45 with a 0.3 s dwell read a walker through 3 layers as sitting 4 times in 4 minutes of the
#: shared videos; 0.35 and 0.6 s once, the synthetic sitting down still found every time, 0.4 s
#: later (docs/benchmarks/signals.md, "Sitting through the film")
SITTING_BELOW, STANDING_ABOVE = 0.35, 0.6
#: a fall: the neck this many torso lengths lower than within the window before lying began. A
#: fall from standing drops it about 2.7 torso lengths in under a second; lying down from sitting
#: about 0.7 per second (benchmarks/signals/events_synthetic.py: 0.8 in 1.5 s called that a fall)
FALL_WINDOW_S, FALL_DROP = 1.0, 1.2
DWELL_S = 0.3
#: sitting down needs this long (standing up again :data:`DWELL_S`)
SIT_DWELL_S = 0.6
LONG_LIE_S = 30.0
LONG_LIE_RANGE = (1.0, 3600.0)
POSTURES = ("standing", "sitting", "lying", "unknown")
#: hri_msgs/BodyPosture's codes
POSTURE_CODES = {"unknown": 0, "standing": 1, "sitting": 2, "lying": 4}
#: a posture not measured for this long (s) becomes unknown
FORGET_S = 1.0


class Posture:
    """One person's posture over time; :meth:`update` returns the events of this frame
    ("fall", "long_lie")."""

    def __init__(self, long_lie_s: float = LONG_LIE_S) -> None:
        self.long_lie_s = float(long_lie_s)
        self.state = "unknown"
        self.lying_since: float | None = None
        self.confidence = 0.0
        self._lying_raw = False
        self._lying = Debounced(DWELL_S, DWELL_S)
        self._sitting_raw: bool | None = None
        self._sit = Debounced(SIT_DWELL_S, DWELL_S)
        self._last_measured = -np.inf
        self._necks: deque[tuple[float, float, float, bool]] = deque()   # t, neck y, unit, lying
        self._long_lie_said = False
        self.fallen = False

    def update(self, t: float, kp: np.ndarray, unit: float | None) -> list[str]:
        events: list[str] = []
        angle = body.torso_angle(kp)
        ext = body.extent(kp)
        wide = None if ext is None or ext[1] <= 0 else ext[0] / max(ext[1], 1.0)
        if angle is not None or wide is not None:
            on = (angle is not None and schmitt(angle, self._lying_raw, LYING_ON_DEG, LYING_OFF_DEG)) or \
                 (wide is not None and schmitt(wide, self._lying_raw, WIDE_ON, WIDE_OFF))
            self._lying_raw = bool(on)
        drop = body.thigh_drop(kp, unit) if unit else None
        if drop is not None:
            self._sitting_raw = bool(schmitt(drop, bool(self._sitting_raw), SITTING_BELOW, STANDING_ABOVE))
        measured = angle is not None or drop is not None
        if measured:
            self._last_measured = t
        was_lying = self._lying.state
        lying = self._lying.update(t, self._lying_raw) if measured else was_lying
        sitting = self._sit.update(t, bool(self._sitting_raw)) if drop is not None else self._sit.state
        if not measured and t - self._last_measured > FORGET_S:
            self.state, self.lying_since = "unknown", None
            self._lying.reset()
            self._necks.clear()
            return events
        neck = body.any_point(kp, priors.NECK, priors.R_SHOULDER, priors.L_SHOULDER)
        if lying and not was_lying:
            self.lying_since = t
            self._long_lie_said = False
            if neck is not None and any(not ly and (neck[1] - y) / u >= FALL_DROP for _, y, u, ly in self._necks):
                events.append("fall")
                self.fallen = True
        if not lying:
            self.lying_since, self.fallen = None, False
        if neck is not None and unit:
            self._necks.append((t, float(neck[1]), unit, lying))
        while self._necks and self._necks[0][0] < t - FALL_WINDOW_S - DWELL_S:
            self._necks.popleft()
        if lying:
            self.state = "lying"
        elif drop is not None or self._sitting_raw is not None:
            self.state = "sitting" if sitting else "standing"
        else:
            self.state = "unknown"
        if lying and self.lying_since is not None and not self._long_lie_said \
                and t - self.lying_since >= self.long_lie_s:
            events.append("long_lie")
            self._long_lie_said = True
        self.confidence = body.confidence(kp, priors.NECK, priors.R_HIP, priors.L_HIP, priors.R_KNEE, priors.L_KNEE)
        return events

    @property
    def long_lie(self) -> bool:
        return self._long_lie_said and self.state == "lying"
