"""``shadowpose run --mcap FILE``: the tracked bodies recorded as ROS 2 messages in an MCAP
file (``ros2 bag play FILE``, Foxglove, rosbags); ``--mcap-json FILE``: the JSON-lines records
in an MCAP file with their JSON Schema, for readers without ROS.

:class:`McapRecorder` writes, per frame, CDR-encoded with the definitions embedded
(``ros2_msgs/``: ROS 2 Humble / Jazzy and ROS4HRI's hri_msgs 2.0.0):

- ``/humans/bodies/tracked`` ``hri_msgs/msg/IdsList`` — the bodies of the frame (every frame);
- ``/humans/bodies/<id>/skeleton2d`` ``hri_msgs/msg/Skeleton2D`` and ``/humans/bodies/<id>/roi``
  ``hri_msgs/msg/NormalizedRegionOfInterest2D`` per body (REP-155; a channel per body);
- ``/shadowpose/markers`` ``visualization_msgs/msg/MarkerArray`` — a DELETEALL, then limbs,
  joints and the id of each body, on a plane 1 m in front of the camera;
- with the signals (docs/SIGNALS.md), per body as the ROS 1 node publishes them:
  ``/humans/bodies/<id>/position`` ``geometry_msgs/msg/PointStamped`` and ``…/velocity``
  ``geometry_msgs/msg/TwistStamped`` (with intrinsics), ``…/posture`` ``hri_msgs/msg/BodyPosture``,
  ``…/gesture`` ``hri_msgs/msg/Gesture`` (while one is made), ``/humans/persons/<id>/engagement_status``
  ``hri_msgs/msg/EngagementLevel`` and ``/humans/persons/<id>/body_id`` ``std_msgs/msg/String``
  (once per body), ``/humans/persons/tracked``, and ``/tf`` ``tf2_msgs/msg/TFMessage``: each body
  with a position as the frame ``body_<id>`` (:func:`~shadowpose.stream.rep155.body_transform`).

:class:`JsonRecorder` writes ``/shadowpose/records``: each frame's JSON record (the same as
``--jsonl``), message encoding ``json``, schema encoding ``jsonschema`` (``schema.json``).

Why two files: rosbag2 plays a file only if all its channels share one serialization format
(rosbag2_cpp's SequentialReader refuses "Topics with different rmw serialization format"),
and the rosbags reader stops at a schema that is not a ROS one; a JSON channel in the ROS 2
file would make both refuse it. Foxglove opens either.

Each header's stamp and each message's log time is the frame's acquisition time
(:class:`~shadowpose.stream.sinks.StreamClock`). The file is written incrementally, in
zstd-compressed chunks, to ``FILE.part``; :meth:`close` (at the end, and after Ctrl-C or
SIGTERM) writes the index and renames it onto ``FILE``. A run that wrote no frame leaves
no file and an earlier ``FILE`` untouched; a process killed outright (SIGKILL, power cut)
leaves ``FILE.part`` with every complete chunk (``mcap recover`` repairs it).
"""

from __future__ import annotations

import functools
import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .rep155 import (BODY_FRAME, TF_TOPIC, body_transform, ENGAGEMENT_TOPIC, GESTURE_TOPIC, PERSON_BODY_TOPIC, PERSONS_TRACKED_TOPIC, POSITION_TOPIC,
                     POSTURE_TOPIC, VELOCITY_TOPIC, body_signals, ADD, DELETEALL, JOINT_SIZE, LABEL_HEIGHT, LIMB_WIDTH, LINE_LIST, MARKER_LIFETIME_S, MARKER_NS,
                     ROI_TOPIC, SKELETON_TOPIC, SPHERE_LIST, TEXT_VIEW_FACING, TRACKED_TOPIC, body_box, body_markers,
                     body_prefix, skeleton_points)
from .marker_cdr import encode_marker_array
from .sinks import StreamClock

ROS2_MSG_DIR = Path(__file__).with_name("ros2_msgs")
MARKER_TOPIC = "/shadowpose/markers"
RECORDS_TOPIC = "/shadowpose/records"
INSTALL_HINT = "pip install mcap mcap-ros2-support (the versions in constraints.txt)"
#: uncompressed bytes per chunk: a few seconds of one person at 30 frames/s, so a killed run
#: loses little and a reader seeks in small steps
CHUNK_SIZE = 256 * 1024
#: ROS 2 .msg primitive types (everything else names a message)
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
                        "uint32", "int64", "uint64", "string", "wstring"})
SEPARATOR = "=" * 80


def _msg_path(type_name: str) -> Path:
    package, _, name = type_name.partition("/")
    return ROS2_MSG_DIR / package / f"{name}.msg"


def _field_types(package: str, text: str) -> list[str]:
    """The message types a .msg text uses, as ``package/Type`` (a bare type is of its own
    package). Constants and default values have primitive types, so they drop out."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = re.sub(r"<=\d+", "", re.sub(r"\[[^\]]*\]$", "", line.split()[0]))   # no array or bound suffix
        if base not in PRIMITIVES:
            out.append(base if "/" in base else f"{package}/{base}")
    return out


@functools.cache
def ros2_definition(type_name: str) -> str:
    """The ``ros2msg`` text MCAP embeds for ``type_name`` (``hri_msgs/Skeleton2D``): its .msg,
    then every type it uses, each once, after a separator line and ``MSG: package/Type`` —
    what ``ros2 bag record`` writes."""
    order: list[str] = []

    def visit(name: str) -> None:
        text = _msg_path(name).read_text(encoding="utf-8")
        for used in _field_types(name.partition("/")[0], text):
            if used not in order and used != type_name:
                order.append(used)
                visit(used)

    visit(type_name)
    parts = [_msg_path(type_name).read_text(encoding="utf-8")]
    parts += [f"{SEPARATOR}\nMSG: {name}\n{_msg_path(name).read_text(encoding='utf-8')}" for name in order]
    return "\n".join(parts)


def _import_mcap():
    try:
        from mcap.writer import CompressionType, Writer
    except ImportError:
        raise InputError(f"--mcap needs the mcap library: {INSTALL_HINT}") from None
    return Writer, CompressionType


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("shadowpose")
    except PackageNotFoundError:
        return "unknown"


class _Recording:
    """An MCAP file written to ``FILE.part`` and renamed onto ``FILE`` by :meth:`close`."""

    profile = ""
    option = "--mcap"

    def __init__(self, path: str | Path, clock: StreamClock | None = None, chunk_size: int = CHUNK_SIZE) -> None:
        Writer, CompressionType = _import_mcap()
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"{self.option} {self.path}: is a folder (give a file name, e.g. run.mcap)")
        self.part = self.path.with_name(self.path.name + ".part")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.part, "wb")
        except OSError as exc:
            raise InputError(f"{self.option} {self.path}: cannot write ({exc.strerror or exc})") from None
        self.writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.writer.start(profile=self.profile, library=f"shadowpose {_version()}")
        self.clock = clock or StreamClock()
        self.frames = self.messages = 0
        self._closed = False

    def summary(self) -> str:
        if self.frames == 0:   # (closed, nothing was written: an earlier file there is as it was)
            return f"{self.option} {self.path}: no frames, nothing written"
        size = self.path.stat().st_size if self._closed and self.path.exists() else self._file.tell()
        return f"{self.option} {self.path}: {self.frames} frames, {self.messages} messages, {size / 1e6:.2f} MB"

    def close(self) -> None:
        """Write the summary and the index, then rename ``FILE.part`` onto ``FILE`` (no frame:
        remove it, leaving an earlier ``FILE`` as it was). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self.frames == 0:
            self._file.close()
            self.part.unlink(missing_ok=True)
            return
        self.writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.part, self.path)


class McapRecorder(_Recording):
    """ROS 2 messages of the tracked bodies (see the module docstring); a :class:`~shadowpose.stream.sinks.Sink`.

    Args:
        path: the .mcap file.
        frame_id: the headers' frame_id (the camera's TF frame).
        prefix: body ids' prefix (default: 4 random letters, as the ROS 1 node's).
        clock: stamps shared with other recordings of the run.
        camera_tilt: the camera's downward tilt (degrees): the body frames' up.
    """

    profile = "ros2"

    def __init__(self, path: str | Path, frame_id: str = "camera", prefix: str | None = None,
                 clock: StreamClock | None = None, chunk_size: int = CHUNK_SIZE, camera_tilt: float = 0.0) -> None:
        try:
            from mcap_ros2._dynamic import serialize_dynamic
        except ImportError:
            raise InputError(f"--mcap needs mcap-ros2-support: {INSTALL_HINT}") from None
        super().__init__(path, clock, chunk_size)
        self.frame_id, self.prefix = frame_id, prefix or body_prefix()
        self.camera_tilt = float(camera_tilt)
        self._schemas: dict[str, tuple[int, object]] = {}
        self._channels: dict[str, int] = {}
        # mcap-ros2-support's own Writer owns its file, so the CDR encoders come from the
        # function it uses (one per message type, compiled from the embedded definition)
        self._serialize_dynamic = serialize_dynamic

    def body_id(self, track_id: int) -> str:
        return f"{self.prefix}{int(track_id)}"

    def _encoder(self, type_name: str):
        if type_name not in self._schemas:
            package, _, name = type_name.partition("/")
            text = ros2_definition(type_name)
            schema_name = f"{package}/msg/{name}"   # rosbag2's spelling of the type
            schema_id = self.writer.register_schema(schema_name, "ros2msg", text.encode())
            # the markers by our own encoder (the same bytes, a fraction of the generic one's time)
            encode = encode_marker_array if type_name == "visualization_msgs/MarkerArray" else \
                self._serialize_dynamic(type_name, text)[type_name]
            self._schemas[type_name] = (schema_id, encode)
        return self._schemas[type_name]

    def _write(self, topic: str, type_name: str, message: dict, stamp_ns: int) -> None:
        schema_id, encode = self._encoder(type_name)
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self.writer.register_channel(topic, "cdr", schema_id)
        self.writer.add_message(channel, log_time=stamp_ns, data=encode(message), publish_time=stamp_ns,
                                sequence=self.frames)
        self.messages += 1

    def write(self, result, record: dict) -> None:
        """One frame's messages, from its JSON record (so they hold the very numbers of ``--jsonl``)."""
        stamp_ns = self.clock.stamp_ns(record)
        header = {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": self.frame_id}
        width, height = record["width"], record["height"]
        people = [(person["id"], self.body_id(person["id"]), np.asarray(person["keypoints"], np.float64))
                  for person in record["people"]]
        self._write(TRACKED_TOPIC, "hri_msgs/IdsList", {"header": header, "ids": [b for _, b, _ in people]}, stamp_ns)
        for _, body_id, keypoints in people:
            points = skeleton_points(keypoints, width, height)
            self._write(SKELETON_TOPIC.format(id=body_id), "hri_msgs/Skeleton2D",
                        {"header": header, "skeleton": [{"x": x, "y": y, "c": c} for x, y, c in points.tolist()]},
                        stamp_ns)
            x0, y0, x1, y1, c = body_box(keypoints, width, height)
            self._write(ROI_TOPIC.format(id=body_id), "hri_msgs/NormalizedRegionOfInterest2D",
                        {"header": header, "xmin": x0, "ymin": y0, "xmax": x1, "ymax": y1, "c": c}, stamp_ns)
        self._write_signals(record, header, stamp_ns)
        self._write(MARKER_TOPIC, "visualization_msgs/MarkerArray",
                    {"markers": self._markers(people, width, height, header)}, stamp_ns)
        self.frames += 1

    def _write_signals(self, record: dict, header: dict, stamp_ns: int) -> None:
        ids, transforms = [], []
        for person in record["people"]:
            values = body_signals(person)
            if values is None:
                return
            body_id = self.body_id(person["id"])
            ids.append(body_id)
            topic = PERSON_BODY_TOPIC.format(id=body_id)
            if topic not in self._channels:   # the person is this body: once, as the ROS node's latched topic
                self._write(topic, "std_msgs/String", {"data": body_id}, stamp_ns)
            if values.position is not None:
                x, y, z = values.position
                self._write(POSITION_TOPIC.format(id=body_id), "geometry_msgs/PointStamped",
                            {"header": header, "point": {"x": x, "y": y, "z": z}}, stamp_ns)
                (tx, ty, tz), (qx, qy, qz, qw) = body_transform(values.position, person.get("yaw"), self.camera_tilt)
                transforms.append({"header": header, "child_frame_id": BODY_FRAME.format(id=body_id),
                                   "transform": {"translation": {"x": tx, "y": ty, "z": tz},
                                                 "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}})
                vx, vy, vz = values.velocity
                self._write(VELOCITY_TOPIC.format(id=body_id), "geometry_msgs/TwistStamped",
                            {"header": header, "twist": {"linear": {"x": vx, "y": vy, "z": vz},
                                                         "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}, stamp_ns)
            if values.posture is not None:
                self._write(POSTURE_TOPIC.format(id=body_id), "hri_msgs/BodyPosture",
                            {"header": header, "posture": values.posture}, stamp_ns)
            if values.gesture is not None:
                self._write(GESTURE_TOPIC.format(id=body_id), "hri_msgs/Gesture",
                            {"header": header, "gesture": values.gesture}, stamp_ns)
            self._write(ENGAGEMENT_TOPIC.format(id=body_id), "hri_msgs/EngagementLevel",
                        {"header": header, "level": values.engagement}, stamp_ns)
        self._write(PERSONS_TRACKED_TOPIC, "hri_msgs/IdsList", {"header": header, "ids": ids}, stamp_ns)
        if transforms:
            self._write(TF_TOPIC, "tf2_msgs/TFMessage", {"transforms": transforms}, stamp_ns)

    @staticmethod
    def _markers(people, width: int, height: int, header: dict) -> list[dict]:
        lifetime = {"sec": int(MARKER_LIFETIME_S), "nanosec": round(MARKER_LIFETIME_S % 1 * 1e9)}
        markers = [{"header": header, "ns": MARKER_NS, "action": DELETEALL}]
        for track_id, body_id, keypoints in people:
            shape = body_markers(keypoints, track_id, width, height)
            r, g, b = shape.colour

            def marker(ns: str, kind: int, size: float, **fields) -> dict:
                return {"header": header, "ns": ns, "id": int(track_id), "type": kind, "action": ADD,
                        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                        "scale": {"x": size, "y": size, "z": size}, "color": {"r": r, "g": g, "b": b, "a": 1.0},
                        "lifetime": lifetime, **fields}

            def points(pts) -> list[dict]:
                return [{"x": x, "y": y, "z": z} for x, y, z in pts]

            label = marker(f"{MARKER_NS}/ids", TEXT_VIEW_FACING, LABEL_HEIGHT, text=body_id)
            if shape.label is not None:
                label["pose"]["position"] = points([shape.label])[0]
            markers += [marker(f"{MARKER_NS}/limbs", LINE_LIST, LIMB_WIDTH, points=points(shape.limbs)),
                        marker(f"{MARKER_NS}/joints", SPHERE_LIST, JOINT_SIZE, points=points(shape.joints)),
                        label]
        return markers


class JsonRecorder(_Recording):
    """Each frame's JSON record on ``/shadowpose/records`` with its JSON Schema; a :class:`~shadowpose.stream.sinks.Sink`."""

    option = "--mcap-json"

    def __init__(self, path: str | Path, clock: StreamClock | None = None, chunk_size: int = CHUNK_SIZE) -> None:
        super().__init__(path, clock, chunk_size)
        from .pipeline import SCHEMA_PATH

        schema = self.writer.register_schema("shadowpose.Record", "jsonschema", SCHEMA_PATH.read_bytes())
        self._channel = self.writer.register_channel(RECORDS_TOPIC, "json", schema)

    def write(self, result, record: dict) -> None:
        import json

        stamp_ns = self.clock.stamp_ns(record)
        self.writer.add_message(self._channel, log_time=stamp_ns, data=json.dumps(record).encode(),
                                publish_time=stamp_ns, sequence=self.frames)
        self.frames += 1
        self.messages += 1
