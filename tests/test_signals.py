"""The signals layer: geometry on synthetic skeletons with exact truth, each state machine on
keypoint sequences (onset, hysteresis, no trigger on noise), the camera's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.signals import Camera, SignalTracker, load_camera_info, track_signals
from shadowpose.signals.engagement import Engagement, visual_engagement
from shadowpose.signals.heading import estimate_heading
from shadowpose.signals.hysteresis import Debounced, zone
from shadowpose.signals.position import PositionFilter, estimate_depth, locate
from shadowpose.signals.synthetic import Body, line_of_sight_yaw

CAM = Camera.from_fov(70.0, height_m=1.2, tilt_deg=10.0).for_size(640, 480)


@pytest.mark.parametrize("z", [1.5, 2.5, 4.0, 5.5])
def test_distance_within_the_body_size_prior_and_nearly_exact_with_the_floor(z):
    plain = Camera.from_fov(70.0, tilt_deg=10.0).for_size(640, 480)
    for stature in (1.70, 1.88):
        body = Body(stature)
        kp = body.keypoints(CAM, x=0.3, z=z)
        truth = float(np.linalg.norm(body.keypoints(CAM, x=0.3, z=z, world=True)[[2, 5, 8, 11]].mean(axis=0)))
        p, sd = locate(kp, plain)
        # size alone: off by the body's share of stature (1.88 m is 2 sd above the prior's mean), and
        # up to 5 % farther near the camera, where the tilt foreshortens the legs that are still kept
        assert abs(np.linalg.norm(p) / truth - 1.70 / stature) < 0.06, (stature, p, truth)
        # a known camera height: the feet on the floor pull it toward the truth, with less doubt
        p_floor, sd_floor = locate(kp, CAM)
        assert abs(np.linalg.norm(p_floor) - truth) < abs(np.linalg.norm(p) - truth) + 0.01
        assert sd_floor < sd


def test_foreshortened_cues_do_not_push_a_turned_body_away():
    cam = Camera.from_fov(70.0).for_size(640, 480)
    front = estimate_depth(Body().keypoints(cam, 0, 3.0), cam)
    side = estimate_depth(Body().keypoints(cam, 0, 3.0, body_yaw=80), cam)
    assert abs(front.z - 3.0) < 0.15 and abs(side.z - 3.0) < 0.3
    assert "shoulders" not in side.cues   # seen edge-on: far too short, dropped


def test_no_position_from_a_head_alone_or_too_few_pixels():
    cam = Camera.from_fov(70.0).for_size(640, 480)
    kp = np.zeros((18, 3), np.float32)
    kp[0] = (320, 240, 1)
    assert estimate_depth(kp, cam) is None and locate(kp, cam) is None


@pytest.mark.parametrize("yaw", [-75, -40, -10, 0, 15, 45, 70])
def test_head_yaw_from_nose_eyes_ears(yaw):
    cam = Camera.from_fov(70.0).for_size(640, 480)
    kp = Body().keypoints(cam, x=-0.5, z=2.0, body_yaw=yaw * 0.5, head_yaw=yaw * 0.5)
    scale = cam.fx / 2.0
    h = estimate_heading(kp, scale)
    assert h is not None and h.source == "head"
    assert abs(h.yaw - line_of_sight_yaw(-0.5, 2.0, yaw * 0.5, yaw * 0.5)) <= 15, h


def test_shoulders_give_the_size_of_a_turn_but_not_its_sign():
    cam = Camera.from_fov(70.0).for_size(640, 480)
    for yaw in (-50, 50):
        kp = Body().keypoints(cam, 0, 2.5, body_yaw=yaw)
        kp[[0, 14, 15, 16, 17]] = 0
        h = estimate_heading(kp, cam.fx / 2.5)
        assert h.yaw is None and h.source == "shoulders" and abs(h.abs_yaw - 50) < 15
    back = Body().keypoints(cam, 0, 2.5, body_yaw=180)
    back[[0, 14, 15, 16, 17]] = 0
    assert estimate_heading(back, cam.fx / 2.5).abs_yaw > 150


def test_zone_hysteresis_at_the_borders():
    assert zone(None) == "unknown"
    seq, z = [], "unknown"
    for d in (1.0, 1.25, 1.28, 1.31, 1.25, 1.05, 3.55, 3.65, 3.75, 3.55, 3.45):
        z = zone(d, z)
        seq.append(z)
    assert seq == ["personal", "personal", "personal", "social", "social", "personal",
                   "social", "social", "public", "public", "social"]


def test_debounced_adds_exactly_its_dwell_and_ignores_blips():
    d = Debounced(0.2, 0.3)
    states = [d.update(k / 10, k in (3,) or 10 <= k < 20) for k in range(30)]
    assert not any(states[:12]) and all(states[12:22]) and not any(states[23:])


def test_kalman_filter_smooths_and_measures_speed():
    f = PositionFilter()
    rng = np.random.default_rng(0)
    for k in range(60):
        t = k / 10
        truth = np.array([0.0, 0.0, 4.0 - 0.5 * t])
        f.update(t, truth * (1 + rng.normal(0, 0.05)), 0.05 * 4)
    assert abs(f.velocity[2] + 0.5) < 0.15 and abs(f.position[2] - (4.0 - 0.5 * 5.9)) < 0.2


def test_engagement_follows_the_heads_turn_with_hysteresis():
    e = Engagement(window_s=2.0)
    levels = [e.update(k / 10, 5.0, np.array([0, 0, 1.5])) for k in range(40)]
    assert levels[5] == "unknown" and levels[-1] == "engaged" and "engaging" in levels
    away = [e.update(4 + k / 10, 80.0, np.array([0, 0, 1.5])) for k in range(40)]
    assert away[-1] == "disengaged" and "disengaging" in away
    # far away is never engaged, however it looks; a lost head becomes unknown
    assert visual_engagement(0.0, np.array([0, 0, 4.5])) == 0.0
    lost = [e.update(8 + k / 10, None, None) for k in range(30)]
    assert lost[-1] == "unknown"


def _person(t_fn, n=40, fps=10.0, **pose):
    cam = Camera.from_fov(70.0).for_size(640, 480)
    b = Body()
    kps = [b.keypoints(cam, 0.0, 2.5, **t_fn(k / fps)) for k in range(n)]
    return [k / fps for k in range(n)], kps


def test_hand_raised_onset_and_offset_and_both():
    times, kps = _person(lambda t: {"arms": "raised" if 1.0 <= t < 2.5 else "down"})
    sig = track_signals(times, kps, 640, 480)
    both = [("both_hands_raised" in s.gestures) for s in sig]
    assert not any(both[:12]) and all(both[13:25]) and not any(both[29:])
    assert not any("left_hand_raised" in s.gestures for s in sig)   # both, not each


def test_waving_is_found_and_a_still_raised_hand_is_not_waving():
    times, kps = _person(lambda t: {"arms": "wave_right", "phase": 2 * math.pi * 2.0 * t})
    sig = track_signals(times, kps, 640, 480)
    assert any("waving" in s.gestures for s in sig[:12])   # within 1.2 s
    times, kps = _person(lambda t: {"arms": "wave_right", "phase": 0.0})
    assert not any("waving" in s.gestures for s in track_signals(times, kps, 640, 480))


def test_no_gesture_on_keypoint_noise_of_a_standing_person():
    rng = np.random.default_rng(1)
    times, kps = _person(lambda t: {}, n=300)
    noisy = []
    for kp in kps:
        kp = kp.copy()
        kp[:, :2] += rng.normal(0, 3.0, (18, 2))
        kp[rng.random(18) < 0.1] = 0
        noisy.append(kp)
    sig = track_signals(times, noisy, 640, 480)
    assert not any(s.gestures for s in sig)
    assert sum(s.posture == "standing" for s in sig) > 0.9 * len(sig)


def test_arms_crossed_and_pointing():
    times, kps = _person(lambda t: {"arms": "crossed"}, n=20)
    assert "arms_crossed" in track_signals(times, kps, 640, 480)[-1].gestures
    times, kps = _person(lambda t: {"arms": "point", "point_elevation_deg": 90, "point_azimuth_deg": 60}, n=20)
    last = track_signals(times, kps, 640, 480, camera_fov=70.0)[-1]
    assert "pointing" in last.gestures and last.pointing["arm"] == "right"
    assert last.pointing["direction"] is not None


def test_sitting_standing_lying_and_a_fall_and_a_long_lie():
    times, kps = _person(lambda t: {"posture": "sitting" if t >= 2 else "standing"})
    postures = [s.posture for s in track_signals(times, kps, 640, 480)]
    assert postures[15] == "standing" and postures[-1] == "sitting"
    times, kps = _person(lambda t: {"posture": "lying" if t >= 2 else "standing"}, n=80)
    tracker = SignalTracker(long_lie_s=3.0)
    events = []
    for t, kp in zip(times, kps):
        people, ev = tracker.update(t, 640, 480, [7], [kp])
        events += [(round(t, 1), e["event"]) for e in ev]
    names = [e for _, e in events]
    assert "fall" in names and "long_lie" in names
    fall_t = dict((e, t) for t, e in events)["fall"]
    assert 2.0 <= fall_t <= 2.7 and dict((e, t) for t, e in events)["long_lie"] <= fall_t + 3.1


def test_camera_checks_are_one_line_errors(tmp_path):
    for bad in (10.0, 170.0):
        with pytest.raises(InputError, match="--camera-fov"):
            Camera.from_fov(bad)
    with pytest.raises(InputError, match="--camera-height"):
        Camera.from_fov(70.0, height_m=12.0)
    with pytest.raises(InputError, match="floor is out of view"):
        Camera.from_fov(70.0, height_m=1.0, tilt_deg=-40.0)
    with pytest.raises(InputError, match="need the camera's intrinsics"):
        SignalTracker(camera_height=1.0)
    with pytest.raises(InputError, match="--long-lie-s"):
        SignalTracker(long_lie_s=0.0)
    missing = tmp_path / "none.yaml"
    with pytest.raises(InputError, match="no such calibration file"):
        load_camera_info(missing)
    broken = tmp_path / "broken.yaml"
    broken.write_text("camera_matrix: [1, 2\n")
    with pytest.raises(InputError, match="not a YAML"):
        load_camera_info(broken)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [0,0,0,0,0,0,0,0,1]}\n")
    with pytest.raises(InputError, match="not a camera's"):
        load_camera_info(wrong)


def test_ros_and_opencv_calibrations_read_alike(tmp_path):
    ros = tmp_path / "ros.yaml"
    ros.write_text("image_width: 640\nimage_height: 480\ncamera_name: cam\n"
                   "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 505, 240, 0, 0, 1]}\n"
                   "distortion_model: plumb_bob\n"
                   "distortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.05, 0, 0, 0]}\n")
    import cv2

    cv = tmp_path / "cv.yaml"
    fs = cv2.FileStorage(str(cv), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", np.array([[500, 0, 320], [0, 505, 240], [0, 0, 1]], np.float64))
    fs.write("distortion_coefficients", np.array([[0.1, -0.05, 0, 0, 0]], np.float64))
    fs.release()
    a, b = load_camera_info(ros), load_camera_info(cv)
    assert (a.fx, a.fy, a.cx, a.cy, a.distortion) == (b.fx, b.fy, b.cx, b.cy, b.distortion)
    half = a.for_size(320, 240)
    assert half.fx == 250 and half.cx == pytest.approx(159.75)
    with pytest.raises(InputError, match="another aspect"):
        a.for_size(640, 360)
    # distortion is undone: a distorted point maps back to the pinhole's
    pts = np.array([[600.0, 50.0]])
    assert not np.allclose(a.undistort(pts), pts)


def test_the_python_example_in_signals_md_runs(capsys):
    import re

    from conftest import REPO

    blocks = re.findall(r"```python\n(.*?)```", (REPO / "docs" / "SIGNALS.md").read_text(), flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "docs/SIGNALS.md", "exec"), {})
    out = capsys.readouterr().out
    assert "waving (person 1)" in out and "2.0 m (social)" in out and "engaged" in out


@pytest.mark.parametrize("argv, message", [
    (["--camera-height", "1.2"], "need the camera's intrinsics"),
    (["--camera-fov", "200"], "--camera-fov 200"),
    (["--camera-fov", "60", "--camera-tilt", "95"], "--camera-tilt 95"),
    (["--camera-fov", "60", "--camera-height", "1.0", "--camera-tilt", "-40"], "floor is out of view"),
    (["--camera-info", "no_such.yaml"], "no such calibration file"),
    (["--camera-fov", "60", "--long-lie-s", "0"], "--long-lie-s 0"),
])
def test_bad_camera_options_are_one_line_before_anything_opens(argv, message, film_video, tmp_path, capsys):
    from shadowpose.cli import main

    out = tmp_path / "k.jsonl"
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()
    with pytest.raises(SystemExit) as stop:   # argparse's own check: its usage, then the error
        main(["run", "--source", str(film_video), "--jsonl", str(out), "--camera-fov", "nan"])
    assert stop.value.code == 2 and "not a finite number" in capsys.readouterr().err and not out.exists()


def test_run_records_carry_valid_signals_and_say_once_why_metric_fields_are_null(film_video, tmp_path, capsys):
    import json

    import jsonschema

    from shadowpose.cli import main
    from shadowpose.stream.pipeline import SCHEMA_PATH

    validate = jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text())).validate
    for extra, metric in (([], False), (["--camera-fov", "60"], True)):
        out = tmp_path / f"k{metric}.jsonl"
        assert main(["run", "--source", str(film_video), "--jsonl", str(out), *extra]) == 0
        err = capsys.readouterr().err
        assert err.count("no camera intrinsics") == (0 if metric else 1)
        records = [json.loads(line) for line in out.read_text().splitlines()]
        people = [p for r in records for p in r["people"]]
        assert people and all(r["v"] == 3 and isinstance(r["events"], list) for r in records)
        for r in records:
            validate(r)
        assert any(p["distance"] is not None for p in people) == metric
        assert all(p["zone"] == "unknown" for p in people) != metric
    out = tmp_path / "plain.jsonl"
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--no-signals"]) == 0
    plain = [json.loads(line) for line in out.read_text().splitlines()]
    assert all("engagement" not in p for r in plain for p in r["people"])


def test_a_person_too_small_to_read_gets_unknown_never_a_guess():
    cam = Camera.from_fov(70.0).for_size(640, 480)
    kp = Body().keypoints(cam, 0.0, 2.5, arms="raised")
    centre = kp[:, :2].mean(axis=0)
    tiny = kp.copy()
    tiny[:, :2] = centre + (kp[:, :2] - centre) * 0.05   # a person 5 % of their size: a few pixels tall
    sig = track_signals([k / 10 for k in range(20)], [tiny] * 20, 640, 480, camera_fov=70.0)[-1]
    assert sig.posture == "unknown" and sig.gestures == [] and sig.position is None and sig.zone == "unknown"
