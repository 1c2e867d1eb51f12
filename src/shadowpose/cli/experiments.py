"""The commands that measure: `simulate`, `evaluate`, `privacy-audit`, `calibrate`, `reproduce`, `quality`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from ..io.reports import fmt
from .args import (FRACTION, LAYERS, NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, add_backend_args, attack_help,
                   backend_spec, enhancer_help, make_estimator, number)


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..film.dataset import film_figure, simulate_folder
    from ..io import iter_image_paths, load_image
    from ..pose.formats import CocoGroundTruth

    from ..film.video import is_video_path, simulate_video

    from ..film import severity_ranges

    spec = None
    if args.film:
        from ..film.spec import read_film_spec

        if args.severity != 1.0:
            raise InputError("--severity and --film exclude each other: a film spec holds its own ranges")
        spec = read_film_spec(args.film)
        args.layers = args.layers or [spec.layers]
    try:
        ranges = spec.ranges if spec else severity_ranges(args.severity)
    except ValueError as exc:
        raise InputError(f"--severity: {exc}") from None
    if any(is_video_path(p) for p in args.inputs):
        if len(args.inputs) != 1:
            raise InputError("simulate takes one video at a time (or image files and folders)")
        if args.layers is None or len(args.layers) != 1:
            raise InputError(f"{args.inputs[0]}: a video is rendered through one film: give one --layers N")
        v = simulate_video(args.inputs[0], args.out, args.layers[0], seed=args.seed, ranges=ranges,
                           progress=not args.quiet)
        print(f"{v.frames} frames ({v.size[0]}x{v.size[1]}, {v.fps:g} fps) through {args.layers[0]} layer(s) → {v.out}")
        return 0
    args.layers = args.layers or [1, 2, 3]
    paths = iter_image_paths(args.inputs)
    gt = CocoGroundTruth(args.gt) if args.gt else None
    res = simulate_folder(paths, args.out, layers=args.layers, seed=args.seed, gt=gt, split=args.split, ranges=ranges,
                          progress=not args.quiet)
    print(f"{res.n_images} images × layers {' '.join(map(str, sorted(set(args.layers))))} → {res.out}/ "
          f"({res.n_rendered} rendered, {res.n_skipped_existing} already there)")
    if args.figure:
        chosen = sorted(p for p in (Path(res.out) / "clear").glob("*.png"))[: args.figure_rows]
        fig = film_figure([load_image(p) for p in chosen], args.figure, seed=args.seed, names=[p.name for p in chosen],
                         ranges=ranges)
        print(f"figure: {fig}")
    return 0



def cmd_evaluate(args: argparse.Namespace) -> int:
    from ..experiments.evaluate import EvalConfig, evaluate_pairs

    cfg = EvalConfig(
        enhancer=args.enhancer, backend=args.backend, net_resolution="x".join(map(str, args.net_resolution)),
        threshold_relative=None if args.threshold_px is not None else args.threshold_rel,
        threshold_px=args.threshold_px, sseq=args.sseq, brisque=args.brisque, layers=args.layers,
        group_by=args.group_by or [], multi_person=args.multi_person, reference_backend=args.reference_backend,
        scales=list(args.scales) if args.scales else None, flip=args.flip, box=args.box,
    )
    estimator = make_estimator(args) if args.multi_person or args.threads is not None else None
    m = evaluate_pairs(args.pair_dir, args.out, cfg, gt=args.gt, sseq_model=args.sseq_model,
                       progress=not args.quiet, estimator=estimator)
    for n, g in sorted(m["by_layers"].items(), key=lambda kv: int(kv[0])):
        extra = (f"  SSEQ {fmt(g['sseq_test'], 2)} (clear {fmt(g['sseq_clear'], 2)}, SR {fmt(g['sr'])})" if "sr" in g else "")
        print(f"{n} layer(s): KR {fmt(g['kr'])}  DR {fmt(g['dr'])}  SmAP {fmt(g['smap'])}{extra}")
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0



def cmd_privacy_audit(args: argparse.Namespace) -> int:
    from ..privacy.attacks import default_attacks
    from ..privacy.audit import AuditConfig, few_faces_note, found_clear_faces, privacy_audit

    cfg = AuditConfig(enhancer=args.enhancer, attacks=args.attack or default_attacks(), wiener_k=args.wiener_k,
                      min_face_confidence=args.min_face_confidence, layers=args.layers)
    audit = privacy_audit(args.pair_dir, args.out, cfg, progress=not args.quiet)
    for n, g in audit["by_layers"].items():
        rates = "  ".join(f"{k} {fmt(v['face_rate'])}" for k, v in g["kinds"].items())
        print(f"{n} layer(s): {g['faces_clear']} clear faces; found again: {rates}; privacy kept {fmt(g['privacy_kept'])}")
    few = few_faces_note(audit["by_layers"])
    if not found_clear_faces(audit["by_layers"]):
        print("note: no face was found in the clear images, so the face rates are undefined here "
              "(the PSNR/SSIM in the report still hold)", file=sys.stderr)
    elif few:
        print(f"note: {few}", file=sys.stderr)
    print(f"report: {Path(args.out) / 'audit.md'}")
    return 0



def cmd_calibrate(args: argparse.Namespace) -> int:
    from ..privacy.calibrate import calibrate, load_calibration, sample_frames
    from ..io import atomic_path, write_json
    from ..metrics.sseq import resolve_model_path

    model = resolve_model_path(args.sseq_model)   # fail before reading any frame
    reference = load_calibration(args.calibration)
    if (args.source is None) == (args.film is None):
        raise InputError("calibrate takes covered frames (FRAMES_DIR_OR_VIDEO) or --film SPEC_JSON, one of the two")
    if args.film:
        frames = film_spec_frames(args.film, args.max_frames)
        args.source = f"the film spec {args.film}"
    else:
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
        from ..io.files import dumps_json

        print(dumps_json(result.to_json(), indent=1))
    else:
        print(md, end="")
    return 0



def film_spec_frames(path: str, count: int) -> list:
    """``count`` frames of a fitted film: the bundled clear photos through it (seeds 0, 1, …)."""
    from ..assets import bundled_photos
    from ..film import simulate
    from ..film.spec import read_film_spec

    spec = read_film_spec(path)
    photos = bundled_photos()
    return [simulate(photos[i % len(photos)], spec.layers, rng=i, ranges=spec.ranges) for i in range(count)]



def cmd_reproduce(args: argparse.Namespace) -> int:
    from ..privacy.attacks import default_attacks
    from ..experiments.reproduce import ReproduceConfig, main_summary, reproduce

    cfg = ReproduceConfig(data=args.data, out=args.out, quick=args.quick, limit=args.limit, split=args.split,
                          seed=args.seed, runs=args.runs, retrain=args.retrain, configs=args.configs,
                          reference_weights=args.reference_weights, sseq_model=args.sseq_model,
                          audit_attacks=args.attack or default_attacks())
    results = reproduce(cfg, progress=not args.quiet)
    print(main_summary(results))
    print(f"report: {Path(args.out) / 'report.md'} ({results['minutes']} min)")
    return 0



def cmd_quality(args: argparse.Namespace) -> int:
    from ..io import iter_image_paths, load_image
    from ..metrics.quality import no_reference_score
    from ..metrics.sseq import resolve_model_path

    paths = iter_image_paths(args.images)
    model = resolve_model_path(args.sseq_model) if args.metric == "sseq" else None
    scores = {}
    for p in paths:
        try:
            scores[str(p)] = no_reference_score(load_image(p), args.metric, model)
        except ValueError as exc:   # an image too small to score
            raise InputError(f"{p}: {exc}") from None
    if args.json:
        from ..io.files import dumps_json

        print(dumps_json(scores, indent=1))
    else:
        for p, v in scores.items():
            print(f"{v:8.3f}  {p}")
    return 0



def _is_video_input(args: argparse.Namespace) -> bool:
    from ..film.video import is_video_path

    return any(is_video_path(p) for p in getattr(args, "inputs", []) or [])



def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    p = sub.add_parser("simulate", help="make clear / film image pairs (or a film video) with the film simulator",
                       description="Images: write a pair folder: OUT/clear/<stem>.png, OUT/shadow_L<n>/<stem>.png, "
                                   "OUT/meta.csv (sampled film parameters) and, with --gt, OUT/annotations.json. "
                                   "A video: `simulate VIDEO --layers N --out OUT.mp4` renders every frame through "
                                   "one film (fixed, with slow drift of the light) at the source's frame rate.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders of images, or one video")
    p.add_argument("--layers", type=LAYERS, nargs="+", default=None,
                   help="film layers to simulate (default: 1 2 3; one value for a video)")
    p.add_argument("--seed", type=NON_NEGATIVE_INT, default=0, help="random seed (same seed, same films)")
    p.add_argument("--severity", type=number(float, 0, 4, low_open=True), default=1.0,
                   help="film severity scale: 1 = the default film, 1.6 = much heavier film (docs/FILM.md); "
                        "recorded in meta.csv (images only)")
    p.add_argument("--film", metavar="SPEC_JSON",
                   help="render a fitted film (a film spec file written by `shadowpose adapt`, OUT.adapt/film.json) "
                        "instead of the default ranges; --layers defaults to the spec's")
    p.add_argument("--gt", metavar="COCO_JSON", help="COCO annotations: re-keyed to the new names in OUT/annotations.json")
    p.add_argument("--split", choices=("all", "test", "train"), default="all",
                   help="COCO split by image id (test: id divisible by 5); default all")
    p.add_argument("--out", required=True, metavar="OUT", help="the pair folder to write (a video: OUT.mp4)")
    p.add_argument("--figure", metavar="PNG", help="also draw clear / 1 / 2 / 3 layers for the first images")
    p.add_argument("--figure-rows", type=POSITIVE_INT, default=3, help="images in the figure (default 3)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_simulate, outputs=lambda a: [("out", "video" if _is_video_input(a) else "images-dir"),
                                                             ("figure", "figure")])

    p = sub.add_parser("evaluate", help="pose and image-quality metrics of an enhancer on a pair folder",
                       description="Enhance the film images of a pair folder, estimate poses on them and on the "
                                   "clear images, and write OUT_DIR/metrics.json, report.md, per_image.csv and "
                                   "metrics_by_layers.png. Resumable: per-image results are cached in OUT_DIR/cache.")
    p.add_argument("pair_dir", metavar="PAIR_DIR", help="a pair folder written by `shadowpose simulate`")
    p.add_argument("--enhancer", default="none", metavar="SPEC", help=enhancer_help("none"))
    p.add_argument("--gt", metavar="COCO_JSON", help="ground truth for OKS AP (default: PAIR_DIR/annotations.json)")
    p.add_argument("--group-by", nargs="+", metavar="COLUMN", help="also group by these meta.csv columns")
    p.add_argument("--layers", type=LAYERS, nargs="+", help="only these shadow_L<n> folders")
    p.add_argument("--sseq", action="store_true", help="also SSEQ of clear and enhanced images, and the Shadow Ratio")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--brisque", action="store_true", help="also BRISQUE of clear and enhanced images")
    p.add_argument("--threshold-rel", type=FRACTION, default=10 / 256,
                   help="keypoint match threshold as a share of the image's longer side (default 10/256)")
    p.add_argument("--threshold-px", type=POSITIVE, help="an absolute threshold in pixels instead")
    p.add_argument("--reference-backend", type=backend_spec, metavar="NAME",
                   help="the backend run on the clear images (default: --backend); e.g. --backend openpose-film "
                        "--reference-backend openpose counts against the original network on the clear twin")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_backend_args(p)
    p.set_defaults(func=cmd_evaluate, outputs=[("out", "dir")])

    p = sub.add_parser("privacy-audit", help="how many faces a detector finds again in film, enhanced and attacked images",
                       description="For a pair folder: the share of the clear images' faces (MediaPipe face "
                                   "detection) found again in the film images, the enhanced images and each "
                                   "attack's reconstruction, and their PSNR/SSIM to the clear images; writes "
                                   "OUT_DIR/audit.json, audit.md, per_image.csv and face_detection.png (no images "
                                   "of people). Resumable: per-image results are cached in OUT_DIR/cache.")
    p.add_argument("pair_dir", metavar="PAIR_DIR", help="a pair folder written by `shadowpose simulate`")
    p.add_argument("--enhancer", default="default", metavar="SPEC", help="the pose pipeline's " + enhancer_help("default"))
    p.add_argument("--attack", action="append", metavar="SPEC", help=attack_help())
    p.add_argument("--wiener-k", type=POSITIVE, help="the Wiener regulariser K (default: tuned per layer count)")
    p.add_argument("--min-face-confidence", type=number(float, 0, 1), default=0.5, help="face detector threshold (default 0.5)")
    p.add_argument("--layers", type=LAYERS, nargs="+", help="only these shadow_L<n> folders")
    p.add_argument("--out", required=True, metavar="OUT_DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_privacy_audit, outputs=[("out", "dir")])

    p = sub.add_parser("calibrate", help="estimate a covered camera's film strength from its frames",
                       description="From frames of a covered camera (an image folder, a video file or a camera "
                                   "index; no clear twin needed): the Shadow Ratio against the clear calibration "
                                   "photos' SSEQ, contrast and veil statistics, the equivalent number of simulated "
                                   "layers, the expected KR/DR/SmAP and face detectability, and a recommendation "
                                   "(the paper advises SR within [0.36, 0.45]). Frames are read, never written.")
    p.add_argument("source", nargs="?", metavar="FRAMES_DIR_OR_VIDEO", help="an image folder, a video file or a camera index")
    p.add_argument("--film", metavar="SPEC_JSON",
                   help="instead of frames: a fitted film (`shadowpose adapt`'s film spec) on the bundled clear photos")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=30, help="frames used, spread over the source (default 30)")
    p.add_argument("--clear", metavar="FRAMES_DIR_OR_VIDEO",
                   help="optional frames of the same scene without the film: compare changes, not absolute values")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--calibration", metavar="JSON", help="a simulator calibration (default: the packaged one)")
    p.add_argument("--out", metavar="DIR", help="also write DIR/calibration.json and calibration.md")
    p.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    p.set_defaults(func=cmd_calibrate, outputs=[("out", "dir")])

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
    p.add_argument("--attack", action="append", metavar="SPEC", help=attack_help())
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce, outputs=[("out", "dir")])

    p = sub.add_parser("quality", help="no-reference image quality (SSEQ or BRISQUE) of images",
                       description="Score images with SSEQ (Liu et al. 2014) or BRISQUE (Mittal et al. 2012); "
                                   "lower is better quality.")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="image files or folders")
    p.add_argument("--metric", choices=("sseq", "brisque"), default="sseq")
    p.add_argument("--sseq-model", metavar="PATH", help="SSEQ model.mat (default: $SHADOWPOSE_SSEQ_MODEL)")
    p.add_argument("--json", action="store_true", help="print one JSON object: path → score")
    p.set_defaults(func=cmd_quality)
