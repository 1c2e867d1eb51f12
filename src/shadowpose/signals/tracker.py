"""Every signal of every tracked person, frame after frame: the one entry point.

>>> import numpy as np
>>> from shadowpose.signals import SignalTracker
>>> signals = SignalTracker(camera_fov=70.0)
>>> kp = np.zeros((18, 3), np.float32)
>>> kp[[1, 2, 5, 8, 11]] = [[320, 150, 1], [290, 150, 1], [350, 150, 1], [300, 230, 1], [340, 230, 1]]
>>> people, events = signals.update(0.0, 640, 480, ids=[1], keypoints=[kp])
>>> people[0].zone, people[0].posture
('social', 'unknown')

:meth:`SignalTracker.update_result` takes a :class:`~shadowpose.stream.pipeline.FrameResult`
(anything with ``time``, ``width``, ``height``, ``ids`` and ``people``);
:func:`track_signals` a single person's keypoint track.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import body
from .camera import Camera, load_camera_info
from .engagement import WINDOW_S, Engagement
from .gestures import SIDES, Gestures, pointing_ray_3d
from .heading import estimate_heading
from .hysteresis import zone as zone_of
from .position import PositionFilter, locate
from .posture import LONG_LIE_RANGE, LONG_LIE_S, Posture

#: a person's body unit (pixels) follows its measurements this fast (the share of each new one)
UNIT_RATE = 0.3
#: a track not updated for this long (s) is forgotten
FORGET_S = 5.0


@dataclass
class PersonSignals:
    """What the signals say about one tracked person in one frame (see docs/SIGNALS.md).

    Metric fields (``position``, ``velocity``, ``distance``, ``distance_sd``) are None
    without the camera's intrinsics or when the body is too small or uncertain; ``zone``
    is then "unknown". ``yaw`` is None when the head's yaw (its sign) is unknown."""

    id: int
    position: tuple[float, float, float] | None = None
    velocity: tuple[float, float, float] | None = None
    distance: float | None = None
    distance_sd: float | None = None
    zone: str = "unknown"
    yaw: float | None = None
    yaw_sd: float | None = None
    engagement: str = "unknown"
    posture: str = "unknown"
    gestures: list[str] = field(default_factory=list)
    pointing: dict | None = None
    lying_s: float | None = None
    fallen: bool = False
    long_lie: bool = False
    confidence: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        """The person's signal fields of the JSON record (schema.json)."""
        r3 = (lambda v: None if v is None else [round(float(x), 3) for x in v])
        r = (lambda v, n=3: None if v is None else round(float(v), n))
        return {"position": r3(self.position), "velocity": r3(self.velocity), "distance": r(self.distance),
                "distance_sd": r(self.distance_sd), "zone": self.zone, "yaw": r(self.yaw, 1),
                "yaw_sd": r(self.yaw_sd, 1), "engagement": self.engagement, "posture": self.posture,
                "gestures": list(self.gestures), "pointing": self.pointing, "lying_s": r(self.lying_s, 2),
                "fallen": self.fallen, "long_lie": self.long_lie,
                "confidence": {k: round(float(v), 3) for k, v in self.confidence.items()}}


class _Track:
    def __init__(self, long_lie_s: float, window_s: float) -> None:
        self.position = PositionFilter()
        self.zone = "unknown"
        self.engagement = Engagement(window_s)
        self.posture = Posture(long_lie_s)
        self.gestures = Gestures()
        self.unit: float | None = None
        self.last_t = -math.inf


class SignalTracker:
    """The signals of tracked people over time.

    Args:
        camera: a :class:`~.camera.Camera` (sized to each frame), or None; or give
        camera_fov: the horizontal field of view (degrees), or
        camera_info: a calibration file (ROS camera_info or OpenCV YAML);
        camera_height, camera_tilt: the camera's height above the floor (m) and downward tilt
            (degrees), with a field of view or calibration;
        long_lie_s: seconds of lying before a long lie (default 30).
        engagement_window_s: the engagement's observation window.

    Bad values raise :class:`~shadowpose.errors.InputError` here, before any frame.
    """

    def __init__(self, camera: Camera | None = None, camera_fov: float | None = None,
                 camera_info: str | None = None, camera_height: float | None = None,
                 camera_tilt: float | None = None, long_lie_s: float = LONG_LIE_S,
                 engagement_window_s: float = WINDOW_S) -> None:
        if camera_fov is not None and camera_info is not None:
            raise InputError("--camera-fov and --camera-info: give one (the calibration holds the field of view)")
        if camera is None and camera_fov is not None:
            camera = Camera.from_fov(camera_fov, camera_height, camera_tilt or 0.0)
        elif camera is None and camera_info is not None:
            camera = load_camera_info(camera_info, camera_height, camera_tilt or 0.0)
        elif camera is None and (camera_height is not None or camera_tilt is not None):
            raise InputError("--camera-height and --camera-tilt need the camera's intrinsics: "
                             "--camera-fov DEG or --camera-info FILE")
        if not LONG_LIE_RANGE[0] <= float(long_lie_s) <= LONG_LIE_RANGE[1]:
            raise InputError(f"--long-lie-s {long_lie_s:g}: between {LONG_LIE_RANGE[0]:g} and {LONG_LIE_RANGE[1]:g} s")
        if not 0.2 <= float(engagement_window_s) <= 60:
            raise InputError(f"engagement window {engagement_window_s:g} s: between 0.2 and 60 s")
        self.camera = camera
        self.long_lie_s = float(long_lie_s)
        self.window_s = float(engagement_window_s)
        self._tracks: dict[int, _Track] = {}
        self._sized: Camera | None = None

    @property
    def metric(self) -> bool:
        """Whether positions and distances are computed (the camera's intrinsics are known)."""
        return self.camera is not None

    def why_not_metric(self) -> str | None:
        """The one line a run prints at start when metric fields stay null, else None."""
        if self.metric:
            return None
        return ("no camera intrinsics: position, distance and zone are null and the engagement uses the head's "
                "yaw alone (give --camera-fov DEG or --camera-info FILE)")

    def update_result(self, result) -> tuple[list[PersonSignals], list[dict]]:
        """The signals of a :class:`~shadowpose.stream.pipeline.FrameResult`."""
        return self.update(result.time, result.width, result.height, result.ids,
                           [p.keypoints for p in result.people])

    def update(self, t: float, width: int, height: int, ids: Sequence[int],
               keypoints: Iterable[np.ndarray]) -> tuple[list[PersonSignals], list[dict]]:
        """One frame at stream time ``t`` (s) of ``width`` x ``height``: the tracked people's
        ids and (18, 3) pixel keypoints → their :class:`PersonSignals` (same order) and the
        frame's events (``{"event": NAME, "id": ID}``: "fall", "long_lie", a gesture's onset)."""
        cam = None
        if self.camera is not None:
            if self._sized is None or (self._sized.width, self._sized.height) != (width, height):
                self._sized = self.camera.for_size(width, height)
            cam = self._sized
        out, events = [], []
        for pid, kp in zip(ids, keypoints):
            kp = np.asarray(kp, np.float64)
            track = self._tracks.get(pid)
            if track is None:
                track = self._tracks[pid] = _Track(self.long_lie_s, self.window_s)
            track.last_t = t
            sig, evs = self._person(track, pid, t, kp, cam)
            out.append(sig)
            events += [{"event": e, "id": int(pid)} for e in evs]
        for pid in [p for p, tr in self._tracks.items() if t - tr.last_t > FORGET_S]:
            del self._tracks[pid]
        return out, events

    def _person(self, track: _Track, pid: int, t: float, kp: np.ndarray, cam: Camera | None):
        unit = body.torso_length(kp)
        if unit is not None:
            track.unit = unit if track.unit is None else (1 - UNIT_RATE) * track.unit + UNIT_RATE * unit
        sig = PersonSignals(int(pid))
        events = list(track.posture.update(t, kp, track.unit))
        sig.posture = track.posture.state
        lying = sig.posture == "lying"
        if lying and track.posture.lying_since is not None:
            sig.lying_s = t - track.posture.lying_since
        sig.fallen, sig.long_lie = track.posture.fallen, track.posture.long_lie
        if sig.posture != "unknown":
            sig.confidence["posture"] = track.posture.confidence
        # where: measured this frame, then smoothed over the track
        where = locate(kp, cam, use_floor=not lying) if cam is not None else None
        if where is not None:
            track.position.update(t, *where)
        if cam is not None and track.position.position is not None and where is not None:
            p, v = track.position.position, track.position.velocity
            sig.position, sig.velocity = tuple(map(float, p)), tuple(map(float, v))
            sig.distance = float(np.linalg.norm(p))
            sig.distance_sd = track.position.distance_sd
        track.zone = zone_of(sig.distance, track.zone)
        sig.zone = track.zone
        # which way: pixels per metre at the person, from the depth when known
        scale = None
        if sig.position is not None:
            scale = math.sqrt(cam.fx * cam.fy) / max(sig.position[2], 0.1)
        heading = estimate_heading(kp, scale)
        if heading is not None:
            sig.yaw = heading.yaw
            sig.yaw_sd = heading.sd
            sig.confidence["yaw"] = max(0.0, 1 - heading.sd / 35.0)
        head_pos = np.array(sig.position) if sig.position is not None else None
        sig.engagement = track.engagement.update(t, None if heading is None else heading.abs_yaw, head_pos)
        if track.engagement.onset:
            events.append("engaged")
        gestures, onsets = track.gestures.update(t, kp, track.unit, lying)
        sig.gestures = gestures
        sig.confidence.update(track.gestures.confidence)
        events += onsets
        if track.gestures.pointing:
            sig.pointing = self._pointing(kp, track.gestures.pointing, cam, sig, heading)
        return sig, events

    @staticmethod
    def _pointing(kp: np.ndarray, side: str, cam: Camera | None, sig: PersonSignals, heading) -> dict:
        s_i, _, w_i = SIDES[side]
        s, w = kp[s_i, :2], kp[w_i, :2]
        d = w - s
        d = d / max(float(np.hypot(*d)), 1e-9)
        out = {"arm": side, "origin_px": [round(float(s[0]), 1), round(float(s[1]), 1)],
               "direction_px": [round(float(d[0]), 3), round(float(d[1]), 3)], "origin": None, "direction": None}
        if cam is not None and sig.position is not None:
            u, v = cam.undistort(s[None])[0]
            shoulder = cam.ray(u, v) * sig.position[2]
            facing = heading is None or heading.abs_yaw < 90
            o, direction = pointing_ray_3d(s, w, cam, shoulder, toward_camera=facing)
            out["origin"] = [round(float(x), 3) for x in o]
            out["direction"] = [round(float(x), 3) for x in direction]
        return out


def track_signals(times: Sequence[float], keypoints: Sequence[np.ndarray], width: int, height: int,
                  **options) -> list[PersonSignals]:
    """One person's keypoint track (their times in s and (18, 3) pixel keypoints) → the
    signals of each frame. ``options``: those of :class:`SignalTracker`."""
    tracker = SignalTracker(**options)
    return [tracker.update(t, width, height, [1], [kp])[0][0] for t, kp in zip(times, keypoints)]
