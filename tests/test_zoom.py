"""The zoomed pass (shadowpose.stream.zoom): the region, the order it is read in, the pipeline and the CLI."""

from __future__ import annotations

import random
import threading
import time

import cv2
import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.pose.keypoints import Person
from shadowpose.stream.zoom import MAX_REGION_SHARE, WHOLE_EVERY, ZoomRegions, people_region


def person_at(points) -> Person:
    kp = np.zeros((18, 3), np.float32)
    for i, (x, y) in enumerate(points):
        kp[i] = (x, y, 0.9)
    return Person(kp, 1.0)


def test_the_region_holds_every_keypoint_with_a_margin_and_stays_inside_the_frame():
    w, h = 360, 640
    one = person_at([(100, 200), (140, 380)])        # 40 x 180 px of keypoints
    x0, y0, x1, y1 = people_region([one], w, h, zoom=2.0, margin=0.25)
    assert x0 <= 100 and x1 >= 140 and y0 <= 200 - 45 and y1 >= 380 + 45     # 0.25 x 180 px each side
    assert x1 - x0 >= w / 2 - 1 and y1 - y0 >= h / 2 - 1                      # at least 1/zoom of the frame
    assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
    x0, y0, x1, y1 = people_region([person_at([(5, 10), (20, 60)])], w, h, zoom=3.0)   # at the corner: moved in
    assert (x0, y0) == (0, 0) and x1 >= w / 3 - 1 and y1 >= h / 3 - 1
    assert people_region([], w, h, 2.0) is None
    assert people_region([Person(np.zeros((18, 3), np.float32))], w, h, 2.0) is None   # nobody has a keypoint
    spread = [person_at([(10, 10)]), person_at([(350, 630)])]                            # the whole frame: no zoom
    assert people_region(spread, w, h, 2.0) is None
    assert people_region([one], w, h, zoom=1.0) is None                                  # zoom 1 is the frame
    assert MAX_REGION_SHARE < 1


class SizeEcho:
    """A fake network: one person whose keypoints say which image it saw (its size), placed at
    the image's centre — so a frame's region depends on the frames before it."""

    def predict(self, rgb):
        time.sleep(random.uniform(0, 0.01))   # workers finish out of order
        h, w = rgb.shape[:2]
        return [person_at([(w / 2 - 10, h / 2 - 20), (w / 2 + 10, h / 2 + 20)])]


def test_every_frame_is_cropped_by_the_frame_lag_before_it_whatever_the_workers_timing():
    frame = np.zeros((640, 360, 3), np.uint8)

    def run(workers: int, lag: int) -> list:
        zoom, out = ZoomRegions(2.0, lag), {}
        seqs = iter(range(40))
        lock = threading.Lock()

        def worker():
            while True:
                with lock:   # taken in order, as StageThreads does
                    seq = next(seqs, None)
                if seq is None:
                    return
                people = zoom.predict(SizeEcho(), SizeEcho(), seq, "cam", frame)
                out[seq] = people[0].keypoints[:2, :2].tolist()

        threads = [threading.Thread(target=worker) for _ in range(workers)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(10)
        return [out[s] for s in range(40)], zoom.zoomed

    random.seed(0)
    sequential, zoomed = run(1, lag=2)
    assert run(2, lag=2) == (sequential, zoomed)   # the same records with two workers at any timing
    assert 0 < zoomed < 40 and zoomed <= 40 - 40 // WHOLE_EVERY   # whole-frame passes come back regularly


def test_a_waiting_frame_gives_up_when_the_stream_stops():
    stop = threading.Event()
    zoom = ZoomRegions(2.0, lag=1, stopped=stop.is_set)
    stop.set()   # frame 0 never recorded: frame 5 would wait for ever
    people = zoom.predict(SizeEcho(), SizeEcho(), 5, "cam", np.zeros((64, 36, 3), np.uint8))
    assert len(people) == 1 and zoom.zoomed == 0   # the whole frame, at once


@pytest.fixture(scope="module")
def small_person_frames(astronaut):
    """12 covered portrait frames (360x640) with the astronaut small in one corner region."""
    from shadowpose.film import simulate

    person = cv2.resize(astronaut[0:480, 100:400], (150, 240), interpolation=cv2.INTER_AREA)
    frames = []
    for i in range(12):
        canvas = np.full((640, 360, 3), 90, np.uint8)
        canvas[300 + i:540 + i, 40:190] = person
        frames.append(simulate(canvas, 1, rng=0))
    return frames


def test_the_pipeline_zooms_finds_the_person_and_gives_the_same_records_every_run(small_person_frames):
    from shadowpose.stream.pipeline import Pipeline

    def records(**options):
        pipe = Pipeline(signals=False, pose_workers=2, **options)
        out = [r.to_json()["people"] for r in pipe.stream(small_person_frames)]
        return out, pipe.stats

    plain, _ = records()
    zoomed, stats = records(zoom=2.0, zoom_resolution="256x192")
    again, _ = records(zoom=2.0, zoom_resolution="256x192")
    assert zoomed == again                       # two workers, the same records
    assert stats.zoomed > 0 and "zoomed" in stats.line()
    assert zoomed != plain
    for frame_people in zoomed[1:]:              # the person is found, where it is (frame pixels)
        assert frame_people, "nobody found in a zoomed frame"
        xy = np.array([k[:2] for k in frame_people[0]["keypoints"] if k[2] > 0])
        assert 30 <= xy[:, 0].mean() <= 200 and 290 <= xy[:, 1].mean() <= 560


def test_a_bad_zoom_is_one_line_and_exit_2_before_the_source_opens(tmp_path, capsys):
    from shadowpose.cli import main
    from shadowpose.stream.pipeline import Pipeline

    missing = str(tmp_path / "never.mp4")
    for flags, expected in ((["--zoom", "4"], "--zoom: zoom must be in 1..3 (1: off), got '4'"),
                            (["--zoom", "0.5"], "--zoom: zoom must be in 1..3 (1: off), got '0.5'"),
                            (["--zoom", "1.05"], "below 1.12 no region is smaller than 80% of the frame"),
                            (["--zoom", "2", "--zoom-resolution", "250x190"], "250x190: each side must be a multiple of 16"),
                            (["--net-resolution", "250x190"], "250x190: each side must be a multiple of 16 (e.g. 256x192)")):
        with pytest.raises(SystemExit) as stop:
            main(["run", "--source", missing, *flags])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err and "never.mp4" not in err, flags
    with pytest.raises(InputError, match="zoom must be in 1..3"):
        Pipeline(zoom=5)
    with pytest.raises(InputError, match="--zoom-resolution: resolution must look like"):
        Pipeline(zoom=2, zoom_resolution="big")
    with pytest.raises(InputError, match="--zoom-whole-every must be a whole number of at least 1"):
        Pipeline(zoom=2, zoom_whole_every=0)


def test_a_camera_never_zoomed_does_not_stall_the_others():
    """Every frame taken is recorded, zoomed or not: a later frame waits for the earlier ones."""
    frame = np.zeros((640, 360, 3), np.uint8)
    zoom = ZoomRegions(2.0, lag=1)
    for seq in range(6):   # camera "blaze" has no zoomed network (BlazePose): its frames go whole
        camera = "blaze" if seq % 2 else "cam"
        done = threading.Event()
        t = threading.Thread(target=lambda: (zoom.predict(SizeEcho(), None if camera == "blaze" else SizeEcho(),
                                                           seq, camera, frame), done.set()))
        t.start()
        t.join(5)
        assert done.is_set(), f"frame {seq} waited for ever"
    assert zoom.zoomed == 2   # cam's frames 2 and 4, from its own earlier frames


class Boxed:
    """A fake network with a box, that says which pass ran and finds people at fixed frame pixels."""

    def __init__(self, net_resolution, people, calls, name):
        self.net_resolution, self.box, self.people, self.calls, self.name = net_resolution, "oriented", people, calls, name

    def predict(self, rgb):
        self.calls.append(self.name)
        return [Person(p.keypoints.copy(), 1.0) for p in self.people] if rgb.shape[1] == 640 else []


def test_people_far_apart_go_through_whole_and_a_missed_person_stays_in_the_crop():
    frame = np.zeros((480, 640, 3), np.uint8)
    calls: list = []
    apart = [person_at([(40, 100), (60, 300)]), person_at([(560, 100), (600, 300)])]   # 560 px apart
    whole, zoomed = Boxed((352, 272), apart, calls, "whole"), Boxed((256, 192), apart, calls, "zoomed")
    zoom = ZoomRegions(1.75, lag=1)
    for seq in range(4):
        zoom.predict(whole, zoomed, seq, "cam", frame)
    assert calls == ["whole"] * 4   # a crop at 256x192 would show them smaller than the frame at 352x272
    calls.clear()
    near = [person_at([(300, 200), (340, 330)])]
    whole, zoomed = Boxed((352, 272), near, calls, "whole"), Boxed((256, 192), near, calls, "zoomed")
    zoom = ZoomRegions(1.75, lag=1)
    for seq in range(4):   # the crops find nobody (the fake finds people only in whole frames) ...
        zoom.predict(whole, zoomed, seq, "cam", frame)
    assert calls == ["whole", "zoomed", "zoomed", "zoomed"]   # ... and the person stays in the region


def test_zoom_that_cannot_apply_says_so(capsys):
    from shadowpose.stream.pipeline import Pipeline

    pipe = Pipeline(zoom=2, backend="mediapipe")   # BlazePose finds its own person: never zoomed
    assert "--zoom is off: backend 'mediapipe' finds its own person" in capsys.readouterr().err
    frames = [np.zeros((240, 320, 3), np.uint8)] * 3
    assert len(list(pipe.stream(frames))) == 3 and pipe.stats.zoomed == 0
