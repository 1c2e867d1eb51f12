"""Several cameras in one stream: names, the cameras file, and :class:`MultiSource`.

One `shadowpose run` for every covered camera of a room or a flat (docs/STREAM.md, "Many
cameras, one box"): one network session for all of them, each camera with its own tracker,
ids and signals. :class:`MultiSource` reads every camera in a thread of its own and hands the
pipeline their frames in turn (round robin over the cameras that have a frame ready), each
:class:`~shadowpose.stream.sources.Frame` tagged with its camera's name:

- **fair**: a camera at 30 frames/s gets one turn per round like a camera at 5, so it cannot
  starve it; ``max_fps`` caps a camera (frames that come sooner are skipped and counted);
- **live cameras never wait for each other**: a live camera keeps only its newest frame (the
  one it replaces counts as dropped, per camera); a file is never dropped from (its reader
  waits);
- **a camera that fails** (unplugged, a URL that stays down after its reconnection backoff) ends
  with a warning while the others go on; one that cannot open at start is left out with a
  warning (:func:`open_cameras`), unless none opens.

The cameras file (``--cameras FILE``, TOML)::

    [[camera]]
    name = "kitchen"                # letters, digits, _ and - (an MQTT topic level, a file stem)
    source = "rtsp://192.168.1.20/stream1"
    max_fps = 10                    # optional
    backend = "openpose-film-fast:adapted.safetensors"   # optional: this camera's own network (adapt's weights)
    camera_fov = 70                 # optional: this camera's signals options (docs/SIGNALS.md)
    camera_height = 2.1
    camera_tilt = 25

Nothing here writes anything.
"""

from __future__ import annotations

import logging
import queue
import re
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, ShadowposeError
from ..io.files import not_there
from .camera_names import camera_name, safe_camera_name
from .sources import URL_RE, Frame, FrameSource, open_source, put_newest

log = logging.getLogger(__name__)

#: cameras one process takes (docs/STREAM.md: 8 cameras at 5 frames/s is the measured limit on 2 cores)
MAX_CAMERAS = 16
#: the keys a camera may have in the cameras file; the signals' options are per camera
SIGNAL_KEYS = ("camera_fov", "camera_info", "camera_height", "camera_tilt", "long_lie_s")
CAMERA_KEYS = ("name", "source", "max_fps", "backend") + SIGNAL_KEYS
#: ``--source NAME=SRC``: the name before the first ``=`` (no ``/`` or ``:`` in it, so a URL's
#: query or a path is never read as a name; the name is then checked by :func:`camera_name`)
NAMED_SOURCE_RE = re.compile(r"^([^=/:\\]+)=(.+)$")
#: frames a file camera reads ahead of the pipeline
FILE_QUEUE = 2
#: seconds the merged stream waits for any camera before looking at the stop flag again
POLL_S = 0.05


@dataclass
class CameraSpec:
    """One camera of a multi-camera run: its name, its source spec, a frame-rate cap, its own
    signals options (:data:`SIGNAL_KEYS`; none: the command's) and its own pose backend
    (``NAME[:WEIGHTS]``; None: the command's)."""

    name: str
    source: str
    max_fps: float | None = None
    signals: dict = field(default_factory=dict)
    backend: str | None = None


def is_path(spec: str) -> bool:
    """A source spec that names a file or a folder (not a camera index, not a URL), as
    :func:`~shadowpose.stream.sources.open_source` reads it."""
    return not spec.isdigit() and not URL_RE.match(spec)


def stem_of(spec: str) -> str:
    """The camera name a source spec gets when none is given (``../a/kitchen.mp4`` → ``kitchen``,
    ``0`` → ``camera0``, a URL → its last path part)."""
    return safe_camera_name(FrameSource(spec).stem)


def camera_signal_options(command: dict, own: dict) -> dict:
    """A camera's signals options: the command's, overridden by the camera's own. A camera that
    names its lens (``camera_fov`` or ``camera_info``) replaces the command's, whichever kind."""
    base = dict(command)
    if "camera_fov" in own or "camera_info" in own:
        base.pop("camera_fov", None)
        base.pop("camera_info", None)
    return {**base, **own}


def parse_sources(sources: list[str]) -> list[CameraSpec]:
    """``--source`` given several times (``SRC`` or ``NAME=SRC``) → camera specs, checked
    (:func:`check_cameras`)."""
    specs = []
    for text in sources:
        m = NAMED_SOURCE_RE.match(text)
        if m and not Path(text).exists():
            specs.append(CameraSpec(camera_name(m.group(1), "--source NAME=SRC:"), m.group(2)))
        else:
            specs.append(CameraSpec(stem_of(text), text))
    return check_cameras(specs, "--source")


def read_cameras_file(path: str | Path) -> list[CameraSpec]:
    """The cameras of a TOML cameras file (module docstring), checked: an unknown key, a
    missing source, a bad name or value is one :class:`InputError` naming the file and the
    camera. A relative file source is taken from the cameras file's folder."""
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such cameras file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    extra = sorted(set(data) - {"camera"})
    if extra:
        raise InputError(f"{path}: unknown key {extra[0]!r} (a cameras file holds [[camera]] tables)")
    tables = data.get("camera")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError(f"{path}: no [[camera]] table (each camera: name = \"…\", source = \"…\")")
    specs = []
    for k, table in enumerate(tables, 1):
        where = f"{path}: camera {table.get('name', k)!r}" if isinstance(table.get("name"), str) else f"{path}: camera {k}"
        unknown = sorted(set(table) - set(CAMERA_KEYS))
        if unknown:
            raise InputError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(CAMERA_KEYS)})")
        if not isinstance(table.get("source"), (str, int)) or isinstance(table.get("source"), bool):
            raise InputError(f"{where}: needs source = \"…\" (a camera index, video, folder or URL)")
        source = str(table["source"])
        if is_path(source) and not Path(source).is_absolute():
            source = str(path.parent / source)
        name = table.get("name", stem_of(source))
        if not isinstance(name, str):
            raise InputError(f"{where}: name must be a string")
        max_fps = table.get("max_fps")
        if max_fps is not None and (isinstance(max_fps, bool) or not isinstance(max_fps, (int, float))
                                    or not 0 < max_fps <= 1000):
            raise InputError(f"{where}: max_fps must be a number in (0, 1000], got {max_fps!r}")
        signals = {key: table[key] for key in SIGNAL_KEYS if key in table}
        for key, value in signals.items():
            wanted = str if key == "camera_info" else (int, float)
            if isinstance(value, bool) or not isinstance(value, wanted):
                raise InputError(f"{where}: {key} must be {'a path' if key == 'camera_info' else 'a number'}, "
                                 f"got {value!r}")
        if "camera_info" in signals and not Path(str(signals["camera_info"])).is_absolute():
            signals["camera_info"] = str(path.parent / str(signals["camera_info"]))
        backend = table.get("backend")
        if backend is not None:
            backend = _backend(backend, path.parent, where)
        specs.append(CameraSpec(camera_name(name, f"{where}: name"), source, max_fps, signals, backend))
    return check_cameras(specs, str(path))


def _backend(value, folder: Path, where: str) -> str:
    """A camera's ``backend = "NAME[:WEIGHTS]"``, its weights' path taken from the cameras
    file's folder, checked by the pose registry."""
    from ..pose import parse_backend

    if not isinstance(value, str):
        raise InputError(f"{where}: backend must be a string (NAME[:WEIGHTS])")
    name, _, weights = value.partition(":")
    if weights and not Path(weights).is_absolute():
        value = f"{name}:{folder / weights}"
    try:
        parse_backend(value)
    except InputError as exc:
        raise InputError(f"{where}: backend: {exc}") from None
    return value


def check_cameras(specs: list[CameraSpec], where: str) -> list[CameraSpec]:
    """The same source twice, two cameras with one name, more than :data:`MAX_CAMERAS`:
    :class:`InputError` naming the camera."""
    if len(specs) > MAX_CAMERAS:
        raise InputError(f"{where}: {len(specs)} cameras; one process takes at most {MAX_CAMERAS} "
                         "(run another `shadowpose run` for the rest)")
    names: dict[str, str] = {}
    sources: dict[str, str] = {}
    for spec in specs:
        if spec.name in names:
            raise InputError(f"{where}: two cameras are named {spec.name!r} ({names[spec.name]} and {spec.source}); "
                             "name them (--source NAME=SRC, or name = \"…\" in a cameras file)")
        key = str(Path(spec.source).resolve()) if is_path(spec.source) else spec.source
        if key in sources:
            raise InputError(f"{where}: camera {spec.name!r}: the same source as camera {sources[key]!r} ({spec.source})")
        names[spec.name], sources[key] = spec.source, spec.name
    return specs


def open_cameras(specs: list[CameraSpec], left_out: dict[str, str] | None = None,
                 **options) -> list[tuple[CameraSpec, FrameSource]]:
    """Each camera's source (:func:`~shadowpose.stream.sources.open_source` with ``options``).
    A path that does not exist is bad input (:class:`InputError`, nothing opened); a camera
    or URL that cannot be opened is left out with a warning on standard error (and its error
    in ``left_out``, by name), unless none opens (then the first camera's error)."""
    for spec in specs:   # every path checked before any camera opens
        if is_path(spec.source) and not Path(spec.source).exists():
            raise InputError(f"camera {spec.name!r}: {not_there(spec.source)}")
    opened, errors = [], []
    try:
        for spec in specs:
            try:
                opened.append((spec, open_source(spec.source, **options)))
            except ShadowposeError as exc:
                if isinstance(exc, InputError):
                    raise InputError(f"camera {spec.name!r}: {exc}") from None
                errors.append(exc)
                if left_out is not None:
                    left_out[spec.name] = one_line(exc)
                print(f"shadowpose: warning: camera {spec.name!r} left out: {exc}", file=sys.stderr)
    except BaseException:
        for _, src in opened:
            src.close()
        raise
    if not opened:
        raise errors[0]
    return opened


def one_line(exc: BaseException) -> str:
    """An error as one line (OpenCV's span several, some say nothing)."""
    return " ".join(str(exc).split()) or type(exc).__name__


class _Reader:
    """One camera's reading thread and its waiting frames (see :class:`MultiSource`). The counts
    are written by the thread alone; once ``ended`` is set, ``delivered`` is final: the frames
    the pipeline gets from this camera."""

    def __init__(self, spec: CameraSpec, src: FrameSource, wake: threading.Condition, stop: threading.Event) -> None:
        self.spec, self.src, self.wake, self.stop = spec, src, wake, stop
        self.q: queue.Queue = queue.Queue(maxsize=1 if src.live else FILE_QUEUE)
        self.ended = False
        self.error: str | None = None
        self.read = self.put = self.dropped = self.capped = 0
        self._last_t: float | None = None
        self.thread = threading.Thread(target=self._run, name=f"shadowpose-camera-{spec.name}", daemon=True)

    @property
    def delivered(self) -> int:
        """Frames put in the queue and not replaced there by a newer one."""
        return self.put - self.dropped

    def _run(self) -> None:
        try:
            gap = 1.0 / self.spec.max_fps if self.spec.max_fps else 0.0
            for frame in self.src:
                if self.stop.is_set():
                    return
                self.read += 1
                if gap and self._last_t is not None and frame.time - self._last_t < gap - 1e-6:
                    self.capped += 1   # above the camera's frame-rate cap
                    continue
                self._last_t = frame.time
                frame.camera = self.spec.name
                if self.src.live:
                    self.dropped += put_newest(self.q, frame)
                    self.put += 1
                else:
                    while not self.stop.is_set():
                        try:
                            self.q.put(frame, timeout=POLL_S)
                            self.put += 1
                            break
                        except queue.Full:
                            continue
                with self.wake:
                    self.wake.notify_all()
        except BaseException as exc:   # a camera that failed ends; the others go on
            self.error = one_line(exc)
            print(f"shadowpose: warning: camera {self.spec.name!r} stopped: {self.error}", file=sys.stderr)
        finally:
            self.ended = True
            with self.wake:
                self.wake.notify_all()

    def take(self) -> Frame | None:
        try:
            return self.q.get_nowait()
        except queue.Empty:
            return None


class MultiSource(FrameSource):
    """The frames of several cameras as one stream (module docstring), each tagged with its
    camera's name in :attr:`Frame.camera`.

    The pipeline sees a source it must not drop from (``live`` is False): each live camera
    drops for itself, so that a frame of one camera never gives way to another camera's.
    ``cameras`` are (spec, opened source) pairs, e.g. from :func:`open_cameras`; the sources
    are closed with this one.
    """

    live = False

    def __init__(self, cameras: list[tuple[CameraSpec, FrameSource]]) -> None:
        if not cameras:
            raise ValueError("MultiSource needs at least one camera")
        # (not FrameSource.__init__: its counters are the cameras' here)
        self.spec, self.cameras = "+".join(spec.name for spec, _ in cameras), cameras
        self.fps = max(src.fps for _, src in cameras)
        self._stop = threading.Event()
        self._wake = threading.Condition()
        self._closed = False
        self.readers = [_Reader(spec, src, self._wake, self._stop) for spec, src in cameras]

    @property
    def names(self) -> list[str]:
        return [spec.name for spec, _ in self.cameras]

    @property
    def stem(self) -> str:
        return "cameras"

    @property
    def any_live(self) -> bool:
        return any(src.live for _, src in self.cameras)

    def __iter__(self) -> Iterator[Frame]:
        for r in self.readers:
            if r.thread.ident is None:
                r.thread.start()
        turn = 0
        while not self._stop.is_set():
            n = len(self.readers)
            for k in range(n):   # round robin from the camera after the last one served
                r = self.readers[(turn + k) % n]
                frame = r.take()
                if frame is not None:
                    turn = (turn + k + 1) % n
                    yield frame
                    break
            else:
                with self._wake:   # looked at under the lock a reader notifies under: no wake-up is missed
                    if all(r.q.empty() for r in self.readers):
                        if all(r.ended for r in self.readers):
                            return
                        self._wake.wait(POLL_S)

    def per_camera(self) -> dict[str, dict]:
        """Per camera: frames read, handed to the pipeline, dropped (a live camera's stale
        frames), skipped by ``max_fps``, whether it ended, and its error."""
        return {r.spec.name: {"read": r.read, "delivered": r.delivered, "dropped": r.dropped, "capped": r.capped,
                              "ended": r.ended, "error": r.error,
                              "reconnects": r.src.reconnects, "corrupt": r.src.corrupt}
                for r in self.readers}

    def finished(self, results: dict[str, int]) -> dict[str, str | None]:
        """The cameras that have ended and whose every frame has come out of the pipeline
        (``results``: camera → results so far): name → the error that stopped it, or None."""
        return {r.spec.name: r.error for r in self.readers
                if r.ended and results.get(r.spec.name, 0) >= r.delivered}

    def errors(self) -> dict[str, str]:
        """The cameras that failed so far: name → the error, on one line."""
        return {r.spec.name: r.error for r in self.readers if r.error}

    @property
    def corrupt(self) -> int:   # the cameras' own counts, summed
        return sum(src.corrupt for _, src in self.cameras)

    @property
    def reconnects(self) -> int:
        return sum(src.reconnects for _, src in self.cameras)

    @property
    def dropped(self) -> int:
        return sum(r.dropped for r in self.readers)

    def dropped_of(self, camera: str | None) -> int:
        """The frames camera ``camera`` dropped so far (a live camera's stale frames)."""
        return next((r.dropped for r in self.readers if r.spec.name == camera), 0)

    def request_stop(self) -> None:
        """Tell the readers and the merged stream to stop (they end within :data:`POLL_S`, a
        camera inside a read when that read returns)."""
        self._stop.set()
        with self._wake:
            self._wake.notify_all()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the readers (within ``timeout_s`` in all) and close the cameras; once. A camera
        whose thread is still inside a read or a reconnection is not released under it (a
        capture released during a read is OpenCV's use after free): a warning says so, and the
        process's end releases it."""
        if self._closed:
            return
        self._closed = True
        self.request_stop()
        deadline = time.monotonic() + timeout_s
        for r in self.readers:
            if r.thread.ident is not None:
                r.thread.join(timeout=max(0.0, deadline - time.monotonic()))
        for r in self.readers:
            if r.thread.is_alive():
                print(f"shadowpose: warning: camera {r.spec.name!r} still reading after {timeout_s:g} s; "
                      "left to the process's end", file=sys.stderr)
            else:
                r.src.close()


__all__ = ["MAX_CAMERAS", "CameraSpec", "MultiSource", "camera_signal_options", "check_cameras", "open_cameras",
           "parse_sources", "read_cameras_file"]
