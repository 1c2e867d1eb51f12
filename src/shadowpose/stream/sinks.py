"""Where a run's results go: small sinks with one job each, fed in order by the consuming loop.

    sinks = [JsonlSink("kp.jsonl"), McapRecorder("run.mcap", clock=clock), MqttPublisher(...).start()]
    for result in pipeline.stream(source):
        record = result.to_json()
        for sink in sinks:
            sink.write(result, record)
    close_all(sinks)

Every sink follows :class:`Sink`: ``write`` is called from the consuming thread and must not
block for long (a network sink queues and sends from its own thread), ``close`` is called
once, after the end, an error, Ctrl-C or SIGTERM, and leaves the output complete; ``summary``
is a phrase for the run's summary line (or ``None``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import IO, Protocol, runtime_checkable

from ..pose.formats import write_openpose_json


@runtime_checkable
class Sink(Protocol):
    """One output of a run (see the module docstring)."""

    def write(self, result, record: dict) -> None:
        """One frame: its :class:`~shadowpose.stream.pipeline.FrameResult` and its JSON record."""

    def close(self) -> None:
        """Finish the output (called once, also after an interruption)."""

    def summary(self) -> str | None:
        """What the sink did, for the summary line."""


def close_all(sinks: list) -> None:
    """Close every sink, the last opened first (files before the network, whose close may wait
    seconds for a broker), each one even if one before it failed; then raise the first error."""
    first: BaseException | None = None
    for sink in reversed(sinks):
        try:
            sink.close()
        except BaseException as exc:   # a second Ctrl-C too: the other outputs still get closed
            first = first or exc
    if first is not None:
        raise first


class StreamClock:
    """Wall-clock time stamps of the frames (nanoseconds since the epoch) for recordings.

    The first result fixes the origin: the wall time its frame was read (now minus the
    pipeline's latency) minus its stream time. Every stamp is then origin + stream time: a
    live source's frames keep the times they were captured at, a file's frames are spaced
    by the file's frame rate (``ros2 bag play`` replays them at the video's speed, however
    fast the pipeline ran). Sinks that share a clock give a frame the same stamp.
    """

    def __init__(self) -> None:
        self.origin_ns: int | None = None

    def stamp_ns(self, record: dict) -> int:
        """The stamp of a frame, from its JSON record (``time``, ``latency_ms.total``)."""
        if self.origin_ns is None:
            latency_ns = round(record["latency_ms"]["total"] * 1e6)
            self.origin_ns = time.time_ns() - latency_ns - round(record["time"] * 1e9)
        return self.origin_ns + round(record["time"] * 1e9)


class JsonlSink:
    """The JSON-lines records, one line per frame, flushed as written (``-``: standard output).

    The file is opened at the first record, so a run without any decodable frame leaves an
    earlier file of that name as it was.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        self._out: IO[str] | None = sys.stdout if self.path == "-" else None
        self.lines = 0
        if self._out is None:
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)

    def write(self, result, record: dict) -> None:
        if self._out is None:
            self._out = open(self.path, "w", encoding="utf-8")
        self._out.write(json.dumps(record) + "\n")
        self._out.flush()   # a robot controller reads the lines as they come
        self.lines += 1

    def close(self) -> None:
        if self._out is not None and self._out is not sys.stdout:
            self._out.close()

    def summary(self) -> None:
        return None


class OpenPoseJsonSink:
    """OpenPose's per-frame files, ``<stem>_<frame:012d>_keypoints.json`` (each written atomically)."""

    def __init__(self, folder: str | Path, stem: str) -> None:
        self.folder, self.stem = Path(folder), stem
        self.folder.mkdir(parents=True, exist_ok=True)

    def write(self, result, record: dict) -> None:
        write_openpose_json(self.folder / f"{self.stem}_{result.frame:012d}_keypoints.json", result.people, result.ids)

    def close(self) -> None:
        pass

    def summary(self) -> None:
        return None


class OneCamera:
    """``sink`` fed only the records of camera ``camera`` (several cameras in one run: a file or
    an MQTT topic per camera)."""

    def __init__(self, sink, camera: str) -> None:
        self.sink, self.camera = sink, camera

    def write(self, result, record: dict) -> None:
        if result.camera == self.camera:
            self.sink.write(result, record)

    def close(self) -> None:
        self.sink.close()

    def summary(self) -> str | None:
        text = self.sink.summary()
        return f"{self.camera}: {text}" if text else None


class DeferSignals:
    """Ctrl-C and SIGTERM wait while a frame's outputs are written, so a recording interrupted
    between two frames closes cleanly instead of being cut inside a message.

    ``install()`` puts its handlers in place once (main thread only; elsewhere it does
    nothing); each ``with guard:`` is then a critical section that costs two attribute
    writes. A signal outside a section acts at once, as before; one inside acts when the
    section ends, by the handler that was there before (Ctrl-C: KeyboardInterrupt; the CLI's
    SIGTERM: Terminated). ``uninstall()`` restores those handlers.

    >>> guard = DeferSignals().install()
    >>> with guard:
    ...     pass
    >>> guard.uninstall()
    """

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self._previous: dict = {}
        self._pending: list[int] = []
        self._inside = False

    def install(self) -> "DeferSignals":
        import signal
        import threading

        if threading.current_thread() is threading.main_thread() and not self._previous:
            for name in self.SIGNALS:
                number = getattr(signal, name)
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def uninstall(self) -> None:
        import signal

        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        if self._inside:
            self._pending.append(signum)
        else:
            self._act(signum, frame)

    def _act(self, signum, frame) -> None:
        import signal

        handler = self._previous.get(signum)
        if callable(handler):
            handler(signum, frame)
        elif handler == signal.SIG_DFL:   # what the signal would have done: stop the process
            self.uninstall()
            signal.raise_signal(signum)

    def __enter__(self) -> "DeferSignals":
        self._inside = True
        return self

    def __exit__(self, *exc) -> None:
        self._inside = False
        if self._pending:
            signum = self._pending[0]
            self._pending.clear()
            self._act(signum, None)
