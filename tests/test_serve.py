"""`shadowpose run --serve`: the live viewer and the Server-Sent Events stream."""

from __future__ import annotations

import http.client
import json
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.stream.server import LiveServer, parse_serve


def record(frame: int, people: int = 1) -> dict:
    kp = [[100.0 + 10 * k, 80.0 + 20 * k, 0.9] for k in range(18)]
    return {"v": 1, "frame": frame, "time": frame / 30, "width": 640, "height": 480,
            "people": [{"id": i + 1, "score": 1.0, "keypoints": [[x + 150 * i, y, c] for x, y, c in kp]}
                       for i in range(people)],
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


def publish_until(srv, stop: threading.Event, people: int = 1):
    frame = 0
    while not stop.is_set():
        srv.publish(record(frame, people))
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


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (Debian's chromium package; .ci/run installs it)")
def test_a_real_browser_draws_skeletons_on_the_canvas(server, tmp_path):
    import cv2

    stop = threading.Event()
    threading.Thread(target=publish_until, args=(server, stop, 2), daemon=True).start()
    coloured = 0
    try:
        # chromium takes its screenshot after --timeout ms whether the page has drawn or not;
        # on a busy 2-core machine its start alone can take seconds, so wait longer on a retry
        for attempt, wait_ms in enumerate((5000, 10000, 20000)):
            shot = tmp_path / f"page{attempt}.png"
            subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                            "--window-size=1000,620", f"--timeout={wait_ms}", f"--screenshot={shot}", server.url],
                           capture_output=True, timeout=120)
            image = cv2.imread(str(shot))
            assert image is not None, "chromium wrote no screenshot"
            hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
            coloured = int(((hsv[..., 1] > 120) & (hsv[..., 2] > 120)).sum())   # the skeletons' colours
            if coloured > 500:
                break
    finally:
        stop.set()
    assert coloured > 500, "no skeleton pixels on the page"
