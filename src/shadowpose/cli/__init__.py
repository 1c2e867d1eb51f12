"""The ``shadowpose`` command line: a thin layer over the Python API.

One module per group of commands (``pose``, ``stream``, ``experiments``, ``models``, ``adapt``), each with
an ``add_commands(sub)`` that registers its parsers; ``args`` holds the argument types and option
groups they share. User errors (bad files, missing models) are printed as one line,
``shadowpose: error: …``, with exit status 2 and no traceback; set ``SHADOWPOSE_DEBUG=1`` (or
``--debug``) to see tracebacks.
"""

from __future__ import annotations

import argparse
import os
import sys

from .. import __version__
from ..errors import ShadowposeError, Terminated
from . import adapt, experiments, models, pose, signals, stream
from .args import check_outputs

#: Exit statuses (README "Exit status"): the same rule for every command.
EXIT_OK, EXIT_PARTIAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shadowpose",
        description="Privacy-preserving pose estimation through a camera covered by translucent film.",
    )
    parser.add_argument("--version", action="version", version=f"shadowpose {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a traceback instead of the one-line error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in (pose, stream, experiments, models, adapt):
        group.add_commands(sub)
    return parser


def _join_negative_resolution(argv: list[str]) -> list[str]:
    """``--net-resolution -1x368`` → ``--net-resolution=-1x368`` (argparse takes -1x368 for an option)."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] == "--net-resolution" and arg.startswith("-1x"):
            out[-1] = f"--net-resolution={arg}"
        else:
            out.append(arg)
    return out



def main(argv: list[str] | None = None) -> int:
    """The ``shadowpose`` command: 0 done, 1 done with inputs skipped (``--keep-going``),
    2 a bad input or a system error (one line on stderr; ``--debug`` shows the traceback),
    130 after Ctrl-C, 143 after SIGTERM."""
    args = build_parser().parse_args(_join_negative_resolution(list(sys.argv[1:] if argv is None else argv)))
    debug = args.debug or bool(os.environ.get("SHADOWPOSE_DEBUG"))
    previous = signals.install()   # Ctrl-C and SIGTERM the same way for every command, started how it may
    try:
        check_outputs(args)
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
        signals.restore(previous)   # main() called in-process (the tests do): the caller's handlers again



def _one_line(exc: BaseException) -> str:
    """A user's error as one line: the file and the operating system's words for an OSError."""
    if isinstance(exc, MemoryError):
        return "out of memory (a smaller image, --net-resolution or --batch-size needs less)"
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror.lower()}" + (f" (and {exc.filename2})" if exc.filename2 else "")
    return " ".join(str(exc).split()) or type(exc).__name__
