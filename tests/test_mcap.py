"""`shadowpose run --mcap` / `--mcap-json`: ROS 2 recordings read back by two independent
readers (mcap-ros2-support's decoder and rosbags), the JSON-schema recording, and a clean
file after SIGTERM. They skip with the reason where a library is absent."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shadowpose.cli import main
from shadowpose.stream.mcap_writer import MARKER_TOPIC, RECORDS_TOPIC, ros2_definition
from shadowpose.stream.rep155 import body_box, skeleton_points
from test_mqtt import frame_folder, validator

from shadowpose.signals.engagement import LEVELS
from shadowpose.signals.posture import POSTURE_CODES

import procs

mcap = pytest.importorskip("mcap", reason="needs the mcap library (pip install mcap)")
mcap_ros2 = pytest.importorskip("mcap_ros2", reason="needs mcap-ros2-support")
rosbags = pytest.importorskip("rosbags", reason="needs the rosbags library (pip install rosbags)")


def read_mcap_ros2(path: Path) -> list[tuple[str, int, object]]:
    """(topic, log time, message) of every message, decoded by mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        return [(channel.topic, message.log_time, msg) for _, channel, message, msg in reader.iter_decoded_messages()]


def read_rosbags(path: Path) -> list[tuple[str, int, object]]:
    """The same with rosbags' reader, which builds its types from the definitions in the file."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


def by_frame(messages: list[tuple[str, int, object]]) -> list[dict[str, object]]:
    """Messages grouped per frame: a frame's messages share one time; the IdsList opens it."""
    frames: list[dict[str, object]] = []
    for topic, _, msg in sorted(messages, key=lambda m: m[1]):
        if topic == "/humans/bodies/tracked":
            frames.append({})
        frames[-1][topic] = msg
    return frames


def check_against_records(messages, records: list[dict], frame_id: str = "camera") -> None:
    """Every frame's messages say what its JSON line says."""
    frames = by_frame(messages)
    assert len(frames) == len(records)
    stamps = []
    for frame, record in zip(frames, records):
        ids = frame["/humans/bodies/tracked"]
        stamp = ids.header.stamp
        stamps.append(stamp.sec * 10**9 + stamp.nanosec)
        assert ids.header.frame_id == frame_id
        prefixes = {body_id[:4] for body_id in ids.ids}
        assert len(prefixes) <= 1 and [int(b[4:]) for b in ids.ids] == [p["id"] for p in record["people"]]
        for body_id, person in zip(ids.ids, record["people"]):
            kp = np.array(person["keypoints"])
            skeleton = frame[f"/humans/bodies/{body_id}/skeleton2d"]
            got = np.array([[p.x, p.y, p.c] for p in skeleton.skeleton])
            assert got.shape == (18, 3)
            np.testing.assert_allclose(got, skeleton_points(kp, record["width"], record["height"]), atol=1e-6)
            roi = frame[f"/humans/bodies/{body_id}/roi"]
            np.testing.assert_allclose([roi.xmin, roi.ymin, roi.xmax, roi.ymax, roi.c],
                                       body_box(kp, record["width"], record["height"]), atol=1e-6)
            assert (skeleton.header.stamp.sec, skeleton.header.stamp.nanosec) == (stamp.sec, stamp.nanosec)
            # the signals: the person's engagement, posture, position as the JSON line has them
            engagement = frame[f"/humans/persons/{body_id}/engagement_status"]
            assert engagement.level == LEVELS.index(person["engagement"])
            if person["posture"] != "unknown":
                assert frame[f"/humans/bodies/{body_id}/posture"].posture == POSTURE_CODES[person["posture"]]
            if person["position"] is not None:
                point = frame[f"/humans/bodies/{body_id}/position"].point
                np.testing.assert_allclose([point.x, point.y, point.z], person["position"], atol=1e-9)
                assert frame[f"/humans/bodies/{body_id}/velocity"].twist.linear.z == pytest.approx(person["velocity"][2])
        assert list(frame["/humans/persons/tracked"].ids) == list(ids.ids)
        placed = [(b, p) for b, p in zip(ids.ids, record["people"]) if p["position"] is not None]
        if placed:   # each body with a position is a TF frame at it
            tf = {t.child_frame_id: t.transform for t in frame["/tf"].transforms}
            for body_id, person in placed:
                move = tf[f"body_{body_id}"]
                np.testing.assert_allclose([move.translation.x, move.translation.y, move.translation.z],
                                           person["position"], atol=1e-9)
                q = [move.rotation.x, move.rotation.y, move.rotation.z, move.rotation.w]
                assert abs(np.linalg.norm(q) - 1) < 1e-9
        markers = frame[MARKER_TOPIC].markers
        assert markers[0].action == 3 and len(markers) == 1 + 3 * len(record["people"])   # DELETEALL, then 3 per body
        for person, (limbs, joints, label) in zip(record["people"], zip(*[iter(markers[1:])] * 3)):
            found = sum(c > 0 for _, _, c in person["keypoints"])
            assert limbs.type == 5 and joints.type == 7 and len(joints.points) == found and label.type == 9
            assert label.text.endswith(str(person["id"])) and all(abs(p.z - 1.0) < 1e-9 for p in joints.points)
    # the stamps are the frames' times: spaced as the video's frames, whatever the pipeline's speed
    np.testing.assert_allclose(np.diff(stamps) / 1e9, np.diff([r["time"] for r in records]), atol=1e-6)


@pytest.fixture(scope="module")
def recorded(film_video, tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap")
    assert main(["run", "--source", str(film_video), "--jsonl", str(out / "k.jsonl"), "--mcap", str(out / "r.mcap"),
                 "--mcap-json", str(out / "records.mcap"), "--frame-id", "head_camera", "--camera-fov", "60"]) == 0
    records = [json.loads(line) for line in (out / "k.jsonl").read_text().splitlines()]
    assert sum(len(r["people"]) for r in records) >= 8, "the astronaut is found in most frames"
    assert any(p["position"] is not None for r in records for p in r["people"]), "no position with --camera-fov"
    return out, records


def test_mcap_ros2_support_decodes_every_message_back_to_the_json_lines(recorded):
    out, records = recorded
    messages = read_mcap_ros2(out / "r.mcap")
    check_against_records(messages, records, frame_id="head_camera")
    assert not (out / "r.mcap.part").exists()


def test_rosbags_decodes_every_message_back_to_the_json_lines(recorded):
    out, records = recorded
    check_against_records(read_rosbags(out / "r.mcap"), records, frame_id="head_camera")


def test_the_json_recording_holds_the_records_with_their_schema(recorded):
    from mcap.reader import make_reader

    from shadowpose.stream.pipeline import SCHEMA_PATH

    out, records = recorded
    with open(out / "records.mcap", "rb") as f:
        got = list(make_reader(f).iter_messages())
    assert {(s.encoding, c.message_encoding, c.topic) for s, c, _ in got} == {("jsonschema", "json", RECORDS_TOPIC)}
    assert json.loads(got[0][0].data) == json.loads(SCHEMA_PATH.read_text())
    decoded = [json.loads(m.data) for _, _, m in got]
    assert decoded == records
    v = validator()
    for r in decoded:
        v.validate(r)
    # one clock for both files: a frame has the same time in each
    ros_times = sorted({t for topic, t, _ in read_mcap_ros2(out / "r.mcap") if topic == "/humans/bodies/tracked"})
    assert ros_times == [m.log_time for _, _, m in got]


def test_the_embedded_definitions_are_ros2_humbles():
    """visualization_msgs and its dependencies as rosbags' ROS 2 Humble type store has them;
    hri_msgs as ROS4HRI's ROS 2 branch (a fixed array of 18 points; a Header without seq)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    humble = get_typestore(Stores.ROS2_HUMBLE)
    compared = set()
    for name in ("visualization_msgs/MarkerArray", "hri_msgs/Skeleton2D", "hri_msgs/IdsList",
                 "hri_msgs/NormalizedRegionOfInterest2D", "hri_msgs/BodyPosture", "hri_msgs/Gesture",
                 "hri_msgs/EngagementLevel", "geometry_msgs/PointStamped", "geometry_msgs/TwistStamped",
                 "std_msgs/String", "tf2_msgs/TFMessage"):
        text = ros2_definition(name)
        parts = text.split("=" * 80 + "\nMSG: ")
        types = get_types_from_msg(parts[0], name.replace("/", "/msg/"))
        for part in parts[1:]:
            sub, _, body = part.partition("\n")
            types.update(get_types_from_msg(body, sub.replace("/", "/msg/")))
        for typename, (consts, fields) in types.items():
            if typename in humble.fielddefs:
                assert fields == humble.fielddefs[typename][1], typename
                compared.add(typename)
    assert {"visualization_msgs/msg/Marker", "std_msgs/msg/Header", "builtin_interfaces/msg/Time",
            "sensor_msgs/msg/CompressedImage", "visualization_msgs/msg/MeshFile", "geometry_msgs/msg/PointStamped",
            "geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/Twist", "std_msgs/msg/String",
            "tf2_msgs/msg/TFMessage", "geometry_msgs/msg/TransformStamped", "geometry_msgs/msg/Transform"} <= compared
    skeleton = get_types_from_msg(ros2_definition("hri_msgs/Skeleton2D").split("=" * 80)[0], "hri_msgs/msg/Skeleton2D")
    fields = dict(skeleton["hri_msgs/msg/Skeleton2D"][1])
    assert fields["skeleton"][1][1] == 18                       # NormalizedPointOfInterest2D[18]
    header = dict(humble.fielddefs["std_msgs/msg/Header"][1])
    assert set(header) == {"stamp", "frame_id"}


def test_sigterm_leaves_a_complete_readable_file(tmp_path):
    out, jsonl = tmp_path / "r.mcap", tmp_path / "k.jsonl"
    with procs.started([sys.executable, "-m", "shadowpose.cli", "run", "--source", frame_folder(tmp_path / "frames", 400),
                        "--jsonl", jsonl, "--mcap", out, "--mcap-json", tmp_path / "records.mcap"],
                       stderr=subprocess.PIPE, text=True) as proc:
        deadline = time.time() + 120
        while time.time() < deadline and (not jsonl.exists() or len(jsonl.read_text().splitlines()) < 10):
            time.sleep(0.05)
        assert (tmp_path / "r.mcap.part").exists() and not out.exists()   # written as it goes, under its .part name
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    records = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert 10 <= len(records) < 400
    assert out.exists() and not (tmp_path / "r.mcap.part").exists()
    check_against_records(read_mcap_ros2(out), records)         # every frame that got its JSON line, nothing cut
    check_against_records(read_rosbags(out), records)
    assert f"--mcap {out}: {len(records)} frames" in err


def test_bad_mcap_outputs_are_one_line_and_nothing_is_written(film_video, tmp_path, capsys):
    assert main(["run", "--source", str(film_video), "--mcap", str(tmp_path / "r.bag")]) == 2
    assert "unsupported output format '.bag' (use .mcap)" in capsys.readouterr().err
    (tmp_path / "d.mcap").mkdir()
    assert main(["run", "--source", str(film_video), "--mcap", str(tmp_path / "d.mcap")]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["run", "--source", str(film_video), "--mcap", str(tmp_path / "a.mcap"),
                 "--mcap-json", str(tmp_path / "a.mcap")]) == 2
    assert "name the same path" in capsys.readouterr().err
    # a source without a decodable frame: an earlier recording stays as it was, no .part is left
    frames = tmp_path / "frames"
    frames.mkdir()
    (frames / "f0.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    (tmp_path / "old.mcap").write_bytes(b"earlier recording")
    assert main(["run", "--source", str(frames), "--mcap", str(tmp_path / "old.mcap")]) == 2
    assert (tmp_path / "old.mcap").read_bytes() == b"earlier recording"
    assert not list(tmp_path.glob("*.part"))


def test_a_signal_while_a_frame_is_written_waits_for_the_frame(ctrl_c):
    import os

    from shadowpose.stream.sinks import DeferSignals, close_all

    guard = DeferSignals().install()
    written = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with guard:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)          # the handler has run by now: the signal waits
                written.append("the whole frame")
        assert written == ["the whole frame"]
        with pytest.raises(KeyboardInterrupt):   # outside a frame it acts at once
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
    finally:
        guard.uninstall()

    class Failing:
        def close(self):
            raise OSError("disk full")

    class Closing:
        closed = False

        def close(self):
            self.closed = True

    ok = Closing()
    with pytest.raises(OSError, match="disk full"):
        close_all([ok, Failing()])                    # the last opened first, the others still closed
    assert ok.closed


def test_our_marker_encoder_writes_the_bytes_of_mcap_ros2_supports():
    """``stream.marker_cdr`` (what --mcap encodes its markers with) against the generic encoder
    compiled from the embedded definition: the same bytes for the recorder's own markers (0 to
    3 people) and for a marker with every optional field set (unicode text, colours, UVs,
    texture and mesh bytes, booleans) or none."""
    from mcap_ros2._dynamic import serialize_dynamic

    from shadowpose.stream.marker_cdr import encode_marker_array
    from shadowpose.stream.mcap_writer import McapRecorder, ros2_definition

    name = "visualization_msgs/MarkerArray"
    generic = serialize_dynamic(name, ros2_definition(name))[name]
    rng = np.random.default_rng(0)
    header = {"stamp": {"sec": 1766000000, "nanosec": 123456789}, "frame_id": "camera"}
    people = [(t, f"b{t}", np.c_[rng.uniform(0, 640, 18), rng.uniform(0, 480, 18),
                                 rng.uniform(0, 1, 18) * (rng.random(18) > 0.3)]) for t in (1, 2, 3)]
    messages = [{"markers": McapRecorder._markers(people[:k], 640, 480, header)} for k in range(4)]
    messages += [{"markers": []}, {"markers": [{}]}, {"markers": [{
        "header": header, "ns": "x", "id": -4, "text": "é€✓", "frame_locked": True, "points": [{"x": 1.0}],
        "colors": [{"r": 0.5, "g": 1.0, "b": 0.0, "a": 1.0}], "uv_coordinates": [{"u": 0.1, "v": 0.2}, {"u": 0.3}],
        "texture": {"header": header, "format": "png", "data": b"\x01\x02\x03"}, "texture_resource": "t://x",
        "mesh_file": {"filename": "m.dae", "data": b"abcde"}, "mesh_use_embedded_materials": True,
        "mesh_resource": "package://y"}]}]
    for message in messages:
        assert encode_marker_array(message) == generic(message)


def test_several_cameras_record_one_file_each_with_its_own_frame(film_video, second_film_video, tmp_path):
    assert main(["run", "--source", f"door={film_video}", "--source", f"hall={second_film_video}",
                 "--jsonl", str(tmp_path / "{camera}.jsonl"), "--mcap", str(tmp_path / "r_{camera}.mcap"),
                 "--mcap-json", str(tmp_path / "j_{camera}.mcap"), "--camera-fov", "60"]) == 0
    for name in ("door", "hall"):
        records = [json.loads(line) for line in (tmp_path / f"{name}.jsonl").read_text().splitlines()]
        assert {r["camera"] for r in records} == {name} and len(records) == 12
        check_against_records(read_mcap_ros2(tmp_path / f"r_{name}.mcap"), records, frame_id=name)
        from mcap.reader import make_reader

        with open(tmp_path / f"j_{name}.mcap", "rb") as f:
            assert [json.loads(m.data)["camera"] for _, _, m in make_reader(f).iter_messages()] == [name] * 12
