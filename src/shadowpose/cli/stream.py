"""`shadowpose run` and `shadowpose ros`: the real-time pipeline on a covered camera."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import InputError
from . import signals
from .args import (FINITE, NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, add_backend_args, add_min_hits, augmentation,
                   enhancer_help, resolution)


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


def apply_quality(args: argparse.Namespace) -> None:
    """``--quality NAME``: the network, its input box, the box's orientation and the zoom of that
    point of the accuracy/speed frontier (:data:`~shadowpose.stream.pipeline.QUALITY`); with any
    of ``--backend``, ``--net-resolution``, ``--box``, ``--zoom``, ``--zoom-resolution`` changed
    too: one line, exit 2."""
    from ..pose.openpose import format_resolution, parse_resolution
    from ..stream.pipeline import QUALITY, RUN_BACKEND, RUN_BOX, RUN_NET_RESOLUTION, RUN_ZOOM

    if args.quality is None:
        return
    zoom_box = format_resolution(args.zoom_resolution) if args.zoom_resolution else None
    given = [flag for flag, value, default in (("--backend", args.backend, RUN_BACKEND),
                                               ("--net-resolution", "x".join(map(str, args.net_resolution)),
                                                RUN_NET_RESOLUTION), ("--box", args.box, RUN_BOX),
                                               ("--zoom", args.zoom, RUN_ZOOM),
                                               ("--zoom-resolution", zoom_box, None))
             if value != default]
    if given:
        raise InputError(f"--quality {args.quality} sets --backend, --net-resolution, --box, --zoom and "
                         f"--zoom-resolution: drop {given[0]} or --quality")
    point = QUALITY[args.quality]
    args.backend, args.box, args.zoom = point.backend, point.box, point.zoom
    args.net_resolution = parse_resolution(point.net_resolution)
    args.zoom_resolution = parse_resolution(point.zoom_resolution) if point.zoom_resolution else None


def zoom_value(text: str) -> float:
    """``--zoom``'s type: 1 (off) or a zoom that can crop (:func:`~shadowpose.stream.zoom.check_zoom`)."""
    from ..stream.zoom import check_zoom

    try:
        return check_zoom(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def zoom_options(args: argparse.Namespace) -> dict:
    """The pipeline's ``zoom`` options from ``--zoom``, ``--zoom-resolution`` and ``--zoom-whole-every``."""
    from ..pose.openpose import format_resolution

    box = args.zoom_resolution
    return {"zoom": args.zoom, "zoom_resolution": format_resolution(box) if box else None,
            "zoom_whole_every": args.zoom_whole_every}


def cameras_of(args: argparse.Namespace) -> list | None:
    """The cameras of a run with several (``--source`` more than once, or ``--cameras FILE``),
    checked before anything opens; None for one (``args.source`` is then its spec and
    ``args.camera`` its name, from ``--source NAME=SRC`` if given so)."""
    from ..stream.camera_names import camera_name

    sources = args.source or []
    specs = camera_specs(args)
    if len(specs) == 1 and not args.cameras:
        args.source = specs[0].source
        named = specs[0].source != sources[0]
        args.camera = camera_name(args.camera) if args.camera else (specs[0].name if named else None)
        return None
    if args.camera:
        raise InputError("--camera names one camera; name each of several with --source NAME=SRC "
                         "or name = \"…\" in the cameras file")
    if args.show and len(specs) > 1:
        raise InputError("--show shows one camera; with several, --serve shows each (docs/STREAM.md)")
    for flag, dest in (("--mcap", "mcap"), ("--mcap-json", "mcap_json")):
        if getattr(args, dest) and "{camera}" not in getattr(args, dest) and len(specs) > 1:
            raise InputError(f"{flag} {getattr(args, dest)}: with several cameras, one recording per camera: put "
                             "{camera} in the path (e.g. run_{camera}.mcap)")
    return specs


def _outputs(args: argparse.Namespace, names: list[str], stem: str | None = None) -> list:
    """The file outputs of a run: one per camera where the option asks for it (``--jsonl`` with
    ``{camera}`` in its path; ``--openpose-json`` names its files by camera, or by the source's
    ``stem`` when there is one camera: OpenPose's ``<source>_<frame>_keypoints.json``)."""
    from ..stream.sinks import JsonlSink, OneCamera, OpenPoseJsonSink

    sinks: list = []
    if args.jsonl:
        if "{camera}" in args.jsonl:
            sinks += [OneCamera(JsonlSink(args.jsonl.replace("{camera}", name)), name) for name in names]
        else:   # one stream of records, each with its camera
            sinks.append(JsonlSink(args.jsonl))
    if args.openpose_json:
        if stem is not None:
            sinks.append(OpenPoseJsonSink(args.openpose_json, stem))
        else:
            sinks += [OneCamera(OpenPoseJsonSink(args.openpose_json, name), name) for name in names]
    return sinks


def results_per_camera(stats) -> dict[str, int]:
    """The results so far of each camera of a multi-camera stream."""
    return {name: len(lat) for name, lat in stats.camera_latency_ms.items()}


def close_ended_cameras(source, stats, sinks: list, closing: list) -> None:
    """Several cameras: a camera that ended (its file is over, or it failed) and whose every frame
    has come out gets its own outputs closed now — its MQTT state goes offline, with the error —
    while the others go on. The closed sinks leave ``sinks``; each closes in a thread of its own
    (a broker's flush may take seconds: the other cameras' frames do not wait), appended to
    ``closing`` as (thread, sink) for the caller to join."""
    import threading

    from ..stream.sinks import OneCamera

    for name, error in source.finished(results_per_camera(stats)).items():
        for sink in [s for s in sinks if isinstance(s, OneCamera) and s.camera == name]:
            if error and hasattr(sink.sink, "stopped_by"):
                sink.sink.stopped_by = error
            sinks.remove(sink)
            thread = threading.Thread(target=sink.close, name=f"shadowpose-close-{name}", daemon=True)
            thread.start()
            closing.append((thread, sink))


def join_closing(closing: list, timeout_s: float = 10.0) -> list[str]:
    """Wait for the outputs :func:`close_ended_cameras` is closing; what they said (the summary's)."""
    import time

    deadline = time.monotonic() + timeout_s
    for thread, _ in closing:
        thread.join(max(0.0, deadline - time.monotonic()))
    return [text for text in (sink.summary() for _, sink in closing) if text]


def mark_failed_cameras(source, sinks: list) -> None:
    """At the end: the outputs of each camera that failed say why (its MQTT offline state)."""
    from ..stream.sinks import OneCamera

    failed = source.errors()
    for sink in sinks:
        if isinstance(sink, OneCamera) and sink.camera in failed and hasattr(sink.sink, "stopped_by"):
            sink.sink.stopped_by = failed[sink.camera]


def _recordings(args: argparse.Namespace, cameras: dict[str, float | None] | None, single_name: str = "camera") -> list:
    """``--mcap`` and ``--mcap-json``: one recording, or one per camera (``{camera}`` in the path;
    each camera's headers then carry its name as their frame_id unless ``--frame-id`` is given).
    ``cameras``: name → its own ``camera_tilt`` (the cameras file's, or None), None for one camera
    (named ``single_name`` where a path or ``--frame-id`` says ``{camera}``).
    A camera's recordings share a clock: one stamp per frame in both."""
    from ..stream.sinks import OneCamera, StreamClock

    sinks: list = []
    clocks = {name: StreamClock() for name in cameras or [None]}
    for dest in ("mcap", "mcap_json"):
        path = getattr(args, dest)
        if not path:
            continue
        from ..stream.mcap_writer import JsonRecorder, McapRecorder

        for name, clock in clocks.items():
            label = name or single_name
            frame_id = (args.frame_id or ("camera" if name is None else name)).replace("{camera}", label)
            target = path.replace("{camera}", label)
            tilt = (cameras or {}).get(name)
            tilt = args.camera_tilt if tilt is None else tilt
            sink = (McapRecorder(target, frame_id=frame_id, clock=clock, camera_tilt=tilt or 0.0)
                    if dest == "mcap" else JsonRecorder(target, clock=clock))
            sinks.append(sink if name is None else OneCamera(sink, name))
    return sinks


def cmd_run(args: argparse.Namespace) -> int:
    from ..stream.camera_names import safe_camera_name
    from ..stream.cameras import MultiSource, open_cameras
    from ..stream.pipeline import Pipeline, show_canvas
    from ..stream.sinks import DeferSignals, OneCamera, close_all
    from ..stream.sources import open_source

    if args.show_image and not args.show:
        raise InputError("--show-image needs --show")
    apply_quality(args)
    specs = cameras_of(args)
    if args.show and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                               or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("--show needs a display (DISPLAY is not set); use --jsonl to see the keypoints")
    if args.no_track and args.min_hits > 1:
        raise InputError("--min-hits needs the tracker: drop --no-track")
    camera = args.camera
    signals_wanted = signal_options(args)
    check_camera_signals(specs, signals_wanted)
    # every option checked before anything opens
    mqtts = {spec.name: _mqtt_publisher(args, spec.name) for spec in specs} if specs else \
        {None: _mqtt_publisher(args, camera or "camera")}
    open_options = {"fps": args.fps, "retries": args.retries, "realtime": args.realtime, "loop": args.loop}
    left_out: dict[str, str] = {}   # cameras that could not be opened: name → why
    if specs:
        source = MultiSource(open_cameras(specs, left_out=left_out, **open_options))
        names = source.names
    else:
        source = open_source(args.source, **open_options)
        camera = camera or safe_camera_name(source.stem)
        names = [camera]
    sinks: list = []
    closing: list = []   # the outputs of cameras that ended early, closing in threads
    pipe = results = None
    guard = DeferSignals()
    try:
        for name, mqtt in mqtts.items():
            if mqtt is not None and name in left_out:   # its retained state says why it is not there
                mqtt.camera, mqtt.stopped_by = name, f"cannot open: {left_out[name]}"
                mqtt.start().close()
            if mqtt is None or (name is not None and name not in names):
                continue
            mqtt.camera = name or camera
            # a refused login or a TLS failure stops here, before the networks load
            sinks.append(mqtt.start() if name is None else OneCamera(mqtt.start(), name))
            print(f"shadowpose run: records on {mqtt.keypoints_topic}, state on {mqtt.state_topic} "
                  f"({args.mqtt})", file=sys.stderr)
        sinks += _recordings(args, {spec.name: spec.signals.get("camera_tilt") for spec in specs
                                    if spec.name in names} if specs else None, camera or "camera")
        if args.serve:
            from ..stream.server import LiveServer, parse_serve

            server = LiveServer(*parse_serve(args.serve)).start()
            sinks.append(server)
            print(f"shadowpose run: live skeletons at {server.url} (records: {server.url}events)", file=sys.stderr)
        sinks += _outputs(args, names, None if specs else source.stem)
        pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, box=args.box,
                        net_resolution="x".join(map(str, args.net_resolution)), track=not args.no_track,
                        smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                        save_enhanced=args.save_enhanced, save_annotated=args.save_annotated,
                        keep_images=args.show_image, onnx=not args.no_onnx, multi_person=args.multi_person,
                        pose_options=augmentation(args), pose_workers=args.pose_workers,
                        signals=signals_wanted, **zoom_options(args))
        say_signals(pipe, "run")
        if specs:
            print(f"shadowpose run: {len(names)} cameras ({', '.join(names)}), one network", file=sys.stderr)
        window = "shadowpose (q to quit)"
        guard.install()
        signals.check()   # a signal that came while the networks loaded, if library code swallowed it
        results = pipe.stream(source, max_frames=args.max_frames, camera=camera)
        for r in results:
            signals.check()
            record = r.to_json()
            with guard:   # a frame's outputs are written whole, even on Ctrl-C / SIGTERM
                for sink in sinks:
                    sink.write(r, record)
                if specs:
                    close_ended_cameras(source, pipe.stats, sinks, closing)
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
            notes: list[str] = []
            try:
                if specs:
                    mark_failed_cameras(source, sinks)
                close_all(sinks)
            finally:
                try:
                    notes = join_closing(closing)   # (the outputs of cameras that ended before the rest)
                finally:
                    source.close()
                if args.show:
                    import cv2

                    cv2.destroyAllWindows()
                if pipe is not None:
                    parts = [pipe.stats.line()] + [text for text in (sink.summary() for sink in sinks) if text] \
                        + notes
                    print(f"shadowpose run: {'; '.join(parts)}", file=sys.stderr)
    if pipe.stats.frames == 0:
        what = args.source if not specs else f"cameras {', '.join(names)}"
        raise InputError(f"{what}: no frame could be decoded (nothing was written)")
    return 0


def cmd_ros(args: argparse.Namespace) -> int:
    from ..stream import ros
    from ..stream.cameras import MultiSource, open_cameras
    from ..stream.pipeline import Pipeline
    from ..stream.sources import open_source

    apply_quality(args)
    specs = ros_cameras(args)
    signals_wanted = signal_options(args)
    check_camera_signals(specs, signals_wanted)
    ros.check_master()   # a missing ROS or master is reported before the networks load
    if args.loop and not (args.source or specs):
        raise InputError("--loop needs --source (a video file or an image folder)")
    open_options = {"fps": args.fps, "realtime": args.realtime, "loop": args.loop}
    if specs:
        source = MultiSource(open_cameras(specs, **open_options))
    else:
        source = open_source(args.source, **open_options) if args.source else None
    pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
                    box=args.box, smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                    onnx=not args.no_onnx, multi_person=args.multi_person, pose_options=augmentation(args),
                    pose_workers=args.pose_workers, signals=signals_wanted, **zoom_options(args))
    say_signals(pipe, "ros")
    ros.init_node(args.node_name)
    publisher = results = None
    ended: set[str] = set()
    watch = ros.MasterWatch().start()   # roscore stopped and started again: the node joins the new one
    try:
        source = source or ros.TopicSource(args.topic)
        cameras = ({spec.name: ((args.frame_id or spec.name).replace("{camera}", spec.name),
                                spec.signals.get("camera_tilt")) for spec in specs if spec.name in source.names}
                   if specs else None)
        publisher = ros.BodyPublisher(frame_id=args.frame_id or "camera", camera_tilt=args.camera_tilt or 0.0,
                                      cameras=cameras)
        markers = ", ".join(m.resolved_name for m in publisher.camera_markers.values())
        print(f"shadowpose ros: {source.spec} → {ros.TRACKED_TOPIC}, {ros.SKELETON_TOPIC.format(id='<id>')}, "
              f"{ros.ROI_TOPIC.format(id='<id>')}, {markers} (no image is published)", file=sys.stderr)
        signals.check()   # a signal that came while the networks loaded, if library code swallowed it
        results = pipe.stream(source, max_frames=args.max_frames)
        for r in results:
            signals.check()
            publisher.publish(r, *(r.source_meta or (None, None)))   # a topic's image: its stamp and frame_id
            if specs:   # a camera that ended, every frame of it out: its bodies leave the tracked list
                for name in set(source.finished(results_per_camera(pipe.stats))) - ended:
                    ended.add(name)
                    publisher.camera_ended(name)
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
    if pipe.stats.frames == 0 and (args.source or specs):
        what = args.source if not specs else "cameras " + ", ".join(spec.name for spec in specs)
        raise InputError(f"{what}: no frame could be decoded (nothing was published)")
    return 0


def ros_cameras(args: argparse.Namespace) -> list | None:
    """The node's cameras when it has several (``--source`` more than once, or ``--cameras``),
    checked; None for one (``args.source`` then its spec, or None with ``--topic``)."""
    specs = camera_specs(args)
    if args.cameras or len(specs) > 1:
        return specs
    args.source = specs[0].source if specs else None
    return None


def camera_specs(args: argparse.Namespace) -> list:
    """The cameras a command names: its cameras file, or each ``--source`` (``[NAME=]SRC``),
    checked (:mod:`~shadowpose.stream.cameras`). ``--source`` and ``--cameras`` are one or the
    other (argparse's group)."""
    from ..stream.cameras import parse_sources, read_cameras_file

    return read_cameras_file(args.cameras) if args.cameras else parse_sources(args.source or [])


def _add_pipeline_args(p: argparse.ArgumentParser) -> None:
    """The pipeline's options that `run` and `ros` share: enhancer, pose backend, pose workers."""
    from ..stream.pipeline import (DEFAULT_QUALITY, QUALITY, RUN_BACKEND, RUN_BOX, RUN_ENHANCER, RUN_NET_RESOLUTION,
                                   RUN_ZOOM)
    from ..pose.openpose import format_resolution
    from ..stream.zoom import LEAST_ZOOM, WHOLE_EVERY, ZOOM_BOX_SCALE, ZOOM_RANGE, zoomed_box

    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=enhancer_help(RUN_ENHANCER))
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION, box=RUN_BOX)
    p.add_argument("--quality", choices=tuple(QUALITY), default=None,
                   help="a point of the accuracy/speed frontier in place of --backend/--net-resolution/--box/--zoom: "
                        + "; ".join(f"{q}: {point.describe()}" for q, point in QUALITY.items())
                        + f" (default: {DEFAULT_QUALITY}; docs/STREAM.md)")
    p.add_argument("--zoom", type=zoom_value, default=RUN_ZOOM, metavar="Z",
                   help=f"crop each frame's network pass to where its camera's people were in an earlier frame, "
                        f"to at least 1/Z of the frame (1: off, or {LEAST_ZOOM:g}..{ZOOM_RANGE[1]:g}; default {RUN_ZOOM:g}"
                        f"{': off' if RUN_ZOOM == 1 else ''}; whole-frame passes find people who enter: "
                        "--zoom-whole-every; docs/STREAM.md \"Zoom\")")
    p.add_argument("--zoom-whole-every", type=POSITIVE_INT, default=WHOLE_EVERY, metavar="N",
                   help=f"with --zoom, one frame in N goes through whole (default {WHOLE_EVERY}): a person who "
                        "enters is found within about N x the pose workers frames")
    p.add_argument("--zoom-resolution", type=resolution, default=None, metavar="WxH",
                   help=f"the network's box for the cropped passes (default: the --net-resolution box scaled by "
                        f"{ZOOM_BOX_SCALE:g}, {RUN_NET_RESOLUTION} → "
                        f"{format_resolution(zoomed_box(RUN_NET_RESOLUTION))})")
    p.add_argument("--pose-workers", type=POSITIVE_INT, default=None, metavar="N",
                   help="frames whose pose network runs at once, one thread each with the default --threads "
                        "(default: on ≤ 2 cores one per core when no enhancer runs and the network runs on ONNX "
                        "Runtime, else 1; a live source: one while it keeps up, a second for 10 s after each dropped frame). "
                        "Above the machine's core count: a warning, and the core count is used")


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


def check_camera_signals(specs: list | None, signals_wanted: dict | bool) -> None:
    """Each camera's own signals options (the cameras file) over the command's, checked now: a
    bad one is one line naming the camera."""
    from ..signals import SignalTracker
    from ..stream.cameras import camera_signal_options

    for spec in specs or ():
        if signals_wanted is not False and spec.signals:
            try:
                SignalTracker(**camera_signal_options(signals_wanted, spec.signals))
            except InputError as exc:
                raise InputError(f"camera {spec.name!r}: {exc}") from None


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
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--source", metavar="[NAME=]SRC", action="append",
                       help="camera index (0), video file, image folder, or rtsp://, http:// URL; give it again for "
                            "more cameras in the same run (one network; NAME= names the camera)")
    where.add_argument("--cameras", metavar="FILE.toml",
                       help="or the cameras of a room or a building: a TOML file of [[camera]] tables (name, source, "
                            "max_fps, and each camera's --camera-* options; docs/STREAM.md)")
    _add_pipeline_args(p)
    p.add_argument("--jsonl", metavar="PATH", help="write one JSON line per frame here ('-': standard output); "
                                                    "{camera} in PATH: one file per camera")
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
    p.add_argument("--frame-id", default=None,
                   help="--mcap: the headers' frame_id (default: camera; several cameras: each camera's name)")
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
    where.add_argument("--source", metavar="[NAME=]SRC", action="append",
                       help="or any `run` source: camera index, video, folder, URL; again for more cameras (each "
                            "camera's bodies in its own frame, NAME or the source's name)")
    where.add_argument("--cameras", metavar="FILE.toml", help="or the cameras of a cameras file (docs/STREAM.md)")
    _add_pipeline_args(p)
    p.add_argument("--node-name", default="shadowpose", help="the ROS node's name (default: shadowpose)")
    p.add_argument("--frame-id", default=None,
                   help="the headers' frame_id for --source (a topic's images keep theirs; default: camera; several "
                        "cameras: each camera's name, or this with {camera} in it)")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    add_min_hits(p)
    _add_signal_args(p)
    _add_replay_args(p, "with --source: a video file or an image folder starts again after its last frame "
                        "(frame numbers go on)")
    p.set_defaults(func=cmd_ros)
