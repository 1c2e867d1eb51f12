"""Frame sources for the real-time pipeline: cameras, video files, image folders, URLs.

``open_source(spec)`` picks the kind from the spec:

- an integer (``"0"``): a camera index (OpenCV VideoCapture) — live;
- ``rtsp://``, ``http://``, ``https://``, … : a network stream — live; on a disconnect it
  reconnects with capped exponential backoff, and gives up with a clear error after
  ``retries`` failed attempts in a row;
- a folder: its images in name order (at ``fps`` frames per second of stream time);
- a file: a video (or one image).

A file or a folder can ``loop``: after its last frame it starts again, without end.

A source iterates :class:`Frame` objects. A corrupt frame (an unreadable image in a folder,
an undecodable frame inside a video) is skipped and counted, and the stream goes on.
Nothing here writes anything.
"""

from __future__ import annotations

import logging
import os
import queue
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..checks import check_image
from ..errors import InputError, ShadowposeError
from ..io import is_image_path, iter_image_paths, load_image
from ..io.files import not_there

log = logging.getLogger(__name__)

URL_RE = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")
#: consecutive undecodable frames after which a video file is taken to have ended
MAX_CORRUPT_RUN = 25


class SourceError(ShadowposeError):
    """A source that cannot be opened, or a live source that could not be reconnected."""


@dataclass
class Frame:
    """One decoded frame.

    Attributes:
        index: position in the source (0-based; frames of a live source that were read
            but dropped by the pipeline still count, so gaps show drops).
        time: seconds of stream time — index / fps for files and folders, time since the
            stream started for live sources.
        rgb: HxWx3 uint8 RGB.
        name: the image's file stem (folders), else None.
        decode_ms: time spent reading and decoding it.
        captured: ``time.perf_counter()`` when the frame came to be: when its reading began, or, in
            a real-time replay (:class:`RealtimeSource`), when a camera would have captured it —
            the start of the capture-to-result latency.
        source_meta: what the source knows of the frame beyond its pixels (a ROS image's
            (stamp, frame_id)); the pipeline hands it on in ``FrameResult.source_meta``.
        camera: the name of the camera it came from when one stream carries several
            (:class:`~shadowpose.stream.cameras.MultiSource`), else None.
    """

    index: int
    time: float
    rgb: np.ndarray
    name: str | None = None
    decode_ms: float = 0.0
    captured: float = 0.0
    source_meta: Any = None
    camera: str | None = None


def put_newest(q: queue.Queue, item) -> bool:
    """Put ``item`` without waiting; a full queue first loses its oldest item (a live source
    keeps only the newest frame). Returns True if an item was lost. For one producer."""
    try:
        q.put_nowait(item)
        return False
    except queue.Full:
        try:
            q.get_nowait()
            lost = True
        except queue.Empty:   # the consumer took it meanwhile
            lost = False
        q.put_nowait(item)
        return lost


class FrameSource:
    """Base: iterate frames; ``live`` sources may be dropped from, files never are."""

    live = False
    fps = 30.0

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.corrupt = 0
        self.reconnects = 0

    @property
    def stem(self) -> str:
        """A name for output files (OpenPose JSON: ``<stem>_<frame:012d>_keypoints.json``)."""
        if URL_RE.match(self.spec):
            tail = self.spec.rstrip("/").rsplit("/", 1)[-1]
            stem = Path(tail.split("?")[0]).stem
        else:
            stem = Path(self.spec).stem if not self.spec.isdigit() else f"camera{self.spec}"
        return re.sub(r"[^A-Za-z0-9_.-]", "_", stem) or "stream"

    def __iter__(self) -> Iterator[Frame]:
        raise NotImplementedError

    def close(self) -> None:
        pass


class FolderSource(FrameSource):
    def __init__(self, spec: str, fps: float = 30.0, loop: bool = False) -> None:
        super().__init__(spec)
        self.fps, self.loop = float(fps), bool(loop)
        self.paths = iter_image_paths([spec])

    def __iter__(self) -> Iterator[Frame]:
        import itertools

        names = itertools.cycle(self.paths) if self.loop else self.paths
        good_in_lap = 0
        for i, p in enumerate(names):
            if self.loop and i and i % len(self.paths) == 0:
                if not good_in_lap:   # a whole lap of corrupt images: looping would spin forever
                    return
                good_in_lap = 0
            t0 = time.perf_counter()
            try:
                rgb = load_image(p)
            except InputError as exc:
                self.corrupt += 1
                log.warning("skipping a corrupt frame: %s", exc)
                continue
            good_in_lap += 1
            yield Frame(i, i / self.fps, rgb, p.stem, (time.perf_counter() - t0) * 1e3, t0)


#: How long a URL may take to open, or to deliver a frame, before it counts as disconnected.
URL_TIMEOUT_MS = 5000


class CaptureSource(FrameSource):
    """OpenCV VideoCapture: video files, cameras and URLs."""

    def __init__(self, spec: str, live: bool, retries: int = 5, backoff: tuple[float, float] = (0.5, 8.0),
                 loop: bool = False) -> None:
        super().__init__(spec)
        self.live, self.loop = live, bool(loop) and not live
        self.retries = int(retries)
        self.backoff = backoff
        self.is_url = bool(URL_RE.match(spec))
        self.cap = self._connect()
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and 0 < fps < 1000 else 30.0
        self.frame_count = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0) if not live else 0

    def _open(self) -> cv2.VideoCapture:
        target: int | str = int(self.spec) if self.spec.isdigit() else self.spec
        if self.is_url:
            # a server that accepts and stays silent would hold each attempt for FFmpeg's 30 s;
            # OpenCV's own warnings are replaced by the retry log line and the final error
            level = cv2.getLogLevel()
            cv2.setLogLevel(1)   # fatal only
            try:
                return cv2.VideoCapture(target, cv2.CAP_FFMPEG, [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, URL_TIMEOUT_MS,
                                                                 cv2.CAP_PROP_READ_TIMEOUT_MSEC, URL_TIMEOUT_MS])
            finally:
                cv2.setLogLevel(level)
        return cv2.VideoCapture(target)

    def _connect(self) -> cv2.VideoCapture:
        """Open, retrying a URL with capped exponential backoff."""
        attempts = self.retries + 1 if self.is_url else 1
        for k in range(attempts):
            cap = self._open()
            if cap.isOpened():
                return cap
            cap.release()
            if k + 1 < attempts:
                delay = min(self.backoff[1], self.backoff[0] * 2 ** k)
                log.warning("%s: cannot connect; retrying in %.1f s (%d/%d)", self.spec, delay, k + 1, self.retries)
                time.sleep(delay)
        if self.is_url:
            raise SourceError(f"{self.spec}: cannot connect (gave up after {attempts} attempts)")
        if self.spec.isdigit():
            raise SourceError(f"camera {self.spec}: cannot open (no such camera, or it is in use)")
        raise SourceError(f"{self.spec}: cannot open as a video")

    def __iter__(self) -> Iterator[Frame]:
        index, corrupt_run, start, lap_start, good_in_lap = 0, 0, time.perf_counter(), 0, 0
        while True:
            t0 = time.perf_counter()
            ok, bgr = self.cap.read()
            if ok and bgr is not None and bgr.ndim == 3:
                corrupt_run = 0
                now = time.perf_counter()
                rgb = np.ascontiguousarray(bgr[:, :, ::-1])
                t = (now - start) if self.live else index / self.fps
                yield Frame(index, t, rgb, None, (now - t0) * 1e3, t0)
                index += 1
                good_in_lap += 1
                continue
            if self.is_url:
                # a network stream that stops delivering: reconnect (or give up with an error)
                self.cap.release()
                self.reconnects += 1
                log.warning("%s: stream interrupted; reconnecting", self.spec)
                self.cap = self._connect()
                continue
            lap = index - lap_start
            if not self.live and self.frame_count and lap < self.frame_count and corrupt_run < MAX_CORRUPT_RUN:
                # an undecodable frame inside a file: skip it and go on
                self.corrupt += 1
                corrupt_run += 1
                index += 1
                log.warning("%s: skipping an undecodable frame (%d)", self.spec, index - 1)
                continue
            if self.loop and good_in_lap:   # --loop: the file again from its first frame (frame numbers go on)
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                lap_start, corrupt_run, good_in_lap = index, 0, 0
                continue
            return  # end of the file, or a camera that stopped

    def close(self) -> None:
        self.cap.release()


class ArraySource(FrameSource):
    """Frames a program already has: any iterable of HxWx3 uint8 RGB arrays (a robot's own
    camera driver, a ROS callback queue …). ``live=True`` lets the pipeline drop frames."""

    def __init__(self, frames, fps: float = 30.0, live: bool = False, name: str = "frames") -> None:
        super().__init__(name)
        self.frames, self.fps, self.live = frames, float(fps), bool(live)

    def __iter__(self) -> Iterator[Frame]:
        start = time.perf_counter()
        for i, rgb in enumerate(self.frames):
            rgb = np.asarray(rgb)
            try:
                check_image(rgb, f"frame {i}")
            except ValueError as exc:
                raise InputError(str(exc)) from None
            now = time.perf_counter()
            yield Frame(i, (now - start) if self.live else i / self.fps, rgb, None, 0.0, now)


class RealtimeSource(FrameSource):
    """A video file or image folder played as a camera would deliver it: frame k is ready at
    k / fps seconds after the start (never sooner), and the pipeline treats the source as live
    (it keeps only the newest frame and counts the ones it drops). So the latency and the drop
    rate that a real camera would see are measured offline; ``Frame.captured`` is the frame's
    time on that schedule."""

    live = True

    def __init__(self, inner: FrameSource) -> None:
        if inner.live:
            raise InputError(f"{inner.spec}: a live source plays in real time already (real-time replay is for "
                             "video files and image folders)")
        self.spec, self.inner, self.fps, self.reconnects = inner.spec, inner, inner.fps, 0

    def __iter__(self) -> Iterator[Frame]:
        start = time.perf_counter()
        for frame in self.inner:
            due = start + frame.index / self.fps
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            frame.captured = due   # a camera would have captured it then: waiting to be decoded counts
            frame.time = frame.index / self.fps
            yield frame

    @property
    def corrupt(self) -> int:   # the inner source skips and counts them
        return self.inner.corrupt

    @property
    def stem(self) -> str:
        return self.inner.stem

    def close(self) -> None:
        self.inner.close()


def open_source(spec: str | int | os.PathLike, fps: float = 30.0, retries: int = 5,
                backoff: tuple[float, float] = (0.5, 8.0), realtime: bool = False,
                loop: bool = False) -> FrameSource:
    """A frame source by spec (see the module docstring).

    Args:
        fps: stream time of image folders (frames per second).
        loop: a video file or an image folder starts again after its last frame, without end
            (frame numbers and stream time go on; a soak test, a demonstration).
        retries: URL reconnection attempts before giving up.
        backoff: (first delay, cap) in seconds of the reconnection backoff.
        realtime: play a video file or image folder at its frame rate, as a camera would
            (:class:`RealtimeSource`).

    Raises:
        SourceError: a camera, URL or video that cannot be opened.
        InputError: a path that does not exist, a folder without images, or ``realtime`` for a
            live source.
    """
    spec = str(spec)
    if realtime and (spec.isdigit() or URL_RE.match(spec)):
        raise InputError(f"{spec}: a camera or stream plays in real time already (real-time replay is for video "
                         "files and image folders)")
    if loop and (spec.isdigit() or URL_RE.match(spec)):
        raise InputError(f"--loop: {spec} is a live source (only a video file or an image folder can loop)")
    if spec.isdigit():
        source: FrameSource = CaptureSource(spec, live=True, retries=0)
    elif URL_RE.match(spec):
        source = CaptureSource(spec, live=True, retries=retries, backoff=backoff)
    else:
        p = Path(spec)
        if p.is_dir():
            source = FolderSource(spec, fps, loop=loop)
        elif not p.exists():
            raise InputError(not_there(p))
        elif is_image_path(p):
            source = FolderSource(spec, fps, loop=loop)
        else:
            source = CaptureSource(spec, live=False, loop=loop)
    return RealtimeSource(source) if realtime else source
