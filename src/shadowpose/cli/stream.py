"""`shadowpose run` and `shadowpose ros`: the real-time pipeline on a covered camera."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import InputError
from . import signals
from .args import FINITE, NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, add_backend_args, add_min_hits, augmentation, enhancer_help


def _mqtt_publisher(args: argparse.Namespace, camera: str):
    """The ``--mqtt`` sink, its options checked (nothing connected yet), or None."""
    mqtt_only = [name for name, given in (("--mqtt-password-file", args.mqtt_password_file),
                                          ("--mqtt-qos", args.mqtt_qos != 0),
                                          ("--mqtt-discovery", args.mqtt_discovery), ("--mqtt-ca", args.mqtt_ca),
                                          ("--mqtt-queue", args.mqtt_queue is not None)) if given]
    if not args.mqtt:
        if mqtt_only:
            raise InputError(f"{mqtt_only[0]} needs --mqtt URL")
        return None
    from ..stream.mqtt import QUEUE_SIZE, MqttPublisher, parse_mqtt_url, read_password

    target = parse_mqtt_url(args.mqtt)
    password = read_password(args.mqtt_password_file) if target.user else None
    if args.mqtt_password_file and not target.user:
        raise InputError("--mqtt-password-file needs a user in the URL (mqtt://USER@HOST/…)")
    return MqttPublisher(target, camera, password=password, qos=args.mqtt_qos, discovery_prefix=args.mqtt_discovery,
                         ca_file=args.mqtt_ca, queue_size=args.mqtt_queue or QUEUE_SIZE)


def one_source(args: argparse.Namespace) -> None:
    """``--source`` given once (argparse keeps every one, so that a second is not dropped without a
    word): ``args.source`` becomes that one, or None."""
    sources = args.source or []
    if len(sources) > 1:
        raise InputError(f"--source given {len(sources)} times ({', '.join(sources)}): one camera per process "
                         "for now — run one `shadowpose run` per camera (docs/STREAM.md)")
    args.source = sources[0] if sources else None


def cmd_run(args: argparse.Namespace) -> int:
    from ..stream.mqtt import camera_name, safe_camera_name
    from ..stream.pipeline import Pipeline, show_canvas
    from ..stream.sinks import DeferSignals, JsonlSink, OpenPoseJsonSink, StreamClock, close_all
    from ..stream.sources import open_source

    one_source(args)
    if args.show_image and not args.show:
        raise InputError("--show-image needs --show")
    if args.show and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                               or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("--show needs a display (DISPLAY is not set); use --jsonl to see the keypoints")
    if args.no_track and args.min_hits > 1:
        raise InputError("--min-hits needs the tracker: drop --no-track")
    camera = camera_name(args.camera) if args.camera else None
    signals_wanted = signal_options(args)
    mqtt = _mqtt_publisher(args, camera or "camera")   # every option checked before anything opens
    source = open_source(args.source, fps=args.fps, retries=args.retries, realtime=args.realtime, loop=args.loop)
    sinks: list = []
    pipe = results = None
    guard = DeferSignals()
    try:
        if mqtt is not None:
            mqtt.camera = camera or safe_camera_name(source.stem)
            sinks.append(mqtt.start())   # a refused login or a TLS failure stops here, before the networks load
            print(f"shadowpose run: records on {mqtt.keypoints_topic}, state on {mqtt.state_topic} "
                  f"({args.mqtt})", file=sys.stderr)
        clock = StreamClock()   # one stamp per frame for both recordings
        if args.mcap:
            from ..stream.mcap_writer import McapRecorder

            sinks.append(McapRecorder(args.mcap, frame_id=args.frame_id, clock=clock,
                                      camera_tilt=args.camera_tilt or 0.0))
        if args.mcap_json:
            from ..stream.mcap_writer import JsonRecorder

            sinks.append(JsonRecorder(args.mcap_json, clock=clock))
        if args.serve:
            from ..stream.server import LiveServer, parse_serve

            server = LiveServer(*parse_serve(args.serve)).start()
            sinks.append(server)
            print(f"shadowpose run: live skeletons at {server.url} (records: {server.url}events)", file=sys.stderr)
        if args.jsonl:
            sinks.append(JsonlSink(args.jsonl))
        if args.openpose_json:
            sinks.append(OpenPoseJsonSink(args.openpose_json, source.stem))
        pipe = Pipeline(enhancer=args.enhancer, backend=args.backend,
                        net_resolution="x".join(map(str, args.net_resolution)), track=not args.no_track,
                        smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                        save_enhanced=args.save_enhanced, save_annotated=args.save_annotated,
                        keep_images=args.show_image, onnx=not args.no_onnx, multi_person=args.multi_person,
                        pose_options=augmentation(args), pose_workers=args.pose_workers,
                        signals=signals_wanted)
        say_signals(pipe, "run")
        window = "shadowpose (q to quit)"
        guard.install()
        signals.check()   # a signal that came while the networks loaded, if library code swallowed it
        results = pipe.stream(source, max_frames=args.max_frames)
        for r in results:
            signals.check()
            record = r.to_json()
            with guard:   # a frame's outputs are written whole, even on Ctrl-C / SIGTERM
                for sink in sinks:
                    sink.write(r, record)
            if args.show:
                import cv2

                cv2.imshow(window, show_canvas(r, args.show_image)[:, :, ::-1])
                if cv2.waitKey(1) & 0xFF in (ord("q"), 27):
                    break
    finally:   # Ctrl-C or SIGTERM too: close the outputs, print the summary, then exit 130 / 143
        guard.uninstall()
        try:
            if results is not None:
                # the pipeline's threads stopped and joined now, not when the interpreter exits: a C++ thread
                # (ONNX Runtime's, OpenCV's) still running then aborts the process (issue 41)
                results.close()
        finally:   # (a second Ctrl-C during the join still closes the outputs)
            try:
                close_all(sinks)
            finally:
                source.close()
                if args.show:
                    import cv2

                    cv2.destroyAllWindows()
                if pipe is not None:
                    parts = [pipe.stats.line()] + [text for text in (sink.summary() for sink in sinks) if text]
                    print(f"shadowpose run: {'; '.join(parts)}", file=sys.stderr)
    if pipe.stats.frames == 0:
        raise InputError(f"{args.source}: no frame could be decoded (nothing was written)")
    return 0


def cmd_ros(args: argparse.Namespace) -> int:
    from ..stream import ros
    from ..stream.pipeline import Pipeline
    from ..stream.sources import open_source

    one_source(args)
    signals_wanted = signal_options(args)
    ros.check_master()   # a missing ROS or master is reported before the networks load
    if args.loop and not args.source:
        raise InputError("--loop needs --source (a video file or an image folder)")
    source = open_source(args.source, fps=args.fps, realtime=args.realtime, loop=args.loop) if args.source else None
    pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
                    smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                    onnx=not args.no_onnx, multi_person=args.multi_person, pose_options=augmentation(args),
                    pose_workers=args.pose_workers, signals=signals_wanted)
    say_signals(pipe, "ros")
    ros.init_node(args.node_name)
    publisher = results = None
    watch = ros.MasterWatch().start()   # roscore stopped and started again: the node joins the new one
    try:
        source = source or ros.TopicSource(args.topic)
        publisher = ros.BodyPublisher(frame_id=args.frame_id, camera_tilt=args.camera_tilt or 0.0)
        print(f"shadowpose ros: {source.spec} → {ros.TRACKED_TOPIC}, {ros.SKELETON_TOPIC.format(id='<id>')}, "
              f"{ros.ROI_TOPIC.format(id='<id>')}, {publisher.markers.resolved_name} (no image is published)",
              file=sys.stderr)
        signals.check()   # a signal that came while the networks loaded, if library code swallowed it
        results = pipe.stream(source, max_frames=args.max_frames)
        for r in results:
            signals.check()
            publisher.publish(r, *(r.source_meta or (None, None)))   # a topic's image: its stamp and frame_id
    finally:   # Ctrl-C or SIGTERM too: leave the ROS graph, print the summary, then exit 130 / 143
        try:
            if results is not None:
                results.close()   # the pipeline's threads joined before the interpreter exits (see cmd_run)
        finally:
            # within ros.LEAVE_S whatever the master does: one that hangs would keep the node running
            if not ros.leave(watch, publisher, source):
                print(f"shadowpose ros: warning: no answer from the ROS master within {ros.LEAVE_S:g} s; "
                      "stopped without unregistering", file=sys.stderr)
            print(f"shadowpose ros: {pipe.stats.line()}", file=sys.stderr)
    if pipe.stats.frames == 0 and args.source:
        raise InputError(f"{args.source}: no frame could be decoded (nothing was published)")
    return 0



def _add_pipeline_args(p: argparse.ArgumentParser) -> None:
    """The pipeline's options that `run` and `ros` share: enhancer, pose backend, pose workers."""
    from ..stream.pipeline import RUN_BACKEND, RUN_ENHANCER, RUN_NET_RESOLUTION

    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=enhancer_help(RUN_ENHANCER))
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION)
    p.add_argument("--pose-workers", type=POSITIVE_INT, default=None, metavar="N",
                   help="frames whose pose network runs at once, one thread each with the default --threads "
                        "(default: on ≤ 2 cores one per core when no enhancer runs and the network runs on ONNX "
                        "Runtime, else 1; a live source: 1). Above the machine's core count: a warning, and the "
                        "core count is used")


def _add_signal_args(p: argparse.ArgumentParser) -> None:
    """Where the camera is and what the signals need (docs/SIGNALS.md); `run` and `ros` alike."""
    g = p.add_argument_group("signals: distance, zone, engagement, gestures, posture (docs/SIGNALS.md)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--camera-fov", type=FINITE, metavar="DEG",
                       help="the camera's horizontal field of view (degrees): positions, distances and zones in metres")
    where.add_argument("--camera-info", metavar="FILE",
                       help="or its calibration: a ROS camera_info YAML or an OpenCV calibration file")
    g.add_argument("--camera-height", type=FINITE, metavar="M",
                   help="the camera's height above the floor (m): the feet on the floor sharpen the distance")
    g.add_argument("--camera-tilt", type=FINITE, metavar="DEG",
                   help="how far the camera looks down (degrees; negative: up; default 0)")
    g.add_argument("--long-lie-s", type=FINITE, default=30.0, metavar="S",
                   help="seconds lying before a long-lie event (default 30)")
    g.add_argument("--no-signals", action="store_true", help="keypoints and ids only")


def signal_options(args: argparse.Namespace) -> dict | bool:
    """The pipeline's ``signals`` argument from the options (False with --no-signals);
    checked here, so that a bad value stops the command before anything opens."""
    from ..signals import SignalTracker

    if getattr(args, "no_signals", False):
        return False
    options = {"camera_fov": args.camera_fov, "camera_info": args.camera_info, "camera_height": args.camera_height,
            "camera_tilt": args.camera_tilt, "long_lie_s": args.long_lie_s}
    SignalTracker(**options)
    return options


def say_signals(pipe, command: str) -> None:
    """The one line at start that says why the metric fields stay null, if they do."""
    why = pipe.signals.why_not_metric() if pipe.signals is not None else None
    if why:
        print(f"shadowpose {command}: {why}", file=sys.stderr)


def _add_replay_args(p: argparse.ArgumentParser, loop_help: str) -> None:
    """How `run` and `ros` play a video file or an image folder."""
    p.add_argument("--fps", type=POSITIVE, default=30.0, help="stream time of an image folder (frames/s, default 30)")
    p.add_argument("--realtime", action="store_true",
                   help="play a video file or image folder at its frame rate, as a camera would: the newest frame "
                        "only, dropped frames counted, so the latency a camera would see is measured offline")
    p.add_argument("--loop", action="store_true", help=loop_help)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    p = sub.add_parser("run", help="real-time pipeline: film camera → pose (→ enhancement first, if asked) → keypoint stream",
                       description="Run the covered-camera pipeline on a camera, video, image folder or URL and "
                                   "write one JSON line of tracked keypoints per frame (docs/STREAM.md). "
                                   "No frame is written anywhere unless --save-enhanced/--save-annotated ask for it.")
    p.add_argument("--source", required=True, metavar="SRC", action="append",
                   help="camera index (0), video file, image folder, or rtsp://, http:// URL (one per run)")
    _add_pipeline_args(p)
    p.add_argument("--jsonl", metavar="PATH", help="write one JSON line per frame here ('-': standard output)")
    p.add_argument("--openpose-json", metavar="DIR", help="also write <source>_<frame:012d>_keypoints.json per frame")
    p.add_argument("--show", action="store_true", help="show the skeletons in a window (on a blank canvas)")
    p.add_argument("--serve", metavar="[HOST:]PORT",
                   help="serve a live skeleton viewer at http://HOST:PORT/ and the records as Server-Sent Events "
                        "at /events (host 127.0.0.1 unless given; never an image)")
    p.add_argument("--show-image", action="store_true", help="with --show: draw on the enhanced frame instead")
    p.add_argument("--mcap", metavar="FILE.mcap",
                   help="record the bodies as ROS 2 messages (hri_msgs, visualization_msgs) in an MCAP file, for "
                        "ros2 bag play and Foxglove")
    p.add_argument("--mcap-json", metavar="FILE.mcap",
                   help="record the JSON records with their JSON Schema in an MCAP file, for readers without ROS")
    p.add_argument("--frame-id", default="camera", help="--mcap: the headers' frame_id (default: camera)")
    mqtt = p.add_argument_group("MQTT (docs/STREAM.md, \"A building with many cameras\")")
    mqtt.add_argument("--mqtt", metavar="URL",
                      help="publish to mqtt://[USER@]HOST[:PORT]/PREFIX (mqtts:// for TLS): records on "
                           "PREFIX/CAMERA/keypoints, a retained PREFIX/CAMERA/state")
    mqtt.add_argument("--camera", metavar="NAME",
                      help="the camera's name in the topics (letters, digits, _ and -; default: the source's name)")
    mqtt.add_argument("--mqtt-password-file", metavar="FILE",
                      help="the broker password for the URL's user: the file's first line (or set "
                           "SHADOWPOSE_MQTT_PASSWORD; never on the command line)")
    mqtt.add_argument("--mqtt-qos", type=int, choices=(0, 1), default=0,
                      help="QoS of the records: 0 at most once (default), 1 at least once")
    mqtt.add_argument("--mqtt-discovery", nargs="?", const="homeassistant", default=None, metavar="PREFIX",
                      help="announce a 'People in view' sensor to Home Assistant (discovery prefix, default "
                           "homeassistant)")
    mqtt.add_argument("--mqtt-ca", metavar="FILE", help="mqtts://: also trust this CA certificate (PEM)")
    mqtt.add_argument("--mqtt-queue", type=POSITIVE_INT, default=None, metavar="N",
                      help="records kept while the broker is away (default 256); beyond that the oldest are dropped")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-track", action="store_true", help="no persistent person ids (and no smoothing)")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    add_min_hits(p)
    _add_signal_args(p)
    p.add_argument("--save-enhanced", metavar="DIR", help="write each enhanced frame (images of people: only if you need them)")
    p.add_argument("--save-annotated", metavar="DIR", help="write each enhanced frame with skeletons drawn")
    p.add_argument("--retries", type=NON_NEGATIVE_INT, default=5, help="URL reconnection attempts before giving up (default 5)")
    _add_replay_args(p, "a video file or an image folder starts again after its last frame, without end "
                        "(frame numbers go on; stop with --max-frames or Ctrl-C): a soak test, a demonstration")
    p.set_defaults(func=cmd_run, outputs=[("jsonl", "jsonl"), ("openpose_json", "dir"), ("save_enhanced", "dir"),
                                     ("save_annotated", "dir"), ("mcap", "mcap"), ("mcap_json", "mcap")])

    p = sub.add_parser("ros", help="a ROS 1 node: covered-camera frames in, ROS4HRI (REP-155) bodies out",
                       description="Run the covered-camera pipeline as a ROS 1 node on a sensor_msgs/Image topic or "
                                   "any `run` source and publish the tracked bodies: /humans/bodies/tracked "
                                   "(hri_msgs/IdsList), /humans/bodies/<id>/skeleton2d (hri_msgs/Skeleton2D) and "
                                   "~markers (visualization_msgs/MarkerArray, for rviz). No image is published "
                                   "(docs/STREAM.md). Needs a running roscore (ROS_MASTER_URI).")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--topic", metavar="TOPIC", help="a sensor_msgs/Image topic: the covered camera")
    where.add_argument("--source", metavar="SRC", action="append",
                       help="or any `run` source: camera index, video, folder, URL (one per node)")
    _add_pipeline_args(p)
    p.add_argument("--node-name", default="shadowpose", help="the ROS node's name (default: shadowpose)")
    p.add_argument("--frame-id", default="camera",
                   help="the headers' frame_id for --source (a topic's images keep theirs; default: camera)")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    add_min_hits(p)
    _add_signal_args(p)
    _add_replay_args(p, "with --source: a video file or an image folder starts again after its last frame "
                        "(frame numbers go on)")
    p.set_defaults(func=cmd_ros)
