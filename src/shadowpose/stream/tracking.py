"""Persistent person ids across frames, and temporal smoothing of keypoints.

- :class:`Tracker`: Hungarian matching (``scipy.optimize.linear_sum_assignment``) of the
  people of a frame to the live tracks, the most recently seen tracks first (DeepSORT's
  matching cascade), on a cost that mixes the mean keypoint distance
  (relative to the person's size) and 1 − IoU of the keypoint boxes; a track lives
  ``max_age_s`` seconds without a match before its id is retired (seconds, not frames: a
  60 frames/s camera then keeps a lost person as long as a 30 frames/s one). Ids are never
  reused.
- :class:`OneEuroFilter`: Casiez, Roussel & Vogel, "1€ Filter: A Simple Speed-based
  Low-pass Filter for Noisy Input in Interactive Systems", CHI 2012 — a low-pass filter
  whose cut-off rises with the speed of the signal: steady keypoints stop jittering, fast
  gestures keep little lag.
- :class:`KeypointSmoother`: a One-Euro filter per track and keypoint coordinate.

All keypoints are (18, 3) arrays (x, y, confidence) in pixels; confidence 0 = missing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..pose.keypoints import Person, box_iou


def prefetch_imports() -> None:
    """Import the Hungarian matching's SciPy module in a background thread: it costs 0.5 s,
    which would otherwise delay a pipeline's start (or its second frame)."""
    import importlib
    import threading

    threading.Thread(target=importlib.import_module, args=("scipy.optimize",), name="shadowpose-prefetch",
                     daemon=True).start()

#: frames per second assumed when :meth:`Tracker.update` is given no times
FALLBACK_FPS = 30.0


def keypoint_box(kp: np.ndarray) -> np.ndarray | None:
    """(x0, y0, x1, y1) of the present keypoints of an (K, 3) array, or None if < 2."""
    present = kp[:, 2] > 0
    if present.sum() < 2:
        return None
    xy = kp[present, :2]
    return np.concatenate([xy.min(0), xy.max(0)])


def match_cost(a: np.ndarray, b: np.ndarray) -> float:
    """Dissimilarity of two people's keypoints, in [0, ∞): the mean distance of the
    keypoints both have, divided by the larger box diagonal, plus 1 − IoU of their boxes.
    Two people with no keypoints in common cost ∞ (never matched)."""
    both = (a[:, 2] > 0) & (b[:, 2] > 0)
    ba, bb = keypoint_box(a), keypoint_box(b)
    if both.sum() < 1 or ba is None or bb is None:
        return math.inf
    scale = max(np.hypot(*(ba[2:] - ba[:2])), np.hypot(*(bb[2:] - bb[:2])), 1.0)
    dist = float(np.linalg.norm(a[both, :2] - b[both, :2], axis=1).mean()) / scale
    return dist + (1.0 - box_iou(ba, bb))


@dataclass
class Track:
    id: int
    keypoints: np.ndarray
    age: int = 0        # frames since last matched
    last_t: float = 0.0  # time (s) it was last matched
    hits: int = 1
    streak: int = 1     # consecutive frames matched, this one included


@dataclass
class Tracker:
    """Assigns persistent ids to the people of consecutive frames.

    Args:
        max_cost: a pair costing more than this is not a match (see :func:`match_cost`;
            1.0 ≈ boxes that barely overlap, or keypoints a whole body-size apart).
        max_age_s: seconds a track survives unmatched (a person briefly lost keeps the id;
            > 0). 1 s: on the covered indoor videos people the network loses for a moment
            come back as the same track (``benchmarks/stream/tracking_ids.py``). A track matched in
            the previous frame may always match the next one, however long the gap (a slow
            source, a paused stream).
        min_hits: a track counts (:meth:`confirmed`) only from its ``min_hits``-th consecutive
            matched frame, as SORT's ``min_hits`` (Bewley et al., ICIP 2016): a false person
            that flickers is never reported, at the price of a real one appearing
            ``min_hits − 1`` frames late. 1 (the default) reports every person at once.
    """

    max_cost: float = 1.0
    max_age_s: float = 1.0
    min_hits: int = 1
    tracks: list[Track] = field(default_factory=list)
    next_id: int = 1
    frames: int = 0        # frames seen (the clock when no times are given)
    last_t: float = -math.inf   # the latest frame's time (s)

    def __post_init__(self) -> None:
        if not self.max_age_s > 0:
            raise ValueError(f"max_age_s must be above 0, got {self.max_age_s}")
        if self.min_hits < 1:
            raise ValueError(f"min_hits must be at least 1, got {self.min_hits}")

    def update(self, people: list[Person], t: float | None = None) -> list[int]:
        """Match the people of the frame taken at ``t`` (seconds; None: frames count as
        1 / :data:`FALLBACK_FPS` s) to the tracks; returns one id per person (in order).
        A time earlier than the last one counts as the last one."""
        now = self.frames / FALLBACK_FPS if t is None else float(t)
        now = max(now, self.last_t)
        self.frames, self.last_t = self.frames + 1, now
        # before matching: a track that missed a frame and was last seen longer ago than
        # max_age_s is gone (the tolerance keeps frame times like k / fps from rounding a
        # gap of exactly max_age_s either way)
        self.tracks = [tr for tr in self.tracks if tr.age == 0 or now - tr.last_t <= self.max_age_s + 1e-9]
        ids = [0] * len(people)
        # DeepSORT's matching cascade (Wojke et al., ICIP 2017): the tracks seen most recently
        # choose first, so a stale track (a fragment of a person, seen once a while ago) cannot
        # take a person from the track that followed them into this frame
        free = list(range(len(people)))
        for age in sorted({tr.age for tr in self.tracks}):
            if not free:
                break
            level = [tr for tr in self.tracks if tr.age == age]
            cost = np.array([[match_cost(tr.keypoints, people[c].keypoints) for c in free] for tr in level])
            from scipy.optimize import linear_sum_assignment   # imported here: 0.5 s of a start (prefetch_imports)

            rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e6))
            taken = set()
            for r, c in zip(rows, cols):
                if cost[r, c] <= self.max_cost:
                    tr, person = level[r], free[c]
                    tr.streak = tr.streak + 1 if tr.age == 0 else 1
                    tr.keypoints, tr.age, tr.hits, tr.last_t = people[person].keypoints.copy(), -1, tr.hits + 1, now
                    ids[person] = tr.id
                    taken.add(person)
            free = [c for c in free if c not in taken]
        for i, p in enumerate(people):
            if ids[i] == 0:
                tr = Track(self.next_id, p.keypoints.copy(), age=-1, last_t=now)
                self.next_id += 1
                self.tracks.append(tr)
                ids[i] = tr.id
        for tr in self.tracks:
            tr.age += 1
        return ids

    def live_ids(self) -> list[int]:
        return [t.id for t in self.tracks]

    def confirmed(self, track_id: int) -> bool:
        """Whether the track ``track_id`` has been matched in its last ``min_hits`` frames."""
        return any(t.id == track_id and t.age == 0 and t.streak >= self.min_hits for t in self.tracks)


class OneEuroFilter:
    """The 1€ filter on arrays (every element filtered independently).

    Args:
        min_cutoff: cut-off frequency (Hz) at rest — lower: less jitter, more lag.
        beta: how fast the cut-off grows with speed — higher: less lag on fast motion.
        d_cutoff: cut-off (Hz) of the speed estimate.
    """

    def __init__(self, min_cutoff: float = 1.0, beta: float = 0.05, d_cutoff: float = 1.0) -> None:
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None
        self.t: float | None = None

    @staticmethod
    def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def reset(self) -> None:
        self.x = self.dx = self.t = None

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        """Filter the sample ``x`` taken at time ``t`` (seconds, increasing)."""
        x = np.asarray(x, np.float64)
        if self.x is None or self.t is None or t <= self.t:
            self.x, self.dx, self.t = x.copy(), np.zeros_like(x), t
            return x.copy()
        dt = t - self.t
        dx = (x - self.x) / dt
        self.dx = self.dx + self._alpha(self.d_cutoff, dt) * (dx - self.dx)
        cutoff = self.min_cutoff + self.beta * np.abs(self.dx)
        self.x = self.x + self._alpha(cutoff, dt) * (x - self.x)
        self.t = t
        return self.x.copy()


class KeypointSmoother:
    """One-Euro filtering of each tracked person's keypoints.

    A keypoint that goes missing restarts its filter when it comes back (no smoothing
    across a gap); a track's filters are dropped with ``forget``.
    """

    def __init__(self, min_cutoff: float = 1.0, beta: float = 0.05, d_cutoff: float = 1.0) -> None:
        self.params = (min_cutoff, beta, d_cutoff)
        self.filters: dict[int, tuple[OneEuroFilter, np.ndarray]] = {}

    def __call__(self, track_id: int, keypoints: np.ndarray, t: float) -> np.ndarray:
        """Smoothed copy of (K, 3) keypoints; confidences are passed through."""
        present = keypoints[:, 2] > 0
        if track_id not in self.filters:
            self.filters[track_id] = (OneEuroFilter(*self.params), present.copy())
        filt, was_present = self.filters[track_id]
        out = keypoints.astype(np.float64).copy()
        xy = out[:, :2].copy()
        if filt.x is not None:
            # a keypoint that was missing (or is missing now) starts again from its sample
            stale = ~(present & was_present)
            filt.x[stale] = xy[stale]
            filt.dx[stale] = 0.0
        out[:, :2] = filt(xy, t)
        out[~present, :2] = keypoints[~present, :2]
        self.filters[track_id] = (filt, present.copy())
        return out.astype(keypoints.dtype)

    def forget(self, keep_ids: list[int]) -> None:
        keep = set(keep_ids)
        for k in [k for k in self.filters if k not in keep]:
            del self.filters[k]
