"""`shadowpose pose` and `shadowpose demo`: keypoints of images."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from .args import add_backend_args, estimator_options, make_estimator


def cmd_pose(args: argparse.Namespace) -> int:
    from ..io import iter_image_paths
    from ..pose.batch import estimate_files, image_id_map_path
    from ..pose.formats import CocoGroundTruth

    paths = iter_image_paths(args.inputs)
    gt = CocoGroundTruth(args.gt) if args.gt else None
    estimator = make_estimator(args)
    res = estimate_files(paths, estimator, args.out, fmt=args.format, gt=gt, draw_dir=args.draw,
                         keep_going=args.keep_going, progress=not args.quiet)
    print(f"{res.n_images} images, {res.n_people} people → {args.out}"
          + (f" (image ids in {image_id_map_path(Path(args.out))})" if args.format == "coco" and gt is None else "")
          + (f"; drawings in {args.draw}" if args.draw else ""))
    if res.failed:
        print(f"shadowpose: error: {len(res.failed)} of {len(paths)} images could not be read", file=sys.stderr)
        return 1
    return 0



def cmd_demo(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    run_demo(Path(args.out), args.backend, **estimator_options(args))
    return 0



def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    from ..pose.openpose import ENGINES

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
    add_backend_args(p)
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="openpose networks: cv2.dnn (the default of openpose), its PyTorch port, or ONNX Runtime "
                        "(the default of openpose-film); the same maps")
    p.set_defaults(func=cmd_pose, outputs=lambda a: [("out", "json" if a.format == "coco" else "images-dir"),
                                                         ("draw", "images-dir")])

    from ..stream.pipeline import RUN_BACKEND, RUN_BOX, RUN_NET_RESOLUTION

    p = sub.add_parser("demo", help="what shadowpose does: a packaged photo through film, and a covered clip through run",
                       description="Show shadowpose on a packaged photo (scikit-image's astronaut) through 1-3 layers "
                                   "of simulated film beside the paper's pipeline, and a generated covered clip "
                                   "through run's pipeline; write the figures, the records and the keypoints.")
    p.add_argument("--out", default="demo_output", metavar="DIR", help="output folder (default: demo_output)")
    add_backend_args(p, default=RUN_BACKEND, net_resolution=RUN_NET_RESOLUTION, box=RUN_BOX)
    p.set_defaults(func=cmd_demo, outputs=[("out", "dir")])
