"""The real-time covered-camera pipeline: frames → (enhancement) → pose → tracked keypoints.

>>> from shadowpose import Pipeline
>>> for result in Pipeline().stream("film_video.mp4"):   # doctest: +SKIP
...     print(result.frame, [(p["id"], p["keypoints"][0]) for p in result.to_json()["people"]])

Three stages run in their own threads (:mod:`.stages`) with bounded queues between them, so decoding,
enhancement and pose estimation overlap (PyTorch and OpenCV release Python's lock while
they compute). A live source (camera, URL) that outpaces the pipeline is dropped from:
the reader keeps only the newest frame and counts the ones it discards, so latency does
not grow. A file or folder is processed completely, one result per decodable frame.

With an enhancer, each frame is fitted into the ``work_size`` box (the pose network's input
box by default) before enhancement: the pose network would shrink it to that anyway, and the
enhancer's cost grows with the area. With none (the default), the network fits the frame as
decoded (one resampling, not two). Keypoints are returned in pixels of the source frame.

Privacy: nothing here writes a frame anywhere unless ``save_enhanced`` or
``save_annotated`` names a folder. The results are keypoints.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..io import write_image
from ..pose.keypoints import Person
from ..pose.openpose import BOXES, format_resolution, oriented_box, parse_resolution
from ..signals import SignalTracker
from .camera_names import safe_camera_name
from .cameras import MultiSource, camera_signal_options
from .sources import ArraySource, Frame, FrameSource, open_source
from .stages import StageThreads
from .tracking import KeypointSmoother, Tracker, prefetch_imports
from .zoom import WHOLE_EVERY, ZoomRegions, check_zoom, zoomed_box

#: JSON-lines schema version (docs/STREAM.md; the JSON Schema is :data:`SCHEMA_PATH`). 2: each
#: person's signals (position, zone, yaw, engagement, posture, gestures …) and the record's events;
#: 3: the record's ``camera`` (several cameras in one run)
STREAM_SCHEMA = 3
SCHEMA_PATH = Path(__file__).with_name("schema.json")
#: default pose network input box of the pipeline, ``--quality balanced`` (docs/STREAM.md "Quality"):
#: since the one-Conv export (EXPORT_VERSION 2) 352x272, +0.05 / +0.06 KR at 2 / 3 layers over
#: 320x240 on the portrait lab views, 45.6 frames/s end to end idle and 21.3 beside a busy process
#: (docs/STREAM.md "352x272, the new default")
RUN_NET_RESOLUTION = "352x272"
#: the pipeline's default pose backend and enhancer (`shadowpose run` and `shadowpose ros` too): the
#: 2-stage film-adapted network on the film image itself — no enhanced image ever exists. On covered
#: indoor videos it reports the right number of people in 74 % of 2-layer frames where the paper's
#: pipeline (`--backend openpose --enhancer default`) does in 31 % (docs/benchmarks/pose.md, benchmarks/stream/video_people.py).
RUN_BACKEND = "openpose-film-fast"
RUN_ENHANCER = "none"
#: the pipeline's network box turned to each frame's orientation (a portrait camera gets a portrait
#: box of the same pixels: :data:`shadowpose.pose.openpose.BOXES`); "fixed" keeps it as given
RUN_BOX = "oriented"
#: the pipeline's zoom: 1 = off, Z = each frame's network pass cropped to where its camera's
#: people were, to at least 1/Z of the frame (:mod:`shadowpose.stream.zoom`). Off by default:
#: zoomed (1.75, at 256x192) the 2-stage network finds +0.04 KR at 2 layers on the portrait lab
#: views, but none at 3, and people are counted a little less often when two are in the frame
#: (0.82 against 0.85 of the frames; docs/STREAM.md "Zoom")
RUN_ZOOM = 1.0


@dataclass(frozen=True)
class Quality:
    """A named point of `run`'s accuracy/speed frontier: the pipeline options it sets."""

    backend: str
    net_resolution: str
    box: str
    zoom: float = 1.0
    zoom_resolution: str | None = None

    def options(self) -> dict:
        """The :class:`Pipeline` keywords of this point."""
        return {"backend": self.backend, "net_resolution": self.net_resolution, "box": self.box, "zoom": self.zoom,
                "zoom_resolution": self.zoom_resolution}

    def describe(self) -> str:
        """One phrase, as ``--help`` and the docs name it: network, box, orientation, zoom."""
        box = format_resolution(zoomed_box(self.net_resolution, self.zoom_resolution))
        zoom = f", zoom {self.zoom:g} at {box}" if self.zoom > 1 else ""
        return f"{self.backend} {self.net_resolution} {self.box}{zoom}"


#: ``--quality``: named points of `run`'s accuracy/speed frontier (:class:`Quality`)
#: (benchmarks/stream/quality_frontier.py; docs/STREAM.md "Quality"). ``balanced`` is the default:
#: the most accurate point that meets the speed targets (issue 40), a live camera included since a
#: second frame goes in flight when the pipeline falls behind (``fast``: the default until then).
#: The next box up (384x288: +0.04 KR) and the 4-stage cut (``openpose-film-4`` 320x240) meet
#: the file targets but not the live one beside a busy process: p95 158-167 ms against
#: balanced's 135-148 (≤ 150 wanted; 149 and 166 in later runs: at the bound; docs/STREAM.md
#: "352x272, the new default")
QUALITY = {
    "fast": Quality("openpose-film-fast", "256x192", "fixed"),
    "balanced": Quality(RUN_BACKEND, RUN_NET_RESOLUTION, RUN_BOX, RUN_ZOOM),
    "accurate": Quality("openpose-film", "432x368", "oriented"),
}
DEFAULT_QUALITY = "balanced"
#: a live source with several pose workers: the second takes frames for this many seconds after
#: a dropped frame (one frame at a time while the pipeline keeps up; a hold long enough that
#: falling behind costs a frame every few seconds, not one each time the second worker rests)
BEHIND_HOLD_S = 10.0
#: the longer side (px) of ``--show``'s window for frames the network is handed as decoded
SHOW_LONG_SIDE = 640
STAGES = ("decode", "enhance", "pose", "track")
#: parts of a stage timed on their own (``signals``: the signals layer's share of ``track``)
PARTS = ("signals",)


@dataclass
class FrameResult:
    """The pipeline's output for one frame.

    ``people`` are in source-frame pixels, smoothed when smoothing is on; ``ids`` are the
    persistent track ids (0 when tracking is off); ``latency_ms`` has one entry per stage
    and ``total`` (decode to result, queueing included); ``dropped`` counts the frames of a
    live source discarded so far. ``image`` (the enhanced frame at work size, in memory
    only) is set only when the pipeline was made with ``keep_images=True``. ``signals`` (one
    :class:`~shadowpose.signals.PersonSignals` per person, None when the signals are off)
    and ``events`` (``{"event": NAME, "id": ID}``: a fall, a long lie, a gesture's onset …)
    come from :class:`~shadowpose.signals.SignalTracker` (docs/SIGNALS.md). ``camera`` names
    the camera (several in one run: :mod:`~shadowpose.stream.cameras`; one: the source's name);
    with several, ``frame``, ``time`` and ``dropped`` are that camera's and the ids are unique
    across the cameras.
    """

    frame: int
    time: float
    width: int
    height: int
    people: list[Person]
    ids: list[int]
    latency_ms: dict[str, float]
    dropped: int = 0
    name: str | None = None
    work_scale: float = 1.0
    image: np.ndarray | None = None   # the enhanced work-size frame, only with keep_images
    source_meta: object = None        # the frame's Frame.source_meta (not in the JSON record)
    signals: list | None = None       # PersonSignals per person (None: signals off)
    events: list[dict] = field(default_factory=list)
    camera: str = "camera"

    def to_json(self) -> dict:
        """The JSON-lines record (docs/STREAM.md)."""
        people = [{"id": i, "score": round(float(p.score), 4),
                   "keypoints": [[round(float(x), 2), round(float(y), 2), round(float(c), 4)]
                                 for x, y, c in p.keypoints]}
                  for i, p in zip(self.ids, self.people)]
        for person, sig in zip(people, self.signals or ()):
            person.update(sig.to_json())
        return {
            "v": STREAM_SCHEMA,
            "camera": self.camera,
            "frame": self.frame,
            "time": round(self.time, 4),
            "width": self.width,
            "height": self.height,
            "people": people,
            "events": list(self.events),
            "latency_ms": {k: round(v, 2) for k, v in self.latency_ms.items()},
            "dropped": self.dropped,
        }


def process_age_s() -> float | None:
    """Seconds since this process started (Linux's /proc; 10 ms resolution), None where unknown."""
    import os

    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])   # field 22, starttime
        with open("/proc/uptime", encoding="ascii") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


@dataclass
class StreamStats:
    """What a run did: counts, mean per-stage times (ms), the capture-to-result latency of
    every frame (``latency_ms``: ``FrameResult.latency_ms["total"]``) and ``startup_s``, the
    seconds from the start of the process (else from the pipeline's creation) to the first result."""

    frames: int = 0
    dropped: int = 0
    corrupt: int = 0
    reconnects: int = 0
    wall_s: float = 0.0
    startup_s: float | None = None
    stage_ms: dict[str, list[float]] = field(default_factory=lambda: {s: [] for s in STAGES})
    latency_ms: list[float] = field(default_factory=list)
    #: several cameras in one stream: per camera, its results' latencies (ms) and its source's counts
    #: (:meth:`~shadowpose.stream.cameras.MultiSource.per_camera`); empty for one camera
    camera_latency_ms: dict[str, list[float]] = field(default_factory=dict)
    camera_counts: dict[str, dict] = field(default_factory=dict)
    #: a live source (the summary says the camera's rate beside the processed one), and the
    #: frames a second pose worker took because the pipeline had fallen behind
    live: bool = False
    extra_frames: int = 0
    #: frames whose network pass was cropped to where their people were (``zoom``)
    zoomed: int = 0

    def count_drop(self) -> None:
        """One frame dropped (the stages' threads call it under their lock)."""
        self.dropped += 1

    def add(self, latency_ms: dict[str, float], wall_s: float, camera: str | None = None) -> None:
        """One more result: its per-stage and total times (ms), the run's seconds so far, and
        the camera it came from when a stream carries several."""
        self.frames += 1
        for k in STAGES:
            self.stage_ms[k].append(latency_ms[k])
        for k in PARTS:
            if k in latency_ms:
                self.stage_ms.setdefault(k, []).append(latency_ms[k])
        self.latency_ms.append(latency_ms["total"])
        self.wall_s = wall_s
        if camera is not None:
            self.camera_latency_ms.setdefault(camera, []).append(latency_ms["total"])

    def summary(self) -> dict:
        out = {"frames": self.frames, "dropped": self.dropped, "corrupt": self.corrupt,
               "reconnects": self.reconnects, "wall_s": round(self.wall_s, 2),
               "fps": round(self.frames / self.wall_s, 2) if self.wall_s > 0 else 0.0,
               "drop_rate": round(self.dropped / (self.frames + self.dropped), 4) if self.frames else 0.0,
               "startup_s": None if self.startup_s is None else round(self.startup_s, 2)}
        if self.zoomed:
            out["zoomed"] = self.zoomed
        if self.live and self.wall_s > 0:   # what the camera sent, processed or dropped
            out["camera_fps"] = round((self.frames + self.dropped) / self.wall_s, 2)
            out["two_in_flight_frames"] = self.extra_frames
        for s, v in self.stage_ms.items():
            if v:
                m = float(np.mean(v))
                out[f"{s}_ms"] = round(m, 2)
                out[f"{s}_fps"] = round(1000.0 / m, 1) if m > 0 else None
        if self.latency_ms:
            p50, p95 = np.percentile(self.latency_ms, [50, 95])
            out["latency_p50_ms"], out["latency_p95_ms"] = round(float(p50), 1), round(float(p95), 1)
        if self.camera_counts:
            out["cameras"] = {}
            for name, counts in self.camera_counts.items():
                lat = self.camera_latency_ms.get(name, [])
                out["cameras"][name] = {"frames": len(lat), "dropped": counts["dropped"], "capped": counts["capped"],
                                        "corrupt": counts["corrupt"], "reconnects": counts["reconnects"],
                                        "error": counts["error"],
                                        "latency_p95_ms": round(float(np.percentile(lat, 95)), 1) if lat else None}
        return out

    def line(self) -> str:
        s = self.summary()
        stages = ", ".join(f"{k} {s[f'{k}_ms']:.1f} ms" for k in STAGES + PARTS if f"{k}_ms" in s)
        latency = (f"; latency p50 {s['latency_p50_ms']:.0f} ms, p95 {s['latency_p95_ms']:.0f} ms"
                   if "latency_p50_ms" in s else "")
        start = f"; first record after {s['startup_s']:.2f} s" if s["startup_s"] is not None else ""
        cameras = "".join(f"; camera {name}: {c['frames']} frames, dropped {c['dropped']}"
                          + (f", p95 {c['latency_p95_ms']:.0f} ms" if c["latency_p95_ms"] is not None else "")
                          + (f", over max_fps {c['capped']}" if c["capped"] else "")
                          + (f", reconnects {c['reconnects']}" if c["reconnects"] else "")
                          + (f", stopped: {c['error']}" if c["error"] else "")
                          for name, c in s.get("cameras", {}).items())
        rate = f"{s['fps']:.1f} frames/s" + (f" of the camera's {s['camera_fps']:.1f}" if "camera_fps" in s else "")
        behind = (f", {s['two_in_flight_frames']} with two in flight"
                  if s.get("two_in_flight_frames") else "") + (f", {s['zoomed']} zoomed" if s.get("zoomed") else "")
        return (f"{s['frames']} frames in {s['wall_s']:.1f} s ({rate}{behind}); dropped {s['dropped']} "
                f"({100 * s['drop_rate']:.1f} %), corrupt {s['corrupt']}, reconnects {s['reconnects']}{latency}{start}; "
                f"per frame: {stages}{cameras}")


def warm_up(estimator):
    """An openpose network's first pass plans its memory (100-200 ms): done on a blank frame,
    before the first real one, not on it. Returns the estimator."""
    if hasattr(estimator, "net_resolution"):
        w, h = (side if side > 0 else 192 for side in estimator.net_resolution)
        estimator.predict(np.zeros((h, w, 3), np.uint8))
    return estimator


class _OneAtATime:
    """An estimator that allows no concurrent calls, shared by pose workers: one call at a time."""

    def __init__(self, estimator) -> None:
        import threading

        self.estimator, self._lock = estimator, threading.Lock()

    def predict(self, rgb: np.ndarray):
        with self._lock:
            return self.estimator.predict(rgb)


@dataclass
class _Tracks:
    """What one camera keeps between its frames: the tracker, the keypoint smoother, the signals."""

    tracker: Tracker | None
    smoother: KeypointSmoother | None
    signals: SignalTracker | None


class _IdSpace:
    """Ids unique across the cameras of one stream: each camera's track ids (1, 2, … per
    tracker) get the next free number the first time they are seen; forgotten with the track."""

    def __init__(self) -> None:
        self._ids: dict[tuple[str | None, int], int] = {}
        self._next = 1

    def map(self, camera: str | None, local: list[int], tracker: Tracker | None) -> list[int]:
        if tracker is None:   # no tracking: no ids to keep apart
            return list(local)
        out = []
        for i in local:
            key = (camera, i)
            if key not in self._ids:
                self._ids[key], self._next = self._next, self._next + 1
            out.append(self._ids[key])
        live = set(tracker.live_ids())
        for key in [k for k in self._ids if k[0] == camera and k[1] not in live]:
            del self._ids[key]
        return out


class Pipeline:
    """Enhancement + pose + tracking over a stream of film-camera frames.

    Args:
        enhancer: an enhancer spec (``default``, ``none``, ``fast:PATH`` …) or an object
            with ``enhance(rgb)``.
        backend: a pose backend name (:data:`shadowpose.pose.BACKENDS`), or a ready
            estimator (``predict(rgb)``).
        net_resolution: the openpose network's input box (default 352x272, turned to the frame's
            orientation by ``box``: real time on 2 cores; docs/STREAM.md).
        box: ``"oriented"`` (default: the box — and the work box — turned to each frame's
            orientation, so a portrait camera gets 272x352) or ``"fixed"`` (as given).
        work_size: (w, h) box frames are fitted into before enhancement (default: the
            openpose box; 480x360 for mediapipe; with no enhancer and an openpose network, none:
            the network fits the decoded frame itself). Never enlarges.
        track: give people persistent ids (:class:`~shadowpose.stream.tracking.Tracker`).
        smooth: One-Euro smoothing of tracked keypoints (needs ``track``).
        max_age_s: seconds a lost person keeps the id.
        min_hits: report a tracked person only from their ``min_hits``-th consecutive frame
            (fewer flickering false people, a new person that much later; needs ``track``).
        min_cutoff, beta: One-Euro parameters (Hz, and per px/s).
        queue_size: frames buffered between stages.
        threads: CPU threads of each network pass (None: on ≤ 2 cores 1, so that the stages and
            the frames in flight do not fight over the cores — with no enhancer and a pose network
            that runs one frame per core, else all of them for the pose network; on more cores
            the libraries' default).
        pose_workers: frames whose pose network runs at once (frame-parallel; results are put
            back in order before tracking). None: on ≤ 2 cores, one per core when no enhancer runs and the
            estimator allows concurrent calls (ONNX Runtime: :attr:`OpenPoseEstimator.concurrent`),
            else 1. One single-threaded pass per core does more frames per second than one pass
            on all cores, idle and beside other work (docs/benchmarks/speed.md). A live source (camera,
            URL, real-time replay) runs one frame at a time while it keeps up — a second frame in
            flight makes each frame wait for the cores — and, unless ``pose_workers`` is given, a
            second once it falls behind, for :data:`BEHIND_HOLD_S` after each dropped frame. Above
            the core count: a warning on standard error, and the core count.
        save_enhanced, save_annotated: folders that receive each enhanced frame, or it
            with the skeletons drawn, as ``<stem>_<frame:012d>.png`` — images of people,
            written only when asked.
        keep_images: hand the enhanced frame to the consumer in ``FrameResult.image``
            (for ``--show-image``); it is never written.
        onnx: run a network enhancer with ONNX Runtime when it is installed (exported to
            a temporary file at start), else PyTorch.
        multi_person: a one-person backend (mediapipe) runs once per openpose box.
        pose_options: more keywords for :func:`~shadowpose.pose.create_estimator`, e.g. the
            test-time augmentation ``{"scales": (1.0, 1.5), "flip": True}`` (each pass costs frames/s).
        signals: the signals of each tracked person (:class:`~shadowpose.signals.SignalTracker`;
            needs ``track``): True (default: no camera intrinsics, so no metric fields), a dict
            of its options (``camera_fov``, ``camera_info``, ``camera_height``, ``camera_tilt``,
            ``long_lie_s``), or False. Bad options raise :class:`~shadowpose.errors.InputError` here.
        zoom: 1 (off) to 3: each frame's network pass cropped to where its camera's people were
            in an earlier frame, to at least 1/zoom of the frame each way; the same records in
            every run (:mod:`shadowpose.stream.zoom`). Out of range: InputError.
        zoom_resolution: the network's box for the cropped passes (None: ``net_resolution``
            scaled by :data:`~shadowpose.stream.zoom.ZOOM_BOX_SCALE`, 352x272 → 256x192).
        zoom_whole_every: with zoom, one frame in this many goes through whole (new people).
    """

    def __init__(self, enhancer=RUN_ENHANCER, backend=RUN_BACKEND, net_resolution: str = RUN_NET_RESOLUTION,
                 work_size: tuple[int, int] | None = None, track: bool = True, smooth: bool = True,
                 max_age_s: float = 1.0, min_hits: int = 1, min_cutoff: float = 1.0, beta: float = 0.05, queue_size: int = 2,
                 threads: int | None = None, save_enhanced: str | Path | None = None,
                 save_annotated: str | Path | None = None, keep_images: bool = False, onnx: bool = True,
                 multi_person: bool = False, pose_options: dict | None = None,
                 pose_workers: int | None = None, box: str = RUN_BOX, signals: bool | dict = True,
                 zoom: float = RUN_ZOOM, zoom_resolution: str | None = None,
                 zoom_whole_every: int = WHOLE_EVERY) -> None:
        import os

        self._created, self._streamed = time.perf_counter(), False
        # the signals' options are checked before anything loads (a fresh tracker per stream)
        self.signal_options = None if signals is False or not track else ({} if signals is True else dict(signals))
        self.signals = SignalTracker(**self.signal_options) if self.signal_options is not None else None
        from ..enhance import create_enhancer
        from ..pose import create_estimator
        self.enhancer = create_enhancer(enhancer) if isinstance(enhancer, str) else enhancer
        cores = os.cpu_count() or 1
        pose_only = getattr(self.enhancer, "name", None) == "none"
        if pose_workers is not None and int(pose_workers) < 1:
            raise ValueError(f"pose_workers must be at least 1, got {pose_workers}")
        if pose_workers is not None and int(pose_workers) > cores:
            # more frames in flight than cores only queue for them (999 on 2 cores: 3 frames in 11.9 s)
            print(f"shadowpose: warning: --pose-workers {pose_workers} is above this machine's {cores} cores; "
                  f"using {cores}", file=sys.stderr)
            pose_workers = cores
        # on a small machine every stage gets one thread; with no enhancer, the pose network
        # takes the cores either as one frame per core (if it allows concurrent calls) or all
        # of them for one frame (decided below, once the estimator exists)
        auto_threads = threads is None and cores <= 2
        if auto_threads:
            threads = cores if pose_only and pose_workers == 1 else 1
        self.threads = threads
        if threads:
            cv2.setNumThreads(int(threads))
        self._onnx_dir = None
        if onnx and not pose_only:   # (no enhancer network: no PyTorch import)
            from ..enhance.inference import with_onnx_runtime

            # ONNX Runtime runs the small networks about twice as fast as PyTorch on a CPU;
            # the exported model (weights, not images) lives in a temporary folder
            self.enhancer, self._onnx_dir = with_onnx_runtime(self.enhancer, threads)
        if box not in BOXES:
            raise InputError(f"--box must be one of {', '.join(BOXES)}, got {box!r}")
        self.box = box
        try:
            self.zoom = check_zoom(zoom)
        except ValueError as exc:
            raise InputError(f"--{exc}") from None
        try:   # (parsed once: the zoomed networks are made with it, per camera network)
            self.zoom_resolution = None if zoom_resolution is None else parse_resolution(zoom_resolution)
        except ValueError as exc:
            raise InputError(f"--zoom-resolution: {exc}") from None
        try:
            self.zoom_whole_every = int(zoom_whole_every)
        except (TypeError, ValueError):
            self.zoom_whole_every = 0
        if self.zoom_whole_every < 1:
            raise InputError(f"--zoom-whole-every must be a whole number of at least 1, got {zoom_whole_every!r}")
        self._zoom: ZoomRegions | None = None   # one per stream
        self._zoomed_of: dict[int, object] = {}  # id(a network) → the same network at zoom_resolution
        # (kept for the networks a camera of several may name for itself: made with the same options)
        self._estimator_options = {"net_resolution": net_resolution, "multi_person": multi_person, "video_mode": True,
                                   "box": box, **(pose_options or {})}
        self.estimator = create_estimator(backend, threads=threads, **self._estimator_options) \
            if isinstance(backend, str) else backend
        self._camera_estimators: dict[str, object] = {}   # backend spec → estimator, shared by its cameras
        if isinstance(backend, str):
            self._camera_estimators[backend] = self.estimator
        self._estimator_of: dict[str, object] = {}         # camera → its own network (several cameras)
        concurrent = bool(getattr(self.estimator, "concurrent", False))
        self._workers_asked = pose_workers is not None
        if pose_workers is None:
            # measured on 2 cores (docs/benchmarks/speed.md); on more, each pass would take ONNX Runtime's
            # whole thread pool, so one frame at a time there
            pose_workers = cores if pose_only and concurrent and cores <= 2 else 1
        elif int(pose_workers) > 1 and not concurrent:
            raise InputError(f"pose backend {getattr(self.estimator, 'name', backend)!r} runs one frame at a time "
                             "(--pose-workers above 1 needs the ONNX Runtime engine)")
        self.pose_workers = int(pose_workers)
        if auto_threads and pose_only and self.pose_workers == 1 and threads != cores:
            # one frame at a time: the pose network has all the cores (19.9 against 17.9
            # frames/s on 2 cores: docs/benchmarks/history.md); cv2.dnn and PyTorch read it per call
            self.threads = threads = cores
            cv2.setNumThreads(cores)
        torch = sys.modules.get("torch")   # imported only if a stage runs PyTorch (not with cached ONNX exports)
        if threads and torch is not None:
            torch.set_num_threads(int(threads))
        # the openpose networks' input box; BlazePose looks at a 256x256 crop of the person:
        # 480x360 frames leave it detail enough
        box = work_size or getattr(self.estimator, "net_resolution", (480, 360))
        self.work_size = (box[0] if box[0] > 0 else 10**6, box[1] if box[1] > 0 else 10**6)
        # with no enhancer an openpose network fits each frame into its box itself: fitting it
        # first resampled it twice (a 362x640 frame to 181x320, then to the network's 176x320),
        # which cost 0.004 KR and 3.5 times the jitter of a still person through 3 layers
        # (benchmarks/stream/run_losses.py); an enhancer's cost grows with the area, so it gets the work box
        self.prefit = work_size is not None or not (pose_only and hasattr(self.estimator, "net_resolution"))
        self.track, self.smooth = bool(track), bool(smooth) and bool(track)
        if not max_age_s > 0:
            raise ValueError(f"max_age_s must be above 0, got {max_age_s}")
        self.max_age_s = float(max_age_s)
        if int(min_hits) < 1:
            raise ValueError(f"min_hits must be at least 1, got {min_hits}")
        self.min_hits = int(min_hits)
        self.one_euro = (float(min_cutoff), float(beta))
        self.queue_size = max(1, int(queue_size))
        self.save_enhanced = Path(save_enhanced) if save_enhanced else None
        self.save_annotated = Path(save_annotated) if save_annotated else None
        self.keep_images = bool(keep_images)
        self.stats = StreamStats()
        if self.track:
            prefetch_imports()
        warm_up(self.estimator)
        if self.zoom > 1:   # (before any source opens: a bad zoom box is an error here)
            why_not = self._add_zoomed(self.estimator, backend)
            if why_not:
                print(f"shadowpose: warning: --zoom is off: {why_not}", file=sys.stderr)

    # -- stages ---------------------------------------------------------------------------

    def _fit(self, rgb: np.ndarray) -> tuple[np.ndarray, float]:
        """The frame fitted into the work box (turned to the frame's orientation with
        ``box="oriented"``, as the network's box is), and the factor back to frame pixels."""
        if not self.prefit:
            return rgb, 1.0
        h, w = rgb.shape[:2]
        bw, bh = self.work_size
        if self.box == "oriented" and max(bw, bh) < 10**6:   # (a -1 side of the box is never turned)
            bw, bh = oriented_box((w, h), (bw, bh))
        s = min(bw / w, bh / h, 1.0)
        if s >= 1.0:
            return rgb, 1.0
        small = cv2.resize(rgb, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
        return small, w / small.shape[1]

    def stream(self, source, max_frames: int | None = None, camera: str | None = None) -> Iterator[FrameResult]:
        """Results for the frames of ``source``: a spec for :func:`~shadowpose.stream.sources.open_source`
        (camera index, video, folder, URL), a :class:`~shadowpose.stream.sources.FrameSource`
        (a :class:`~shadowpose.stream.cameras.MultiSource` for several cameras: each tracked on
        its own, ids unique across them), or any iterable of HxWx3 uint8 RGB arrays. ``camera``
        names a single source in ``FrameResult.camera`` (default: the source's name).

        Stops at the end of the source, after ``max_frames`` results, or when the consumer
        stops iterating (``break``, Ctrl-C); ``self.stats`` then holds the run's summary.
        """
        if isinstance(source, FrameSource):
            src = source
        elif isinstance(source, (str, int, Path)):
            src = open_source(source)
        else:
            src = ArraySource(source)
        multi = isinstance(src, MultiSource)
        first_stream, self._streamed = not self._streamed, True
        t_called = self._created if first_stream else time.perf_counter()
        self.stats = stats = StreamStats()
        # a live source runs one frame at a time while it keeps up (a second frame in flight makes
        # each frame wait for the cores) and a second once it falls behind, for BEHIND_HOLD_S
        # after the last dropped frame (docs/STREAM.md); a file wants every frame, fast. Several
        # cameras want every core: their frames are independent
        workers, extra_when_behind = self.pose_workers, 0.0
        if src.live and not multi and not self._workers_asked and workers > 1:
            extra_when_behind = BEHIND_HOLD_S
        # several live cameras: one frame waiting per stage, so a frame is never older than the queues allow
        queue_size = 1 if multi and src.any_live else self.queue_size
        stages = StageThreads(src, self._enhance, self._pose, workers, queue_size, on_drop=stats.count_drop,
                              extra_when_behind=extra_when_behind)
        default_name = camera or safe_camera_name(src.stem)
        options = {spec.name: spec.signals for spec, _ in src.cameras} if multi else {}
        self._estimator_of = {spec.name: self._network(spec.backend) for spec, _ in src.cameras
                              if spec.backend} if multi else {}
        self._zoom = self._zoom_regions(src.cameras if multi else (), workers, stages.stop.is_set)
        tracks: dict[str | None, _Tracks] = {}
        ids = _IdSpace() if multi else None
        t_start = time.perf_counter()
        try:
            stages.start()   # inside the try: a signal while they start still stops and joins those started
            for frame, enhanced, scale, enhance_ms, people, pose_ms in stages.results():
                t0 = time.perf_counter()
                state = tracks.get(frame.camera)
                if state is None:
                    state = tracks[frame.camera] = self._new_tracks(options.get(frame.camera, {}))
                result = self._finish(frame, enhanced, scale, people, state, src.stem)
                result.camera = frame.camera or default_name
                if ids is not None:
                    result.ids = ids.map(frame.camera, result.ids, state.tracker)
                t1 = time.perf_counter()
                if state.signals is not None:
                    result.signals, result.events = state.signals.update_result(result)
                t2 = time.perf_counter()
                result.latency_ms = {"decode": frame.decode_ms, "enhance": enhance_ms, "pose": pose_ms,
                                     "track": (t2 - t0) * 1e3, "signals": (t2 - t1) * 1e3,
                                     "total": (t2 - frame.captured) * 1e3}
                if multi:
                    stats.dropped = src.dropped
                    result.dropped = src.dropped_of(frame.camera)
                else:
                    result.dropped = stats.dropped
                if stats.frames == 0:   # the process's first stream: from its start; a later one: from its call
                    age = process_age_s() if first_stream else None
                    stats.startup_s = age if age is not None else time.perf_counter() - t_called
                stats.add(result.latency_ms, time.perf_counter() - t_start, frame.camera if multi else None)
                yield result
                if max_frames is not None and stats.frames >= max_frames:
                    break
        finally:
            if multi:   # the cameras' readers first: the stages' reader waits in the merged stream
                src.request_stop()
            stages.close()
            src.close()
            stats.wall_s = time.perf_counter() - t_start
            stats.corrupt, stats.reconnects = src.corrupt, src.reconnects
            stats.live, stats.extra_frames = bool(src.live), stages.extra_frames
            stats.zoomed = self._zoom.zoomed if self._zoom is not None else 0
            if multi:
                stats.dropped, stats.camera_counts = src.dropped, src.per_camera()
        stages.raise_error()

    def _new_tracks(self, signal_options: dict) -> _Tracks:
        """A camera's tracker, smoother and signals (its own ``signal_options`` over the pipeline's)."""
        tracker = Tracker(max_age_s=self.max_age_s, min_hits=self.min_hits) if self.track else None
        smoother = KeypointSmoother(*self.one_euro) if self.smooth else None
        signals = (SignalTracker(**camera_signal_options(self.signal_options, signal_options))
                   if self.signal_options is not None else None)
        return _Tracks(tracker, smoother, signals)

    def _enhance(self, frame: Frame) -> tuple:
        """The enhancer stage: the frame fitted into the work box and enhanced, with its timing."""
        t0 = time.perf_counter()
        work, scale = self._fit(frame.rgb)
        enhanced = self.enhancer.enhance(work)
        return frame, enhanced, scale, (time.perf_counter() - t0) * 1e3

    def _network(self, backend: str):
        """A camera's own pose network (``NAME[:WEIGHTS]``), made once per distinct spec, with the
        pipeline's options; one that allows no concurrent calls runs one frame at a time."""
        if backend not in self._camera_estimators:
            from ..pose import create_estimator

            est = warm_up(create_estimator(backend, threads=self.threads, **self._estimator_options))
            self._camera_estimators[backend] = est if getattr(est, "concurrent", False) else _OneAtATime(est)
        return self._camera_estimators[backend]

    def _zoom_regions(self, cameras, workers: int, stopped) -> ZoomRegions | None:
        """One stream's :class:`ZoomRegions` (None without zoom), each camera network's zoomed pass
        made first (the pose workers only read them)."""
        if self.zoom <= 1:
            return None
        for spec, _ in cameras:
            if spec.backend:
                self._add_zoomed(self._network(spec.backend), spec.backend)
        return ZoomRegions(self.zoom, workers, stopped, self.zoom_whole_every)

    def _add_zoomed(self, estimator, backend) -> str | None:
        """Make ``estimator``'s zoomed pass: the same network (``backend``, a spec) at
        ``zoom_resolution``; itself when no other box is asked for (or it was given ready-made).
        None — no zoom — for a network without a box (BlazePose finds its own person) and when
        an enhancer runs (the frame is fitted into the box before it: a crop holds no more
        detail); then returns why, for a warning."""
        if id(estimator) in self._zoomed_of:
            return None
        inner = getattr(estimator, "estimator", estimator)   # (an estimator shared one call at a time)
        if not hasattr(inner, "net_resolution") or self.prefit:
            self._zoomed_of[id(estimator)] = None
            return ("an enhancer runs (the frame is fitted into the box before it)" if hasattr(inner, "net_resolution")
                    else f"backend {getattr(inner, 'name', backend)!r} finds its own person")
        box = zoomed_box(inner.net_resolution, self.zoom_resolution)
        same = box == tuple(inner.net_resolution) or not isinstance(backend, str)
        if not same:
            from ..pose import create_estimator

            options = {**self._estimator_options, "net_resolution": format_resolution(box)}
            zoomed = warm_up(create_estimator(backend, threads=self.threads, **options))
            if not getattr(zoomed, "concurrent", False):
                zoomed = _OneAtATime(zoomed)
        self._zoomed_of[id(estimator)] = estimator if same else zoomed
        return None

    def _pose(self, item: tuple, seq: int) -> tuple:
        """The pose stage: the people of the enhanced frame (by its camera's network; cropped to
        where its people were with ``zoom``), with its timing. ``seq``: the order it was taken in."""
        frame, enhanced, scale, enhance_ms = item
        t0 = time.perf_counter()
        estimator = self._estimator_of.get(frame.camera, self.estimator)
        if self._zoom is None:
            people = estimator.predict(enhanced)
        else:   # (every frame through it, zoomed or not: later frames wait for the earlier ones' records)
            people = self._zoom.predict(estimator, self._zoomed_of.get(id(estimator)), seq, frame.camera, enhanced)
        return frame, enhanced, scale, enhance_ms, people, (time.perf_counter() - t0) * 1e3

    def _finish(self, frame: Frame, enhanced: np.ndarray, scale: float, people: list[Person],
                state: _Tracks, stem: str) -> FrameResult:
        tracker, smoother = state.tracker, state.smoother
        out = []
        for p in people:
            kp = p.keypoints.copy()
            present = kp[:, 2] > 0
            kp[present, :2] = (kp[present, :2] + 0.5) * scale - 0.5   # work image → frame pixels
            out.append(Person(kp, p.score))
        ids = tracker.update(out, frame.time) if tracker is not None else [0] * len(out)
        if smoother is not None:
            out = [Person(smoother(i, p.keypoints, frame.time), p.score) for i, p in zip(ids, out)]
            smoother.forget(tracker.live_ids())
        if tracker is not None and tracker.min_hits > 1:   # not yet seen long enough to report
            kept = [k for k, i in enumerate(ids) if tracker.confirmed(i)]
            out, ids, people = [out[k] for k in kept], [ids[k] for k in kept], [people[k] for k in kept]
        if self.save_enhanced or self.save_annotated:
            name = f"{frame.camera or stem}_{frame.index:012d}.png"
            if self.save_enhanced:
                write_image(self.save_enhanced / name, enhanced)
            if self.save_annotated:
                from ..pose.draw import draw_people

                write_image(self.save_annotated / name, draw_people(enhanced, people))
        h, w = frame.rgb.shape[:2]
        return FrameResult(frame.index, frame.time, w, h, out, ids, {}, 0, frame.name, scale,
                           enhanced if self.keep_images else None, frame.source_meta)


def show_canvas(result: FrameResult, show_image: bool = False) -> np.ndarray:
    """What ``--show`` displays, at work size (a frame handed to the network as decoded: at most
    :data:`SHOW_LONG_SIDE` px): the skeletons on a blank canvas, or on the enhanced frame with
    ``show_image`` (``--show-image``; needs ``keep_images``)."""
    from ..pose.draw import blank_canvas, draw_people

    s = result.work_scale
    if s <= 1.0:
        s = max(1.0, max(result.width, result.height) / SHOW_LONG_SIDE)
    people = []
    for p in result.people:
        kp = p.keypoints.copy()
        kp[:, :2] = (kp[:, :2] + 0.5) / s - 0.5
        people.append(Person(kp, p.score))
    if show_image and result.image is not None:
        base = result.image
        size = (max(1, round(result.width / s)), max(1, round(result.height / s)))
        if base.shape[1::-1] != size:
            base = cv2.resize(base, size, interpolation=cv2.INTER_AREA)
    else:
        base = blank_canvas(max(1, round(result.height / s)), max(1, round(result.width / s)))
    canvas = draw_people(base, people)
    for i, p in zip(result.ids, people):
        kp = p.keypoints[p.keypoints[:, 2] > 0]
        if i and len(kp):
            x, y = kp[:, 0].min(), kp[:, 1].min()
            cv2.putText(canvas, str(i), (int(x), max(12, int(y) - 6)), cv2.FONT_HERSHEY_SIMPLEX,
                        max(0.5, canvas.shape[0] / 700), (255, 255, 255), 2, cv2.LINE_AA)
    return canvas
