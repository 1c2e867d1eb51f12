"""The ``shadowpose`` command line: a thin layer over the Python API.

User errors (bad files, missing models) are printed as one line, ``shadowpose: error:
…``, with exit status 2 and no traceback; set ``SHADOWPOSE_DEBUG=1`` to see tracebacks.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from . import __version__
from .errors import InputError, ShadowposeError, Terminated
from .io.reports import fmt


def _number(kind: type, low: float | None = None, high: float | None = None, low_open: bool = False):
    """An argparse type: a ``kind`` number within [low, high] (``low_open``: above low), so a
    bad value stops the command before any work, with the option named by argparse."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if low is not None and (value <= low if low_open else value < low):
            raise argparse.ArgumentTypeError(f"{text} must be {'above' if low_open else 'at least'} {low:g}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{text} must be at most {high:g}")
        return value

    parse.__name__ = kind.__name__   # argparse names the type in its messages
    return parse


POSITIVE_INT = _number(int, 1)
NON_NEGATIVE_INT = _number(int, 0)
POSITIVE = _number(float, 0, low_open=True)
FRACTION = _number(float, 0, 1, low_open=True)
LAYERS = _number(int, 1, 3)
#: The largest network input side: beyond it one image needs gigabytes.
MAX_NET_SIDE = 2048


def _resolution(text: str) -> tuple[int, int]:
    from .pose.openpose import parse_resolution

    try:
        w, h = parse_resolution(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if max(w, h) > MAX_NET_SIDE:
        raise argparse.ArgumentTypeError(f"{text}: a side above {MAX_NET_SIDE} needs more memory than a frame is worth")
    return w, h


def _scale(text: str) -> float:
    from .pose.openpose import SCALE_RANGE

    return _number(float, *SCALE_RANGE)(text)


def _enhancer_help(default: str) -> str:
    from .enhance import ENHANCERS

    return f"enhancer NAME[:WEIGHTS] (default: {default}) — {ENHANCERS.help()}"


def _backend(text: str) -> str:
    from .pose import parse_backend

    try:
        parse_backend(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _attack_help() -> str:
    from .privacy.attacks import ATTACKS

    return (f"a privacy attack: {ATTACKS.help()}; or any enhancer spec, e.g. attacker (the shipped learned "
            "reconstruction attacker) or NAME:WEIGHTS; repeat for several (default: wiener and attacker)")


def _architectures() -> str:
    from .enhance.nets import ARCHITECTURES

    return ", ".join(ARCHITECTURES.names())


def _add_backend_args(p: argparse.ArgumentParser, default: str = "openpose",
                      net_resolution: str | None = None) -> None:
    from .pose import BACKENDS
    from .pose.openpose import DEFAULT_NET_RESOLUTION, format_resolution

    net_resolution = net_resolution or format_resolution(DEFAULT_NET_RESOLUTION)
    p.add_argument("--backend", type=_backend, default=default, metavar="NAME[:WEIGHTS]",
                   help=f"pose estimator (default: {default}) — {BACKENDS.help()}")
    p.add_argument("--net-resolution", type=_resolution, default=net_resolution, metavar="WxH",
                   help="openpose networks: box the network input is fitted into, keeping the aspect "
                        f"ratio; -1 for one side (default: {net_resolution})")
    p.add_argument("--scales", type=_scale, nargs="+", default=None, metavar="S",
                   help="openpose networks, test-time augmentation: average the maps at these input scales "
                        "(x --net-resolution), e.g. 1 1.5, after the inputs; a scale s costs about s² of one pass (default: 1)")
    p.add_argument("--flip", action="store_true",
                   help="openpose networks, test-time augmentation: also average the maps of the mirror image "
                        "(twice the passes)")
    p.add_argument("--multi-person", action="store_true",
                   help="mediapipe: run BlazePose on each person box found by openpose "
                        "(BlazePose alone finds one person per image)")
    p.add_argument("--threads", type=POSITIVE_INT, default=None, help="CPU threads of the pose network (default: the libraries' choice; run on ≤ 2 cores: 1 per network stage, all for the pose network with --enhancer none)")


def _estimator_options(args: argparse.Namespace) -> dict:
    """create_estimator's keywords from a command's backend arguments."""
    options = {"net_resolution": args.net_resolution, "threads": args.threads, "multi_person": args.multi_person}
    if getattr(args, "engine", None):
        options["engine"] = args.engine
    return {**options, **_augmentation(args)}


def _augmentation(args: argparse.Namespace) -> dict:
    """The test-time augmentation keywords (``scales``, ``flip``) a command was given, none when not."""
    from .pose import augmentation_options

    if args.scales and max(args.net_resolution) * max(args.scales) > MAX_NET_SIDE:
        raise InputError(f"--scales {max(args.scales):g} × --net-resolution {max(args.net_resolution)} is a side above "
                         f"{MAX_NET_SIDE}: more memory than a frame is worth")
    return augmentation_options(args.scales, args.flip)


def _make_estimator(args: argparse.Namespace):
    from .pose import create_estimator

    return create_estimator(args.backend, **_estimator_options(args))


def cmd_pose(args: argparse.Namespace) -> int:
    from .io import iter_image_paths
    from .pose.batch import estimate_files, image_id_map_path
    from .pose.formats import CocoGroundTruth

    paths = iter_image_paths(args.inputs)
    gt = CocoGroundTruth(args.gt) if args.gt else None
    estimator = _make_estimator(args)
    res = estimate_files(paths, estimator, args.out, fmt=args.format, gt=gt, draw_dir=args.draw,
                         keep_going=args.keep_going, progress=not args.quiet)
    print(f"{res.n_images} images, {res.n_people} people → {args.out}"
          + (f" (image ids in {image_id_map_path(Path(args.out))})" if args.format == "coco" and gt is None else "")
          + (f"; drawings in {args.draw}" if args.draw else ""))
    if res.failed:
        print(f"shadowpose: error: {len(res.failed)} of {len(paths)} images could not be read", file=sys.stderr)
        return 1
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    import json

    from .stream.pipeline import Pipeline, show_canvas
    from .pose.formats import write_openpose_json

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
                    pose_options=_augmentation(args))
    from .stream.sources import open_source

    source = open_source(args.source, fps=args.fps, retries=args.retries)
    server = None
    if args.serve:
        from .stream.server import LiveServer, parse_serve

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
    from .stream import ros
    from .stream.pipeline import Pipeline
    from .stream.sources import open_source

    ros.check_master()   # a missing ROS or master is reported before the networks load
    source = open_source(args.source, fps=args.fps) if args.source else None
    pipe = Pipeline(enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
                    smooth=not args.no_smooth, min_hits=args.min_hits, threads=args.threads,
                    onnx=not args.no_onnx, multi_person=args.multi_person, pose_options=_augmentation(args))
    ros.init_node(args.node_name)
    publisher = None
    try:
        source = source or ros.TopicSource(args.topic)
        publisher = ros.BodyPublisher(frame_id=args.frame_id)
        print(f"shadowpose ros: {source.spec} → {ros.TRACKED_TOPIC}, {ros.SKELETON_TOPIC.format(id='<id>')}, "
              f"{ros.ROI_TOPIC.format(id='<id>')}, {publisher.markers.resolved_name} (no image is published)",
              file=sys.stderr)
        for r in pipe.stream(source, max_frames=args.max_frames):
            publisher.publish(r, *(r.source_meta or (None, None)))   # a topic's image: its stamp and frame_id
    finally:   # Ctrl-C or SIGTERM too: leave the ROS graph, print the summary, then exit 130 / 143
        if publisher is not None:
            publisher.close()
        if source is not None:
            source.close()
        ros.shutdown()
        print(f"shadowpose ros: {pipe.stats.line()}", file=sys.stderr)
    if pipe.stats.frames == 0 and args.source:
        raise InputError(f"{args.source}: no frame could be decoded (nothing was published)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .film.dataset import film_figure, simulate_folder
    from .io import iter_image_paths, load_image
    from .pose.formats import CocoGroundTruth

    from .film.video import is_video_path, simulate_video

    if any(is_video_path(p) for p in args.inputs):
        if len(args.inputs) != 1:
            raise InputError("simulate takes one video at a time (or image files and folders)")
        if args.layers is None or len(args.layers) != 1:
            raise InputError(f"{args.inputs[0]}: a video is rendered through one film: give one --layers N")
        v = simulate_video(args.inputs[0], args.out, args.layers[0], seed=args.seed, progress=not args.quiet)
        print(f"{v.frames} frames ({v.size[0]}x{v.size[1]}, {v.fps:g} fps) through {args.layers[0]} layer(s) → {v.out}")
        return 0
    args.layers = args.layers or [1, 2, 3]
    paths = iter_image_paths(args.inputs)
    gt = CocoGroundTruth(args.gt) if args.gt else None
    from .film import severity_ranges

    try:
        ranges = severity_ranges(args.severity)
    except ValueError as exc:
        raise InputError(f"--severity: {exc}") from None
    res = simulate_folder(paths, args.out, layers=args.layers, seed=args.seed, gt=gt, split=args.split, ranges=ranges,
                          progress=not args.quiet)
    print(f"{res.n_images} images × layers {' '.join(map(str, sorted(set(args.layers))))} → {res.out}/ "
          f"({res.n_rendered} rendered, {res.n_skipped_existing} already there)")
    if args.figure:
        chosen = sorted(p for p in (Path(res.out) / "clear").glob("*.png"))[: args.figure_rows]
        fig = film_figure([load_image(p) for p in chosen], args.figure, seed=args.seed, names=[p.name for p in chosen])
        print(f"figure: {fig}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .experiments.evaluate import EvalConfig, evaluate_pairs

    cfg = EvalConfig(
        enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
        threshold_relative=None if args.threshold_px is not None else args.threshold_rel,
        threshold_px=args.threshold_px, sseq=args.sseq, brisque=args.brisque, layers=args.layers,
        group_by=args.group_by or [], multi_person=args.multi_person, reference_backend=args.reference_backend,
        scales=list(args.scales) if args.scales else None, flip=args.flip,
    )
    estimator = _make_estimator(args) if args.multi_person or args.threads is not None else None
    m = evaluate_pairs(args.pair_dir, args.out, cfg, gt=args.gt, sseq_model=args.sseq_model,
                       progress=not args.quiet, estimator=estimator)
    for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
        extra = f"  SSEQ {g['sseq_test']:.2f} (clear {g['sseq_clear']:.2f}, SR {g['sr']:.3f})" if "sr" in g else ""
        print(f"{n} layer(s): KR {fmt(g['kr'])}  DR {fmt(g['dr'])}  SmAP {fmt(g['smap'])}{extra}")
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0


def cmd_privacy_audit(args: argparse.Namespace) -> int:
    from .privacy.attacks import default_attacks
    from .privacy.audit import AuditConfig, found_clear_faces, privacy_audit

    cfg = AuditConfig(enhancer=args.enhancer, attacks=args.attack or default_attacks(), wiener_k=args.wiener_k,
                      min_face_confidence=args.min_face_confidence, layers=args.layers)
    audit = privacy_audit(args.pair_dir, args.out, cfg, progress=not args.quiet)
    for n, g in audit["by_layers"].items():
        rates = "  ".join(f"{k} {fmt(v['face_rate'])}" for k, v in g["kinds"].items())
        print(f"{n} layer(s): {g['faces_clear']} clear faces; found again: {rates}; privacy kept {fmt(g['privacy_kept'])}")
    if not found_clear_faces(audit["by_layers"]):
        print("note: no face was found in the clear images, so the face rates are undefined here "
              "(the PSNR/SSIM in the report still hold)", file=sys.stderr)
    print(f"report: {Path(args.out) / 'audit.md'}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .privacy.calibrate import calibrate, load_calibration, sample_frames
    from .io import atomic_path, write_json
    from .metrics.sseq import resolve_model_path

    model = resolve_model_path(args.sseq_model)   # fail before reading any frame
    reference = load_calibration(args.calibration)
    frames = sample_frames(args.source, args.max_frames)
    clear = sample_frames(args.clear, args.max_frames) if args.clear else None
    result = calibrate(frames, model, source=str(args.source), calibration=reference, clear_frames=clear)
    md = result.to_markdown()
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "calibration.json", result.to_json(), indent=1)
        with atomic_path(out / "calibration.md") as tmp:
            tmp.write_text(md, encoding="utf-8")
    if args.json:
        from .io.files import dumps_json

        print(dumps_json(result.to_json(), indent=1))
    else:
        print(md, end="")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .privacy.attacks import default_attacks
    from .experiments.reproduce import ReproduceConfig, main_summary, reproduce

    cfg = ReproduceConfig(data=args.data, out=args.out, quick=args.quick, limit=args.limit, split=args.split,
                          seed=args.seed, runs=args.runs, retrain=args.retrain, configs=args.configs,
                          reference_weights=args.reference_weights, sseq_model=args.sseq_model,
                          audit_attacks=args.attack or default_attacks())
    results = reproduce(cfg, progress=not args.quiet)
    print(main_summary(results))
    print(f"report: {Path(args.out) / 'report.md'} ({results['minutes']} min)")
    return 0


def cmd_quality(args: argparse.Namespace) -> int:
    from .io import iter_image_paths, load_image
    from .metrics.quality import no_reference_score
    from .metrics.sseq import resolve_model_path

    paths = iter_image_paths(args.images)
    model = resolve_model_path(args.sseq_model) if args.metric == "sseq" else None
    scores = {}
    for p in paths:
        try:
            scores[str(p)] = no_reference_score(load_image(p), args.metric, model)
        except ValueError as exc:   # an image too small to score
            raise InputError(f"{p}: {exc}") from None
    if args.json:
        from .io.files import dumps_json

        print(dumps_json(scores, indent=1))
    else:
        for p, v in scores.items():
            print(f"{v:8.3f}  {p}")
    return 0


def cmd_enhance(args: argparse.Namespace) -> int:
    from .enhance.batch import enhance_files
    from .io import iter_image_paths

    paths = iter_image_paths(args.inputs)
    n = enhance_files(paths, args.out, args.enhancer, batch_size=args.batch_size, threads=args.threads,
                      onnx=not args.no_onnx, progress=not args.quiet)
    print(f"{n} images enhanced with {args.enhancer} → {args.out}/")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .enhance import create_enhancer
    from .enhance.inference import NetworkEnhancer, export_onnx
    from .errors import InputError

    if args.backend:
        return _export_pose(args.backend, args.onnx)
    enh = create_enhancer(args.enhancer or "default")
    if not isinstance(enh, NetworkEnhancer):
        raise InputError(f"enhancer {args.enhancer or 'default'!r} is not a trained network that can be exported")
    print(f"exported {export_onnx(enh.model, args.onnx)}")
    return 0


def _export_pose(backend: str, onnx: str) -> int:
    """Export a film-adapted pose network with the grouping its weights file recommends."""
    from .errors import InputError
    from .pose import SHIPPED, parse_backend, shipped_weights
    from .pose.torch_openpose import export_onnx, load_weights

    if not str(onnx).endswith(".onnx"):   # the pose backends recognise an ONNX file by its suffix
        raise InputError(f"{onnx}: a pose network's ONNX file must end in .onnx (it then runs as "
                         f"--backend {parse_backend(backend)[0]}:{onnx})")
    name, weights = parse_backend(backend)
    if weights is None and name in SHIPPED:
        weights = shipped_weights(name)   # checksum checked, as when it runs
    if weights is None:
        raise InputError(f"pose backend {backend!r} has no trained weights to export (only the film-adapted "
                         f"networks do: {', '.join(SHIPPED)}, or NAME:WEIGHTS)")
    model, meta = load_weights(weights)
    print(f"exported {export_onnx(model, onnx, grouping=meta.get('grouping'))}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from functools import partial

    from .pose.torch_openpose import ARCH as POSE_ARCH
    from .runs import read_toml

    doc = read_toml(args.config)
    if doc.get("model", {}).get("arch") == POSE_ARCH:   # a film-adapted pose network
        from .pose.train import PoseTrainConfig, train_pose

        cfg = PoseTrainConfig.from_dict(doc, args.config)
        run = partial(train_pose, cfg, config_path=args.config)
    else:
        from .enhance.train import train

        run = partial(train, args.config, arch=args.enhancer)
    try:
        final = run(args.out, resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        if (Path(args.out) / "ckpt" / "latest.json").is_file():
            print(f"shadowpose: stopped; --resume goes on from {args.out}'s last checkpoint", file=sys.stderr)
        raise
    print(f"weights: {final}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(Path(args.out), args.backend, **_estimator_options(args))
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    from .assets import ASSETS, fetch_model, find_model

    if args.action == "list":
        for a in ASSETS.values():
            try:
                p = find_model(a)
                state = f"ready: {p}" if p else f"not fetched (would go to {a.cache_path})"
            except ShadowposeError as exc:
                state = f"invalid: {exc}"
            print(f"{a.name}  [{a.licence}, {a.size / 1e6:.1f} MB from {a.requirement}]  {state}")
        return 0
    names = args.names or list(ASSETS)
    for name in names:
        if name not in ASSETS:
            raise ShadowposeError(f"unknown model {name!r} (known: {', '.join(ASSETS)})")
        asset = ASSETS[name]
        if args.source is None and not args.force:
            try:
                existing = find_model(asset)
            except ShadowposeError:
                existing = None  # a corrupt copy is replaced below
            if existing is not None:
                print(f"{name}: ready ({existing})")
                continue
        path = fetch_model(asset, args.source)
        print(f"{name}: fetched and verified ({path})")
    return 0


def _add_min_hits(p: argparse.ArgumentParser) -> None:
    """``--min-hits`` of `run` and `ros` (the tracker's confirmation, :class:`~shadowpose.stream.tracking.Tracker`)."""
    p.add_argument("--min-hits", type=POSITIVE_INT, default=1, metavar="N",
                   help="report a person only from their N-th consecutive frame (fewer flickering false people; "
                        "default 1: at once)")


def build_parser() -> argparse.ArgumentParser:
    from .pose.openpose import ENGINES

    parser = argparse.ArgumentParser(
        prog="shadowpose",
        description="Privacy-preserving pose estimation through a camera covered by translucent film.",
    )
    parser.add_argument("--version", action="version", version=f"shadowpose {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a traceback instead of the one-line error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("pose", help="estimate body keypoints on images",
                       description="Estimate COCO-18 body keypoints on image files or folders.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders of images")
    p.add_argument("--out", required=True, metavar="PATH",
                   help="--format openpose: folder for <stem>_keypoints.json; --format coco: results file")
    p.add_argument("--format", choices=("openpose", "coco"), default="openpose",
                   help="OpenPose per-image JSON (default) or one COCO results file")
    p.add_argument("--gt", metavar="COCO_JSON", help="COCO annotations to take image ids from (by file name)")
    p.add_argument("--draw", metavar="DIR", help="also write each image with its skeletons drawn (<stem>.png)")
    p.add_argument("--keep-going", action="store_true", help="skip unreadable images instead of stopping")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_backend_args(p)
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="openpose networks: cv2.dnn (the default of openpose), its PyTorch port, or ONNX Runtime "
                        "(the default of openpose-film); the same maps")
    p.set_defaults(func=cmd_pose)

    p = sub.add_parser("run", help="real-time pipeline: film camera → pose (→ enhancement first, if asked) → keypoint stream",
                       description="Run the covered-camera pipeline on a camera, video, image folder or URL and "
                                   "write one JSON line of tracked keypoints per frame (docs/STREAM.md). "
                                   "No frame is written anywhere unless --save-enhanced/--save-annotated ask for it.")
    p.add_argument("--source", required=True, metavar="SRC",
                   help="camera index (0), video file, image folder, or rtsp://, http:// URL")
    from .stream.pipeline import RUN_BACKEND, RUN_ENHANCER, RUN_NET_RESOLUTION

    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=_enhancer_help(RUN_ENHANCER) + "; none: off")
    _add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION)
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
    _add_min_hits(p)
    p.add_argument("--save-enhanced", metavar="DIR", help="write each enhanced frame (images of people: only if you need them)")
    p.add_argument("--save-annotated", metavar="DIR", help="write each enhanced frame with skeletons drawn")
    p.add_argument("--fps", type=POSITIVE, default=30.0, help="stream time of an image folder (frames/s, default 30)")
    p.add_argument("--retries", type=NON_NEGATIVE_INT, default=5, help="URL reconnection attempts before giving up (default 5)")
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("ros", help="a ROS 1 node: covered-camera frames in, ROS4HRI (REP-155) bodies out",
                       description="Run the covered-camera pipeline as a ROS 1 node on a sensor_msgs/Image topic or "
                                   "any `run` source and publish the tracked bodies: /humans/bodies/tracked "
                                   "(hri_msgs/IdsList), /humans/bodies/<id>/skeleton2d (hri_msgs/Skeleton2D) and "
                                   "~markers (visualization_msgs/MarkerArray, for rviz). No image is published "
                                   "(docs/STREAM.md). Needs a running roscore (ROS_MASTER_URI).")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--topic", metavar="TOPIC", help="a sensor_msgs/Image topic: the covered camera")
    where.add_argument("--source", metavar="SRC", help="or any `run` source: camera index, video, folder, URL")
    p.add_argument("--enhancer", default=RUN_ENHANCER, metavar="SPEC", help=_enhancer_help(RUN_ENHANCER) + "; none: off")
    _add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION)
    p.add_argument("--node-name", default="shadowpose", help="the ROS node's name (default: shadowpose)")
    p.add_argument("--frame-id", default="camera",
                   help="the headers' frame_id for --source (a topic's images keep theirs; default: camera)")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--no-smooth", action="store_true", help="no One-Euro smoothing of keypoints")
    _add_min_hits(p)
    p.add_argument("--fps", type=POSITIVE, default=30.0, help="stream time of an image folder (frames/s, default 30)")
    p.add_argument("--no-onnx", action="store_true", help="run the enhancer with PyTorch even if ONNX Runtime is installed")
    p.set_defaults(func=cmd_ros)

    p = sub.add_parser("simulate", help="make clear / film image pairs (or a film video) with the film simulator",
                       description="Images: write a pair folder: OUT/clear/<stem>.png, OUT/shadow_L<n>/<stem>.png, "
                                   "OUT/meta.csv (sampled film parameters) and, with --gt, OUT/annotations.json. "
                                   "A video: `simulate VIDEO --layers N --out OUT.mp4` renders every frame through "
                                   "one film (fixed, with slow drift of the light) at the source's frame rate.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders of images, or one video")
    p.add_argument("--layers", type=LAYERS, nargs="+", default=None,
                   help="film layers to simulate (default: 1 2 3; one value for a video)")
    p.add_argument("--seed", type=NON_NEGATIVE_INT, default=0, help="random seed (same seed, same films)")
    p.add_argument("--severity", type=_number(float, 0, 4, low_open=True), default=1.0,
                   help="film severity scale: 1 = the default film, 1.6 = much heavier film (docs/FILM.md); "
                        "recorded in meta.csv (images only)")
    p.add_argument("--gt", metavar="COCO_JSON", help="COCO annotations: re-keyed to the new names in OUT/annotations.json")
    p.add_argument("--split", choices=("all", "test", "train"), default="all",
                   help="COCO split by image id (test: id divisible by 5); default all")
    p.add_argument("--out", required=True, metavar="OUT", help="the pair folder to write (a video: OUT.mp4)")
    p.add_argument("--figure", metavar="PNG", help="also draw clear / 1 / 2 / 3 layers for the first images")
    p.add_argument("--figure-rows", type=POSITIVE_INT, default=3, help="images in the figure (default 3)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("evaluate", help="pose and image-quality metrics of an enhancer on a pair folder",
                       description="Enhance the film images of a pair folder, estimate poses on them and on the "
                                   "clear images, and write OUT_DIR/metrics.json, report.md, per_image.csv and "
                                   "metrics_by_layers.png. Resumable: per-image results are cached in OUT_DIR/cache.")
    p.add_argument("pair_dir", metavar="PAIR_DIR", help="a pair folder written by `shadowpose simulate`")
    p.add_argument("--enhancer", default="none", metavar="SPEC", help=_enhancer_help("none"))
    p.add_argument("--gt", metavar="COCO_JSON", help="ground truth for OKS AP (default: PAIR_DIR/annotations.json)")
    p.add_argument("--group-by", nargs="+", metavar="COLUMN", help="also group by these meta.csv columns")
    p.add_argument("--layers", type=LAYERS, nargs="+", help="only these shadow_L<n> folders")
    p.add_argument("--sseq", action="store_true", help="also SSEQ of clear and enhanced images, and the Shadow Ratio")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--brisque", action="store_true", help="also BRISQUE of clear and enhanced images")
    p.add_argument("--threshold-rel", type=FRACTION, default=10 / 256,
                   help="keypoint match threshold as a share of the image's longer side (default 10/256)")
    p.add_argument("--threshold-px", type=POSITIVE, help="an absolute threshold in pixels instead")
    p.add_argument("--reference-backend", type=_backend, metavar="NAME",
                   help="the backend run on the clear images (default: --backend); e.g. --backend openpose-film "
                        "--reference-backend openpose counts against the original network on the clear twin")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_backend_args(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("privacy-audit", help="how many faces a detector finds again in film, enhanced and attacked images",
                       description="For a pair folder: the share of the clear images' faces (MediaPipe face "
                                   "detection) found again in the film images, the enhanced images and each "
                                   "attack's reconstruction, and their PSNR/SSIM to the clear images; writes "
                                   "OUT_DIR/audit.json, audit.md, per_image.csv and face_detection.png (no images "
                                   "of people). Resumable: per-image results are cached in OUT_DIR/cache.")
    p.add_argument("pair_dir", metavar="PAIR_DIR", help="a pair folder written by `shadowpose simulate`")
    p.add_argument("--enhancer", default="default", metavar="SPEC", help="the pose pipeline's " + _enhancer_help("default"))
    p.add_argument("--attack", action="append", metavar="SPEC", help=_attack_help())
    p.add_argument("--wiener-k", type=POSITIVE, help="the Wiener regulariser K (default: tuned per layer count)")
    p.add_argument("--min-face-confidence", type=_number(float, 0, 1), default=0.5, help="face detector threshold (default 0.5)")
    p.add_argument("--layers", type=LAYERS, nargs="+", help="only these shadow_L<n> folders")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_privacy_audit)

    p = sub.add_parser("calibrate", help="estimate a covered camera's film strength from its frames",
                       description="From frames of a covered camera (an image folder, a video file or a camera "
                                   "index; no clear twin needed): the Shadow Ratio against the clear calibration "
                                   "photos' SSEQ, contrast and veil statistics, the equivalent number of simulated "
                                   "layers, the expected KR/DR/SmAP and face detectability, and a recommendation "
                                   "(the paper advises SR within [0.36, 0.45]). Frames are read, never written.")
    p.add_argument("source", metavar="FRAMES_DIR_OR_VIDEO", help="an image folder, a video file or a camera index")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=30, help="frames used, spread over the source (default 30)")
    p.add_argument("--clear", metavar="FRAMES_DIR_OR_VIDEO",
                   help="optional frames of the same scene without the film: compare changes, not absolute values")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--calibration", metavar="JSON", help="a simulator calibration (default: the packaged one)")
    p.add_argument("--out", metavar="DIR", help="also write DIR/calibration.json and calibration.md")
    p.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("reproduce", help="the paper's evaluation end to end: SR, distance x background, "
                                         "enhancers, ablation, privacy",
                       description="Simulate 1/2/3-layer film over the photos of a COCO-style folder at the paper's "
                                   "two distances (4 m = half size on a padded canvas) with a background-clutter "
                                   "label, evaluate the film image, the default enhancer, the authors' MiniRes, "
                                   "minires, aodnet, mbllen, the committed loss-ablation runs and the film-adapted pose networks "
                                   "(openpose-film, openpose-film-fast; no enhancer), audit privacy, "
                                   "check the calibration, and write OUT_DIR/report.md with figures and "
                                   "results.json. Resumable.")
    p.add_argument("--data", required=True, metavar="DIR", help="a COCO-style folder: images/ and person_keypoints.json")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("--quick", action="store_true", help="a smoke run on 4 photos (about 10 minutes), labelled as such")
    p.add_argument("--limit", type=POSITIVE_INT, help="use only the first N photos of the split")
    p.add_argument("--split", default="test", choices=("test", "train", "all"), help="COCO split (default test)")
    p.add_argument("--seed", type=NON_NEGATIVE_INT, default=0, help="film simulator seed (default 0)")
    p.add_argument("--runs", default="training", metavar="DIR",
                   help="committed training runs for the ablation (default: training)")
    p.add_argument("--retrain", action="store_true", help="train the ablation runs into OUT_DIR/training instead (hours)")
    p.add_argument("--configs", default="configs/experiments", metavar="DIR", help="experiment configs for --retrain")
    p.add_argument("--reference-weights", metavar="H5", help="the authors' released MiniRes weights (200_.h5)")
    p.add_argument("--attack", action="append", metavar="SPEC", help=_attack_help())
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("enhance", help="enhance film images with an enhancer",
                       description="Enhance images (files or folders); outputs keep the inputs' stems and "
                                   "pixel sizes (PNG). Networks run with ONNX Runtime when installed, else PyTorch.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--enhancer", default="default", metavar="SPEC", help=_enhancer_help("default"))
    p.add_argument("--batch-size", type=POSITIVE_INT, default=8, help="images of one size enhanced together (default 8)")
    p.add_argument("--threads", type=POSITIVE_INT, default=None, help="CPU threads")
    p.add_argument("--no-onnx", action="store_true", help="use PyTorch even if ONNX Runtime is installed")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_enhance)

    p = sub.add_parser("export", help="export a trained enhancer or pose network to ONNX",
                       description="Write a trained network as ONNX with dynamic batch, height and width "
                                   "(run by ONNX Runtime; a pose network's file keeps the grouping its weights "
                                   "recommend, and runs as --backend openpose-film:FILE.onnx).")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--enhancer", default=None, metavar="SPEC", help="an enhancer NAME[:WEIGHTS] (default: default)")
    what.add_argument("--backend", type=_backend, default=None, metavar="NAME[:WEIGHTS]",
                      help="a film-adapted pose network instead (openpose-film, openpose-film-fast, or NAME:WEIGHTS)")
    p.add_argument("--onnx", required=True, metavar="PATH")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("train", help="train an enhancement network on simulated film",
                       description="Train an enhancer on clear photos through freshly simulated film "
                                   "(see configs/ and docs/ENHANCE.md). Checkpoints often; --resume continues "
                                   "a killed run exactly. Several processes: torchrun --nproc-per-node N -m "
                                   "shadowpose.cli train ...")
    p.add_argument("--config", required=True, metavar="FILE", help="a TOML configuration (configs/fast.toml)")
    p.add_argument("--enhancer", metavar="ARCH", help="override the config's architecture (" + _architectures() + ")")
    p.add_argument("--out", required=True, metavar="RUN_DIR")
    p.add_argument("--resume", action="store_true", help="continue the run in RUN_DIR from its last checkpoint")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("quality", help="no-reference image quality (SSEQ or BRISQUE) of images",
                       description="Score images with SSEQ (Liu et al. 2014) or BRISQUE (Mittal et al. 2012); "
                                   "lower is better quality.")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="image files or folders")
    p.add_argument("--metric", choices=("sseq", "brisque"), default="sseq")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--json", action="store_true", help="print one JSON object: path → score")
    p.set_defaults(func=cmd_quality)

    p = sub.add_parser("demo", help="run the main job on a packaged photo",
                       description="Run pose estimation on a packaged photo (scikit-image's astronaut) "
                                   "and write the annotated picture and keypoints JSON.")
    p.add_argument("--out", default="demo_output", metavar="DIR", help="output folder (default: demo_output)")
    _add_backend_args(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("models", help="fetch or list the downloadable models",
                       description="Fetch models into the user cache (verified by SHA-256) or list them.")
    p.add_argument("action", choices=("fetch", "list"))
    p.add_argument("names", nargs="*", help="models to fetch (default: all)")
    p.add_argument("--from", dest="source", metavar="PATH",
                   help="install from a local copy of the source archive or of the model file (offline)")
    p.add_argument("--force", action="store_true", help="fetch again even if a verified copy exists")
    p.set_defaults(func=cmd_models)
    return parser


#: Exit statuses (README "Exit status"): the same rule for every command.
EXIT_OK, EXIT_PARTIAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


FIGURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")


def _check_outputs(args: argparse.Namespace) -> None:
    """The one output-path check, before any work: each output of the command is the right
    kind (file or folder), writable, and no folder of outputs is where its input images are."""
    from .io import check_output_dir, check_output_file

    cmd = args.command
    images_in = tuple(getattr(args, "inputs", None) or ())
    outputs: list[tuple[str, str]] = {
        "pose": [("out", "file" if getattr(args, "format", "") == "coco" else "dir"), ("draw", "dir")],
        "run": [("jsonl", "file"), ("openpose_json", "dir"), ("save_enhanced", "dir"), ("save_annotated", "dir")],
        "simulate": [("out", "file" if _is_video_input(args) else "dir"), ("figure", "figure")],
        "evaluate": [("out", "dir")], "privacy-audit": [("out", "dir")], "calibrate": [("out", "dir")],
        "reproduce": [("out", "dir")], "enhance": [("out", "dir")], "export": [("onnx", "file")],
        "train": [("out", "dir")], "demo": [("out", "dir")],
    }.get(cmd, [])
    for dest, kind in outputs:
        value = getattr(args, dest, None)
        if not value or value == "-":
            continue
        if kind == "dir":
            check_output_dir(value, images_in if dest in ("out", "draw") and cmd in ("pose", "enhance", "simulate")
                             else ())
        else:
            check_output_file(value, FIGURE_SUFFIXES if kind == "figure" else ())


def _is_video_input(args: argparse.Namespace) -> bool:
    from .film.video import is_video_path

    return any(is_video_path(p) for p in getattr(args, "inputs", []) or [])


def _join_negative_resolution(argv: list[str]) -> list[str]:
    """``--net-resolution -1x368`` → ``--net-resolution=-1x368`` (argparse takes -1x368 for an option)."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] == "--net-resolution" and arg.startswith("-1x"):
            out[-1] = f"--net-resolution={arg}"
        else:
            out.append(arg)
    return out


def _terminate(signum, frame):
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    """The ``shadowpose`` command: 0 done, 1 done with inputs skipped (``--keep-going``),
    2 a bad input or a system error (one line on stderr; ``--debug`` shows the traceback),
    130 after Ctrl-C, 143 after SIGTERM."""
    import signal
    import threading

    args = build_parser().parse_args(_join_negative_resolution(list(sys.argv[1:] if argv is None else argv)))
    debug = args.debug or bool(os.environ.get("SHADOWPOSE_DEBUG"))
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        _check_outputs(args)
        return int(args.func(args) or 0)
    except (ShadowposeError, OSError, MemoryError) as exc:
        if debug:
            raise
        print(f"shadowpose: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("shadowpose: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("shadowpose: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _one_line(exc: BaseException) -> str:
    """A user's error as one line: the file and the operating system's words for an OSError."""
    if isinstance(exc, MemoryError):
        return "out of memory (a smaller image, --net-resolution or --batch-size needs less)"
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror.lower()}" + (f" (and {exc.filename2})" if exc.filename2 else "")
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
