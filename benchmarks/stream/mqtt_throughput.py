"""Records per second through an MQTT broker on this machine, with 1, 4 and 16 publishers.

Usage (nothing else running; loopback only, bounded in time and count):
    flock /tmp/shadowpose-cpu.lock .venv/bin/python benchmarks/stream/mqtt_throughput.py \\
        [--publishers 1 4 16] [--seconds 5] [--max-records 200000] [--qos 0 1]

Starts Debian's mosquitto on a free 127.0.0.1 port (its own configuration, no persistence)
and one subscriber (paho-mqtt, in this process) on ``bench/+/keypoints``. For each number of
publishers it starts that many processes, each a :class:`shadowpose.stream.mqtt.MqttPublisher`
(the code `run --mqtt` uses) for its own camera, offering a one-person record (18 keypoints,
the size of a real one) as fast as it can for ``--seconds`` seconds (at most
``--max-records``); then it waits for the queues to drain. Prints a Markdown table: records
offered, sent (on the wire, or acknowledged with QoS 1), dropped by the publishers' bounded
queues, received by the subscriber, and records/s received (from its first to its last
record) — the rate the whole chain
(publishers, broker, subscriber, all on this machine's cores) carries, and what it means in
30-frames/s cameras; and the broker's own CPU time per record received.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def record(frame: int) -> dict:
    kp = [[312.41 + k, 101.93 + 7 * k, 0.8123] for k in range(18)]
    return {"v": 3, "camera": "camera", "frame": frame, "time": round(frame / 30, 4), "width": 640, "height": 480,
            "people": [{"id": 1, "score": 0.8311, "keypoints": kp}], "events": [],
            "latency_ms": {"decode": 0.52, "enhance": 0.01, "pose": 31.2, "track": 0.61, "total": 48.3}, "dropped": 0}


def publish(port: int, camera: str, qos: int, seconds: float, max_records: int, start_at: float, out) -> None:
    from shadowpose.stream.mqtt import MqttPublisher

    pub = MqttPublisher(f"mqtt://127.0.0.1:{port}/bench", camera, qos=qos).start()
    while time.time() < start_at:   # all publishers begin together
        time.sleep(0.001)
    end, n = time.perf_counter() + seconds, 0
    while n < max_records and time.perf_counter() < end:
        pub.write(None, record(n))
        n += 1
        time.sleep(0)               # let the sender thread have the interpreter
    pub.close(timeout=10)
    out.put((n, pub.sent, pub.dropped, pub.lost))


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (its /proc entry)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_broker(folder: Path, extra: str = "max_queued_messages 100000\n") -> tuple[subprocess.Popen, int]:
    """A mosquitto of its own on a free loopback port (``extra``: more lines of its config); (process, port)."""
    mosquitto = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = folder / "mosquitto.conf"
    config.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n{extra}"
                      + ("user root\n" if os.geteuid() == 0 else ""))
    proc = subprocess.Popen([mosquitto, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return proc, port
        except OSError:
            time.sleep(0.05)
    raise SystemExit("mosquitto did not start")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--publishers", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--seconds", type=float, default=5.0, help="how long each publisher offers records")
    ap.add_argument("--max-records", type=int, default=200_000, help="at most this many records per publisher")
    ap.add_argument("--qos", type=int, nargs="+", choices=(0, 1), default=[0, 1])
    args = ap.parse_args()
    if not (shutil.which("mosquitto") or os.path.exists("/usr/sbin/mosquitto")):
        raise SystemExit("needs Debian's mosquitto (apt install mosquitto)")
    import paho.mqtt.client as mqtt

    print(f"{os.cpu_count()} cores; a record is {len(json.dumps(record(0), separators=(',', ':')))} bytes; "
          f"{args.seconds:g} s per run\n")
    print("| QoS | publishers | offered | sent | dropped (queues full) | received | received records/s | "
          "30-frames/s cameras | broker CPU per record |")
    print("|---|---|---|---|---|---|---|---|---|")
    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory() as tmp:
        broker, port = start_broker(Path(tmp))
        received = [0, 0.0, 0.0]   # count, first and last arrival (perf_counter)
        lock = threading.Lock()

        def on_message(client, userdata, message):
            now = time.perf_counter()
            with lock:
                if received[0] == 0:
                    received[1] = now
                received[0] += 1
                received[2] = now

        sub = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2)
        sub.on_message = on_message
        sub.on_connect = lambda c, u, f, rc, p=None: c.subscribe("bench/+/keypoints", qos=1)
        sub.connect("127.0.0.1", port)
        sub.loop_start()
        try:
            time.sleep(0.5)
            for qos in args.qos:
                for n in args.publishers:
                    with lock:
                        received[:] = [0, 0.0, 0.0]
                    out = ctx.Queue()
                    start_at = time.time() + 2.0 + 0.1 * n        # time for every process to connect
                    procs = [ctx.Process(target=publish, args=(port, f"cam{i}", qos, args.seconds, args.max_records,
                                                               start_at, out)) for i in range(n)]
                    broker_cpu = cpu_s(broker.pid)
                    for p in procs:
                        p.start()
                    counts = [out.get(timeout=120) for _ in procs]
                    for p in procs:
                        p.join(30)
                    seen, still = -1, 0
                    while still < 10:                             # until the subscriber has had all (1 s quiet)
                        time.sleep(0.1)
                        with lock:
                            still, seen = (still + 1, seen) if received[0] == seen else (0, received[0])
                    broker_ms = 1e3 * (cpu_s(broker.pid) - broker_cpu)
                    offered, sent, dropped, lost = (sum(c[k] for c in counts) for k in range(4))
                    with lock:
                        got, first, last = received
                    rate = got / (last - first) if last > first else 0.0   # over the time records arrived
                    print(f"| {qos} | {n} | {offered} | {sent} | {dropped} | {got} | {rate:,.0f} | {rate / 30:,.0f} | "
                          f"{1e3 * broker_ms / max(got, 1):.0f} µs |", flush=True)
        finally:
            sub.disconnect()
            sub.loop_stop()
            broker.kill()
            broker.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
