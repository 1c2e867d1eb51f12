"""A ROS 1 node: covered-camera frames in, ROS4HRI (REP-155) bodies out — never an image.

    shadowpose ros --topic /camera/image_raw      # frames from a sensor_msgs/Image topic
    shadowpose ros --source covered.mp4           # or from any `shadowpose run` source

Published (REP-155 where it has a topic for it):

- ``/humans/bodies/tracked`` (``hri_msgs/IdsList``): the ids of the bodies in the last frame;
- ``/humans/bodies/<id>/skeleton2d`` (``hri_msgs/Skeleton2D``): that body's 18 joints in
  REP-155's order (:data:`~shadowpose.pose.keypoints.REP155_TO_COCO18_INDEX`: COCO-18 with
  the eyes and ears swapped), x / y divided by the image's width / height, c the confidence
  (0, with x = y = 0: not found);
- ``/humans/bodies/<id>/roi`` (``hri_msgs/NormalizedRegionOfInterest2D``): the box around
  its joints, normalised the same way, c their mean confidence;
- ``~markers`` (``visualization_msgs/MarkerArray``, ``/shadowpose/markers`` for the default
  node name): limbs, joints and ids for rviz, drawn on a plane 1 m in front of the camera's
  frame (optical axes: x right, y down, z forward; focal length = image width, about a 53°
  field of view) — a picture of the keypoints, not a 3-D estimate.

A body id is the pipeline's track number behind a random prefix drawn at start (``kqzt3``),
so ids stay unique across restarts, as REP-155 asks; a body's topics are unadvertised
after it has been gone for ``linger_s`` seconds of stream time (longer than the tracker
keeps a lost person's id, so a person who comes back finds their topics still there). Each header carries the acquisition time of
the image (the input message's stamp and frame_id on a topic). The node advertises no
image topic: the film image is read, never republished.

ROS comes from Debian (``apt install ros-core python3-rospy python3-genpy python3-sensor-msgs
python3-visualization-msgs``) or a ROS distribution under /opt/ros; :func:`import_rospy`
finds it from a virtual environment. ``hri_msgs`` comes from its package when one is
installed, else its classes are generated at start with genpy from the definitions shipped in
``ros_msgs/`` (the same fields and constants, so the same md5sums: nodes built against
ROS4HRI's package read these messages).
"""

from __future__ import annotations

import functools
import glob
import queue
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from .rep155 import (BODY_FRAME, TF_TOPIC, body_transform, ENGAGEMENT_TOPIC, PERSON_BODY_TOPIC, PERSONS_TRACKED_TOPIC, POSITION_TOPIC,
                     POSTURE_TOPIC, GESTURE_TOPIC, VELOCITY_TOPIC, ADD, DELETEALL, JOINT_SIZE, LABEL_HEIGHT, LIMB_WIDTH, LINE_LIST, MARKER_LIFETIME_S, MARKER_NS,
                     ROI_TOPIC, SKELETON_TOPIC, SPHERE_LIST, TEXT_VIEW_FACING, TRACKED_TOPIC, body_box, body_markers,
                     body_prefix, body_signals, skeleton_points, track_colour)
from .sources import Frame, FrameSource, put_newest

__all__ = ["BodyPublisher", "TopicSource", "body_box", "check_master", "hri_msgs", "image_to_rgb", "import_rospy",
           "init_node", "leave", "marker_array", "skeleton_message", "skeleton_points", "track_colour",
           "LEAVE_S", "ROI_TOPIC", "SKELETON_TOPIC", "TRACKED_TOPIC"]

INSTALL_HINT = ("apt install ros-core python3-rospy python3-genpy python3-sensor-msgs "
                "python3-visualization-msgs (docs/STREAM.md)")
#: where Debian's python3-rospy and ROS distributions put their Python packages
ROS_PYTHON_DIRS = ("/usr/lib/python3/dist-packages", "/opt/ros/*/lib/python3/dist-packages")
MSG_DIR = Path(__file__).with_name("ros_msgs")
#: the hri_msgs types published (the first holds the others' types for genpy)
HRI_MESSAGES = ("Skeleton2D", "NormalizedPointOfInterest2D", "IdsList", "NormalizedRegionOfInterest2D",
                "BodyPosture", "Gesture", "EngagementLevel")
MARKER_TOPIC = "~markers"
#: 8-bit sensor_msgs/Image encodings read: channels, and the channel order that makes RGB
ENCODINGS = {"rgb8": (3, (0, 1, 2)), "bgr8": (3, (2, 1, 0)), "rgba8": (4, (0, 1, 2)),
             "bgra8": (4, (2, 1, 0)), "mono8": (1, (0, 0, 0))}
#: seconds a stopping node waits for the ROS master while it leaves the graph. Unregistering is
#: an XML-RPC call to the master with no timeout (rospy's): a master that is stopped or hangs, or
#: a host gone from the network, never answers, and a node told to stop would never exit
#: (issue 38: a node exits within 2 s of SIGTERM whatever its master is doing).
LEAVE_S = 0.8


def import_rospy():
    """``rospy``, from the environment or else from Debian's / a ROS distribution's Python
    folder (appended to ``sys.path``, so the environment's own packages keep precedence).

    Raises:
        InputError: ROS 1 is not installed (the message says what to install).
    """
    try:
        import rospy
    except ImportError:
        for pattern in ROS_PYTHON_DIRS:
            for folder in sorted(glob.glob(pattern)):
                if (Path(folder) / "rospy").is_dir() and folder not in sys.path:
                    sys.path.append(folder)
        try:
            import rospy
        except ImportError:
            raise InputError(f"ROS 1 (rospy) is not installed: {INSTALL_HINT}") from None
    return rospy


@functools.cache
def hri_msgs() -> SimpleNamespace:
    """The ``hri_msgs`` classes this node publishes: :data:`HRI_MESSAGES` — the installed
    package's, or generated with genpy."""
    import_rospy()
    try:
        import hri_msgs.msg as installed

        return SimpleNamespace(**{name: getattr(installed, name) for name in HRI_MESSAGES})
    except (ImportError, AttributeError):
        pass
    try:
        import genpy.dynamic
        from std_msgs.msg import Header
    except ImportError:
        raise InputError(f"genpy or std_msgs is missing: {INSTALL_HINT}") from None

    def definition(name: str) -> str:
        return (MSG_DIR / f"{name}.msg").read_text(encoding="utf-8")

    # genpy's input is one message followed by the other types ("gendeps --cat"); it makes a
    # class for each, so one call builds them all (and the Header they share)
    names = HRI_MESSAGES
    texts = [definition(names[0]), "MSG: std_msgs/Header\n" + Header._full_text]
    texts += [f"MSG: hri_msgs/{name}\n" + definition(name) for name in names[1:]]
    classes = genpy.dynamic.generate_dynamic(f"hri_msgs/{names[0]}", ("\n" + "=" * 80 + "\n").join(texts))
    return SimpleNamespace(**{name: classes[f"hri_msgs/{name}"] for name in names})


@functools.cache
def tf_message():
    """``tf2_msgs/TFMessage``: the installed package's, or generated with genpy from its one
    field (``geometry_msgs/TransformStamped[] transforms``: the same md5sum)."""
    import_rospy()
    try:
        from tf2_msgs.msg import TFMessage

        return TFMessage
    except ImportError:
        pass
    import genpy.dynamic
    from geometry_msgs.msg import TransformStamped

    text = ("geometry_msgs/TransformStamped[] transforms\n\n" + "=" * 80 + "\nMSG: geometry_msgs/TransformStamped\n"
            + TransformStamped._full_text)
    return genpy.dynamic.generate_dynamic("tf2_msgs/TFMessage", text)["tf2_msgs/TFMessage"]


def check_master() -> None:
    """Raises ``InputError`` unless ROS is installed and a master answers at ``ROS_MASTER_URI``."""
    import_rospy()
    import rosgraph

    if not rosgraph.is_master_online():
        raise InputError(f"no ROS master at {rosgraph.get_master_uri()}: start roscore, or set ROS_MASTER_URI")


class MasterWatch:
    """Keeps the node in the ROS graph when roscore stops and starts again (a robot's master is
    restarted; a ROS 1 node does not re-register by itself, so new subscribers would never
    find its topics). A thread asks the master for its pid every ``every_s`` seconds: while
    it is gone, one warning line, and publishing goes on to the subscribers already connected
    (ROS 1 topics are peer to peer); when a master answers again with another pid, every
    topic this node publishes or subscribes to is registered with it (and a subscription
    learns the topic's publishers), with one line saying so. ``restarts``: masters re-joined."""

    def __init__(self, every_s: float = 1.0) -> None:
        import threading

        import rosgraph

        self.rospy = import_rospy()
        self.master = rosgraph.Master(self.rospy.get_name())
        self.every_s, self.restarts, self.lost = float(every_s), 0, False
        self._pid = self._ask()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="shadowpose-ros-master", daemon=True)

    def start(self) -> "MasterWatch":
        self._thread.start()
        return self

    def stop(self, wait_s: float = 0.5) -> None:
        """No more polls. Waits at most ``wait_s`` for the thread: it is a daemon, and one blocked
        on a master that does not answer (no timeout) is left behind, not waited for."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(wait_s)

    def _ask(self) -> int | None:
        """The master's pid, or None when no master answers."""
        import xmlrpc.client

        import rosgraph

        try:
            return int(self.master.getPid())
        except (OSError, rosgraph.MasterException, xmlrpc.client.Error):
            return None

    def _run(self) -> None:
        import rosgraph

        while not self._stop.wait(self.every_s):
            pid = self._ask()
            if pid is None:
                if not self.lost:
                    print(f"shadowpose ros: warning: the ROS master at {rosgraph.get_master_uri()} is gone; "
                          "publishing to connected subscribers goes on, waiting for it to return", file=sys.stderr)
                self.lost = True
            elif self.lost or pid != self._pid:
                n = self._register()
                if n is None:
                    continue   # it went again: the next poll tries once more
                self.restarts += 1
                print(f"shadowpose ros: the ROS master is back (pid {pid}); {n} topics registered again",
                      file=sys.stderr)
                self._pid, self.lost = pid, False

    def _register(self) -> int | None:
        """Register this node's topics with the master that answers now (None: it did not)."""
        import xmlrpc.client

        import rosgraph
        from rospy.impl.registration import get_topic_manager

        api = self.rospy.core.get_node_uri()
        topics = get_topic_manager()
        try:
            publications, subscriptions = topics.get_publications(), topics.get_subscriptions()
            for topic, kind in publications:
                self.master.registerPublisher(topic, kind, api)
            for topic, kind in subscriptions:
                publishers = self.master.registerSubscriber(topic, kind, api)
                # as the master itself would tell the node: the publishers it now knows of
                xmlrpc.client.ServerProxy(api).publisherUpdate("/master", topic, publishers)
        except (OSError, rosgraph.MasterException, xmlrpc.client.Error):
            return None
        return len(publications) + len(subscriptions)


def init_node(name: str = "shadowpose") -> None:
    """Register this process with the ROS master as node ``name``; Ctrl-C and SIGTERM stay
    the command's (rospy's signal handlers are off). Raises ``InputError`` as :func:`check_master`."""
    check_master()
    import_rospy().init_node(name, anonymous=False, disable_signals=True)


def leave(*parts, reason: str = "done", timeout_s: float = LEAVE_S) -> bool:
    """Stop a node's ``parts`` (a :class:`MasterWatch`, :class:`BodyPublisher` or
    :class:`TopicSource`; None is skipped) and leave the ROS graph, in at most ``timeout_s``
    seconds whatever the master does.

    The watch stops polling first; then, in a daemon thread, rospy's shutdown unregisters
    every topic with the master in one call (having dropped its registration listeners, so
    that the publishers and the subscription then close without asking the master again) and
    the parts close. A master that has gone refuses at once; one that hangs never answers
    (rospy's calls have no timeout), so the thread is waited for ``timeout_s`` only and, if
    still busy, left behind: the process exits anyway (rospy's exit hook sees that the
    shutdown has begun and returns).

    Returns whether the master answered (or refused) in time; False: the node went without
    unregistering, its topics stay listed by that master until ``rosnode cleanup`` or until a
    node of the same name registers. An error of a part's ``close`` is raised here.
    """
    import threading

    rospy = import_rospy()
    for part in parts:
        if isinstance(part, MasterWatch):
            part.stop(wait_s=0)
    answered = threading.Event()
    failed: list[BaseException] = []

    def work() -> None:
        try:
            # rospy runs its shutdown hooks in order: the node's own (added by init_node), which
            # unregisters with the master, before this one
            rospy.core.add_shutdown_hook(lambda _reason: answered.set())
            rospy.signal_shutdown(reason)
            for part in parts:
                if part is not None and not isinstance(part, MasterWatch):
                    part.close()
        except BaseException as exc:   # re-raised by the caller
            failed.append(exc)

    thread = threading.Thread(target=work, name="shadowpose-ros-leave", daemon=True)
    thread.start()
    # rospy then waits (up to 0.5 s) for its registration thread, which needs no master: the
    # deadline covers it too, and cuts it short when the master took the time
    thread.join(timeout_s)
    if failed:
        raise failed[0]
    return answered.is_set()


def image_to_rgb(msg) -> np.ndarray:
    """A ``sensor_msgs/Image`` as an HxWx3 uint8 RGB array.

    Reads the 8-bit encodings of :data:`ENCODINGS` (rgb8, bgr8, rgba8, bgra8, mono8) and rows
    padded to ``step`` bytes. Raises ``InputError`` for another encoding or sizes that do not
    add up.
    """
    encoding = msg.encoding.lower()
    if encoding not in ENCODINGS:
        raise InputError(f"image encoding {msg.encoding!r} is not supported ({', '.join(ENCODINGS)})")
    channels, order = ENCODINGS[encoding]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = msg.data if isinstance(msg.data, (bytes, bytearray)) else bytes(msg.data)
    if h < 1 or w < 1 or step < w * channels or len(data) < step * h:
        raise InputError(f"a {w}x{h} {encoding} image with step {step} needs {step * h} bytes, has {len(data)}")
    rows = np.frombuffer(data, np.uint8, count=step * h).reshape(h, step)
    pixels = rows[:, : w * channels].reshape(h, w, channels)
    return np.ascontiguousarray(pixels[:, :, list(order)])


class TopicSource(FrameSource):
    """The frames of a ``sensor_msgs/Image`` topic (call :func:`init_node` first).

    A live source: the subscriber keeps only the newest image, and so does the pipeline.
    Each frame's ``source_meta`` is its message's (stamp, frame_id), so results are published
    with their image's acquisition time. An image that cannot be read stops the stream with
    an ``InputError`` naming the topic.
    """

    live = True

    def __init__(self, topic: str) -> None:
        super().__init__(topic)
        rospy = import_rospy()
        from sensor_msgs.msg import Image

        self._rospy = rospy
        self._images: queue.Queue = queue.Queue(maxsize=1)
        self._error: str | None = None
        self._closed = False
        # a large buffer: rospy's default (64 KiB) makes a subscriber lag behind big images
        self._sub = rospy.Subscriber(topic, Image, self._on_image, queue_size=1, buff_size=2 ** 24)

    @property
    def stem(self) -> str:
        return re.sub(r"[^A-Za-z0-9_.-]", "_", self.spec.strip("/")) or "topic"

    def _on_image(self, msg) -> None:
        start = time.perf_counter()
        try:
            rgb = image_to_rgb(msg)
        except InputError as exc:
            self._error = f"{self.spec}: {exc}"
            return
        # the pipeline is busy: keep the newest image
        put_newest(self._images, (rgb, (msg.header.stamp, msg.header.frame_id),
                                  (time.perf_counter() - start) * 1000, start))

    def __iter__(self):
        start = time.perf_counter()
        index = 0
        while not (self._closed or self._rospy.is_shutdown()):
            if self._error:
                raise InputError(self._error)
            try:
                rgb, meta, decode_ms, received = self._images.get(timeout=0.1)
            except queue.Empty:
                continue
            yield Frame(index, received - start, rgb, None, decode_ms, received, source_meta=meta)
            index += 1

    def close(self) -> None:
        self._closed = True
        self._sub.unregister()


def skeleton_message(keypoints: np.ndarray, width: int, height: int, header):
    """An ``hri_msgs/Skeleton2D`` of one person (see :func:`skeleton_points`)."""
    msgs = hri_msgs()
    points = [msgs.NormalizedPointOfInterest2D(x=float(x), y=float(y), c=float(c))
              for x, y, c in skeleton_points(keypoints, width, height)]
    return msgs.Skeleton2D(header=header, skeleton=points)


def marker_array(people, track_ids, body_ids, width: int, height: int, header,
                 lifetime_s: float = MARKER_LIFETIME_S):
    """``visualization_msgs/MarkerArray``: a DELETEALL, then per body its limbs (LINE_LIST),
    joints (SPHERE_LIST) and id (TEXT_VIEW_FACING) on the plane z = 1 m of the header's frame
    (:func:`~shadowpose.stream.rep155.body_markers`)."""
    rospy = import_rospy()
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    markers = [Marker(header=header, ns=MARKER_NS, action=DELETEALL)]
    for person, track_id, body_id in zip(people, track_ids, body_ids):
        shape = body_markers(person.keypoints, track_id, width, height)
        colour = ColorRGBA(*shape.colour, 1.0)

        def marker(ns: str, kind: int, size: float) -> Marker:
            m = Marker(header=header, ns=ns, id=int(track_id), type=kind, action=ADD, color=colour,
                       lifetime=rospy.Duration(lifetime_s))
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = size
            return m

        limbs = marker(f"{MARKER_NS}/limbs", LINE_LIST, LIMB_WIDTH)
        limbs.points = [Point(*p) for p in shape.limbs]
        joints = marker(f"{MARKER_NS}/joints", SPHERE_LIST, JOINT_SIZE)
        joints.points = [Point(*p) for p in shape.joints]
        label = marker(f"{MARKER_NS}/ids", TEXT_VIEW_FACING, LABEL_HEIGHT)
        label.text = body_id
        if shape.label is not None:
            label.pose.position = Point(*shape.label)
        markers += [limbs, joints, label]
    return MarkerArray(markers=markers)


@dataclass
class _Body:
    """One body's publishers and the stream time (s) it was last seen; its signals'
    publishers (:data:`SIGNAL_TOPICS`) are made when the first signals come."""

    skeleton: object
    roi: object
    last_seen: float
    signals: dict | None = None
    camera: str | None = None   # the camera it was seen by (several cameras: stream times are per camera)

    def unregister(self) -> None:
        self.skeleton.unregister()
        self.roi.unregister()
        for pub in (self.signals or {}).values():
            pub.unregister()


class BodyPublisher:
    """Publishes pipeline results (:class:`~shadowpose.stream.pipeline.FrameResult`) as
    REP-155 bodies and rviz markers (call :func:`init_node` first).

    Args:
        frame_id: the camera's frame, for results without a source message.
        linger_s: seconds of stream time a vanished body's topics stay advertised (a
            person lost for a moment keeps the id and the subscribers keep their
            connection); at least the tracker's ``max_age_s``.
        prefix: the body ids' prefix (default: 4 random lowercase letters).
        camera_tilt: the camera's downward tilt (degrees): the body frames' up.
        cameras: several cameras in one stream (``FrameResult.camera``): name → (its frame id, its
            tilt or None for ``camera_tilt``). Each camera's bodies are stamped with its frame;
            ``/humans/bodies/tracked`` lists the bodies every camera sees now (ids are unique
            across cameras); each camera draws its markers on ``~<camera>/markers``.
    """

    def __init__(self, frame_id: str = "camera", linger_s: float = 2.0, prefix: str | None = None,
                 camera_tilt: float = 0.0, cameras: dict[str, tuple[str, float | None]] | None = None) -> None:
        rospy = import_rospy()
        from visualization_msgs.msg import MarkerArray

        self._rospy, self._msgs = rospy, hri_msgs()
        self.frame_id, self.linger_s = frame_id, float(linger_s)
        self.prefix = prefix or body_prefix()
        self.tracked = rospy.Publisher(TRACKED_TOPIC, self._msgs.IdsList, queue_size=1)
        self.cameras = dict(cameras or {})
        # the rviz markers: ~markers, or each camera's own ~<camera>/markers
        self.camera_markers = ({name: rospy.Publisher(f"~{name}/markers", MarkerArray, queue_size=1)
                                for name in self.cameras} if self.cameras
                               else {None: rospy.Publisher(MARKER_TOPIC, MarkerArray, queue_size=1)})
        self._bodies: dict[str, _Body] = {}
        self._seen: dict[str | None, tuple[list[str], bool]] = {}   # camera → (its bodies now, with signals)
        self.persons = rospy.Publisher(PERSONS_TRACKED_TOPIC, self._msgs.IdsList, queue_size=1)
        self.camera_tilt = float(camera_tilt)
        self._tf = None   # /tf, advertised with the first body that has a position

    def _signal_publishers(self, body_id: str) -> dict:
        from geometry_msgs.msg import PointStamped, TwistStamped
        from std_msgs.msg import String

        m, P = self._msgs, self._rospy.Publisher
        pubs = {"position": P(POSITION_TOPIC.format(id=body_id), PointStamped, queue_size=1),
                "velocity": P(VELOCITY_TOPIC.format(id=body_id), TwistStamped, queue_size=1),
                "posture": P(POSTURE_TOPIC.format(id=body_id), m.BodyPosture, queue_size=1),
                "gesture": P(GESTURE_TOPIC.format(id=body_id), m.Gesture, queue_size=1),
                "engagement": P(ENGAGEMENT_TOPIC.format(id=body_id), m.EngagementLevel, queue_size=1),
                "body_id": P(PERSON_BODY_TOPIC.format(id=body_id), String, queue_size=1, latch=True)}
        pubs["body_id"].publish(String(data=body_id))   # the person is this body (latched, as REP-155's links)
        return pubs

    def _publish_signals(self, body: _Body, body_id: str, sig, header) -> None:
        from geometry_msgs.msg import Point, PointStamped, TwistStamped, Vector3

        if body.signals is None:
            body.signals = self._signal_publishers(body_id)
        pubs, m = body.signals, self._msgs
        values = body_signals(sig.to_json())
        if values.position is not None:
            pubs["position"].publish(PointStamped(header=header, point=Point(*values.position)))
            twist = TwistStamped(header=header)
            twist.twist.linear = Vector3(*values.velocity)
            pubs["velocity"].publish(twist)
        if values.posture is not None:
            pubs["posture"].publish(m.BodyPosture(header=header, posture=values.posture))
        if values.gesture is not None:
            pubs["gesture"].publish(m.Gesture(header=header, gesture=values.gesture))
        pubs["engagement"].publish(m.EngagementLevel(header=header, level=values.engagement))

    def _publish_frames(self, ids: list[str], signals, header, tilt: float) -> None:
        """Each body with a position as the TF frame ``body_<id>`` (:func:`body_transform`)."""
        from geometry_msgs.msg import Quaternion, TransformStamped, Vector3

        transforms = []
        for body_id, sig in zip(ids, signals):
            if sig.position is None:
                continue
            (x, y, z), (qx, qy, qz, qw) = body_transform(sig.position, sig.yaw, tilt)
            tf = TransformStamped(header=header, child_frame_id=BODY_FRAME.format(id=body_id))
            tf.transform.translation, tf.transform.rotation = Vector3(x, y, z), Quaternion(qx, qy, qz, qw)
            transforms.append(tf)
        if transforms:
            if self._tf is None:
                self._tf = self._rospy.Publisher(TF_TOPIC, tf_message(), queue_size=10)
            self._tf.publish(tf_message()(transforms=transforms))

    def body_id(self, track_id: int) -> str:
        return f"{self.prefix}{int(track_id)}"

    def publish(self, result, stamp=None, frame_id: str | None = None) -> list[str]:
        """Publish one result; ``stamp`` (a ``rospy.Time``) defaults to when its frame was read.
        Returns the body ids published."""
        if stamp is None:   # the frame's acquisition: now minus the pipeline's latency
            stamp = self._rospy.Time.from_sec(time.time() - result.latency_ms.get("total", 0.0) / 1000)
        from std_msgs.msg import Header

        camera = result.camera if self.cameras else None
        own_frame, own_tilt = self.cameras.get(camera, (self.frame_id, None))
        tilt = self.camera_tilt if own_tilt is None else float(own_tilt)
        header = Header(stamp=stamp, frame_id=frame_id or own_frame)
        ids = [self.body_id(i) for i in result.ids]
        self._seen[camera] = (ids, result.signals is not None)
        # what every camera sees now (one camera: this frame's bodies)
        tracked = [b for seen, _ in self._seen.values() for b in seen]
        self.tracked.publish(self._msgs.IdsList(header=header, ids=tracked))
        for body_id, person in zip(ids, result.people):
            body = self._bodies.get(body_id)
            if body is None:
                body = self._bodies[body_id] = _Body(
                    self._rospy.Publisher(SKELETON_TOPIC.format(id=body_id), self._msgs.Skeleton2D, queue_size=1),
                    self._rospy.Publisher(ROI_TOPIC.format(id=body_id), self._msgs.NormalizedRegionOfInterest2D,
                                          queue_size=1), result.time, camera=camera)
            body.skeleton.publish(skeleton_message(person.keypoints, result.width, result.height, header))
            x0, y0, x1, y1, c = body_box(person.keypoints, result.width, result.height)
            body.roi.publish(self._msgs.NormalizedRegionOfInterest2D(header=header, xmin=x0, ymin=y0, xmax=x1,
                                                                     ymax=y1, c=c))
            body.last_seen = result.time
        for body_id, sig in zip(ids, result.signals or ()):
            self._publish_signals(self._bodies[body_id], body_id, sig, header)
        if result.signals is not None:
            persons = [b for seen, with_signals in self._seen.values() if with_signals for b in seen]
            self.persons.publish(self._msgs.IdsList(header=header, ids=persons))
            self._publish_frames(ids, result.signals, header, tilt)
        gone = [b for b, body in self._bodies.items()
                if body.camera == camera and result.time - body.last_seen > self.linger_s]
        for body_id in gone:
            self._bodies.pop(body_id).unregister()
        self.camera_markers[camera].publish(marker_array(result.people, result.ids, ids, result.width, result.height,
                                                         header))
        return ids

    def camera_ended(self, camera: str) -> None:
        """Several cameras: ``camera`` ended (its file is over, or it failed): its bodies leave the
        tracked lists and their topics are unadvertised."""
        self._seen.pop(camera, None)
        for body_id in [b for b, body in self._bodies.items() if body.camera == camera]:
            self._bodies.pop(body_id).unregister()

    def close(self) -> None:
        for body in self._bodies.values():
            body.unregister()
        self._bodies.clear()
        self.tracked.unregister()
        self.persons.unregister()
        if self._tf is not None:
            self._tf.unregister()
        for markers in self.camera_markers.values():
            markers.unregister()
