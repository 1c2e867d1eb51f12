"""Soak of the live paths: `run --serve` with clients that come, read slowly and vanish; a URL
source whose server stops and returns; `shadowpose ros` with roscore stopped and restarted.

Usage (under the CPU lock: the pipeline takes both cores):
    flock /tmp/shadowpose-cpu.lock .venv/bin/python benchmarks/stream/soak.py [--minutes 10]
        [--clients 50] [--parts serve url ros] [--out bench_out/soak]

Everything is bounded in time and count and stays on loopback (127.0.0.1):

- serve: ``shadowpose run --source covered.mp4 --loop --serve`` for ``--minutes`` on a 640x480
  covered-camera video (2 layers; made once from ``--video``, as stream_speed.py makes it).
  Up to ``--clients`` clients at once read /events: each connects, reads at its own slow
  pace (4 KB every 0 to 2 s), and after 2 to 60 s closes, resets the connection, or stops
  reading and vanishes; one in five crawls (512 bytes every 2 s through a 4 KB receive
  window, for 1 to 4 minutes), so that its queue on the server fills; every 20 s a malformed request (a 100 KB header line, or 300
  headers) must be answered 400. At the start, the middle and the end the clients are let
  go and, once none is connected, the server process's resident memory, open file
  descriptors and threads are read from /proc (comparable: no client connected); growth
  must stay within 10 %. Per client: records delivered, and records dropped (gaps in the
  frame numbers it received: the server drops the oldest records of a client that reads
  slower than the stream). The server's stderr must hold no traceback. Unless ``--no-outputs``,
  the run also publishes to a mosquitto of the soak's own (``--mqtt``, loopback) and records
  ``--mcap`` and ``--mcap-json``: the records the broker's subscriber received (at each
  checkpoint and in all), and the two recordings' message counts once the run has stopped
  (read from each file's summary: the file was closed cleanly).
- url: an MJPEG server on loopback streams the covered video at 15 frames/s to
  ``shadowpose run --source http://127.0.0.1:PORT/stream.mjpg --jsonl -``; after
  ``--url-seconds``/3 it stops (its connections closed) for 10 s, then returns on the same
  port. Reported: frames served, records received, the reconnects and dropped frames of the
  run's summary, the time from the server's return to the next record, and the longest gap
  between records outside the outage (a stall would show there).
- ros: roscore on a free port; ``shadowpose ros --source covered.mp4 --loop``; a subscriber
  started before counts /shadowpose/markers messages; roscore is stopped for 5 s and
  started again; a second subscriber, started after the restart, must receive messages
  (the node registered again) — reported: messages of each, the time to the second's first.

Writes OUT/soak.json and prints a Markdown summary.
"""

from __future__ import annotations

import argparse
import http.server
import json
import os
import random
import shutil
import signal
import socket
import socketserver
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stream_speed import film_video_640  # noqa: E402  (the same covered video as the speed benchmark)

PYTHON = sys.executable
ROS_PYTHON = "/usr/bin/python3"   # Debian's rospy (the node finds it itself; the probes run under it)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def proc_stats(pid: int) -> dict:
    """Resident memory (MB), open file descriptors and threads of a process, from /proc."""
    status = Path(f"/proc/{pid}/status").read_text()
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    return {"rss_mb": round(int(fields["VmRSS"].split()[0]) / 1024, 1),
            "fds": len(os.listdir(f"/proc/{pid}/fd")), "threads": int(fields["Threads"])}


def _default_sigint() -> None:
    """A child takes Ctrl-C as a user's terminal would (a shell's background job ignores it), and
    is terminated if the soak itself dies (Linux's parent-death signal): a killed soak must not
    leave a `run --loop` behind, using the CPU for ever."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass   # not Linux: the soak's own clean-up still stops its children


def _interrupt(proc: subprocess.Popen, timeout: float = 60.0):
    """Ctrl-C for ``proc``; its exit status, or "did not stop within 60 s" (then killed)."""
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return f"did not stop within {timeout:g} s of SIGINT (killed)"


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.2)
    raise SystemExit(f"soak: gave up waiting for {what}")


# ------------------------------------------------------------------------------ serve

class Client(threading.Thread):
    """One /events client: reads records at its own pace, then leaves in its own way."""

    def __init__(self, port: int, rng: random.Random, stop: threading.Event) -> None:
        super().__init__(daemon=True)
        self.port, self.stop = port, stop
        self.delay = rng.choice([0.0, 0.05, 0.2, 0.5, 1.0, 2.0])       # seconds between reads
        self.life = rng.uniform(2, 60)
        self.leave = rng.choice(["close", "reset", "vanish"])
        # one in five reads a few bytes every 2 s for minutes through a small window: the
        # server's queue for it fills, and it loses the oldest records
        self.crawl = rng.random() < 0.2
        if self.crawl:
            self.delay, self.life, self.leave = 2.0, rng.uniform(60, 240), "close"
        self.frames: list[int] = []
        self.error: str | None = None

    def run(self) -> None:
        try:
            s = socket.socket()
            if self.crawl:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            s.settimeout(10)
            s.connect(("127.0.0.1", self.port))
        except OSError as exc:
            self.error = f"connect: {exc}"
            return
        s.settimeout(1.0)
        try:
            s.sendall(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            buf, end = b"", time.monotonic() + self.life
            while time.monotonic() < end and not self.stop.is_set():
                if self.leave == "vanish" and time.monotonic() > end - self.life / 2:
                    time.sleep(0.2)   # connected, never reads again: the server must not wait for it
                    continue
                try:
                    chunk = s.recv(512 if self.crawl else 4096)
                except socket.timeout:
                    continue
                if not chunk:
                    break
                buf += chunk
                while b"\n\n" in buf:
                    event, buf = buf.split(b"\n\n", 1)
                    for line in event.split(b"\n"):
                        if line.startswith(b"data: "):
                            self.frames.append(json.loads(line[6:])["frame"])
                if self.delay:
                    time.sleep(self.delay)
        except OSError as exc:
            self.error = str(exc)
        finally:
            if self.leave == "reset":
                s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
            s.close()

    def summary(self) -> dict:
        gaps = sum(b - a - 1 for a, b in zip(self.frames, self.frames[1:]) if b > a + 1)
        return {"delivered": len(self.frames), "dropped": gaps, "delay_s": self.delay, "leave": self.leave,
                "life_s": round(self.life), "crawl": self.crawl}


def malformed(port: int, kind: str) -> bytes:
    head = b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n"
    body = (b"X-Long: " + b"a" * 100_000 + b"\r\n") if kind == "long line" else \
        b"".join(b"X-%d: v\r\n" % i for i in range(300))
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        try:
            s.sendall(head + body + b"\r\n")
        except OSError:
            pass   # the server may answer and close before it has read everything
        try:
            return s.recv(64)
        except OSError:
            return b""


class Broker:
    """Debian's mosquitto on a free loopback port (no persistence) and a subscriber that counts
    the keypoints records it is sent — ``run --mqtt``'s delivery over the soak."""

    def __init__(self, out: Path) -> None:
        import paho.mqtt.client as paho

        self.port = free_port()
        conf = out / "mosquitto.conf"
        conf.write_text(f"listener {self.port} 127.0.0.1\npersistence false\nallow_anonymous true\n"
                        + ("user root\n" if os.geteuid() == 0 else ""))
        mosquitto = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
        self.proc = subprocess.Popen([mosquitto, "-c", str(conf)], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, preexec_fn=_default_sigint)
        wait_for(lambda: _connects(self.port), 10, "mosquitto")
        self.records = 0
        self.client = paho.Client(paho.CallbackAPIVersion.VERSION2)
        self.client.on_connect = lambda c, *a: c.subscribe("soak/#", qos=0)
        self.client.on_message = self._count
        self.client.connect("127.0.0.1", self.port)
        self.client.loop_start()

    def _count(self, client, userdata, message) -> None:
        if message.topic.endswith("/keypoints"):
            self.records += 1

    def stop(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()
        self.proc.kill()
        self.proc.wait()


def _connects(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
        return True
    except OSError:
        return False


def mcap_messages(path: Path) -> int | str:
    """The messages of an MCAP file, from its summary (the file closed cleanly), or what is wrong."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary().statistics.message_count
    except Exception as exc:   # a benchmark reports what it found
        return f"unreadable: {exc}"


def soak_serve(video: Path, out: Path, minutes: float, max_clients: int, seed: int, outputs: bool = True) -> dict:
    port = free_port()
    err_path = out / "serve.stderr"
    cmd = [PYTHON, "-m", "shadowpose.cli", "run", "--source", str(video), "--loop", "--serve", f"127.0.0.1:{port}"]
    broker = None
    if outputs:   # the other live outputs at the same time (issue 41): a broker's subscriber, two recordings
        broker = Broker(out)
        for name in ("soak.mcap", "soak_records.mcap"):
            (out / name).unlink(missing_ok=True)
        cmd += ["--mqtt", f"mqtt://127.0.0.1:{broker.port}/soak", "--mcap", str(out / "soak.mcap"),
                "--mcap-json", str(out / "soak_records.mcap")]
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_default_sigint)
    rng = random.Random(seed)
    clients: list[Client] = []
    samples, bad_answers, t0 = {}, [], time.monotonic()
    try:
        wait_for(lambda: "live skeletons at" in err_path.read_text(), 120, "the server")
        stop = threading.Event()
        total = minutes * 60
        checkpoints = {"start": min(30.0, total * 0.2), "middle": total / 2, "end": total - 5}
        next_malformed = 20.0
        while True:
            now = time.monotonic() - t0
            due = [k for k, at in checkpoints.items() if k not in samples and now >= at]
            if due:   # let every client go, then read the process at rest
                stop.set()
                for c in clients:
                    c.join(15)
                stop = threading.Event()
                time.sleep(3)
                samples[due[0]] = {"t_s": round(now), **proc_stats(proc.pid),
                                   "sse_records": sum(c.summary()["delivered"] for c in clients),
                                   **({"mqtt_records": broker.records} if broker else {})}
                print(f"soak serve: {due[0]} {samples[due[0]]}", file=sys.stderr)
                if due[0] == "end":
                    break
                continue
            if now >= next_malformed:
                kind = "long line" if len(bad_answers) % 2 == 0 else "300 headers"
                bad_answers.append((kind, malformed(port, kind)[:12].decode("latin-1")))
                next_malformed += 20.0
            alive = [c for c in clients if c.is_alive()]
            target = rng.randint(1, max_clients)
            for _ in range(max(0, min(target, max_clients) - len(alive))):
                c = Client(port, rng, stop)
                c.start()
                clients.append(c)
            if proc.poll() is not None:
                raise SystemExit(f"soak: the server exited with {proc.returncode}")
            time.sleep(1.0)
    finally:
        code = _interrupt(proc)
        if broker is not None:
            time.sleep(1.0)   # the last records reach the subscriber
            broker.stop()
    stderr = err_path.read_text()
    recordings = ({"mqtt_records_received": broker.records, "mcap_messages": mcap_messages(out / "soak.mcap"),
                   "mcap_json_records": mcap_messages(out / "soak_records.mcap")} if broker else {})
    per_client = [c.summary() for c in clients]
    delivered = [c["delivered"] for c in per_client]
    dropped = [c["dropped"] for c in per_client]
    growth = {k: round(samples["end"][k] / samples["start"][k] - 1, 3) for k in ("rss_mb", "fds", "threads")}
    return {
        "command": " ".join(cmd), "minutes": minutes, "exit_status": code,
        "clients": len(per_client), "max_clients_at_once": max_clients,
        "client_errors": sum(c.error is not None for c in clients),
        "delivered": {"total": sum(delivered), "median": statistics.median(delivered), "max": max(delivered)},
        "dropped": {"total": sum(dropped), "median": statistics.median(dropped), "max": max(dropped),
                    "clients_with_drops": sum(d > 0 for d in dropped),
                    "crawling_clients": sum(c["crawl"] for c in per_client),
                    "crawling_clients_with_drops": sum(c["crawl"] and c["dropped"] > 0 for c in per_client)},
        "per_client": per_client, "process": samples, "growth": growth, **recordings,
        "malformed_requests": len(bad_answers), "malformed_answered_400": sum("400" in a for _, a in bad_answers),
        "stderr_warning_lines": sum("warning: live server" in line for line in stderr.splitlines()),
        "tracebacks": stderr.count("Traceback"),
        "summary_line": next((line for line in stderr.splitlines() if line.startswith("shadowpose run:")
                              and "frames in" in line), None),
    }


# ------------------------------------------------------------------------------ url

class MjpegServer:
    """An MJPEG (multipart/x-mixed-replace) stream of a video's frames at ``fps``, looping;
    ``stop()`` closes the listening socket and every connection, ``start()`` listens again."""

    def __init__(self, video: Path, port: int, fps: float = 15.0) -> None:
        cap = cv2.VideoCapture(str(video))
        self.jpegs = []
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            self.jpegs.append(cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes())
        self.port, self.fps, self.served, self.server = port, fps, 0, None
        self.up = threading.Event()

    def start(self) -> None:
        owner = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                i = 0
                try:
                    while owner.up.is_set():
                        jpg = owner.jpegs[i % len(owner.jpegs)]
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                         % len(jpg) + jpg + b"\r\n")
                        owner.served += 1
                        i += 1
                        time.sleep(1 / owner.fps)
                except OSError:
                    pass

        class Server(socketserver.ThreadingMixIn, http.server.HTTPServer):
            daemon_threads = True
            allow_reuse_address = True

        self.up.set()
        self.server = Server(("127.0.0.1", self.port), Handler)
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def stop(self) -> None:
        self.up.clear()   # the handlers leave their loops and close their connections
        self.server.shutdown()
        self.server.server_close()


def soak_url(video: Path, out: Path, seconds: float, outage_s: float = 10.0) -> dict:
    port = free_port()
    server = MjpegServer(video, port)
    server.start()
    url = f"http://127.0.0.1:{port}/stream.mjpg"
    cmd = [PYTHON, "-m", "shadowpose.cli", "run", "--source", url, "--jsonl", "-"]
    err_path = out / "url.stderr"
    arrivals: list[float] = []
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, preexec_fn=_default_sigint)
    reader = threading.Thread(target=lambda: [arrivals.append(time.monotonic()) for _ in proc.stdout], daemon=True)
    reader.start()
    wait_for(lambda: len(arrivals) > 0, 120, "the first record from the URL")
    t0 = time.monotonic()
    time.sleep(seconds / 3)
    down = time.monotonic()
    server.stop()
    time.sleep(outage_s)
    server.start()
    back = time.monotonic()
    time.sleep(seconds - seconds / 3)
    code = _interrupt(proc)
    server.stop()
    reader.join(5)
    stderr = err_path.read_text()
    after = [t for t in arrivals if t > back]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:]) if a >= t0 and not (a <= back and b >= down)]
    return {
        "command": " ".join(cmd), "seconds": seconds, "outage_s": outage_s, "exit_status": code,
        "frames_served": server.served, "records": len(arrivals),
        "records_during_outage": sum(down + 1.0 < t < back for t in arrivals),
        "recovery_s": round(after[0] - back, 2) if after else None,
        "longest_gap_outside_outage_s": round(max(gaps), 2) if gaps else None,
        "summary_line": next((line for line in stderr.splitlines() if "frames in" in line), None),
        "tracebacks": stderr.count("Traceback"),
    }


# ------------------------------------------------------------------------------ ros

SUBSCRIBER = """
import sys, time, rospy
from visualization_msgs.msg import MarkerArray
rospy.init_node(sys.argv[1], anonymous=True, disable_signals=True)
rospy.Subscriber('/shadowpose/markers', MarkerArray, lambda m: print(time.time(), flush=True))
while True:
    time.sleep(0.5)
"""


def soak_ros(video: Path, out: Path, seconds: float, outage_s: float = 5.0) -> dict:
    if shutil.which("roscore") is None or not Path(ROS_PYTHON).exists():
        return {"skipped": "ROS 1 is not installed (roscore; .ci/run installs it with apt)"}
    port = free_port()
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_HOME": str(out / "ros_home")}
    py_env = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}

    def roscore():
        p = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        wait_for(lambda: subprocess.run(["rosnode", "list"], env=env, capture_output=True).returncode == 0, 60,
                 "roscore")
        return p

    def subscriber(name):
        return subprocess.Popen([ROS_PYTHON, "-c", SUBSCRIBER, name], env=py_env, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)

    def lines(p, into):
        threading.Thread(target=lambda: [into.append(float(line)) for line in p.stdout], daemon=True).start()

    core = roscore()
    err_path = out / "ros.stderr"
    cmd = [PYTHON, "-m", "shadowpose.cli", "ros", "--source", str(video), "--loop"]
    with open(err_path, "w") as err:
        node = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_default_sigint)
    first, second = [], []
    sub_a = subscriber("soak_a")
    lines(sub_a, first)
    try:
        wait_for(lambda: len(first) > 0, 120, "the node's first message")
        time.sleep(seconds / 2)
        os.killpg(core.pid, signal.SIGINT)
        core.wait(30)
        down = time.time()
        time.sleep(outage_s)
        core = roscore()
        back = time.time()
        sub_b = subscriber("soak_b")
        lines(sub_b, second)
        time.sleep(seconds / 2)
    finally:
        code = _interrupt(node)
        for p in (sub_a, locals().get("sub_b")):
            if p is not None:
                p.kill()
        os.killpg(core.pid, signal.SIGINT)
        core.wait(30)
    stderr = err_path.read_text()
    return {
        "command": " ".join(cmd), "seconds": seconds, "outage_s": outage_s, "exit_status": code,
        "messages_first_subscriber": len(first),
        "messages_first_subscriber_during_outage": sum(down < t < back for t in first),
        "messages_second_subscriber": len(second),
        "second_subscriber_first_message_s": round(second[0] - back, 2) if second else None,
        "node_lines": [line for line in stderr.splitlines() if line.startswith("shadowpose ros:")],
        "tracebacks": stderr.count("Traceback"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default="../shared/data/videos/indoor_1person.avi")
    ap.add_argument("--out", default="bench_out/soak")
    ap.add_argument("--minutes", type=float, default=10.0, help="the serve soak's duration (default 10)")
    ap.add_argument("--clients", type=int, default=50, help="clients connected at most at once (default 50)")
    ap.add_argument("--url-seconds", type=float, default=90.0, help="the URL source's run (default 90)")
    ap.add_argument("--ros-seconds", type=float, default=40.0, help="the ROS node's run (default 40)")
    ap.add_argument("--parts", nargs="+", choices=("serve", "url", "ros"), default=["serve", "url", "ros"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-outputs", action="store_true",
                    help="the serve soak without --mqtt (a mosquitto of its own) and --mcap / --mcap-json")
    args = ap.parse_args()
    if not 0.5 <= args.minutes <= 60 or not 1 <= args.clients <= 200:
        ap.error("--minutes within [0.5, 60] and --clients within [1, 200]: a soak is bounded")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    video = film_video_640(Path(args.video), out)
    results = {"video": str(video), "cpu_count": os.cpu_count()}
    if "serve" in args.parts:
        results["serve"] = soak_serve(video, out, args.minutes, args.clients, args.seed, not args.no_outputs)
    if "url" in args.parts:
        results["url"] = soak_url(video, out, args.url_seconds)
    if "ros" in args.parts:
        results["ros"] = soak_ros(video, out, args.ros_seconds)
    (out / "soak.json").write_text(json.dumps(results, indent=1))
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "per_client"} if isinstance(v, dict) else v
                      for k, v in results.items()}, indent=1))
    ok = all(r.get("tracebacks", 0) == 0 and r.get("exit_status", 130) == 130
             for r in results.values() if isinstance(r, dict))
    if "serve" in results:
        ok &= all(g <= 0.10 for g in results["serve"]["growth"].values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
