"""The real-time pipeline: sources, JSON lines, tracking through the pipeline, drops,
errors, and the guarantee that no image is written."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from shadowpose.cli import main
from shadowpose.stream.pipeline import SCHEMA_PATH, Pipeline, show_canvas
from shadowpose.stream.sources import Frame, FrameSource, SourceError, open_source

import procs

IMAGE_MAGIC = (b"\x89PNG", b"\xff\xd8\xff", b"BM", b"GIF8", b"RIFF", b"II*\x00", b"MM\x00*")


def validator():
    import jsonschema

    return jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text()))


def test_simulate_video_keeps_frames_size_and_rate(clear_video, film_video):
    a, b = cv2.VideoCapture(str(clear_video)), cv2.VideoCapture(str(film_video))
    assert b.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0)
    assert int(b.get(cv2.CAP_PROP_FRAME_COUNT)) == 12
    ok, fa = a.read()
    ok2, fb = b.read()
    assert ok and ok2 and fa.shape == fb.shape == (240, 320, 3)
    assert fb.std() < 0.8 * fa.std()                           # the film lowers contrast
    meta = json.loads(Path(str(film_video) + ".film.json").read_text())
    assert meta["layers"] == 2 and meta["frames"] == 12 and meta["film"]["n_layers"] == 2
    # one film over time: consecutive frames of the same scene differ little
    ok3, fb2 = b.read()
    assert np.abs(fb2.astype(float) - fb).mean() < 12


def test_simulate_video_wants_one_layer_count(clear_video, tmp_path, capsys):
    assert main(["simulate", str(clear_video), "--layers", "1", "2", "--out", str(tmp_path / "x.mp4")]) == 2
    assert "one --layers N" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()


def test_video_file_one_valid_line_per_frame(film_video, tmp_path, openpose_model_path):
    out = tmp_path / "keypoints.jsonl"
    op = tmp_path / "op"
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--openpose-json", str(op)]) == 0
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["frame"] for r in lines] == list(range(12))
    v = validator()
    for r in lines:
        v.validate(r)
    assert lines[5]["time"] == pytest.approx(0.5)
    found = [p for r in lines for p in r["people"]]
    assert len(found) >= 8, "the astronaut is found through 2 layers in most frames"
    assert len({p["id"] for p in found}) == 1                  # one person, one id
    names = sorted(p.name for p in op.iterdir())
    assert names[0] == "covered_000000000000_keypoints.json" and len(names) == 12
    doc = json.loads((op / names[3]).read_text())
    assert "people" in doc
    ids = {tuple(e["person_id"]) for n in names for e in json.loads((op / n).read_text())["people"]}
    assert ids == {(found[0]["id"],)}                      # OpenPose's person_id is the track id


def test_run_with_test_time_augmentation(film_video, tmp_path, openpose_model_path):
    out = tmp_path / "keypoints.jsonl"
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--max-frames", "3",
                 "--backend", "openpose", "--flip", "--scales", "1", "1.25"]) == 0
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == 3 and sum(len(r["people"]) for r in lines) >= 2
    pipe = Pipeline(enhancer="none", backend="openpose", pose_options={"flip": True, "scales": (1.0, 1.25)})
    assert pipe.estimator.flip and pipe.estimator.scales == (1.0, 1.25)


def test_image_folder_with_a_corrupt_frame_goes_on(tmp_path, astronaut):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(5):
        cv2.imwrite(str(folder / f"f{i:03d}.png"), astronaut[::4, ::4, ::-1])
    (folder / "f002.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    pipe = Pipeline(enhancer="none", backend=FakeEstimator())
    results = list(pipe.stream(str(folder)))
    assert [r.frame for r in results] == [0, 1, 3, 4]
    assert [r.name for r in results] == ["f000", "f001", "f003", "f004"]
    assert pipe.stats.corrupt == 1 and pipe.stats.frames == 4


def test_unreachable_url_gives_a_clear_error_after_capped_retries(capsys):
    t0 = time.perf_counter()
    with pytest.raises(SourceError, match=r"127.0.0.1:9.*gave up after 3 attempts"):
        open_source("http://127.0.0.1:9/stream.mjpg", retries=2, backoff=(0.05, 0.1))
    assert time.perf_counter() - t0 < 20
    assert main(["run", "--source", "http://127.0.0.1:9/x.mjpg", "--retries", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("shadowpose: error: http://127.0.0.1:9/x.mjpg: cannot connect")


def test_missing_source_is_one_line(tmp_path, capsys):
    assert main(["run", "--source", str(tmp_path / "nope.mp4")]) == 2
    assert "nope.mp4: no such file or folder" in capsys.readouterr().err


class FakeEstimator:
    """Two people crossing: frame i's pixel value tells the estimator where they are."""

    name = "fake"

    def __init__(self, people_per_frame=None, delay=0.0):
        self.people_per_frame = people_per_frame
        self.delay = delay

    def predict(self, rgb):
        time.sleep(self.delay)
        if self.people_per_frame is None:
            return []
        return self.people_per_frame(int(rgb[0, 0, 0]))


class ListSource(FrameSource):
    def __init__(self, n, live=False, period=0.0, size=(120, 160)):
        super().__init__("synthetic")
        self.n, self.live, self.period, self.size = n, live, period, size

    def __iter__(self):
        for i in range(self.n):
            if self.period:
                time.sleep(self.period)
            yield Frame(i, i / 30, np.full((*self.size, 3), i % 256, np.uint8), captured=time.perf_counter())


def crossing(i):
    from test_tracking import person_at

    a, b = person_at(20 + 3 * i, 60), person_at(140 - 3 * i, 75)
    return [a, b] if i % 3 else [b, a]                  # the detector's order changes


def test_tracking_ids_through_the_pipeline():
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(crossing), smooth=False, work_size=(160, 120))
    results = list(pipe.stream(ListSource(40)))
    assert len(results) == 40
    # the person walking right is the higher one (smaller y)
    ids_a = {r.ids[int(np.argmin([p.keypoints[1, 1] for p in r.people]))] for r in results}
    assert len(ids_a) == 1, "the person walking right keeps one id"
    assert all(sorted(r.ids) == [1, 2] for r in results)


def test_smoothing_reduces_jitter():
    rng = np.random.default_rng(0)
    jitter = rng.normal(0, 3, (60, 2))

    def noisy(i):
        from test_tracking import person_at

        return [person_at(80 + jitter[i, 0], 60 + jitter[i, 1])]

    raw = [r.people[0].keypoints[0, 0] for r in Pipeline(enhancer="none", backend=FakeEstimator(noisy), smooth=False,
                                                          work_size=(160, 120)).stream(ListSource(60))]
    smooth = [r.people[0].keypoints[0, 0] for r in Pipeline(enhancer="none", backend=FakeEstimator(noisy),
                                                             work_size=(160, 120)).stream(ListSource(60))]
    assert np.std(smooth[10:]) < 0.6 * np.std(raw[10:])


def test_live_source_drops_instead_of_queueing():
    # frames arrive every 5 ms, the estimator needs 30 ms: most frames must be dropped,
    # and the newest frames are the ones processed
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(delay=0.03), work_size=(160, 120))
    results = list(pipe.stream(ListSource(120, live=True, period=0.005)))
    s = pipe.stats.summary()
    assert s["dropped"] > 40 and len(results) + s["dropped"] <= 120
    assert max(r.latency_ms["total"] for r in results) < 500
    assert results[-1].frame >= 110


def test_file_source_is_never_dropped():
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(delay=0.005), work_size=(160, 120))
    assert len(list(pipe.stream(ListSource(50)))) == 50 and pipe.stats.dropped == 0


def test_end_of_stream_and_early_stop_leave_no_threads():
    before = threading.active_count()
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(), work_size=(160, 120))
    for n, _ in enumerate(pipe.stream(ListSource(100))):
        if n == 5:
            break
    time.sleep(0.3)
    assert threading.active_count() == before
    assert pipe.stats.frames == 6 and "frames/s" in pipe.stats.line()


def test_blank_canvas_shows_no_image():
    def one(i):
        from test_tracking import person_at

        return [person_at(80, 60)]

    pipe = Pipeline(enhancer="none", backend=FakeEstimator(one), work_size=(160, 120), keep_images=True)
    r = list(pipe.stream(ListSource(201, size=(120, 160))))[200]
    frame_value = 200     # frame 200 is grey 200 everywhere: any such pixel would be a leak
    canvas = show_canvas(r)
    assert canvas.shape == (120, 160, 3)
    assert not np.any(np.all(canvas == frame_value, axis=2)), "no pixel of the frame on the canvas"
    assert canvas.any(), "the skeleton is drawn"
    assert np.any(np.all(show_canvas(r, show_image=True) == frame_value, axis=2))


def test_no_image_is_written_during_a_run(film_video, tmp_path, openpose_model_path):
    from shadowpose.film.video import VIDEO_SUFFIXES
    from shadowpose.io import IMAGE_SUFFIXES

    work, tmp, out = tmp_path / "cwd", tmp_path / "tmp", tmp_path / "out"
    for d in (work, tmp, out):
        d.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "TEMP": str(tmp), "TMP": str(tmp)}
    seen: dict[Path, bytes] = {}
    with procs.started([sys.executable, "-m", "shadowpose.cli", "run", "--source", film_video,
                        "--jsonl", out / "k.jsonl", "--openpose-json", out / "op"],
                       cwd=work, env=env, stderr=subprocess.PIPE, text=True) as proc:
        while True:          # watch the folders during the run: a file that comes and goes counts too
            running = proc.poll() is None
            for d in (work, tmp, out):
                for p in d.rglob("*"):
                    if p.is_file() and p not in seen:
                        try:
                            with open(p, "rb") as f:
                                seen[p] = f.read(8)
                        except OSError:          # vanished between listing and reading
                            seen[p] = b""
            if not running:
                break
            time.sleep(0.01)
        err = proc.stderr.read()
    assert proc.returncode == 0, err
    assert "12 frames" in err
    assert any(p.suffix == ".jsonl" for p in seen), "the run wrote its keypoints"
    for p, head in seen.items():
        assert p.suffix.lower() not in IMAGE_SUFFIXES | VIDEO_SUFFIXES, p
        assert not head.startswith(IMAGE_MAGIC), p


def test_ctrl_c_stops_cleanly_with_a_summary(tmp_path, astronaut):
    folder = tmp_path / "many"
    folder.mkdir()
    # full-size frames (tens of ms of pose each), so that a loaded machine cannot finish all
    # 400 before the signal; hard links keep the set-up instant
    cv2.imwrite(str(folder / "f0000.png"), astronaut[..., ::-1])
    for i in range(1, 400):
        os.link(folder / "f0000.png", folder / f"f{i:04d}.png")
    out = tmp_path / "k.jsonl"
    with procs.started([sys.executable, "-m", "shadowpose.cli", "run", "--source", folder,
                        "--enhancer", "none", "--jsonl", out], stop_signal=signal.SIGINT, stderr=subprocess.PIPE,
                       text=True,
                       # started as a script's background job is (issue 38): SIGINT ignored, which Python
                       # keeps ignored; the command must take Ctrl-C all the same
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) as proc:
        deadline = time.time() + 120
        while time.time() < deadline and (not out.exists() or out.stat().st_size == 0):
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err   # the summary, then the exit status of Ctrl-C
    lines = out.read_text().splitlines()
    assert 0 < len(lines) < 400
    json.loads(lines[-1])                                     # the last line is complete
    assert "frames in" in err and "dropped 0" in err


def test_stream_of_arrays_and_a_bad_one():
    from shadowpose.errors import InputError

    pipe = Pipeline(enhancer="none", backend=FakeEstimator(), work_size=(160, 120))
    frames = [np.full((120, 160, 3), 9, np.uint8)] * 3
    assert [r.frame for r in pipe.stream(iter(frames))] == [0, 1, 2]
    with pytest.raises(InputError, match="frame 1: expected an HxWx3 uint8"):
        list(pipe.stream([frames[0], np.zeros((4, 4))]))


class FakeCap:
    """A VideoCapture stand-in: opens or not, then yields ``n`` frames and fails."""

    def __init__(self, opened, n):
        self.opened, self.n = opened, n

    def isOpened(self):
        return self.opened

    def read(self):
        if self.n <= 0:
            return False, None
        self.n -= 1
        return True, np.zeros((8, 8, 3), np.uint8)

    def get(self, prop):
        return 25.0 if prop == cv2.CAP_PROP_FPS else 0.0

    def release(self):
        pass


def test_a_url_that_disconnects_is_reconnected_with_backoff(monkeypatch):
    from shadowpose.stream import sources

    # connect → 3 frames → drop; 1 failed attempt; connect → 2 frames → drop; then it is gone
    caps = iter([FakeCap(True, 3), FakeCap(False, 0), FakeCap(True, 2)] + [FakeCap(False, 0)] * 10)
    monkeypatch.setattr(sources.CaptureSource, "_open", lambda self: next(caps))
    sleeps = []
    monkeypatch.setattr(sources.time, "sleep", lambda s: sleeps.append(s))
    src = open_source("rtsp://camera.local/stream", retries=3, backoff=(0.5, 1.5))
    frames = []
    with pytest.raises(SourceError, match="gave up after 4 attempts"):
        for f in src:
            frames.append(f.index)
    assert frames == [0, 1, 2, 3, 4]                     # indices continue across the reconnect
    assert src.reconnects == 2
    assert sleeps == [0.5, 0.5, 1.0, 1.5]                # doubling, capped at 1.5 s


# -- frame-parallel pose, real-time replay, latency ----------------------------------------------

class ConcurrentEstimator(FakeEstimator):
    """A fake that may run in several threads at once and takes a different time per frame."""

    concurrent = True

    def predict(self, rgb):
        time.sleep(0.002 * (int(rgb[0, 0, 0]) * 7 % 5))   # frames finish out of order
        return super().predict(rgb)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="several pose workers need 2 cores or more (they are capped at the core count)")
def test_frame_parallel_pose_keeps_frame_order_and_tracks_as_one_worker():
    one = list(Pipeline(enhancer="none", backend=ConcurrentEstimator(crossing), smooth=False, work_size=(160, 120),
                        pose_workers=1).stream(ListSource(40)))
    two = Pipeline(enhancer="none", backend=ConcurrentEstimator(crossing), smooth=False, work_size=(160, 120),
                   pose_workers=2)   # (at most the core count: 2 here)
    many = list(two.stream(ListSource(40)))
    assert two.pose_workers == 2
    assert [r.frame for r in many] == list(range(40)) == [r.frame for r in one]
    assert [r.ids for r in many] == [r.ids for r in one]
    for a, b in zip(one, many):
        for p, q in zip(a.people, b.people):
            np.testing.assert_array_equal(p.keypoints, q.keypoints)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="several pose workers need 2 cores or more (they are capped at the core count)")
def test_frame_parallel_needs_an_estimator_that_allows_it():
    from shadowpose.errors import InputError

    with pytest.raises(InputError, match="one frame at a time"):
        Pipeline(enhancer="none", backend=FakeEstimator(), pose_workers=2)
    assert Pipeline(enhancer="none", backend=FakeEstimator()).pose_workers == 1
    cores = os.cpu_count() or 1
    assert Pipeline(enhancer="none", backend=ConcurrentEstimator()).pose_workers == (cores if cores <= 2 else 1)


class SlowConcurrentEstimator(FakeEstimator):
    """A fake that may run in several threads at once, ``delay`` seconds a frame (sleeping: it
    needs no core, so two run in the time of one, as two single-threaded passes on two cores)."""

    concurrent = True


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="several pose workers need 2 cores or more (they are capped at the core count)")
def test_a_live_source_gets_a_second_frame_in_flight_only_once_it_falls_behind():
    # a camera at 50 frames/s, a network of 30 ms a frame: one frame at a time keeps 33 of 50
    behind = Pipeline(enhancer="none", backend=SlowConcurrentEstimator(delay=0.03), work_size=(160, 120))
    assert behind.pose_workers == 2
    list(behind.stream(ListSource(150, live=True, period=0.02)))
    one = Pipeline(enhancer="none", backend=SlowConcurrentEstimator(delay=0.03), work_size=(160, 120), pose_workers=1)
    list(one.stream(ListSource(150, live=True, period=0.02)))
    s, s1 = behind.stats.summary(), one.stats.summary()
    assert s1["drop_rate"] > 0.2 and s["drop_rate"] < 0.5 * s1["drop_rate"], (s, s1)
    assert s["two_in_flight_frames"] > 40 and "with two in flight" in behind.stats.line()
    assert "of the camera's" in behind.stats.line() and 30 < s["camera_fps"] < 55
    # a network that keeps up: one frame at a time all along, each frame as soon as it can be
    keeps_up = Pipeline(enhancer="none", backend=SlowConcurrentEstimator(delay=0.005), work_size=(160, 120))
    list(keeps_up.stream(ListSource(60, live=True, period=0.02)))
    k = keeps_up.stats.summary()
    assert k["dropped"] == 0 and k["two_in_flight_frames"] == 0 and "two in flight" not in keeps_up.stats.line()


def test_realtime_replay_keeps_the_clock_drops_and_measures_latency(tmp_path):
    from shadowpose.stream.sources import RealtimeSource

    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(30):
        cv2.imwrite(str(folder / f"{i:03d}.png"), np.full((60, 80, 3), i, np.uint8))
    source = open_source(folder, fps=30, realtime=True)
    assert isinstance(source, RealtimeSource) and source.live and source.stem == "frames"
    t0 = time.perf_counter()
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(delay=0.08), work_size=(80, 60))
    results = list(pipe.stream(source))
    assert time.perf_counter() - t0 >= 29 / 30 - 0.02           # never faster than the camera would be
    s = pipe.stats.summary()
    assert s["dropped"] > 10 and len(results) + s["dropped"] == 30   # the estimator keeps up with 1 in 3
    assert 0 < s["drop_rate"] < 1 and s["latency_p95_ms"] >= s["latency_p50_ms"] >= 80
    assert all(r.latency_ms["total"] < 400 for r in results)        # newest frames only: no queue builds up
    assert s["startup_s"] is not None and "p95" in pipe.stats.line() and "first record after" in pipe.stats.line()


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="several pose workers need 2 cores or more (they are capped at the core count)")
def test_pose_workers_for_a_network_that_runs_one_frame_at_a_time_is_one_line(film_video, capsys):
    assert main(["run", "--source", str(film_video), "--backend", "openpose", "--pose-workers", "2", "--jsonl", "-"]) == 2
    err = capsys.readouterr().err
    assert "one frame at a time" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_realtime_replay_is_for_files_and_folders(capsys):
    with pytest.raises(Exception, match="real time already"):
        open_source("0", realtime=True)
    assert main(["run", "--source", "rtsp://127.0.0.1:9/x", "--realtime", "--jsonl", "-"]) == 2
    assert "real time already" in capsys.readouterr().err


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="several pose workers need 2 cores or more (they are capped at the core count)")
def test_pose_workers_give_the_keypoints_of_one_frame_at_a_time(film_video, tmp_path):
    """The shipped network on a covered video: frames in flight at once change nothing in the records."""
    records = {}
    for workers in ("1", "2", "3"):
        out = tmp_path / f"w{workers}.jsonl"
        assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--pose-workers", workers,
                     "--threads", "1"]) == 0
        records[workers] = [(r["frame"], r["people"]) for r in map(json.loads, out.read_text().splitlines())]
    assert records["1"] == records["2"] == records["3"] and sum(len(p) for _, p in records["1"]) >= 8


def test_loop_starts_a_file_or_a_folder_again_and_refuses_live_sources(tmp_path, capsys):
    from shadowpose.cli import main
    from shadowpose.errors import InputError
    from shadowpose.io import write_image
    from shadowpose.stream.sources import open_source

    for i in range(3):
        write_image(tmp_path / "frames" / f"f{i}.png", np.full((32, 48, 3), 40 * i, np.uint8))
    folder = open_source(str(tmp_path / "frames"), loop=True)
    got = [(f.index, f.name) for f, _ in zip(folder, range(7))]
    assert got == [(0, "f0"), (1, "f1"), (2, "f2"), (3, "f0"), (4, "f1"), (5, "f2"), (6, "f0")]
    video = tmp_path / "v.mp4"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (48, 32))
    for i in range(4):
        w.write(np.full((32, 48, 3), 50 * i, np.uint8))
    w.release()
    assert [f.index for f in open_source(str(video))] == [0, 1, 2, 3]          # without --loop: once
    looped = open_source(str(video), loop=True)
    frames = [f for f, _ in zip(looped, range(10))]
    assert [f.index for f in frames] == list(range(10)) and frames[9].time == pytest.approx(0.9)
    np.testing.assert_allclose(frames[4].rgb.mean(), frames[0].rgb.mean(), atol=3)   # the first frame again
    for live in ("0", "http://127.0.0.1:9/x.mjpg"):
        with pytest.raises(InputError, match="--loop: .* is a live source"):
            open_source(live, loop=True)
    out = tmp_path / "k.jsonl"
    assert main(["run", "--source", str(tmp_path / "frames"), "--loop", "--max-frames", "7", "--enhancer", "none",
                 "--backend", "openpose", "--jsonl", str(out)]) == 0
    assert [json.loads(line)["frame"] for line in out.read_text().splitlines()] == list(range(7))


@pytest.fixture(scope="module")
def portrait_film_video(tmp_path_factory, astronaut):
    """8 portrait frames (180x320) of the astronaut through 2 layers: a portrait camera."""
    folder = tmp_path_factory.mktemp("portrait")
    clear = folder / "clear.mp4"
    w = cv2.VideoWriter(str(clear), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (180, 320))
    for i in range(8):
        crop = astronaut[4 * i:4 * i + 480, 120:390]
        w.write(cv2.resize(crop, (180, 320), interpolation=cv2.INTER_AREA)[:, :, ::-1].copy())
    w.release()
    out = folder / "portrait.mp4"
    assert main(["simulate", str(clear), "--layers", "2", "--out", str(out), "-q"]) == 0
    return out


def test_box_and_quality_reach_the_pipeline(portrait_film_video, tmp_path, capsys, openpose_model_path):
    from shadowpose.stream.pipeline import QUALITY

    def people(**options):
        return [r.to_json()["people"] for r in Pipeline(**options).stream(str(portrait_film_video))]

    def run(*extra):
        out = tmp_path / f"run{len(list(tmp_path.iterdir()))}.jsonl"
        assert main(["run", "--source", str(portrait_film_video), "--jsonl", str(out), "--no-signals", *extra]) == 0
        return [json.loads(line)["people"] for line in out.read_text().splitlines()]

    fixed, turned = run("--box", "fixed"), run()             # turned to the frame: the default
    assert turned == people(signals=False) and fixed == people(box="fixed", signals=False)
    balanced = QUALITY["balanced"]
    assert turned == run("--quality", "balanced") and (balanced.net_resolution, balanced.box) == ("352x272", "oriented")
    assert run("--quality", "fast") == people(**QUALITY["fast"].options(), signals=False)
    assert turned != fixed                                   # a portrait frame: the turned box sees it larger
    assert run("--quality", "accurate") == people(**QUALITY["accurate"].options(), signals=False)
    for flag in (["--box", "fixed"], ["--zoom", "2"], ["--zoom-resolution", "256x192"]):
        assert main(["run", "--source", str(portrait_film_video), "--quality", "accurate", *flag]) == 2
        assert f"--quality accurate sets --backend, --net-resolution, --box, --zoom and --zoom-resolution: drop {flag[0]}" \
            in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:   # argparse's choices: its one line, exit 2
        main(["run", "--source", str(portrait_film_video), "--quality", "best"])
    assert stop.value.code == 2 and "invalid choice: 'best'" in capsys.readouterr().err


class SizeRecorder(FakeEstimator):
    """An openpose-like network (it has a box and fits frames itself) that records what it is given."""

    net_resolution = (160, 120)

    def __init__(self):
        super().__init__()
        self.shapes = []

    def predict(self, rgb):
        self.shapes.append(rgb.shape)
        return []


def test_with_no_enhancer_an_openpose_network_fits_the_frame_as_decoded():
    """One resampling, not two (benchmarks/stream/run_losses.py): the frame reaches the network
    as decoded; an enhancer or a work_size asked for still gets the fitted frame."""
    for enhancer, work_size, expected in (("none", None, (240, 320, 3)), ("clahe", None, (120, 160, 3)),
                                          ("none", (160, 120), (120, 160, 3))):
        est = SizeRecorder()
        results = list(Pipeline(enhancer=enhancer, backend=est, work_size=work_size, box="fixed")
                       .stream(ListSource(3, size=(240, 320))))
        assert len(results) == 3 and set(est.shapes[-3:]) == {expected}, (enhancer, work_size, est.shapes)   # (after the warm-up)
        assert results[0].work_scale == 320 / expected[1]


def test_show_draws_a_frame_handed_over_as_decoded_at_most_its_long_side():
    from test_tracking import person_at

    from shadowpose.stream.pipeline import SHOW_LONG_SIDE

    class Boxed(SizeRecorder):
        def predict(self, rgb):
            return [person_at(600, 300)]

    r = list(Pipeline(enhancer="none", backend=Boxed(), box="fixed", keep_images=True)
             .stream(ListSource(2, size=(720, 1280))))[-1]
    assert r.work_scale == 1.0
    assert show_canvas(r).shape == (SHOW_LONG_SIDE * 720 // 1280, SHOW_LONG_SIDE, 3)
    assert show_canvas(r, show_image=True).shape == (SHOW_LONG_SIDE * 720 // 1280, SHOW_LONG_SIDE, 3)
