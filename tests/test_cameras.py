"""Several cameras in one run (issue 39): the same keypoints as one run per camera, ids unique
across cameras, per-camera files, a fair share for a slow camera, a frame-rate cap, a camera
that fails while the others go on, and bad input refused before any camera opens."""

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from shadowpose.cli import main
from shadowpose.errors import InputError
from shadowpose.stream.cameras import (MAX_CAMERAS, CameraSpec, MultiSource, parse_sources, read_cameras_file)
from shadowpose.stream.pipeline import SCHEMA_PATH, Pipeline
from shadowpose.stream.sources import Frame, FrameSource

from test_stream import FakeEstimator, ListSource, crossing


def records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def without_ids(record: dict) -> list:
    return [{k: v for k, v in p.items() if k != "id"} for p in record["people"]]


def test_two_cameras_give_each_camera_the_keypoints_of_its_own_run(film_video, second_film_video, tmp_path,
                                                                    openpose_model_path):
    import jsonschema

    both = tmp_path / "{camera}.jsonl"
    assert main(["run", "--source", f"door={film_video}", "--source", str(second_film_video),
                 "--jsonl", str(both), "--camera-fov", "60"]) == 0
    merged = tmp_path / "all.jsonl"
    assert main(["run", "--source", f"door={film_video}", "--source", str(second_film_video),
                 "--jsonl", str(merged), "--camera-fov", "60"]) == 0
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text()))
    ids_by_camera = {}
    for name, video in (("door", film_video), ("hall", second_film_video)):
        alone = tmp_path / f"alone_{name}.jsonl"
        assert main(["run", "--source", str(video), "--jsonl", str(alone), "--camera-fov", "60"]) == 0
        mine, theirs = records(tmp_path / f"{name}.jsonl"), records(alone)
        assert len(mine) == len(theirs) == 12
        assert all(r["camera"] == name for r in mine) and theirs[0]["camera"] == Path(video).stem
        assert [r["frame"] for r in mine] == list(range(12))
        assert [without_ids(r) for r in mine] == [without_ids(r) for r in theirs]   # signals included
        assert sum(len(r["people"]) for r in mine) >= 10
        for r in mine:
            validator.validate(r)
        ids_by_camera[name] = {p["id"] for r in mine for p in r["people"]}
    assert not ids_by_camera["door"] & ids_by_camera["hall"]   # ids unique across the cameras
    together = records(merged)
    assert sorted(r["camera"] for r in together) == ["door"] * 12 + ["hall"] * 12


def test_cameras_file_names_sources_and_gives_each_camera_its_own_signals(film_video, second_film_video, tmp_path,
                                                                         openpose_model_path):
    cameras = tmp_path / "rooms.toml"
    cameras.write_text(f'[[camera]]\nname = "kitchen"\nsource = "{film_video}"\ncamera_fov = 60\n\n'
                       f'[[camera]]\nname = "hall"\nsource = "{second_film_video}"\nmax_fps = 5\n')
    out = tmp_path / "run.jsonl"
    assert main(["run", "--cameras", str(cameras), "--jsonl", str(out)]) == 0
    rs = records(out)
    kitchen = [r for r in rs if r["camera"] == "kitchen"]
    hall = [r for r in rs if r["camera"] == "hall"]
    assert len(kitchen) == 12 and len(hall) == 6          # 10 frames/s capped at 5
    assert [r["frame"] for r in hall] == [0, 2, 4, 6, 8, 10]
    assert any(p["distance"] is not None for r in kitchen for p in r["people"])   # its lens is known
    assert all(p["distance"] is None for r in hall for p in r["people"])         # this one's is not


def test_a_camera_that_cannot_open_is_left_out_and_the_others_run(film_video, tmp_path, capsys, openpose_model_path):
    out = tmp_path / "run.jsonl"
    assert main(["run", "--source", str(film_video), "--source", "porch=http://127.0.0.1:9/x.mjpg",
                 "--retries", "0", "--jsonl", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: camera 'porch' left out" in err and "Traceback" not in err
    assert {r["camera"] for r in records(out)} == {Path(film_video).stem} and len(records(out)) == 12


class FailingSource(FrameSource):
    """A camera unplugged after ``n`` frames."""

    live = False

    def __init__(self, n):
        super().__init__("failing")
        self.n = n

    def __iter__(self):
        for i in range(self.n):
            yield Frame(i, i / 30, np.full((120, 160, 3), i, np.uint8), captured=time.perf_counter())
        raise OSError("device unplugged")


def test_a_camera_that_fails_ends_with_a_warning_while_the_others_go_on(capsys):
    src = MultiSource([(CameraSpec("a", "a"), FailingSource(3)), (CameraSpec("b", "b"), ListSource(40))])
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(crossing), work_size=(160, 120))
    results = list(pipe.stream(src))
    assert sum(r.camera == "a" for r in results) == 3 and sum(r.camera == "b" for r in results) == 40
    assert "camera 'a' stopped: device unplugged" in capsys.readouterr().err
    summary = pipe.stats.summary()["cameras"]
    assert summary["a"]["error"] == "device unplugged" and summary["b"]["frames"] == 40
    assert "camera a: 3 frames" in pipe.stats.line()


def test_ids_are_unique_across_cameras_and_each_camera_tracks_on_its_own():
    src = MultiSource([(CameraSpec("a", "a"), ListSource(30)), (CameraSpec("b", "b"), ListSource(30))])
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(crossing), work_size=(160, 120))
    results = list(pipe.stream(src))
    ids = {name: {i for r in results if r.camera == name for i in r.ids} for name in "ab"}
    assert len(ids["a"]) == len(ids["b"]) == 2 and not ids["a"] & ids["b"]
    alone = list(Pipeline(enhancer="none", backend=FakeEstimator(crossing), work_size=(160, 120))
                 .stream(ListSource(30)))
    for name in "ab":   # the same tracks as a camera alone: its ids renumbered, nothing else
        mine = [r for r in results if r.camera == name]
        rename = dict(zip(sorted(ids[name]), sorted({i for r in alone for i in r.ids})))
        assert [[rename[i] for i in r.ids] for r in mine] == [r.ids for r in alone]


def test_a_slow_camera_gets_its_turn_beside_a_fast_one():
    # a 200 frames/s camera and a 10 frames/s one, a pipeline that does 40 frames/s: the slow camera
    # must not wait behind the fast one's frames
    fast = ListSource(400, live=True, period=0.005)
    slow = ListSource(20, live=True, period=0.1)
    src = MultiSource([(CameraSpec("fast", "f"), fast), (CameraSpec("slow", "s"), slow)])
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(delay=0.025), work_size=(160, 120), pose_workers=1)
    results = list(pipe.stream(src))
    per = pipe.stats.summary()["cameras"]
    # (of 20; a queue shared by both cameras would give the slow one about 20 x 40/200 = 4)
    assert per["slow"]["frames"] >= 16, per
    assert per["fast"]["dropped"] > 50, per
    slow_latency = [r.latency_ms["total"] for r in results if r.camera == "slow"]
    assert np.median(slow_latency) < 300, slow_latency


def test_closing_early_leaves_no_threads():
    before = threading.active_count()
    src = MultiSource([(CameraSpec("a", "a"), ListSource(100)), (CameraSpec("b", "b"), ListSource(100, live=True))])
    pipe = Pipeline(enhancer="none", backend=FakeEstimator(), work_size=(160, 120))
    for n, _ in enumerate(pipe.stream(src)):
        if n == 5:
            break
    time.sleep(0.3)
    assert threading.active_count() == before


def test_named_sources_and_their_checks(tmp_path):
    video = tmp_path / "kitchen.mp4"
    video.write_bytes(b"")
    specs = parse_sources([str(video), "porch=rtsp://10.0.0.2/s?a=1", "0"])
    assert [(s.name, s.source) for s in specs] == [("kitchen", str(video)), ("porch", "rtsp://10.0.0.2/s?a=1"),
                                                   ("camera0", "0")]
    with pytest.raises(InputError, match="two cameras are named 'kitchen'"):
        parse_sources([str(video), f"kitchen={tmp_path / 'other.mp4'}"])
    with pytest.raises(InputError, match="camera 'b': the same source as camera 'a'"):
        parse_sources([f"a={video}", f"b={tmp_path / '.' / 'kitchen.mp4'}"])
    with pytest.raises(InputError, match="'front door'.*letters, digits"):
        parse_sources(["front door=rtsp://x/y", "0"])
    with pytest.raises(InputError, match=f"at most {MAX_CAMERAS}"):
        parse_sources([str(k) for k in range(MAX_CAMERAS + 1)])


@pytest.mark.parametrize("text, message", [
    ('[[camera]]\nname = "a"\nsource = "0"\nlayers = 2\n', "camera 'a': unknown key 'layers'"),
    ('[[camera]]\nname = "a"\n', "camera 'a': needs source"),
    ('[[camera]]\nname = "a b"\nsource = "0"\n', "name 'a b'"),
    ('[[camera]]\nname = "a"\nsource = "0"\nmax_fps = 0\n', "camera 'a': max_fps must be"),
    ('[[camera]]\nname = "a"\nsource = "0"\n[[camera]]\nname = "a"\nsource = "1"\n', "two cameras are named 'a'"),
    ('[[camera]]\nname = "a"\nsource = "0"\n[[camera]]\nname = "b"\nsource = "0"\n', "the same source as camera 'a'"),
    ('cameras = 2\n', "unknown key 'cameras'"),
    ('[[camera]\n', "not valid TOML"),
])
def test_a_bad_cameras_file_is_one_line_before_any_camera_opens(tmp_path, capsys, text, message):
    path = tmp_path / "cameras.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        read_cameras_file(path)
    out = tmp_path / "out.jsonl"
    assert main(["run", "--cameras", str(path), "--jsonl", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"shadowpose: error: {path}") and not out.exists()


@pytest.mark.parametrize("extra, message", [
    (["--camera", "x"], "--camera names one camera"),
    (["--show"], "--show shows one camera"),
    (["--mcap", "x.mcap"], "put {camera} in the path"),
    (["--mcap-json", "x.mcap"], "put {camera} in the path"),
    (["--camera-fov", "300"], "field of view"),
])
def test_options_that_take_one_camera_or_bad_values_stop_before_any_camera_opens(film_video, second_film_video,
                                                                                 tmp_path, capsys, extra, message):
    out = tmp_path / "out.jsonl"
    assert main(["run", "--source", str(film_video), "--source", str(second_film_video), "--jsonl", str(out),
                 *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not out.exists()


def test_a_bad_signals_option_of_one_camera_names_it(film_video, tmp_path, capsys):
    cameras = tmp_path / "c.toml"
    cameras.write_text(f'[[camera]]\nname = "door"\nsource = "{film_video}"\ncamera_tilt = 95\n')
    assert main(["run", "--cameras", str(cameras)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camera 'door'" in err[0] and "tilt" in err[0]


def test_a_camera_with_its_own_network_gets_that_networks_keypoints(film_video, second_film_video, tmp_path,
                                                                     openpose_model_path):
    cameras = tmp_path / "rooms.toml"
    cameras.write_text(f'[[camera]]\nname = "door"\nsource = "{film_video}"\nbackend = "openpose-film"\n\n'
                       f'[[camera]]\nname = "hall"\nsource = "{second_film_video}"\n')
    assert main(["run", "--cameras", str(cameras), "--jsonl", str(tmp_path / "{camera}.jsonl")]) == 0
    for name, video, backend in (("door", film_video, "openpose-film"), ("hall", second_film_video, None)):
        alone = tmp_path / f"alone_{name}.jsonl"
        assert main(["run", "--source", str(video), "--jsonl", str(alone),
                     *(["--backend", backend] if backend else [])]) == 0
        assert [without_ids(r) for r in records(tmp_path / f"{name}.jsonl")] == [without_ids(r) for r in records(alone)]
    six, two = records(tmp_path / "alone_door.jsonl"), []
    assert main(["run", "--source", str(film_video), "--jsonl", str(tmp_path / "fast.jsonl")]) == 0
    two = records(tmp_path / "fast.jsonl")
    assert [without_ids(r) for r in six] != [without_ids(r) for r in two]   # (the two networks differ)


def test_a_bad_backend_of_one_camera_names_it(tmp_path, capsys):
    cameras = tmp_path / "c.toml"
    cameras.write_text('[[camera]]\nname = "door"\nsource = "0"\nbackend = "openpose-nope"\n')
    assert main(["run", "--cameras", str(cameras)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camera 'door': backend" in err[0]


def test_a_cameras_own_calibration_replaces_the_commands_lens(film_video, second_film_video, tmp_path,
                                                              openpose_model_path):
    from shadowpose.stream.cameras import camera_signal_options

    assert camera_signal_options({"camera_fov": 60, "camera_info": None, "camera_height": 1.2},
                                 {"camera_info": "c.yaml"}) == {"camera_height": 1.2, "camera_info": "c.yaml"}
    assert camera_signal_options({"camera_fov": 60}, {"camera_tilt": 5}) == {"camera_fov": 60, "camera_tilt": 5}
    (tmp_path / "door.yaml").write_text(
        "image_width: 320\nimage_height: 240\ncamera_name: door\n"
        "camera_matrix: {rows: 3, cols: 3, data: [300, 0, 160, 0, 300, 120, 0, 0, 1]}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")
    cameras = tmp_path / "rooms.toml"
    cameras.write_text(f'[[camera]]\nname = "door"\nsource = "{film_video}"\ncamera_info = "door.yaml"\n\n'
                       f'[[camera]]\nname = "hall"\nsource = "{second_film_video}"\n')
    out = tmp_path / "run.jsonl"
    assert main(["run", "--cameras", str(cameras), "--camera-fov", "60", "--jsonl", str(out)]) == 0
    distances = {name: [p["distance"] for r in records(out) if r["camera"] == name for p in r["people"]
                        if p["distance"] is not None] for name in ("door", "hall")}
    # the same person at the same size: a 300 px focal length (57° across 320 px) against the 60° lens
    assert distances["door"] and distances["hall"]
    assert np.median(distances["door"]) != pytest.approx(np.median(distances["hall"]), rel=1e-3)


def test_openpose_files_are_named_by_source_alone_and_by_camera_with_several(film_video, second_film_video, tmp_path,
                                                                              openpose_model_path):
    assert main(["run", "--source", str(film_video), "--openpose-json", str(tmp_path / "one"), "--max-frames", "2"]) == 0
    assert sorted(p.name for p in (tmp_path / "one").iterdir())[0] == f"{Path(film_video).stem}_000000000000_keypoints.json"
    assert main(["run", "--source", f"door={film_video}", "--source", f"hall={second_film_video}",
                 "--openpose-json", str(tmp_path / "two")]) == 0
    names = sorted(p.name for p in (tmp_path / "two").iterdir())
    assert len(names) == 24 and names[0] == "door_000000000000_keypoints.json" and names[-1].startswith("hall_")


def test_a_camera_is_finished_once_every_frame_it_delivered_has_come_out():
    src = MultiSource([(CameraSpec("a", "a"), ListSource(5)), (CameraSpec("b", "b"), ListSource(3))])
    frames = list(src)
    assert [f.camera for f in frames].count("a") == 5
    assert src.finished({"a": 5, "b": 2}) == {"a": None} and src.finished({"a": 5, "b": 3}) == {"a": None, "b": None}
    src.close()
    src.close()   # (once)


def test_a_cameras_option_of_the_wrong_type_is_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[[camera]]\nname = "a"\nsource = "0"\ncamera_fov = "70"\n')
    with pytest.raises(InputError, match="camera 'a': camera_fov must be a number"):
        read_cameras_file(path)
