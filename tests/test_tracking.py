"""Tracking ids across frames and One-Euro smoothing, on synthetic sequences."""

import numpy as np

from shadowpose.pose.keypoints import Person
from shadowpose.stream.tracking import KeypointSmoother, OneEuroFilter, Tracker, match_cost

# a standing person's 18 keypoints around (0, 0), about 60 x 170 px
SKELETON = np.array([[0, -80], [0, -60], [-20, -60], [-25, -30], [-28, 0], [20, -60], [25, -30], [28, 0],
                     [-12, 10], [-14, 50], [-15, 90], [12, 10], [14, 50], [15, 90], [-5, -85], [5, -85],
                     [-10, -82], [10, -82]], np.float32)


def person_at(x, y, missing=()):
    kp = np.concatenate([SKELETON + [x, y], np.ones((18, 1), np.float32)], 1)
    kp[list(missing)] = 0
    return Person(kp, 0.9)


def test_two_people_crossing_keep_their_ids():
    # A walks right, B walks left; they pass each other (never closer than 36 px) and the
    # detector lists them in a random order each frame.
    rng = np.random.default_rng(0)
    tracker = Tracker()
    history = {}
    for f in range(40):
        a = person_at(100 + 8 * f, 200 + rng.normal(0, 1))
        b = person_at(420 - 8 * f, 236 + rng.normal(0, 1))
        people, names = [a, b], ["A", "B"]
        if rng.uniform() < 0.5:
            people, names = people[::-1], names[::-1]
        for name, tid in zip(names, tracker.update(people)):
            history.setdefault(name, set()).add(tid)
    assert len(history["A"]) == len(history["B"]) == 1 and history["A"] != history["B"]


def test_a_briefly_lost_person_keeps_the_id_and_a_long_gone_one_does_not():
    tracker = Tracker(max_age_s=5 / 30)    # without times, frames count as 1/30 s
    assert tracker.update([person_at(100, 100)]) == [1]
    for _ in range(4):
        assert tracker.update([]) == []
    assert tracker.update([person_at(104, 101, missing=(3, 4, 9))]) == [1]   # back, partly occluded
    for _ in range(7):
        tracker.update([])
    assert tracker.live_ids() == []
    assert tracker.update([person_at(104, 101)]) == [2]    # a new id, never a reused one


def test_the_age_limit_is_in_seconds_whatever_the_frame_rate():
    for fps in (15, 60):
        tracker = Tracker(max_age_s=1.0)
        assert tracker.update([person_at(100, 100)], 0.0) == [1]
        for k in range(1, int(0.9 * fps)):                  # lost for 0.9 s: kept
            tracker.update([], k / fps)
        assert tracker.update([person_at(102, 100)], 0.9) == [1]
        for k in range(1, int(1.2 * fps)):                  # then for 1.2 s: retired
            tracker.update([], 0.9 + k / fps)
        assert tracker.update([person_at(102, 100)], 2.1) == [2]


def test_match_cost_prefers_the_same_person():
    a = person_at(100, 100).keypoints
    assert match_cost(a, person_at(103, 100).keypoints) < 0.2
    assert match_cost(a, person_at(400, 100).keypoints) > 1.0
    assert match_cost(a, np.zeros((18, 3), np.float32)) == float("inf")


def test_one_euro_removes_jitter_and_follows_motion():
    rng = np.random.default_rng(1)
    f = OneEuroFilter(min_cutoff=1.0, beta=0.05)
    t = np.arange(200) / 30.0
    still = np.array([f(np.array([50.0 + rng.normal(0, 2)]), ti)[0] for ti in t])
    assert still[30:].std() < 0.5 * 2.0                         # jitter at least halved
    f2 = OneEuroFilter(min_cutoff=1.0, beta=0.05)
    ramp = 300.0 * t                                            # 300 px/s: a fast gesture
    out = np.array([f2(np.array([v]), ti)[0] for v, ti in zip(ramp, t)])
    lag = (ramp - out)[30:].mean()
    slow = OneEuroFilter(min_cutoff=1.0, beta=0.0)             # without the speed term
    lag0 = (ramp - np.array([slow(np.array([v]), ti)[0] for v, ti in zip(ramp, t)]))[30:].mean()
    assert lag < 0.25 * lag0 and lag < 10


def test_smoother_restarts_a_keypoint_after_a_gap():
    s = KeypointSmoother()
    for i in range(10):
        s(1, person_at(100, 100).keypoints, i / 30)
    moved = person_at(100, 100, missing=(4,)).keypoints
    s(1, moved, 10 / 30)
    back = person_at(100, 100).keypoints
    back[4, :2] += 200                                          # the wrist reappears elsewhere
    out = s(1, back, 11 / 30)
    np.testing.assert_allclose(out[4, :2], back[4, :2])          # not dragged from its old place
    assert np.all(out[:, 2] == back[:, 2])
    s.forget([])
    assert s.filters == {}


def test_min_hits_hides_a_flickering_person_and_reports_a_steady_one_from_its_nth_frame():
    from shadowpose.stream.pipeline import Pipeline

    steady, ghost = person_at(100, 100), person_at(250, 120)
    frames = [[steady, ghost], [steady], [steady, ghost], [steady], [steady]]   # the ghost never twice in a row
    tracker = Tracker(min_hits=3)
    shown = []
    for people in frames:
        ids = tracker.update(people)
        shown.append([i for i in ids if tracker.confirmed(i)])
    steady_id = shown[2][0]
    assert shown == [[], [], [steady_id], [steady_id], [steady_id]]

    class Fixed:   # the same detections each frame, through the pipeline
        name = "fixed"

        def __init__(self):
            self.k = 0

        def predict(self, rgb):
            self.k += 1
            return [steady, ghost] if self.k % 2 else [steady]

    blank = [np.zeros((240, 320, 3), np.uint8)] * 5
    counts = [len(r.people) for r in Pipeline(enhancer="none", backend=Fixed(), min_hits=3, smooth=False,
                                               work_size=(320, 240)).stream(blank)]
    assert counts == [0, 0, 1, 1, 1]
    assert [len(r.people) for r in Pipeline(enhancer="none", backend=Fixed(), smooth=False,
                                            work_size=(320, 240)).stream(blank)] == [2, 1, 2, 1, 2]


def test_a_stale_fragment_track_cannot_take_the_person_from_their_own_track():
    # frame 0: the person and a fragment of them (hips and knees the grouping left apart) get
    # ids 1 and 2; at frame 20 the person splits again, their upper body a second detection.
    # One assignment over all tracks would hand the person to the fragment's stale track
    # (their upper body has no part in common with it) and their own track to the upper body.
    tracker = Tracker(max_age_s=1.0)
    fragment = person_at(100, 100, missing=[k for k in range(18) if k not in (8, 9, 11, 12)])
    assert tracker.update([person_at(100, 100), fragment], 0.0) == [1, 2]
    for f in range(1, 20):
        assert tracker.update([person_at(100 + f, 100)], f / 30) == [1]
    ids = tracker.update([person_at(120, 100), person_at(120, 100, missing=range(8, 18))], 20 / 30)
    assert ids[0] == 1


def test_a_slow_source_keeps_its_ids_and_bad_settings_or_times_are_refused_or_tamed():
    import pytest

    tracker = Tracker(max_age_s=1.0)
    for k in range(5):   # a frame every 2 s: each track was matched in the frame before
        assert tracker.update([person_at(100 + k, 100)], 2.0 * k) == [1]
    back = Tracker(max_age_s=1.0)
    back.update([person_at(100, 100)], 10.0)
    back.update([], 11.0)
    back.update([], 3.0)          # time went back: counts as 11.0, the track is not revived
    assert back.update([], 12.5) == [] and back.live_ids() == []
    for bad in ({"max_age_s": 0}, {"min_hits": 0}):
        with pytest.raises(ValueError):
            Tracker(**bad)
