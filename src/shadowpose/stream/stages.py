"""The pipeline's worker threads: a reader, an enhancer stage and the pose workers, joined by queues.

:class:`StageThreads` runs ``enhance(frame)`` and ``pose(item)`` (the pipeline's two stages,
numpy in, numpy out) over a :class:`~shadowpose.stream.sources.FrameSource` in threads of their
own, so that decoding, enhancement and the pose network overlap; :meth:`StageThreads.results`
gives the pose stage's results back in frame order. A file source is never dropped from (the
queues make the reader wait); from a live one (camera, URL, real-time replay) a waiting frame
gives way to a newer one and counts as dropped. Several pose workers run frames at once (the
estimator must allow concurrent calls); their results are put back in order. With
``extra_when_behind`` (a live source), the workers beyond the first take a frame only within that
many seconds of the last dropped one: one frame at a time while the pipeline keeps up (each frame
as soon as possible), two in flight once it falls behind (every frame the CPU allows).

A thread that fails stops the others and its error is raised by :meth:`StageThreads.raise_error`
in the consumer; :meth:`StageThreads.close` stops and joins every started thread (also after a
signal during :meth:`StageThreads.start`).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterator

from .sources import FrameSource, put_newest

#: seconds between two looks at the stop flag while a queue is full or empty
POLL_S = 0.05
#: seconds each thread gets to end when the stages are closed
JOIN_S = 5.0


class _Stop(Exception):
    """Raised inside a thread once the stages are told to stop."""


_END = object()


class StageThreads:
    """``src``'s frames through ``enhance`` and then ``pose`` in threads (see the module docstring).

    Args:
        src: the frames (``src.live`` decides dropping).
        enhance: frame → item, in one thread.
        pose: (item, seq) → result, in ``workers`` threads; ``seq`` numbers the items in the
            order the workers took them (the frames' order), from 0.
        workers: pose workers (1: one frame at a time).
        queue_size: frames buffered between the stages (a live source: 1, no stale frame waits).
        on_drop: called (from the reader or the enhancer thread, under a lock) for each dropped frame.
        extra_when_behind: seconds; if above 0, workers beyond the first take frames only within
            that long of the last dropped frame (``extra_frames`` counts the frames they took).
    """

    def __init__(self, src: FrameSource, enhance: Callable, pose: Callable, workers: int, queue_size: int,
                 on_drop: Callable[[], None], extra_when_behind: float = 0.0) -> None:
        self.src, self.workers = src, int(workers)
        self.extra_when_behind, self.extra_frames = float(extra_when_behind), 0
        self._last_drop = -float("inf")
        self._ended = threading.Event()   # a worker saw the end: the gated ones take it too
        self.stop = threading.Event()
        self.errors: list[BaseException] = []
        self._on_drop, self._drop_lock = on_drop, threading.Lock()
        size = 1 if src.live else queue_size
        self.q_in: queue.Queue = queue.Queue(maxsize=size)
        self.q_enh: queue.Queue = queue.Queue(maxsize=size)
        self.q_out: queue.Queue = queue.Queue(maxsize=queue_size)
        self._counter = iter(range(2 ** 62))
        self._taking = threading.Lock()
        self._pose = pose
        self.threads = [threading.Thread(target=self._guarded(self._reader), name="shadowpose-reader", daemon=True),
                        threading.Thread(target=self._guarded(self._stage), args=(self.q_in, self.q_enh, enhance),
                                         name="shadowpose-enhance", daemon=True)]
        self.threads += [threading.Thread(target=self._guarded(self._pose_worker), args=(k,),
                                          name=f"shadowpose-pose-{k}", daemon=True) for k in range(self.workers)]

    # -- the consumer's side ------------------------------------------------------------------

    def start(self) -> None:
        for t in self.threads:
            t.start()

    def results(self) -> Iterator:
        """The pose results in frame order (workers finish out of order), until every worker
        ended or the stages were stopped."""
        waiting: dict[int, object] = {}
        next_seq, ended = 0, 0
        try:
            while ended < self.workers:
                item = self._get(self.q_out)
                if item is _END:
                    ended += 1
                    continue
                waiting[item[0]] = item[1]
                while next_seq in waiting:
                    yield waiting.pop(next_seq)
                    next_seq += 1
        except _Stop:
            return

    def close(self) -> None:
        """Stop every thread and join those started (each within :data:`JOIN_S`)."""
        self.stop.set()
        for t in self.threads:
            if t.ident is not None:   # (started)
                t.join(timeout=JOIN_S)

    def raise_error(self) -> None:
        """The first error of a thread, raised in the consumer."""
        if self.errors:
            raise self.errors[0]

    # -- the threads ---------------------------------------------------------------------------

    def _put(self, q: queue.Queue, item) -> None:
        while not self.stop.is_set():
            try:
                q.put(item, timeout=POLL_S)
                return
            except queue.Full:
                continue
        raise _Stop

    def _get(self, q: queue.Queue):
        while not self.stop.is_set():
            try:
                return q.get(timeout=POLL_S)
            except queue.Empty:
                continue
        raise _Stop

    def _guarded(self, body: Callable) -> Callable:
        """A thread's target: run ``body``; stop quietly when told to, hand any error to the
        consumer (and stop the others)."""
        def run(*args) -> None:
            try:
                body(*args)
            except _Stop:
                pass
            except BaseException as exc:
                self.errors.append(exc)
                self.stop.set()
        return run

    def _count_drop(self, lost: bool) -> None:
        """Two threads drop frames (the reader and the enhancer stage): one counter, no lost update."""
        if lost:
            with self._drop_lock:
                self._last_drop = time.perf_counter()
                self._on_drop()

    def _reader(self) -> None:
        for frame in self.src:
            if self.stop.is_set():
                return
            if self.src.live:   # keep only the newest frame: drop the waiting one, count it
                self._count_drop(put_newest(self.q_in, frame))
            else:
                self._put(self.q_in, frame)
        self._put(self.q_in, _END)

    def _stage(self, q_src: queue.Queue, q_dst: queue.Queue, work: Callable) -> None:
        """Take items from q_src, put work(item) into q_dst, pass the end marker on. From a live
        source a waiting item gives way to a newer one (and counts as dropped): a frame never
        waits for a busy stage while a newer one exists."""
        while True:
            item = self._get(q_src)
            if item is _END:
                self._put(q_dst, _END)
                return
            if self.src.live:
                out = work(item)   # (not inside the count: the reader counts its own drops meanwhile)
                self._count_drop(put_newest(q_dst, out))
            else:
                self._put(q_dst, work(item))

    def _behind(self) -> bool:
        return time.perf_counter() - self._last_drop <= self.extra_when_behind

    def _pose_worker(self, k: int = 0) -> None:
        """One of the pose workers: items in, results out (in any order, numbered in the order
        the workers took them: the frames' order); the end marker goes back for the next worker,
        and each worker's end is counted downstream. A gated worker (``k`` ≥ 1 with
        ``extra_when_behind``) waits while the pipeline keeps up."""
        gated = k > 0 and self.extra_when_behind > 0
        while True:
            if gated and not self._behind() and not self._ended.is_set():
                if self.stop.wait(POLL_S / 5):
                    raise _Stop
                continue
            with self._taking:
                item = self._get(self.q_enh)
                if item is _END:
                    self._ended.set()
                    self._put(self.q_enh, _END)
                else:
                    seq = next(self._counter)
                    self.extra_frames += gated
            if item is _END:
                self._put(self.q_out, _END)
                return
            self._put(self.q_out, (seq, self._pose(item, seq)))


__all__ = ["JOIN_S", "POLL_S", "StageThreads"]
