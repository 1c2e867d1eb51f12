"""`shadowpose run` and `shadowpose ros`: the real-time pipeline on a covered camera."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..errors import InputError
from .args import NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, add_backend_args, add_min_hits, augmentation, enhancer_help


def cmd_run(args: argparse.Namespace) -> int:
    import json

    from ..stream.pipeline import Pipeline, show_canvas
    from ..pose.formats import write_openpose_json

    if args.show_image and not args.show:
        raise InputError("--show-image needs --show")
    if args.show and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                               or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("--show needs a display (DISPLAY is not set); use --jsonl to see the keypoints")
    if args.no_track and args.min_hits > 1:
        raise InputError("--min-hits needs the tracker: drop --no-track")
    pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
                    track=not args.no_track, smooth=not args.no_smooth, min_hits=args.min_hits,
                    threads=args.threads, save_enhanced=args.save_enhanced, save_annotated=args.save_annotated,
                    keep_images=args.show_image, onnx=not args.no_onnx, multi_person=args.multi_person,
                    pose_options=augmentation(args))
    from ..stream.sources import open_source

    source = open_source(args.source, fps=args.fps, retries=args.retries, loop=args.loop)
    server = None
    if args.serve:
        from ..stream.server import LiveServer, parse_serve

        server = LiveServer(*parse_serve(args.serve)).start()
        print(f"shadowpose run: live skeletons at {server.url} (records: {server.url}events)", file=sys.stderr)
    out = sys.stdout if args.jsonl == "-" else None
    if args.jsonl and out is None:
        Path(args.jsonl).parent.mkdir(parents=True, exist_ok=True)
    op_dir = Path(args.openpose_json) if args.openpose_json else None
    if op_dir:
        op_dir.mkdir(parents=True, exist_ok=True)
    window = "shadowpose (q to quit)"
    try:
        for r in pipe.stream(source, max_frames=args.max_frames):
            rec = r.to_json()
            if out is None and args.jsonl:
                # opened at the first result: a source with no decodable frame leaves an earlier file intact
                out = open(args.jsonl, "w", encoding="utf-8")
            if server is not None:
                server.publish(rec)
            if out is not None:
                out.write(json.dumps(rec) + "\n")
                out.flush()   # a robot controller reads the lines as they come
            if op_dir:
                write_openpose_json(op_dir / f"{source.stem}_{r.frame:012d}_keypoints.json", r.people, r.ids)
            if args.show:
                import cv2

                cv2.imshow(window, show_canvas(r, args.show_image)[:, :, ::-1])
                if cv2.waitKey(1) & 0xFF in (ord("q"), 27):
                    break
    finally:   # Ctrl-C or SIGTERM too: close the outputs, print the summary, then exit 130 / 143
        if server is not None:
            server.stop()
        if out is not None and out is not sys.stdout:
            out.close()
        if args.show:
            import cv2

            cv2.destroyAllWindows()
        print(f"shadowpose run: {pipe.stats.line()}", file=sys.stderr)
    if pipe.stats.frames == 0:
        raise InputError(f"{args.source}: no frame could be decoded (nothing was written)")
    return 0



def cmd_ros(args: argparse.Namespace) -> int:
    from ..stream import ros
    from ..stream.pipeline import Pipeline
    from ..stream.sources import open_source

    ros.check_master()   # a missing ROS or master is reported before the networks load
    if args.loop and not args.source:
        raise InputError("--loop needs --source (a video file or an image folder)")
    source = open_source(args.source, fps=args.fps, loop=args.loop) if args.source else None
    pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
                    smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                    onnx=not args.no_onnx, multi_person=args.multi_person, pose_options=augmentation(args))
    ros.init_node(args.node_name)
    publisher = None
    watch = ros.MasterWatch().start()   # roscore stopped and started again: the node joins the new one
    try:
        source = source or ros.TopicSource(args.topic)
        publisher = ros.BodyPublisher(frame_id=args.frame_id)
        print(f"shadowpose ros: {source.spec} → {ros.TRACKED_TOPIC}, {ros.SKELETON_TOPIC.format(id='<id>')}, "
              f"{ros.ROI_TOPIC.format(id='<id>')}, {publisher.markers.resolved_name} (no image is published)",
              file=sys.stderr)
        for r in pipe.stream(source, max_frames=args.max_frames):
            publisher.publish(r, *(r.source_meta or (None, None)))   # a topic's image: its stamp and frame_id
    finally:   # Ctrl-C or SIGTERM too: leave the ROS graph, print the summary, then exit 130 / 143
        watch.stop()
        if publisher is not None:
            publisher.close()
        if source is not None:
            source.close()
        ros.shutdown()
        print(f"shadowpose ros: {pipe.stats.line()}", file=sys.stderr)
    if pipe.stats.frames == 0 and args.source:
        raise InputError(f"{args.source}: no frame could be decoded (nothing was published)")
    return 0



def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    p = sub.add_parser("run", help="real-time pipeline: film camera → pose (→ enhancement first, if asked) → keypoint stream",
                       description="Run the covered-camera pipeline on a camera, video, image folder or URL and "
                                   "write one JSON line of tracked keypoints per frame (docs/STREAM.md). "
                                   "No frame is written anywhere unless --save-enhanced/--save-annotated ask for it.")
    p.add_argument("--source", required=True, metavar="SRC",
                   help="camera index (0), video file, image folder, or rtsp://, http:// URL")
    from ..stream.pipeline import RUN_BACKEND, RUN_ENHANCER, RUN_NET_RESOLUTION

    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=enhancer_help(RUN_ENHANCER))
    add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION)
    p.add_argument("--jsonl", metavar="PATH", help="write one JSON line per frame here ('-': standard output)")
    p.add_argument("--openpose-json", metavar="DIR", help="also write <source>_<frame:012d>_keypoints.json per frame")
    p.add_argument("--show", action="store_true", help="show the skeletons in a window (on a blank canvas)")
    p.add_argument("--serve", metavar="[HOST:]PORT",
                   help="serve a live skeleton viewer at http://HOST:PORT/ and the records as Server-Sent Events "
                        "at /events (host 127.0.0.1 unless given; never an image)")
    p.add_argument("--show-image", action="store_true", help="with --show: draw on the enhanced frame instead")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-track", action="store_true", help="no persistent person ids (and no smoothing)")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    add_min_hits(p)
    p.add_argument("--save-enhanced", metavar="DIR", help="write each enhanced frame (images of people: only if you need them)")
    p.add_argument("--save-annotated", metavar="DIR", help="write each enhanced frame with skeletons drawn")
    p.add_argument("--fps", type=POSITIVE, default=30.0, help="stream time of an image folder (frames/s, default 30)")
    p.add_argument("--retries", type=NON_NEGATIVE_INT, default=5, help="URL reconnection attempts before giving up (default 5)")
    p.add_argument("--loop", action="store_true",
                   help="a video file or an image folder starts again after its last frame, without end "
                        "(frame numbers go on; stop with --max-frames or Ctrl-C): a soak test, a demonstration")
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    p.set_defaults(func=cmd_run, outputs=[("jsonl", "file"), ("openpose_json", "dir"), ("save_enhanced", "dir"),
                                     ("save_annotated", "dir")])

    p = sub.add_parser("ros", help="a ROS 1 node: covered-camera frames in, ROS4HRI (REP-155) bodies out",
                       description="Run the covered-camera pipeline as a ROS 1 node on a sensor_msgs/Image topic or "
                                   "any `run` source and publish the tracked bodies: /humans/bodies/tracked "
                                   "(hri_msgs/IdsList), /humans/bodies/<id>/skeleton2d (hri_msgs/Skeleton2D) and "
                                   "~markers (visualization_msgs/MarkerArray, for rviz). No image is published "
                                   "(docs/STREAM.md). Needs a running roscore (ROS_MASTER_URI).")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--topic", metavar="TOPIC", help="a sensor_msgs/Image topic: the covered camera")
    where.add_argument("--source", metavar="SRC", help="or any `run` source: camera index, video, folder, URL")
    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=enhancer_help(RUN_ENHANCER))
    add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION)
    p.add_argument("--node-name", default="shadowpose", help="the ROS node's name (default: shadowpose)")
    p.add_argument("--frame-id", default="camera",
                   help="the headers' frame_id for --source (a topic's images keep theirs; default: camera)")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    add_min_hits(p)
    p.add_argument("--fps", type=POSITIVE, default=30.0, help="stream time of an image folder (frames/s, default 30)")
    p.add_argument("--loop", action="store_true",
                   help="with --source: a video file or an image folder starts again after its last frame "
                        "(frame numbers go on)")
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    p.set_defaults(func=cmd_ros)
