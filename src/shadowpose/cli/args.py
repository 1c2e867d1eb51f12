"""Argument types and option groups shared by the commands, and the output-path check."""

from __future__ import annotations

import argparse
from pathlib import Path
import math

from ..errors import InputError


def number(kind: type, low: float | None = None, high: float | None = None, low_open: bool = False):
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


FINITE = number(float)
POSITIVE_INT = number(int, 1)
NON_NEGATIVE_INT = number(int, 0)
POSITIVE = number(float, 0, low_open=True)
FRACTION = number(float, 0, 1, low_open=True)
LAYERS = number(int, 1, 3)
#: The largest network input side: beyond it one image needs gigabytes.
MAX_NET_SIDE = 2048



def resolution(text: str) -> tuple[int, int]:
    from ..pose.openpose import NET_MULTIPLE, parse_resolution

    try:
        w, h = parse_resolution(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if any(side != -1 and side % NET_MULTIPLE for side in (w, h)):
        near = "x".join(str(side if side == -1 else max(NET_MULTIPLE, round(side / NET_MULTIPLE) * NET_MULTIPLE))
                        for side in (w, h))
        raise argparse.ArgumentTypeError(f"{text}: each side must be a multiple of {NET_MULTIPLE} (e.g. {near})")
    if max(w, h) > MAX_NET_SIDE:
        raise argparse.ArgumentTypeError(f"{text}: a side above {MAX_NET_SIDE} needs more memory than a frame is worth")
    return w, h


def scale(text: str) -> float:
    from ..pose.openpose import SCALE_RANGE

    return number(float, *SCALE_RANGE)(text)


def registry_help(registry) -> str:
    """A registry's entries for an argparse help text: its ``%`` escaped (argparse formats every
    help with ``%``, so a description's "17 % fewer" would break ``--help``)."""
    return registry.help().replace("%", "%%")


def enhancer_help(default: str) -> str:
    from ..enhance import ENHANCERS

    return f"enhancer NAME[:WEIGHTS] (default: {default}) — {registry_help(ENHANCERS)}"


def backend_spec(text: str) -> str:
    from ..pose import parse_backend

    try:
        parse_backend(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def attack_help() -> str:
    from ..privacy.attacks import ATTACKS

    return (f"a privacy attack: {registry_help(ATTACKS)}; or any enhancer spec, e.g. attacker (the shipped learned "
            "reconstruction attacker) or NAME:WEIGHTS; repeat for several (default: wiener and attacker)")


def architectures() -> str:
    from ..enhance.nets import ARCHITECTURES

    return ", ".join(ARCHITECTURES.names())


class LazyHelp(argparse._StoreAction):
    """A stored option whose ``help`` may be a function, called only when help is shown: the
    enhancement networks' registry imports PyTorch, which would add 1.7 s to every start."""

    @property
    def help(self):
        return self._help() if callable(self._help) else self._help

    @help.setter
    def help(self, value):
        self._help = value


def add_backend_args(p: argparse.ArgumentParser, default: str = "openpose",
                      net_resolution: str | None = None, box: str = "fixed") -> None:
    from ..pose import BACKENDS
    from ..pose.openpose import BOXES, DEFAULT_NET_RESOLUTION, format_resolution

    net_resolution = net_resolution or format_resolution(DEFAULT_NET_RESOLUTION)
    p.add_argument("--backend", type=backend_spec, default=default, metavar="NAME[:WEIGHTS]",
                   help=f"pose estimator (default: {default}) — {registry_help(BACKENDS)}")
    p.add_argument("--net-resolution", type=resolution, default=net_resolution, metavar="WxH",
                   help="openpose networks: box the network input is fitted into, keeping the aspect "
                        f"ratio; -1 for one side (default: {net_resolution})")
    p.add_argument("--box", choices=BOXES, default=box,
                   help="openpose networks: 'oriented' turns the --net-resolution box to each image's orientation "
                        "(a portrait frame gets a portrait box of the same pixels), 'fixed' keeps it as given "
                        f"(default: {box})")
    p.add_argument("--scales", type=scale, nargs="+", default=None, metavar="S",
                   help="openpose networks, test-time augmentation: average the maps at these input scales "
                        "(x --net-resolution), e.g. 1 1.5, after the inputs; a scale s costs about s² of one pass (default: 1)")
    p.add_argument("--flip", action="store_true",
                   help="openpose networks, test-time augmentation: also average the maps of the mirror image "
                        "(twice the passes)")
    p.add_argument("--multi-person", action="store_true",
                   help="mediapipe: run BlazePose on each person box found by openpose "
                        "(BlazePose alone finds one person per image)")
    p.add_argument("--threads", type=POSITIVE_INT, default=None, help="CPU threads of each pose network pass (default: the libraries' choice; run on ≤ 2 cores: 1 per pass, "
                        "or all of them when one frame runs at a time with --enhancer none)")


def add_min_hits(p: argparse.ArgumentParser) -> None:
    """``--min-hits`` of `run` and `ros` (the tracker's confirmation, :class:`~shadowpose.stream.tracking.Tracker`)."""
    p.add_argument("--min-hits", type=POSITIVE_INT, default=1, metavar="N",
                   help="report a person only from their N-th consecutive frame (fewer flickering false people; "
                        "default 1: at once)")


def estimator_options(args: argparse.Namespace) -> dict:
    """create_estimator's keywords from a command's backend arguments."""
    options = {"net_resolution": args.net_resolution, "threads": args.threads, "multi_person": args.multi_person,
               "box": args.box}
    if getattr(args, "engine", None):
        options["engine"] = args.engine
    return {**options, **augmentation(args)}


def augmentation(args: argparse.Namespace) -> dict:
    """The test-time augmentation keywords (``scales``, ``flip``) a command was given, none when not."""
    from ..pose import augmentation_options

    if args.scales and max(args.net_resolution) * max(args.scales) > MAX_NET_SIDE:
        raise InputError(f"--scales {max(args.scales):g} × --net-resolution {max(args.net_resolution)} is a side above "
                         f"{MAX_NET_SIDE}: more memory than a frame is worth")
    return augmentation_options(args.scales, args.flip)


def make_estimator(args: argparse.Namespace):
    from ..pose import create_estimator

    return create_estimator(args.backend, **estimator_options(args))


#: the options whose values a command reads (an output may not be one of these files)
INPUT_OPTIONS = ("inputs", "source", "footage", "clear", "labels", "gt", "config", "pairs")


def check_outputs(args: argparse.Namespace) -> None:
    """The one output-path check, before any work: each output a command declares (its parser's
    ``outputs`` default: ``(dest, kind)`` pairs, or a function of the arguments giving them) is
    the right kind — a folder (``dir``; ``images-dir``: not where its input images are) or a file
    of one of :data:`shadowpose.io.kinds.FILE_KINDS` (its suffix, and an existing file there
    replaced only if it is of that kind: :func:`~shadowpose.io.kinds.check_replaceable`) —
    writable, no two outputs name the same path, and no output is one of the command's input files."""
    from ..io import check_output_dir, check_output_file
    from ..io.files import resolved
    from ..io.kinds import FILE_KINDS, check_replaceable

    outputs = getattr(args, "outputs", ())
    images_in = tuple(getattr(args, "inputs", None) or ())
    inputs: dict[Path, str] = {}
    for dest in INPUT_OPTIONS:
        values = getattr(args, dest, None)
        for value in values if isinstance(values, (list, tuple)) else [values]:
            if isinstance(value, (str, Path)) and value != "-" and Path(value).is_file():
                inputs.setdefault(resolved(value), option_name(dest))
    seen: dict[Path, str] = {}
    for dest, kind in (outputs(args) if callable(outputs) else outputs):
        value = getattr(args, dest, None)
        if not value or value == "-":
            continue
        option, path = option_name(dest), resolved(value)
        if path in seen:
            raise InputError(f"{seen[path]} and {option} name the same path ({value}): each output needs its own")
        seen[path] = option
        if path in inputs:
            raise InputError(f"{option} {value}: is the input of {inputs[path]}; it would be replaced — "
                             "name another path")
        if kind in ("dir", "images-dir"):
            check_output_dir(value, images_in if kind == "images-dir" else ())
        else:
            check_output_file(value, FILE_KINDS[kind].suffixes if kind != "onnx" else ())
            if kind == "onnx" and not str(value).lower().endswith(".onnx"):
                raise InputError(f"{value}: an ONNX file must end in .onnx (--enhancer and --backend NAME:FILE "
                                 "pick ONNX Runtime by that suffix)")
            check_replaceable(value, kind, option)


def option_name(dest: str) -> str:
    """The option a parser's ``dest`` comes from, for messages (positional ``inputs`` as INPUT)."""
    return {"inputs": "INPUT", "footage": "FOOTAGE", "pairs": "PAIR_DIR"}.get(dest, "--" + dest.replace("_", "-"))