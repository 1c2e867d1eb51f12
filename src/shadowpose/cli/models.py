"""The commands of networks and weights: `enhance`, `export`, `train`, `models`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError, ShadowposeError
from .args import POSITIVE_INT, LazyHelp, architectures, backend_spec, enhancer_help


def cmd_enhance(args: argparse.Namespace) -> int:
    from ..enhance.batch import enhance_files
    from ..io import iter_image_paths

    paths = iter_image_paths(args.inputs)
    n = enhance_files(paths, args.out, args.enhancer, batch_size=args.batch_size, threads=args.threads,
                      onnx=not args.no_onnx, progress=not args.quiet)
    print(f"{n} images enhanced with {args.enhancer} → {args.out}/")
    return 0



def cmd_export(args: argparse.Namespace) -> int:
    from ..enhance import create_enhancer
    from ..enhance.inference import NetworkEnhancer, export_onnx

    if args.backend:
        return _export_pose(args.backend, args.onnx)
    enh = create_enhancer(args.enhancer or "default")
    if not isinstance(enh, NetworkEnhancer):
        raise InputError(f"enhancer {args.enhancer or 'default'!r} is not a trained network that can be exported")
    arch = enh.meta.get("arch")   # recorded in the file: it runs under this architecture's names only
    print(f"exported {export_onnx(enh.model, args.onnx, arch=arch, kwargs=enh.meta.get('kwargs'))}")
    return 0



def cmd_train(args: argparse.Namespace) -> int:
    from functools import partial

    from ..pose.torch_openpose import ARCH as POSE_ARCH
    from ..runs import read_toml

    doc = read_toml(args.config)
    if doc.get("model", {}).get("arch") == POSE_ARCH:   # a film-adapted pose network
        from ..pose.train import PoseTrainConfig, train_pose

        cfg = PoseTrainConfig.from_dict(doc, args.config)
        run = partial(train_pose, cfg, config_path=args.config)
    else:
        from ..enhance.train import train

        run = partial(train, args.config, arch=args.enhancer)
    try:
        final = run(args.out, resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        if (Path(args.out) / "ckpt" / "latest.json").is_file():
            print(f"shadowpose: stopped; --resume goes on from {args.out}'s last checkpoint", file=sys.stderr)
        raise
    print(f"weights: {final}")
    return 0



def cmd_models(args: argparse.Namespace) -> int:
    from ..assets import ASSETS, fetch_model, find_model

    if args.action == "list":
        for line in model_list():
            print(line)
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



def model_list() -> list[str]:
    """One line per selectable model: the downloadable OpenPose graph (fetched or not), then the
    pose and enhancer weights shipped in the package, each with its size, licence, the training
    run that made it and whether the installed file's checksum verifies."""
    from ..assets import ASSETS, find_model
    from ..enhance import ENHANCERS
    from ..pose import BACKENDS, FIRST_STAGES

    lines = ["downloadable (`shadowpose models fetch`):"]
    for a in ASSETS.values():
        try:
            p = find_model(a)
            state = f"checksum verified: {p}" if p else f"not fetched (would go to {a.cache_path})"
        except ShadowposeError as exc:
            state = f"checksum FAILS: {exc}"
        lines.append(f"  {a.name}  [{a.licence}; {a.size / 1e6:.1f} MB from {a.requirement}; "
                     f"--backend openpose]  {state}")
    for title, registry, option in (("pose networks", BACKENDS, "--backend"), ("enhancers", ENHANCERS, "--enhancer")):
        lines.append(f"shipped {title} ({option} NAME):")
        listed = set()
        for entry in registry:
            w = entry.weights
            if w is None or w in listed:
                continue
            listed.add(w)
            size = _size(w.file.stat().st_size) if w.file.is_file() else "size unknown"
            same = [e.name for e in registry if e.weights == w and e.name != entry.name and e.name not in FIRST_STAGES]
            cuts = [f"{e.name}: its first {FIRST_STAGES[e.name][1]} stages" for e in registry
                    if e.weights == w and e.name in FIRST_STAGES]
            alias = (f" (= {', '.join(same)})" if same else "") + (f" (also {'; '.join(cuts)})" if cuts else "")
            lines.append(f"  {entry.name}{alias}  [{w.licence}; {size}; trained in {w.run}]  {w.state()}: {w.file}")
    return lines


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 100_000 else f"{n / 1e3:.0f} kB"


def _export_pose(backend: str, onnx: str) -> int:
    """Export a film-adapted pose network with the grouping its weights file recommends."""
    from ..pose import FIRST_STAGES, SHIPPED, parse_backend, shipped_weights
    from ..pose.openpose import first_stages_of
    from ..pose.torch_openpose import export_onnx, load_weights

    name, weights = parse_backend(backend)
    shipped, stages = FIRST_STAGES.get(name, (name, None))
    if weights is None and shipped in SHIPPED:
        weights = shipped_weights(shipped, name)   # checksum checked, as when it runs
    if weights is None:
        raise InputError(f"pose backend {backend!r} has no trained weights to export (only the film-adapted "
                         f"networks do: {', '.join([*SHIPPED, *FIRST_STAGES])}, or NAME:WEIGHTS)")
    model, meta = load_weights(weights)
    if stages is not None:
        model = first_stages_of(model, stages, weights)
    print(f"exported {export_onnx(model, onnx, grouping=meta.get('grouping'))}")
    return 0



def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register this module's commands on the ``shadowpose`` parser."""
    p = sub.add_parser("enhance", help="enhance film images with an enhancer",
                       description="Enhance images (files or folders); outputs keep the inputs' stems and "
                                   "pixel sizes (PNG). Networks run with ONNX Runtime when installed, else PyTorch.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files or folders")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--enhancer", default="default", metavar="SPEC", help=enhancer_help("default"))
    p.add_argument("--batch-size", type=POSITIVE_INT, default=8, help="images of one size enhanced together (default 8)")
    p.add_argument("--threads", type=POSITIVE_INT, default=None, help="CPU threads")
    p.add_argument("--no-onnx", action="store_true", help="use PyTorch even if ONNX Runtime is installed")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_enhance, outputs=[("out", "images-dir")])

    p = sub.add_parser("export", help="export a trained enhancer or pose network to ONNX",
                       description="Write a trained network as ONNX with dynamic batch, height and width "
                                   "(run by ONNX Runtime; a pose network's file keeps the grouping its weights "
                                   "recommend, and runs as --backend openpose-film:FILE.onnx).")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--enhancer", default=None, metavar="SPEC", help="an enhancer NAME[:WEIGHTS] (default: default)")
    what.add_argument("--backend", type=backend_spec, default=None, metavar="NAME[:WEIGHTS]",
                      help="a film-adapted pose network instead (openpose-film, openpose-film-4, openpose-film-fast, or NAME:WEIGHTS)")
    p.add_argument("--onnx", required=True, metavar="PATH")
    p.set_defaults(func=cmd_export, outputs=[("onnx", "onnx")])   # NAME:FILE.onnx runs on ONNX Runtime by its suffix

    p = sub.add_parser("train", help="train an enhancement network on simulated film",
                       description="Train an enhancer on clear photos through freshly simulated film "
                                   "(see configs/ and docs/ENHANCE.md). Checkpoints often; --resume continues "
                                   "a killed run exactly. Several processes: torchrun --nproc-per-node N -m "
                                   "shadowpose.cli train ...")
    p.add_argument("--config", required=True, metavar="FILE", help="a TOML configuration (configs/fast.toml)")
    p.add_argument("--enhancer", metavar="ARCH", action=LazyHelp,
                   help=lambda: f"override the config's architecture ({architectures()})")
    p.add_argument("--out", required=True, metavar="RUN_DIR")
    p.add_argument("--resume", action="store_true", help="continue the run in RUN_DIR from its last checkpoint")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train, outputs=[("out", "dir")])

    p = sub.add_parser("models", help="fetch the downloadable models, or list every selectable one",
                       description="Fetch models into the user cache (verified by SHA-256), or list every model "
                                   "a command can select: the downloadable OpenPose graph and the pose and enhancer "
                                   "weights shipped in the package, with size, licence, training run and whether "
                                   "the checksum verifies.")
    p.add_argument("action", choices=("fetch", "list"))
    p.add_argument("names", nargs="*", help="models to fetch (default: all)")
    p.add_argument("--from", dest="source", metavar="PATH",
                   help="install from a local copy of the source archive or of the model file (offline)")
    p.add_argument("--force", action="store_true", help="fetch again even if a verified copy exists")
    p.set_defaults(func=cmd_models)
