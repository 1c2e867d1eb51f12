"""Ctrl-C and SIGTERM for every command: an exception in the main thread, and a record that it came.

The handlers raise ``KeyboardInterrupt`` (SIGINT) and :class:`~shadowpose.errors.Terminated`
(SIGTERM), so that a command stops cleanly (outputs closed, summary, exit 130 / 143). Python runs
a handler at the next bytecode of the main thread, wherever that is — and an exception raised
inside library code that swallows everything (``except:``) is lost: 2 of 24 `run --serve`
stopped 0.02 s after their first line, while the pose network loaded, never stopped (issue 41).
So each handler also records the signal, and a long command calls :func:`check` at its
checkpoints (after its set-up, at each frame), which raises again what was lost.
"""

from __future__ import annotations

import signal
import threading

from ..errors import Terminated

_received: list[int] = []


def _raise(signum: int) -> None:
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def _handle(signum, frame) -> None:
    _received.append(signum)
    _raise(signum)


def install() -> dict:
    """The command's handlers for SIGINT and SIGTERM (main thread only; elsewhere nothing),
    whatever was there — an ignored SIGINT included (a script's background job: Ctrl-C and the
    SIGINT a supervisor or a test sends would never reach it; issue 38). Returns the previous
    handlers for :func:`restore`; forgets earlier signals."""
    _received.clear()
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {number: signal.signal(number, _handle) for number in (signal.SIGINT, signal.SIGTERM)}


def restore(previous: dict) -> None:
    """The handlers :func:`install` replaced (``main()`` called in-process, as the tests do)."""
    for number, handler in previous.items():
        signal.signal(number, handler)


def check() -> None:
    """Raise the exception of a signal that came, if one did and was swallowed on its way."""
    if _received:
        _raise(_received[0])


__all__ = ["check", "install", "restore"]
