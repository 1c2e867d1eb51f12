"""ROS4HRI (REP-155) bodies from pipeline results, without ROS: the topic names, body ids,
normalised joints, boxes and the marker geometry that the ROS 1 node (``ros.py``) and the
ROS 2 recording (``mcap_writer.py``) both publish. Pure numpy; each writer wraps these
values in its own message classes.
"""

from __future__ import annotations

import colorsys
import random
import string
from dataclasses import dataclass

import numpy as np

from ..pose.keypoints import DRAWN_LIMBS, REP155_TO_COCO18_INDEX
from ..signals.engagement import LEVELS
from ..signals.gestures import GESTURE_CODES
from ..signals.posture import POSTURE_CODES

TRACKED_TOPIC = "/humans/bodies/tracked"
SKELETON_TOPIC = "/humans/bodies/{id}/skeleton2d"
ROI_TOPIC = "/humans/bodies/{id}/roi"
#: each body's signals (REP-155's names; a person per body, with the body's id, linked by body_id)
POSITION_TOPIC = "/humans/bodies/{id}/position"
VELOCITY_TOPIC = "/humans/bodies/{id}/velocity"
POSTURE_TOPIC = "/humans/bodies/{id}/posture"
GESTURE_TOPIC = "/humans/bodies/{id}/gesture"
ENGAGEMENT_TOPIC = "/humans/persons/{id}/engagement_status"
PERSON_BODY_TOPIC = "/humans/persons/{id}/body_id"
PERSONS_TRACKED_TOPIC = "/humans/persons/tracked"
#: each body with a position as a TF frame (REP-155's ``body_<id>``: x where the person faces, z up)
TF_TOPIC = "/tf"
BODY_FRAME = "body_{id}"
#: of several gestures at once, the one a Gesture message carries (it holds one)
GESTURE_ORDER = ("waving", "both_hands_raised", "left_hand_raised", "right_hand_raised", "arms_crossed")
#: the markers' namespace, and their sizes in metres on the plane 1 m in front of the camera
MARKER_NS = "shadowpose"
LIMB_WIDTH, JOINT_SIZE, LABEL_HEIGHT = 0.008, 0.02, 0.05
#: seconds a marker stays drawn without an update (a vanished body fades out by itself)
MARKER_LIFETIME_S = 1.0
#: visualization_msgs/Marker's type and action codes (the same in ROS 1 and ROS 2)
LINE_LIST, SPHERE_LIST, TEXT_VIEW_FACING = 5, 7, 9
ADD, DELETEALL = 0, 3


def body_prefix() -> str:
    """4 random lowercase letters: body ids are ``<prefix><track id>``, unique across runs, as REP-155 asks."""
    return "".join(random.choices(string.ascii_lowercase, k=4))


@dataclass(frozen=True)
class BodySignals:
    """A person's signals as REP-155 messages carry them: position and velocity (metres,
    m/s, optical frame; None when unknown), hri_msgs/BodyPosture's and hri_msgs/Gesture's
    codes (None: nothing to publish) and hri_msgs/EngagementLevel's level."""

    position: tuple[float, float, float] | None
    velocity: tuple[float, float, float] | None
    posture: int | None
    gesture: int | None
    engagement: int


def body_signals(person: dict) -> BodySignals | None:
    """A JSON record's person (:class:`~shadowpose.signals.PersonSignals`' fields) → its
    messages' values; None when the record has no signals (``--no-signals``)."""
    if "engagement" not in person:
        return None
    posture = person.get("posture", "unknown")
    gesture = next((g for g in GESTURE_ORDER if g in person.get("gestures", ())), None)
    position, velocity = person.get("position"), person.get("velocity")
    return BodySignals(tuple(position) if position is not None else None,
                       tuple(velocity) if velocity is not None else None,
                       POSTURE_CODES[posture] if posture != "unknown" else None,
                       GESTURE_CODES[gesture] if gesture is not None else None,
                       LEVELS.index(person["engagement"]))


def body_transform(position, yaw_deg: float | None, tilt_deg: float = 0.0) -> tuple[tuple, tuple]:
    """The ``body_<id>`` frame in the camera's optical frame: (translation (x, y, z) m,
    rotation quaternion (x, y, z, w)). Its origin is the body's position; z points up (the
    world's up: the camera tilted ``tilt_deg`` down), x where the person faces — the line of
    sight to the camera turned by the head's yaw about the vertical (positive toward the
    image's right), toward the camera when the yaw is unknown — and y to the person's left
    (REP-103's axes, as REP-155's frames).

    >>> t, q = body_transform((0.0, 0.0, 2.0), 0.0)
    >>> t, [round(v, 3) for v in q]      # facing the camera: x = -z of the optical frame
    ((0.0, 0.0, 2.0), [0.5, 0.5, -0.5, 0.5])
    """
    p = np.asarray(position, np.float64)
    t = np.radians(tilt_deg)
    up = np.array([0.0, -np.cos(t), -np.sin(t)])
    to_camera = -p - (-p @ up) * up
    norm = np.linalg.norm(to_camera)
    to_camera = to_camera / norm if norm > 1e-9 else np.array([0.0, 0.0, -1.0])
    a = np.radians(yaw_deg or 0.0)
    # Rodrigues about up: positive angles turn the facing toward the image's right (+x)
    x = to_camera * np.cos(a) + np.cross(up, to_camera) * np.sin(a) + up * (up @ to_camera) * (1 - np.cos(a))
    y = np.cross(up, x)
    return tuple(float(v) for v in p), _quaternion(np.stack([x, y, up], axis=1))


def _quaternion(m: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix → its unit quaternion (x, y, z, w), w ≥ 0 (Shepperd's method)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2 * np.sqrt(tr + 1)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i], v[j], v[k] = s / 4, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q = (*v, (m[k, j] - m[j, k]) / s)
    q = np.array(q, np.float64)
    q = q if q[3] >= 0 else -q
    return tuple(float(v) for v in q / np.linalg.norm(q))


def skeleton_points(keypoints: np.ndarray, width: int, height: int) -> np.ndarray:
    """(18, 3) COCO-18 keypoints in pixels → (18, 3) REP-155 joints: x / width, y / height
    (clipped to [0, 1]) and the confidence; a missing joint is (0, 0, 0)."""
    kp = np.asarray(keypoints, np.float64)[list(REP155_TO_COCO18_INDEX)]
    out = np.zeros_like(kp)
    found = kp[:, 2] > 0
    out[found, 0] = np.clip(kp[found, 0] / width, 0.0, 1.0)
    out[found, 1] = np.clip(kp[found, 1] / height, 0.0, 1.0)
    out[found, 2] = np.clip(kp[found, 2], 0.0, 1.0)
    return out


def body_box(keypoints: np.ndarray, width: int, height: int) -> tuple[float, float, float, float, float]:
    """(xmin, ymin, xmax, ymax, c): the box around the found joints divided by the image's
    width / height (clipped to [0, 1]), c their mean confidence; all 0 without a joint."""
    pts = skeleton_points(keypoints, width, height)
    found = pts[pts[:, 2] > 0]
    if not len(found):
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    (x0, y0), (x1, y1) = found[:, :2].min(axis=0), found[:, :2].max(axis=0)
    return (float(x0), float(y0), float(x1), float(y1), float(found[:, 2].mean()))


def track_colour(track_id: int) -> tuple[float, float, float]:
    """A distinct, stable RGB colour per track (hues a golden angle apart)."""
    return colorsys.hsv_to_rgb((track_id * 0.618034) % 1.0, 0.75, 1.0)


Point3 = tuple[float, float, float]


@dataclass
class BodyMarkers:
    """What rviz / Foxglove draw of one body, in the camera's optical frame (x right, y down,
    z forward), on the plane z = 1 m: ``limbs`` as pairs of points (a LINE_LIST), ``joints``
    (a SPHERE_LIST) and the id ``label`` above the highest joint (None without a joint)."""

    limbs: list[Point3]
    joints: list[Point3]
    label: Point3 | None
    colour: tuple[float, float, float]


def body_markers(keypoints: np.ndarray, track_id: int, width: int, height: int) -> BodyMarkers:
    """One body's marker geometry: pixels projected onto the plane 1 m in front of the camera
    with a focal length of the image width (about a 53° field of view) — a picture of the
    2-D keypoints, not a 3-D estimate."""
    kp = np.asarray(keypoints, np.float64)
    focal = float(width)

    def point(x: float, y: float) -> Point3:
        return ((float(x) - width / 2) / focal, (float(y) - height / 2) / focal, 1.0)

    limbs: list[Point3] = []
    for a, b in DRAWN_LIMBS:
        if kp[a, 2] > 0 and kp[b, 2] > 0:
            limbs += [point(kp[a, 0], kp[a, 1]), point(kp[b, 0], kp[b, 1])]
    joints = [point(x, y) for x, y, c in kp if c > 0]
    found = kp[kp[:, 2] > 0]
    label = None
    if len(found):
        top = found[np.argmin(found[:, 1])]
        label = point(top[0], top[1] - 0.04 * height)
    return BodyMarkers(limbs, joints, label, track_colour(track_id))
