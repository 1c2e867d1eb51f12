"""`shadowpose run --serve`: the live viewer and the Server-Sent Events stream."""

from __future__ import annotations

import http.client
import json
import shutil
import threading
import time

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.stream.server import LiveServer, parse_serve

import procs


def record(frame: int, people: int = 1) -> dict:
    kp = [[100.0 + 10 * k, 80.0 + 20 * k, 0.9] for k in range(18)]
    return {"v": 3, "camera": "camera", "frame": frame, "time": frame / 30, "width": 640, "height": 480,
            "people": [{"id": i + 1, "score": 1.0, "keypoints": [[x + 150 * i, y, c] for x, y, c in kp]}
                       for i in range(people)], "events": [],
            "latency_ms": {"decode": 1.0, "enhance": 1.0, "pose": 10.0, "track": 0.1, "total": 20.0}, "dropped": 0}


@pytest.fixture
def server():
    srv = LiveServer("127.0.0.1", 0).start()
    yield srv
    srv.stop()


def get(srv, path):
    conn = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=10)
    conn.request("GET", path)
    return conn, conn.getresponse()


def read_events(response, n: int) -> list[dict]:
    out = []
    while len(out) < n:
        line = response.fp.readline().decode()
        if line.startswith("data: "):
            out.append(json.loads(line[6:]))
    return out


def publish_until(srv, stop: threading.Event, people: int = 1, **signals):
    frame = 0
    while not stop.is_set():
        rec = record(frame, people)
        for p in rec["people"]:
            p.update(signals)
        srv.publish(rec)
        frame += 1
        time.sleep(0.03)


def test_parse_serve_defaults_to_localhost():
    assert parse_serve("8080") == ("127.0.0.1", 8080) and parse_serve("0.0.0.0:81") == ("0.0.0.0", 81)
    with pytest.raises(InputError, match="HOST:PORT"):
        parse_serve("eighty")


def test_every_route_has_its_content_type_and_none_serves_an_image(server):
    routes = {r.resource.canonical for r in server._app().router.routes()}
    assert routes == {"/", "/events", "/schema.json", "/skeleton.json"}
    expected = {"/": "text/html", "/schema.json": "application/schema+json", "/skeleton.json": "application/json",
                "/events": "text/event-stream"}
    for path in sorted(routes):
        conn, resp = get(server, path)
        assert resp.status == 200 and resp.getheader("Content-Type").startswith(expected[path]), path
        assert not resp.getheader("Content-Type").startswith("image/")
        conn.close()
    conn, resp = get(server, "/frame.jpg")
    assert resp.status == 404


def test_events_are_valid_records_to_two_clients_at_once(server):
    import jsonschema

    from shadowpose.stream.pipeline import SCHEMA_PATH

    schema = json.loads(SCHEMA_PATH.read_text())
    (c1, r1), (c2, r2) = get(server, "/events"), get(server, "/events")
    stop = threading.Event()
    threading.Thread(target=publish_until, args=(server, stop), daemon=True).start()
    try:
        got1, got2 = read_events(r1, 5), read_events(r2, 5)
    finally:
        stop.set()
    for rec in got1 + got2:
        jsonschema.validate(rec, schema)
    assert got1[-1]["frame"] > got1[0]["frame"] and got2[-1]["frame"] > got2[0]["frame"]
    c1.close(), c2.close()


def test_a_client_that_stops_reading_never_stalls_the_pipeline(server):
    stalled, _ = get(server, "/events")          # connected, never read
    conn, live = get(server, "/events")
    time.sleep(0.2)
    start = time.perf_counter()
    for frame in range(3000):
        server.publish(record(frame))
    assert time.perf_counter() - start < 2.0     # publishing never waits for a client
    stop = threading.Event()
    threading.Thread(target=publish_until, args=(server, stop), daemon=True).start()
    try:
        assert read_events(live, 3)
    finally:
        stop.set()
    # the kernel buffers a stalled socket's first megabytes (loopback: up to 4 MB sent + 32 MB
    # received), so keep publishing until they are full; the client's queue must then drop
    deadline = time.perf_counter() + 60
    frame = 3000
    while server.dropped == 0 and time.perf_counter() < deadline:
        for _ in range(1000):
            server.publish(record(frame, people=10))
            frame += 1
        time.sleep(0.05)
    assert server.dropped > 0                    # the slow client lost its oldest records
    stalled.close(), conn.close()


def test_a_port_in_use_is_a_one_line_error(server):
    with pytest.raises(InputError, match="cannot listen"):
        LiveServer("127.0.0.1", server.port).start()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


#: the viewer's header, above the canvas, in the 1000x620 window's screenshots
HEADER_PX = 40


def coloured_pixels(png: bytes, red: bool = False) -> int:
    """Pixels in the skeletons' colours (saturated and bright) of a PNG screenshot; ``red``:
    only the red of the viewer's fall badge (no track's colour is red)."""
    import cv2

    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None, "chromium sent no screenshot"
    image = image[HEADER_PX:]   # the canvas only: the header's "connecting…" is red too
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    bright = (hsv[..., 1] > 120) & (hsv[..., 2] > 120)
    if red:
        bright &= (hsv[..., 0] < 6) | (hsv[..., 0] > 174)
    return int(bright.sum())


async def coloured_pixels_on_page(url: str, profile, enough: int, deadline_s: float = 90.0, red: bool = False) -> int:
    """Open ``url`` in headless chromium and screenshot it over the DevTools protocol every
    half second until ``enough`` pixels have the skeletons' colours or the deadline passes;
    returns the last count. (A fixed ``--screenshot --timeout`` raced chromium's start on a
    busy 2-core machine: the test failed when the page had not drawn yet.)"""
    import asyncio
    import base64
    import re

    import aiohttp

    session, mark = procs.session()   # its own process group, and a mark its helper processes inherit
    proc = await asyncio.create_subprocess_exec(
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1000,620",
        "--remote-debugging-port=0", f"--user-data-dir={profile}", url,
        stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE, **session)
    loop = asyncio.get_running_loop()
    end = loop.time() + deadline_s
    drain = None
    try:
        port = None
        while port is None:
            line = (await asyncio.wait_for(proc.stderr.readline(), end - loop.time())).decode()
            assert line, "chromium exited without opening its DevTools port"
            if m := re.search(r"DevTools listening on ws://[^/]+:(\d+)/", line):
                port = int(m.group(1))
        drain = asyncio.ensure_future(proc.stderr.read())   # chromium must never block on a full pipe
        async with aiohttp.ClientSession(timeout=aiohttp.ClientTimeout(total=deadline_s)) as http:
            pages: list = []
            while not pages and loop.time() < end:   # the page target exists once chromium has opened the URL
                async with http.get(f"http://127.0.0.1:{port}/json/list") as r:
                    pages = [t for t in await r.json(content_type=None) if t["type"] == "page"]
                await asyncio.sleep(0.2)
            assert pages, "chromium opened no page"
            async with http.ws_connect(pages[0]["webSocketDebuggerUrl"], max_msg_size=0) as ws:
                coloured, request = 0, 0
                while coloured < enough and loop.time() < end:
                    request += 1
                    await ws.send_json({"id": request, "method": "Page.captureScreenshot", "params": {"format": "png"}})
                    reply: dict = {}
                    while reply.get("id") != request:   # skip events and other replies
                        reply = await ws.receive_json(timeout=max(1.0, end - loop.time()))
                    coloured = coloured_pixels(base64.b64decode(reply["result"]["data"]), red)
                    await asyncio.sleep(0.5)
                return coloured
    finally:
        procs.kill(proc.pid, mark)   # chromium and its helper processes
        await proc.wait()
        if drain is not None:
            await drain   # ends at the pipe's end of file


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (Debian's chromium package; .ci/run installs it)")
def test_a_real_browser_draws_skeletons_on_the_canvas(server, tmp_path):
    import asyncio

    stop = threading.Event()
    threading.Thread(target=publish_until, args=(server, stop, 2), daemon=True).start()
    try:
        coloured = asyncio.run(coloured_pixels_on_page(server.url, tmp_path / "profile", enough=500))
    finally:
        stop.set()
    assert coloured >= 500, "no skeleton pixels on the page"


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (Debian's chromium package; .ci/run installs it)")
def test_a_real_browser_draws_a_fall_badge_and_none_without_a_fall(server, tmp_path):
    import asyncio

    for fallen in (False, True):
        stop = threading.Event()
        threading.Thread(target=publish_until, args=(server, stop, 1), daemon=True,
                         kwargs={"fallen": fallen, "posture": "lying" if fallen else "standing",
                                 "engagement": "disengaged", "gestures": [], "distance": 2.5, "zone": "social"}).start()
        try:
            red = asyncio.run(coloured_pixels_on_page(server.url, tmp_path / f"profile{fallen}", enough=200,
                                                      deadline_s=60 if fallen else 8, red=True))
        finally:
            stop.set()
        assert (red >= 200) if fallen else red < 20, (fallen, red)


def publish_two_cameras(srv, stop: threading.Event) -> None:
    """Records of two cameras in turn, as one run of several cameras sends them: someone has fallen
    in view of the porch camera, the hall camera sees a person standing."""
    frame = 0
    while not stop.is_set():
        for camera, fallen in (("porch", True), ("hall", False)):
            rec = record(frame)
            rec["camera"] = camera
            rec["people"][0].update(fallen=fallen, posture="lying" if fallen else "standing", engagement="disengaged",
                                    gestures=[], distance=2.5, zone="social")
            srv.publish(rec)
        frame += 1
        time.sleep(0.03)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (Debian's chromium package; .ci/run installs it)")
def test_a_real_browser_shows_the_camera_it_is_switched_to(server, tmp_path):
    import asyncio

    stop = threading.Event()
    threading.Thread(target=publish_two_cameras, args=(server, stop), daemon=True).start()
    try:
        porch = asyncio.run(coloured_pixels_on_page(server.url + "?camera=porch", tmp_path / "p1", enough=200,
                                                    deadline_s=60, red=True))
        hall = asyncio.run(coloured_pixels_on_page(server.url + "?camera=hall", tmp_path / "p2", enough=200,
                                                   deadline_s=8, red=True))
        hall_skeleton = asyncio.run(coloured_pixels_on_page(server.url + "?camera=hall", tmp_path / "p3", enough=500))
    finally:
        stop.set()
    assert porch >= 200 and hall < 20 and hall_skeleton >= 500, (porch, hall, hall_skeleton)
