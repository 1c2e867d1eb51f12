"""``shadowpose run --serve [HOST:]PORT``: the keypoint stream over HTTP, and a live viewer.

An aiohttp server in a background thread of the running pipeline:

- ``GET /`` — a page shipped in the package (``viewer.html``: HTML and JavaScript, no CDN,
  no build step) that draws the tracked skeletons with their ids on a blank canvas, with
  frames/s, latency, the number of people and a history of that number. Never an image.
- ``GET /events`` — every JSON-lines record (docs/STREAM.md) as a Server-Sent Event
  (``text/event-stream``, one record per ``data:`` line), for any program.
- ``GET /schema.json`` — the records' JSON Schema; ``GET /skeleton.json`` — the COCO-18
  keypoint names and the limbs the page draws.

There is no route that serves image bytes, whatever the pipeline keeps. The server binds
127.0.0.1 unless told otherwise. Each client has a small queue and a small send buffer: a
client that is slow or gone loses the oldest records (counted), so it never stalls the
pipeline or other clients, and never reads records minutes old.
"""

from __future__ import annotations

import asyncio
import json
import logging
import sys
import threading
import time
from importlib import resources

from ..errors import InputError
from ..pose.keypoints import COCO18_NAMES, DRAWN_LIMBS

#: Records queued per client; a slower client loses the oldest (as a live camera's frames are).
CLIENT_QUEUE = 8
LOCALHOST = "127.0.0.1"
#: At most one line per this many seconds about bad requests (a scanner sends thousands).
LOG_EVERY_S = 10.0
#: How long stop() lets the clients' handlers finish before it cancels them.
STOP_TIMEOUT_S = 1.0


class OneLineLog(logging.Handler):
    """What aiohttp and the event loop report (a malformed request, a client gone mid-write)
    as one line on stderr, never a traceback, and at most one line per ``every`` seconds
    (the lines skipped meanwhile are counted in the next). ``lines``: the lines written."""

    def __init__(self, every: float = LOG_EVERY_S) -> None:
        super().__init__(logging.WARNING)
        self.every, self.last, self.skipped, self.lines = every, -float("inf"), 0, 0

    def emit(self, record: logging.LogRecord) -> None:
        exc = record.exc_info[1] if record.exc_info else None
        self.say(record.getMessage().replace("Error handling request", "bad HTTP request"), exc)

    def say(self, message: str, exc: BaseException | None = None) -> None:
        if isinstance(exc, (ConnectionError, asyncio.CancelledError)):
            return   # a client that went away mid-stream: what a live stream expects, not news
        now = time.monotonic()
        if now - self.last < self.every:
            self.skipped += 1
            return
        # aiohttp's HTTP errors carry the status and the reason ("400, message: Too many headers")
        detail = " ".join(str(exc).split())[:120] if exc is not None else ""
        more = f"; {self.skipped} more since the last line" if self.skipped else ""
        print(f"shadowpose: warning: live server: {message}" + (f" ({detail})" if detail else "") + more,
              file=sys.stderr)
        self.last, self.skipped, self.lines = now, 0, self.lines + 1


def parse_serve(spec: str) -> tuple[str, int]:
    """``"PORT"`` or ``"HOST:PORT"`` → (host, port); the host defaults to 127.0.0.1.

    >>> parse_serve("8080"), parse_serve("0.0.0.0:9000")
    (('127.0.0.1', 8080), ('0.0.0.0', 9000))
    """
    host, _, port = str(spec).rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise InputError(f"--serve {spec!r}: give PORT or HOST:PORT (e.g. 8080 or 127.0.0.1:8080)") from None
    if not 0 <= number <= 65535:
        raise InputError(f"--serve {spec!r}: a port is 0..65535")
    return host or LOCALHOST, number


class LiveServer:
    """The HTTP server of a running pipeline (see the module docstring).

    ``start()`` binds and returns once it is listening (a port in use is a one-line error);
    ``publish(record)`` may be called from any thread; ``stop()`` closes every connection.
    """

    def __init__(self, host: str = LOCALHOST, port: int = 0) -> None:
        self.host, self.port = host, int(port)
        self.dropped = 0
        self._clients: set[asyncio.Queue] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stopping: asyncio.Event | None = None
        self.log = OneLineLog()
        self._logger = logging.Logger("shadowpose.serve")   # its own, unregistered: never the root's tracebacks
        self._logger.addHandler(self.log)

    # -- the thread's side ----------------------------------------------------------------

    def _app(self):
        from aiohttp import web

        page = resources.files("shadowpose.stream").joinpath("viewer.html").read_text("utf-8")
        schema = resources.files("shadowpose.stream").joinpath("schema.json").read_text("utf-8")

        async def index(request):
            return web.Response(text=page, content_type="text/html", charset="utf-8")

        async def schema_route(request):
            return web.Response(text=schema, content_type="application/schema+json", charset="utf-8")

        skeleton = json.dumps({"keypoints": list(COCO18_NAMES), "limbs": [list(limb) for limb in DRAWN_LIMBS]})

        async def skeleton_route(request):
            return web.Response(text=skeleton, content_type="application/json", charset="utf-8")

        async def events(request):
            _small_send_buffers(request.transport)
            response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"})
            await response.prepare(request)
            queue: asyncio.Queue = asyncio.Queue(CLIENT_QUEUE)
            self._clients.add(queue)
            try:
                while True:
                    record = await queue.get()
                    if record is None:   # the server stops
                        break
                    await response.write(f"data: {record}\n\n".encode())
            except (ConnectionResetError, asyncio.CancelledError):
                pass
            finally:
                self._clients.discard(queue)
            return response

        app = web.Application()
        app.router.add_get("/", index)
        app.router.add_get("/events", events)
        app.router.add_get("/schema.json", schema_route)
        app.router.add_get("/skeleton.json", skeleton_route)
        return app

    def _serve(self) -> None:
        from aiohttp import web

        async def main():
            # shutdown_timeout: a client that stopped reading holds its handler in a write; on stop
            # it is cancelled after a second, not waited for aiohttp's default minute
            runner = web.AppRunner(self._app(), handle_signals=False, logger=self._logger,
                                   shutdown_timeout=STOP_TIMEOUT_S)
            await runner.setup()
            site = web.TCPSite(runner, self.host, self.port)
            try:
                await site.start()
            except OSError as exc:
                self._error = exc
                self._ready.set()
                await runner.cleanup()
                return
            self.port = runner.addresses[0][1]
            self._stopping = asyncio.Event()
            self._ready.set()
            await self._stopping.wait()
            for queue in list(self._clients):
                _offer(queue, None)
            await asyncio.sleep(0.05)
            await runner.cleanup()

        self._loop = asyncio.new_event_loop()
        self._loop.set_exception_handler(lambda loop, ctx: self.log.say(ctx.get("message", "error"), ctx.get("exception")))
        try:
            self._loop.run_until_complete(main())
        finally:
            self._loop.close()

    # -- the pipeline's side --------------------------------------------------------------

    def start(self) -> "LiveServer":
        self._thread = threading.Thread(target=self._serve, name="shadowpose-serve", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._error is not None:
            raise InputError(f"--serve {self.host}:{self.port}: cannot listen ({self._error.strerror or self._error})")
        if self.host not in (LOCALHOST, "localhost", "::1"):
            print(f"shadowpose: warning: serving keypoints on {self.host}:{self.port}: reachable from other "
                  "machines on this network (no frames are served, but people's poses are)", file=sys.stderr)
        return self

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}/"

    def publish(self, record: dict) -> None:
        """Send one JSON-lines record to every client (never blocks)."""
        if self._loop is None or not self._clients:
            return
        text = json.dumps(record, separators=(",", ":"))
        self._loop.call_soon_threadsafe(self._fan_out, text)

    def _fan_out(self, text: str) -> None:
        for queue in list(self._clients):
            if not _offer(queue, text):
                self.dropped += 1

    # -- as a sink of the run (shadowpose.stream.sinks.Sink) ---------------------------------

    def write(self, result, record: dict) -> None:
        self.publish(record)

    def close(self) -> None:
        self.stop()

    def summary(self) -> str | None:
        return f"--serve: {self.dropped} records dropped for slow clients" if self.dropped else None

    def stop(self) -> None:
        if self._loop is not None and self._stopping is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._stopping.set)
        if self._thread is not None:
            self._thread.join(10)


#: Bytes a slow client's connection may hold unsent (kernel and event loop): a few records.
#: The kernel's default would buffer megabytes — minutes of stale records — before the
#: client's queue filled and dropped the oldest, as a live stream should.
SEND_BUFFER = 16384


def _small_send_buffers(transport) -> None:
    import socket

    if transport is None:
        return
    transport.set_write_buffer_limits(high=SEND_BUFFER)
    sock = transport.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)


def _offer(queue: asyncio.Queue, item) -> bool:
    """Put without waiting; a full queue loses its oldest item. False if one was lost."""
    lost = False
    while True:
        try:
            queue.put_nowait(item)
            return not lost
        except asyncio.QueueFull:
            queue.get_nowait()
            lost = True
