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
from . import adapt, experiments, models, pose, stream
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
    previous = previous_int = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
        # Started with SIGINT ignored (a script's background job: POSIX shells ignore it there, and
        # Python keeps an ignored SIGINT ignored), Ctrl-C and the SIGINT a supervisor or a test sends
        # to stop a command cleanly would never reach it: `run` and `ros` would go on for ever
        # (issue 38). Every command takes Ctrl-C the same way, started how it may: KeyboardInterrupt,
        # the outputs closed, exit 130.
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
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
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if previous_int is not None:   # main() called in-process (the tests do): the caller's SIGINT again
            signal.signal(signal.SIGINT, previous_int)



def _one_line(exc: BaseException) -> str:
    """A user's error as one line: the file and the operating system's words for an OSError."""
    if isinstance(exc, MemoryError):
        return "out of memory (a smaller image, --net-resolution or --batch-size needs less)"
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror.lower()}" + (f" (and {exc.filename2})" if exc.filename2 else "")
    return " ".join(str(exc).split()) or type(exc).__name__
