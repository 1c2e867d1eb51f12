"""The ROS 1 node (`shadowpose ros`, shadowpose.stream.ros).

The message and conversion tests need no ROS; the ones that build messages need genpy, and
the integration test a real roscore (Debian: ros-core python3-rospy python3-genpy
python3-sensor-msgs python3-visualization-msgs; `.ci/run` installs them). They skip with the
reason where ROS is absent.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.pose.keypoints import COCO18_NAMES, REP155_NAMES, REP155_TO_COCO18_INDEX
from shadowpose.stream import ros

import procs

#: md5sums of ROS4HRI's hri_msgs 0.9.0 (github.com/ros4hri/hri_msgs, ROS 1 branch), computed
#: with genpy from its .msg files: the shipped definitions must give the same, or nodes
#: built against the real package refuse the connection.
ROS4HRI_MD5 = {"IdsList": "84a63f55b5676f78b625e8a8bb809fe5", "Skeleton2D": "efedc2dc59671380a1d9b497f0740be4",
               "NormalizedPointOfInterest2D": "eb224da30b2d872f41cf40e039cdb0d6",
               "NormalizedRegionOfInterest2D": "33eb96af02d4b1dd1457132b5c2149c2",
               # computed with genpy from ROS4HRI's own definitions (hri_msgs msg/*.msg)
               "BodyPosture": "52f95070a71954a985e0ab92dd4d4eb9", "Gesture": "c64cc745a3c18d0a7abe6aed5be4f345",
               "EngagementLevel": "98693df082bea7da40fa598b187373d9"}


def _ros_missing() -> str | None:
    if shutil.which("roscore") is None:
        return "ROS 1 is not installed (no roscore; Debian: apt install ros-core python3-rospy python3-genpy)"
    try:
        ros.import_rospy()
        import genpy  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except (InputError, ImportError) as exc:
        return f"ROS 1's Python packages are missing: {exc}"
    return None


needs_ros = pytest.mark.skipif(_ros_missing() is not None, reason=str(_ros_missing()))


def _coco18_name(rep155: str) -> str:
    side, _, part = rep155.partition("_")
    if side in ("LEFT", "RIGHT"):
        return side[0] + part.title()
    return rep155.title()


def test_rep155_joints_are_the_coco18_parts_of_the_same_name():
    assert len(REP155_TO_COCO18_INDEX) == len(REP155_NAMES) == 18
    assert sorted(REP155_TO_COCO18_INDEX) == list(range(18))
    for rep, coco in zip(REP155_NAMES, REP155_TO_COCO18_INDEX):
        assert COCO18_NAMES[coco] == _coco18_name(rep), rep
    # the difference that matters: REP-155 puts the left eye / ear first
    assert REP155_NAMES[14] == "LEFT_EYE" and COCO18_NAMES[14] == "REye"


def test_the_shipped_skeleton_definition_has_the_joint_codes_of_the_table():
    text = (ros.MSG_DIR / "Skeleton2D.msg").read_text()
    codes = {name: int(value) for name, value in re.findall(r"^uint8 (\w+) = (\d+)$", text, re.M)}
    assert codes == {name: i for i, name in enumerate(REP155_NAMES)}


def _image(rgb: np.ndarray, encoding: str, pad: int = 0) -> SimpleNamespace:
    if encoding == "mono8":
        px = rgb[:, :, :1]
    elif encoding.startswith("bgr"):
        px = rgb[:, :, ::-1]
    else:
        px = rgb
    if encoding.endswith("a8"):
        px = np.concatenate([px, np.full(px.shape[:2] + (1,), 255, np.uint8)], axis=2)
    h, w, c = px.shape
    rows = np.zeros((h, w * c + pad), np.uint8)
    rows[:, : w * c] = px.reshape(h, w * c)
    return SimpleNamespace(height=h, width=w, step=w * c + pad, encoding=encoding, data=rows.tobytes())


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8", "mono8"])
def test_images_of_every_8bit_encoding_read_as_rgb(encoding):
    rgb = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    out = ros.image_to_rgb(_image(rgb, encoding, pad=3))
    expected = np.repeat(rgb[:, :, :1], 3, axis=2) if encoding == "mono8" else rgb
    assert out.dtype == np.uint8 and out.shape == (5, 7, 3)
    np.testing.assert_array_equal(out, expected)


def test_an_unreadable_image_is_one_clear_error():
    rgb = np.zeros((4, 4, 3), np.uint8)
    bayer = _image(rgb, "bgr8")
    bayer.encoding = "bayer_rggb8"
    with pytest.raises(InputError, match="encoding 'bayer_rggb8' is not supported"):
        ros.image_to_rgb(bayer)
    short = _image(rgb, "rgb8")
    short.data = short.data[:-5]
    with pytest.raises(InputError, match="needs 48 bytes, has 43"):
        ros.image_to_rgb(short)


def test_skeleton_points_are_normalised_in_rep155_order():
    kp = np.zeros((18, 3), np.float32)
    kp[0] = (320, 120, 0.9)     # nose
    kp[14] = (300, 100, 0.8)    # REye (COCO-18 14) → RIGHT_EYE (REP-155 15)
    kp[15] = (340, 100, 0.7)    # LEye → LEFT_EYE (14)
    kp[4] = (700, -5, 0.5)      # outside the image: clipped
    pts = ros.skeleton_points(kp, 640, 480)
    np.testing.assert_allclose(pts[0], (0.5, 0.25, 0.9), atol=1e-6)
    np.testing.assert_allclose(pts[14], (340 / 640, 100 / 480, 0.7), atol=1e-6)
    np.testing.assert_allclose(pts[15], (300 / 640, 100 / 480, 0.8), atol=1e-6)
    np.testing.assert_allclose(pts[4], (1.0, 0.0, 0.5), atol=1e-6)
    assert not pts[1].any()   # missing: (0, 0, 0)
    assert ros.body_box(kp, 640, 480) == pytest.approx((300 / 640, 0.0, 1.0, 120 / 480, (0.9 + 0.8 + 0.7 + 0.5) / 4))
    assert ros.body_box(np.zeros((18, 3)), 640, 480) == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_without_ros_or_a_master_the_node_says_so_in_one_line(tmp_path, capsys):
    from shadowpose.cli import main

    with socket.socket() as s:   # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    old = os.environ.get("ROS_MASTER_URI")
    os.environ["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}"
    try:
        assert main(["ros", "--topic", "/camera/image_raw"]) == 2
    finally:
        if old is None:
            os.environ.pop("ROS_MASTER_URI")
        else:
            os.environ["ROS_MASTER_URI"] = old
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    expected = "no ROS master at" if _ros_missing() is None else "ROS 1 (rospy) is not installed"
    assert expected in err[0] and "Traceback" not in err[0]


@needs_ros
def test_the_generated_hri_msgs_are_ros4hri_s():
    msgs = ros.hri_msgs()
    for name, md5 in ROS4HRI_MD5.items():
        cls = getattr(msgs, name)
        assert cls._type == f"hri_msgs/{name}" and cls._md5sum == md5
    from std_msgs.msg import Header

    kp = np.zeros((18, 3), np.float32)
    kp[1] = (10, 20, 1.0)
    msg = ros.skeleton_message(kp, 100, 100, Header(frame_id="cam"))
    assert len(msg.skeleton) == 18 and msg.skeleton[1].x == pytest.approx(0.1) and msg.skeleton[0].c == 0
    assert msgs.Skeleton2D.LEFT_EYE == 14 and msgs.Skeleton2D.RIGHT_EAR == 17
    tf = ros.tf_message()
    assert tf._type == "tf2_msgs/TFMessage" and tf._md5sum == "94810edda583a504dfda3829e70d7eec"   # tf2_msgs' own


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ros_env(tmp_path) -> dict:
    """The environment of a test's own master on a free port (and of the nodes that use it)."""
    return {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{_free_port()}", "ROS_HOSTNAME": "127.0.0.1",
            "ROS_HOME": str(tmp_path / "ros_home")}


def _start_roscore(env: dict) -> subprocess.Popen:
    """roscore on ``env``'s port, once its master answers; stop it with :func:`_stop_roscore`
    (its rosmaster and rosout leave its process group: procs finds them by their mark)."""
    import xmlrpc.client

    core = procs.start(["roscore", "-p", env["ROS_MASTER_URI"].rsplit(":", 1)[1]], env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    while True:
        try:
            xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getPid("/test")
            return core
        except OSError:
            if time.monotonic() > deadline or core.poll() is not None:
                procs.stop(core, signal.SIGKILL, grace_s=0)
                pytest.fail("roscore did not start within 30 s")
            time.sleep(0.3)


def _stop_roscore(core: subprocess.Popen) -> None:
    """Ctrl-C, as a terminal would (roslaunch then stops the master and rosout), then SIGKILL
    to all three after 15 s; once stopped, again is nothing."""
    procs.stop(core, signal.SIGINT, grace_s=15)


@pytest.fixture
def roscore(tmp_path):
    env = _ros_env(tmp_path)
    core = _start_roscore(env)
    try:
        yield env
    finally:
        _stop_roscore(core)


@needs_ros
def test_the_node_publishes_ros4hri_bodies_from_a_covered_camera_topic(roscore, tmp_path):
    from shadowpose.demo import demo_image
    from shadowpose.film import simulate
    from shadowpose.stream.pipeline import Pipeline

    frame = simulate(demo_image(), layers=2, rng=0)
    np.save(tmp_path / "frames.npy", frame[None])
    with procs.started([sys.executable, "-m", "shadowpose.cli", "ros", "--topic", "/camera/image_raw", "--no-smooth",
                        "--camera-fov", "60"],
                       stop_signal=signal.SIGINT, env=roscore, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True) as node:
        try:
            probe = procs.run([sys.executable, Path(__file__).with_name("ros_probe.py"), tmp_path / "frames.npy",
                               tmp_path / "got.json", "--timeout", "120"],
                              env=roscore, capture_output=True, text=True, timeout=200)
            assert probe.returncode == 0, probe.stderr[-2000:]
        finally:
            node.send_signal(signal.SIGINT)   # Ctrl-C: the node leaves the graph and prints its summary
            out, err = node.communicate(timeout=60)
    assert node.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "shadowpose ros: " in err and "frames in" in err
    got = json.loads((tmp_path / "got.json").read_text())

    # the node advertises bodies and markers, and no image of any kind
    topics = got["node_topics"]
    assert topics.get(ros.TRACKED_TOPIC) == "hri_msgs/IdsList"
    assert topics.get("/shadowpose/markers") == "visualization_msgs/MarkerArray"
    assert any(t.endswith("/skeleton2d") and v == "hri_msgs/Skeleton2D" for t, v in topics.items())
    assert any(t.endswith("/roi") and v == "hri_msgs/NormalizedRegionOfInterest2D" for t, v in topics.items())
    assert not set(topics.values()) & set(got["image_types"])
    assert set(topics.values()) <= {"hri_msgs/IdsList", "hri_msgs/Skeleton2D", "hri_msgs/NormalizedRegionOfInterest2D",
                                    "visualization_msgs/MarkerArray", "rosgraph_msgs/Log", "hri_msgs/BodyPosture",
                                    "hri_msgs/Gesture", "hri_msgs/EngagementLevel", "geometry_msgs/PointStamped",
                                    "geometry_msgs/TwistStamped", "std_msgs/String", "tf2_msgs/TFMessage"}
    # the signals: each body's position, velocity, posture, gesture; its person's engagement and link
    body = next(t.split("/")[3] for t in topics if t.endswith("/skeleton2d"))
    assert topics.get(ros.POSITION_TOPIC.format(id=body)) == "geometry_msgs/PointStamped"
    assert topics.get(ros.VELOCITY_TOPIC.format(id=body)) == "geometry_msgs/TwistStamped"
    assert topics.get(ros.POSTURE_TOPIC.format(id=body)) == "hri_msgs/BodyPosture"
    assert topics.get(ros.ENGAGEMENT_TOPIC.format(id=body)) == "hri_msgs/EngagementLevel"
    assert topics.get(ros.PERSON_BODY_TOPIC.format(id=body)) == "std_msgs/String"
    assert topics.get(ros.PERSONS_TRACKED_TOPIC) == "hri_msgs/IdsList"
    assert topics.get("/tf") == "tf2_msgs/TFMessage"        # body_<id> frames (a position came)

    # one person, tracked under one id, on its skeleton topic, stamped with its image's time
    ids = [t["ids"] for t in got["tracked"] if t["ids"]]
    assert ids and all(len(i) == 1 for i in ids) and len({i[0] for i in ids}) == 1
    skeletons = got["skeletons"]
    assert len(skeletons) >= 3
    first = skeletons[0]
    assert first["topic"] == ros.SKELETON_TOPIC.format(id=ids[0][0]) and first["frame_id"] == "film_camera"
    assert all(s["stamp"] in got["sent_stamps"] for s in skeletons)

    # the joints are the pipeline's keypoints, normalised, in REP-155's order
    result = next(iter(Pipeline(smooth=False).stream([frame])))
    expected = ros.skeleton_points(result.people[0].keypoints, frame.shape[1], frame.shape[0])
    np.testing.assert_allclose(np.array(first["points"]), expected, atol=2e-3)
    assert (expected[:, 2] > 0).sum() >= 8   # a person, not a stray part (at run's default box)
    roi = got["rois"][0]
    assert roi["topic"] == ros.ROI_TOPIC.format(id=ids[0][0])
    np.testing.assert_allclose(roi["box"], ros.body_box(result.people[0].keypoints, frame.shape[1], frame.shape[0]),
                               atol=2e-3)

    # rviz: a DELETEALL, then limbs (LINE_LIST), joints (SPHERE_LIST) and the id as text
    drawn = [m for m in got["markers"] if 5 in m["types"]]
    assert drawn and drawn[0]["types"] == [0, 5, 7, 9] and drawn[0]["points"][1] >= 2 * 7   # seven limbs or more
    assert drawn[0]["texts"][3] == ids[0][0]


def _published_by(env: dict, node: str) -> set[str]:
    import xmlrpc.client

    try:
        code, _, (publishers, _, _) = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getSystemState("/test")
    except OSError:
        return set()
    return {topic for topic, nodes in publishers if node in nodes}


def _frames_node(tmp_path) -> list:
    """A `shadowpose ros` node on three small frames played in a loop (no topic to feed)."""
    from shadowpose.io import write_image

    for i in range(3):
        write_image(tmp_path / "frames" / f"f{i}.png", np.full((48, 64, 3), 60 * i, np.uint8))
    return [sys.executable, "-m", "shadowpose.cli", "ros", "--source", tmp_path / "frames", "--loop", "--fps", "5",
            "--enhancer", "none", "--backend", "openpose", "--threads", "1"]


def _wait_registered(env: dict, node: subprocess.Popen, timeout_s: float = 90) -> None:
    deadline = time.monotonic() + timeout_s
    while ros.TRACKED_TOPIC not in _published_by(env, "/shadowpose"):
        assert node.poll() is None and time.monotonic() < deadline, "the node did not start"
        time.sleep(0.3)


@needs_ros
def test_the_node_waits_for_a_restarted_roscore_and_registers_again(tmp_path):
    """roscore stopped and started again mid-run (decided: wait and reconnect): the node says
    so in one line each way, and the new master knows its topics, so new subscribers find it."""
    env = _ros_env(tmp_path)
    core = _start_roscore(env)
    try:
        with procs.started(_frames_node(tmp_path), stop_signal=signal.SIGINT, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True) as node:
            try:
                _wait_registered(env, node)
                _stop_roscore(core)   # roscore goes; another answers on the same port
                time.sleep(3)
                assert node.poll() is None, "the node must wait for the master"
                core = _start_roscore(env)
                deadline = time.monotonic() + 20
                while ros.TRACKED_TOPIC not in _published_by(env, "/shadowpose"):
                    assert time.monotonic() < deadline, "the node did not register with the new master"
                    time.sleep(0.3)
            finally:
                node.send_signal(signal.SIGINT)
                _, err = node.communicate(timeout=60)
    finally:
        _stop_roscore(core)
    assert node.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.count("the ROS master at") == 1 and err.count("the ROS master is back") == 1, err


@needs_ros
@pytest.mark.parametrize("master", ["killed", "frozen"])
def test_the_node_stops_within_2_s_of_sigterm_whatever_its_master_does(tmp_path, master):
    """Issue 38: rospy's calls to the master have no timeout, and a node whose master had gone
    took over 3 s to stop; one whose master hangs (stopped: it takes connections, never
    answers) never stopped. Either way SIGTERM stops it, 143, within 2 s, its summary printed."""
    import xmlrpc.client

    env = _ros_env(tmp_path)
    core = _start_roscore(env)
    master_pid = None
    try:
        with procs.started(_frames_node(tmp_path), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           text=True) as node:
            _wait_registered(env, node)
            master_pid = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getPid("/test")[2]
            os.kill(master_pid, signal.SIGKILL if master == "killed" else signal.SIGSTOP)
            time.sleep(1.5)   # the node's watch polls the master once a second: it has noticed, or hangs on it
            assert node.poll() is None, "the node must outlast its master"
            sent = time.monotonic()
            node.send_signal(signal.SIGTERM)
            _, err = node.communicate(timeout=30)
            stopped_s = time.monotonic() - sent
    finally:
        if master == "frozen" and master_pid is not None:
            with contextlib.suppress(ProcessLookupError):   # a stopped master would not take roslaunch's Ctrl-C
                os.kill(master_pid, signal.SIGKILL)
        _stop_roscore(core)
    assert node.returncode == 143, err
    print(f"the node stopped {stopped_s:.2f} s after SIGTERM, its master {master}")   # (pytest -s shows it)
    assert stopped_s < 2.0, f"the node took {stopped_s:.2f} s to stop: {err}"
    assert "Traceback" not in err and "frames in" in err, err
    if master == "frozen":
        assert "no answer from the ROS master" in err, err


@needs_ros
def test_one_node_publishes_the_bodies_of_two_cameras_each_in_its_own_frame(roscore, tmp_path):
    from shadowpose.demo import demo_image
    from shadowpose.film import simulate
    from shadowpose.io import write_image

    for name, shift in (("door", 0), ("hall", 40)):
        write_image(tmp_path / name / "f0.png", simulate(np.roll(demo_image(), shift, axis=1), layers=2, rng=0))
    with procs.started([sys.executable, "-m", "shadowpose.cli", "ros", "--source", f"door={tmp_path / 'door'}",
                        "--source", f"hall={tmp_path / 'hall'}", "--loop", "--fps", "5", "--no-smooth"],
                       stop_signal=signal.SIGINT, env=roscore, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True) as node:
        try:
            probe = procs.run([sys.executable, Path(__file__).with_name("ros_probe.py"), "-", tmp_path / "got.json",
                               "--timeout", "120", "--frame-ids", "door", "hall",
                               "--markers", "/shadowpose/door/markers", "/shadowpose/hall/markers"],
                              env=roscore, capture_output=True, text=True, timeout=200)
            assert probe.returncode == 0, probe.stderr[-2000:]
        finally:
            node.send_signal(signal.SIGINT)
            out, err = node.communicate(timeout=60)
    assert node.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "camera door:" in err and "camera hall:" in err
    got = json.loads((tmp_path / "got.json").read_text())
    frames = {s["topic"].split("/")[3]: s["frame_id"] for s in got["skeletons"]}
    assert set(frames.values()) == {"door", "hall"}            # each camera's bodies in its frame
    # one tracked list holds the bodies of both cameras, ids unique across them (the hall's frame, rolled
    # round, may also show the split person as a second body)
    both = [t["ids"] for t in got["tracked"] if {frames.get(b) for b in t["ids"]} == {"door", "hall"}]
    assert both and len(set(both[-1])) == len(both[-1]) >= 2
    assert "/shadowpose/door/markers" in got["node_topics"] and "/shadowpose/hall/markers" in got["node_topics"]
