"""The other end of `shadowpose ros` in tests/test_ros.py: a separate ROS node (rospy can
be initialised once per process) that publishes covered-camera frames on a sensor_msgs/Image
topic, subscribes to what shadowpose publishes, and writes what it received as JSON.

    python tests/ros_probe.py FRAMES.npy OUT.json [--timeout S]

FRAMES.npy: (N, H, W, 3) uint8 RGB frames, published in turn as bgr8 images, 5 per second,
until three skeletons, a box and a marker array with limbs came back (or the timeout).
FRAMES ``-``: publish nothing (a node with its own sources) and listen until skeletons in
``--frames-ids`` frames and a tracked list of that many bodies came (markers: ``--markers``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from shadowpose.stream import ros

IMAGE_TYPES = {"sensor_msgs/Image", "sensor_msgs/CompressedImage"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("frames")
    ap.add_argument("out")
    ap.add_argument("--timeout", type=float, default=90.0)
    ap.add_argument("--node", default="/shadowpose")
    ap.add_argument("--frame-ids", nargs="*", default=[], help="with FRAMES -: the cameras' frames to wait for")
    ap.add_argument("--markers", nargs="*", default=None, help="marker topics (default: NODE/markers)")
    args = ap.parse_args()
    rospy = ros.import_rospy()
    import rosgraph
    from sensor_msgs.msg import Image
    from visualization_msgs.msg import MarkerArray

    msgs = ros.hri_msgs()
    rospy.init_node("probe", disable_signals=True)
    frames = np.load(args.frames) if args.frames != "-" else None
    got = {"tracked": [], "skeletons": [], "rois": [], "markers": [], "sent_stamps": [], "md5": {
        "IdsList": msgs.IdsList._md5sum, "Skeleton2D": msgs.Skeleton2D._md5sum}}
    subscribed: dict[str, object] = {}

    def on_skeleton(topic):
        def callback(msg):
            got["skeletons"].append({"topic": topic, "stamp": msg.header.stamp.to_nsec(),
                                     "frame_id": msg.header.frame_id,
                                     "points": [[p.x, p.y, p.c] for p in msg.skeleton]})
        return callback

    def on_roi(topic):
        def callback(msg):
            got["rois"].append({"topic": topic, "stamp": msg.header.stamp.to_nsec(),
                                "box": [msg.xmin, msg.ymin, msg.xmax, msg.ymax, msg.c]})
        return callback

    def on_tracked(msg):
        got["tracked"].append({"ids": list(msg.ids), "stamp": msg.header.stamp.to_nsec()})
        for body_id in msg.ids:
            topic = ros.SKELETON_TOPIC.format(id=body_id)
            if topic not in subscribed:
                subscribed[topic] = rospy.Subscriber(topic, msgs.Skeleton2D, on_skeleton(topic))
                roi = ros.ROI_TOPIC.format(id=body_id)
                subscribed[roi] = rospy.Subscriber(roi, msgs.NormalizedRegionOfInterest2D, on_roi(roi))

    def on_markers(msg):
        got["markers"].append({"types": [m.type for m in msg.markers],
                               "points": [len(m.points) for m in msg.markers],
                               "texts": [m.text for m in msg.markers]})

    rospy.Subscriber(ros.TRACKED_TOPIC, msgs.IdsList, on_tracked)
    for topic in args.markers or [args.node + "/markers"]:
        rospy.Subscriber(topic, MarkerArray, on_markers)
    camera = rospy.Publisher("/camera/image_raw", Image, queue_size=1)
    master = rosgraph.Master("/probe")
    deadline = time.monotonic() + args.timeout
    i = 0
    while frames is None and time.monotonic() < deadline:   # listening only
        time.sleep(0.2)
        seen = {sk["frame_id"] for sk in got["skeletons"]}
        if seen >= set(args.frame_ids) and any(len(t["ids"]) >= len(args.frame_ids) for t in got["tracked"]) \
                and len(got["markers"]) >= len(args.frame_ids):
            break
    while frames is not None and time.monotonic() < deadline:
        rgb = frames[i % len(frames)]
        msg = Image(height=rgb.shape[0], width=rgb.shape[1], encoding="bgr8", is_bigendian=0,
                    step=rgb.shape[1] * 3, data=np.ascontiguousarray(rgb[:, :, ::-1]).tobytes())
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = "film_camera"
        got["sent_stamps"].append(msg.header.stamp.to_nsec())
        camera.publish(msg)
        i += 1
        time.sleep(0.2)
        if len(got["skeletons"]) >= 3 and got["rois"] and any(5 in m["types"] for m in got["markers"]):
            break
    # what the shadowpose node advertises, with the types the master knows
    publishers, _, _ = master.getSystemState()
    types = dict(master.getTopicTypes())
    got["node_topics"] = {topic: types.get(topic) for topic, nodes in publishers if args.node in nodes}
    got["image_types"] = sorted(IMAGE_TYPES)
    got["frames_sent"] = i
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(got, f)
    rospy.signal_shutdown("probe done")


if __name__ == "__main__":
    main()
