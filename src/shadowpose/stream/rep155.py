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
