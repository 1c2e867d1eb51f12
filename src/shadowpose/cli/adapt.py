"""The command that learns a user's film: `adapt`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: adapt ran, but no candidate passed the ship rules: nothing was written (the shipped network stays).
EXIT_REFUSED = 1


def cmd_adapt(args: argparse.Namespace) -> int:
    from ..pose.adapt import Adapt

    job = Adapt(footage=args.footage, out=Path(args.out), minutes=args.minutes, clear=args.clear or [],
                base=args.base, resume=args.resume, data=Path(args.data),
                figure=Path(args.figure) if args.figure else None, labels=Path(args.labels) if args.labels else None,
                empty=args.empty or [], progress=not args.quiet)
    job.check()   # every bad input before any work
    try:
        result = job.run()
    except KeyboardInterrupt:
        kept = ", ".join(job.budget.stages) if job.budget is not None and job.budget.stages else "nothing yet"
        print(f"shadowpose: stopped; `shadowpose adapt ... --out {args.out} --resume` goes on from {job.state} "
              f"(kept: {kept})", file=sys.stderr)
        raise
    j = result.judged
    for name, v in j.items():
        agreement = f"  footage agreement {v['footage_agreement']:.3f}" if "footage_agreement" in v else ""
        if "footage_keypoints" in v:
            agreement += f", {v['footage_keypoints']:.1f} keypoints per frame"
        labelled = f"labelled-frames PCK {v['labelled_pck']:.3f}  " if "labelled_pck" in v else ""
        print(f"{name:16s} {labelled}fitted-film PCK {v['film_pck']:.3f}  clear PCK {v['clear_pck']:.3f}  "
              f"{v['false_people']:.2f} people per empty {'frame' if v.get('rooms_seen') in ('labels', 'empty footage') else 'room'}"
              f"{agreement}")
    spec = result.spec_path if result.spec_path is not None else "not fitted"
    print(f"film spec: {spec} ({result.minutes:.1f} of --minutes {args.minutes:g} used)")
    if result.written is None:
        print("not written: " + "; ".join(result.reasons) + f" — the shipped {args.base} stays the better choice "
              f"(details: {job.state / 'ship.json'})")
        return EXIT_REFUSED
    name = args.base
    print(f"weights: {result.written} ({result.chosen}); use --backend {name}:{result.written}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    from ..pose.adapt import BASES

    p = sub.add_parser("adapt", help="learn your film from covered footage and fine-tune the pose network to it",
                       description="Fit the film simulator to unlabeled footage of your covered camera (images, "
                                   "folders, videos), fine-tune the shipped pose network on that film within "
                                   "--minutes, and write the weights only if they beat the shipped ones on held-out "
                                   "photos through the fitted film (or, with --labels, on your labelled frames), keep "
                                   "clear photos within 0.02 PCK and report "
                                   "no more people in empty rooms (exit 1 and nothing written otherwise). Each stage's "
                                   "result (film spec and statistics, pseudo-labels, judgements, checkpoints) is kept "
                                   "in OUT.adapt/ as it ends; --resume goes on from the first one not kept. No "
                                   "footage frame is written unless --figure names a file.")
    p.add_argument("footage", nargs="+", metavar="FOOTAGE", help="covered images, folders of images or videos")
    p.add_argument("--out", required=True, metavar="WEIGHTS", help="the weights file to write (*.safetensors; never overwritten)")
    p.add_argument("--minutes", type=float, default=20.0,
                   help="the whole command's budget in minutes, the film fit and the judging included, counted over "
                        "--resume (default 20, at most 1440): it ends at most 30 s or 5 %% past it, whichever is more")
    p.add_argument("--clear", nargs="+", metavar="PHOTOS",
                   help="clear photos (or folders) of the scene without the film, to fit the film on "
                        "(default: the photos bundled with scikit-image); also added to the training photos. "
                        "Without DIR/lspet, at least 16 with people in view: every other one is held out, "
                        "labelled by the original network, to judge on")
    p.add_argument("--base", choices=list(BASES), default="openpose-film",
                   help="the shipped network to start from (default openpose-film)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run of OUT.adapt/ from its first stage not kept, within what is left "
                        "of --minutes (a larger --minutes gives it more)")
    p.add_argument("--data", default="../shared/data", metavar="DIR",
                   help="training and validation photos, each used if present: DIR/lspet (labelled; else "
                        "--clear photos are judged on), DIR/sots_indoor/clear (empty rooms; else held-out clear "
                        "photos without people), DIR/coco_person, DIR/coco_extra (default ../shared/data)")
    p.add_argument("--labels", metavar="JSON",
                   help="COCO person keypoints of some covered frames of your camera (file names relative to the "
                        "file, or under images/ beside it; not among FOOTAGE): adapt then judges on them — the "
                        "real film — instead of the fitted film. At least 10 frames with a person; 50 recommended. "
                        "Frames listed with no annotation (no one in view; 5 or more) are judged as your empty room")
    p.add_argument("--empty", nargs="+", metavar="EMPTY_FOOTAGE",
                   help="a few seconds of your covered camera with nobody in view (images, folders or videos; not "
                        "among FOOTAGE): half become hard negatives of the run (and every layer learns), half judge "
                        "the empty-room rule on your room through your film. Frames in which the shipped network "
                        "finds people are named (its false people, kept; take them out if someone was in view)")
    p.add_argument("--figure", metavar="PNG", help="also draw footage frames beside the fitted film (shows your frames)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_adapt, outputs=[("out", "safetensors"), ("figure", "figure")])
