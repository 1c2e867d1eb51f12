"""`shadowpose run --mqtt` against a real broker: Debian's mosquitto, started by each test on a
free loopback port with its own configuration (`.ci/run` installs it; the tests skip with the
reason where it or paho-mqtt is absent)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from shadowpose.cli import main
from shadowpose.errors import InputError
from shadowpose.stream.mqtt import SIGNAL_FLAGS, MqttPublisher, parse_mqtt_url, read_password

import procs

try:
    import paho.mqtt.client as paho
except ImportError:   # the URL tests need no client
    paho = None

MOSQUITTO = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.path.exists("/usr/sbin/mosquitto") else None)
needs_broker = pytest.mark.skipif(MOSQUITTO is None or paho is None,
                                  reason="needs Debian's mosquitto (apt install mosquitto) and paho-mqtt")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Broker:
    """A mosquitto of the test's own: loopback only, no persistence, optional login and TLS."""

    def __init__(self, folder: Path, users: dict[str, str] | None = None, tls: tuple[Path, Path] | None = None) -> None:
        self.folder, self.port = folder, free_port()
        lines = [f"listener {self.port} 127.0.0.1", "persistence false", "log_dest stderr",
                 "user root" if os.geteuid() == 0 else ""]   # as root it would switch to the 'mosquitto' user
        if users:
            passwords = folder / "passwords"
            passwords.touch(mode=0o600)
            for user, password in users.items():
                procs.run(["mosquitto_passwd", "-b", passwords, user, password], check=True, capture_output=True,
                          timeout=30)
            lines += ["allow_anonymous false", f"password_file {passwords}"]
        else:
            lines.append("allow_anonymous true")
        if tls:
            lines += [f"certfile {tls[0]}", f"keyfile {tls[1]}"]
        self.config = folder / "mosquitto.conf"
        self.config.write_text("\n".join(lines) + "\n")
        self.proc: subprocess.Popen | None = None

    def start(self) -> "Broker":
        with open(self.folder / "mosquitto.log", "ab") as log:
            self.proc = procs.start([MOSQUITTO, "-c", self.config], stdout=subprocess.DEVNULL, stderr=log)
        deadline = time.time() + 10
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return self
            except OSError:
                time.sleep(0.05)
        self.kill()
        raise RuntimeError(f"mosquitto did not start: {(self.folder / 'mosquitto.log').read_text()}")

    def kill(self) -> None:
        """Gone at once, no goodbye (a broker that crashed); again is nothing."""
        if self.proc is not None:
            procs.stop(self.proc, signal.SIGKILL, grace_s=0)

    def url(self, prefix: str = "building", user: str | None = None, scheme: str = "mqtt") -> str:
        return f"{scheme}://{user + '@' if user else ''}127.0.0.1:{self.port}/{prefix}"


@pytest.fixture
def broker(tmp_path):
    b = Broker(tmp_path).start()
    yield b
    b.kill()


class Subscriber:
    """A paho client that collects (topic, payload, retained) of what it is sent; it
    resubscribes after a reconnect (the broker may be restarted)."""

    def __init__(self, port: int, topic: str, user: str | None = None, password: str | None = None) -> None:
        self.messages: list[tuple[str, bytes, bool]] = []
        self.lock = threading.Lock()
        self.client = paho.Client(paho.CallbackAPIVersion.VERSION2)
        if user:
            self.client.username_pw_set(user, password)
        self.client.reconnect_delay_set(0.1, 0.5)
        self.subscribed = threading.Event()
        self.client.on_connect = lambda c, u, f, rc, p=None: c.subscribe(topic, qos=1)
        self.client.on_subscribe = lambda *a: self.subscribed.set()
        self.client.on_message = self._on_message
        self.client.connect("127.0.0.1", port)
        self.client.loop_start()
        assert self.subscribed.wait(10), "the subscriber could not subscribe"

    def _on_message(self, client, userdata, msg) -> None:
        with self.lock:
            self.messages.append((msg.topic, msg.payload, bool(msg.retain)))

    def on(self, suffix: str) -> list[tuple[str, bytes, bool]]:
        with self.lock:
            return [m for m in self.messages if m[0].endswith(suffix)]

    def wait_for(self, predicate, timeout: float = 30.0) -> bool:
        deadline = time.time() + timeout
        while time.time() < deadline:
            if predicate():
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def retained(port: int, topic: str, **login) -> dict | None:
    """The retained message on ``topic`` as a fresh subscriber gets it (None if none)."""
    sub = Subscriber(port, topic, **login)
    sub.wait_for(lambda: sub.messages, timeout=1.0)
    sub.close()
    return json.loads(sub.messages[-1][1]) if sub.messages else None


def validator():
    import jsonschema

    from shadowpose.stream.pipeline import SCHEMA_PATH

    return jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text()))


def frame_folder(folder: Path, n: int) -> Path:
    """``n`` copies (hard links) of one film frame of the astronaut: a source that takes
    seconds to process, set up instantly."""
    import cv2

    from shadowpose.demo import demo_image
    from shadowpose.film import simulate

    folder.mkdir()
    cv2.imwrite(str(folder / "f0000.png"), simulate(demo_image(), layers=2, rng=0)[..., ::-1])
    for i in range(1, n):
        os.link(folder / "f0000.png", folder / f"f{i:04d}.png")
    return folder


def run_process(*args: str, **kwargs):
    """``with run_process(...) as proc:`` — `shadowpose run` (tests/procs.py: stopped at the exit)."""
    return procs.started([sys.executable, "-m", "shadowpose.cli", "run", *args], stderr=subprocess.PIPE, text=True,
                         **kwargs)


# -- URLs and options (no broker) -------------------------------------------------------------

def test_urls_parse_and_bad_ones_are_refused():
    t = parse_mqtt_url("mqtt://broker:1884/a/b")
    assert (t.tls, t.host, t.port, t.user, t.prefix) == (False, "broker", 1884, None, "a/b")
    assert parse_mqtt_url("mqtts://u@h").port == 8883 and parse_mqtt_url("mqtt://h/").prefix == "shadowpose"
    for url, message in [("http://h/x", "give mqtt://"), ("mqtt://u:secret@h/x", "no password in the URL"),
                         ("mqtt://h:99999/x", "port"), ("mqtt:///x", "no broker host"),
                         ("mqtt://h/a/+/b", "may not contain"), ("mqtt://h/x?y=1", "no '?'")]:
        with pytest.raises(InputError, match=re.escape(message)):
            parse_mqtt_url(url)


def test_password_from_a_file_or_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADOWPOSE_MQTT_PASSWORD", "from-env")
    assert read_password() == "from-env"
    (tmp_path / "pw").write_text("from-file\n")
    assert read_password(tmp_path / "pw") == "from-file"
    with pytest.raises(InputError, match="cannot read"):
        read_password(tmp_path / "missing")


@pytest.mark.parametrize("argv, message", [
    (["--mqtt", "mqtt://u:pw@127.0.0.1/x"], "no password in the URL"),
    (["--mqtt", "tcp://127.0.0.1/x"], "give mqtt://"),
    (["--mqtt-qos", "1"], "--mqtt-qos needs --mqtt"),
    (["--mqtt", "mqtt://127.0.0.1/x", "--camera", "front door"], "--camera 'front door'"),
    (["--mqtt", "mqtt://127.0.0.1/x", "--mqtt-password-file", "pw"], "needs a user"),
    (["--mqtt", "mqtt://no-such-host.invalid/x"], "unknown host"),
])
def test_a_bad_mqtt_option_is_one_line_before_any_work(argv, message, film_video, tmp_path, capsys):
    out = tmp_path / "k.jsonl"
    t0 = time.perf_counter()
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("shadowpose: error:") and message in err[0], err
    assert not out.exists() and time.perf_counter() - t0 < 10   # no network was loaded, nothing written


def test_a_broker_that_is_down_never_stalls_the_pipeline():
    if paho is None:
        pytest.skip("paho-mqtt is not installed")
    pub = MqttPublisher(f"mqtt://127.0.0.1:{free_port()}/x", "cam", queue_size=10, reconnect_delay_s=(0.1, 0.2))
    t0 = time.perf_counter()
    pub.start()                                   # nobody listens: a warning, and it goes on at once
    assert time.perf_counter() - t0 < 1.0
    t0 = time.perf_counter()
    for i in range(2000):
        pub.write(None, {"frame": i, "people": []})
    assert time.perf_counter() - t0 < 1.0, "write() waited for the network"
    pub.close(timeout=0.3)
    assert (pub.sent, pub.dropped, pub.lost) == (0, 2000, 0)
    assert "0 records sent, 2000 dropped" in pub.summary()


# -- against mosquitto --------------------------------------------------------------------------

@needs_broker
def test_signals_are_retained_on_off_topics_with_home_assistant_binary_sensors(broker):
    """Waving and a fall turn their retained topics ON and back OFF; each flag has a binary
    sensor's discovery config, available with the camera's state; all OFF once the run ends."""
    sub = Subscriber(broker.port, "home/#")
    pub = MqttPublisher(broker.url("home"), "hall", discovery_prefix="homeassistant").start()
    person = {"id": 1, "gestures": [], "engagement": "disengaged", "fallen": False, "long_lie": False}
    frames = [person, {**person, "gestures": ["waving"]}, {**person, "gestures": ["waving"]},
              {**person, "fallen": True}, person]
    for i, p in enumerate(frames):
        pub.write(None, {"frame": i, "people": [p]})
        # each change goes out before the next frame (a flag that flickers within one send is not lost)
        assert sub.wait_for(lambda: pub._flags_dirty == set() and not pub._queue, timeout=5)
    assert sub.wait_for(lambda: len(sub.on("/signals/fall")) >= 3, timeout=10)
    waving = [m[1].decode() for m in sub.on("home/hall/signals/waving")]
    fall = [m[1].decode() for m in sub.on("home/hall/signals/fall")]
    assert waving == ["OFF", "ON", "OFF"] and fall == ["OFF", "ON", "OFF"]
    configs = {t: c for t, c in pub.signal_discovery()}
    assert set(configs) == {f"homeassistant/binary_sensor/shadowpose_hall/{n}/config" for n in SIGNAL_FLAGS}
    fall_config = retained(broker.port, "homeassistant/binary_sensor/shadowpose_hall/fall/config")
    assert fall_config["state_topic"] == "home/hall/signals/fall" and fall_config["device_class"] == "safety"
    assert fall_config["availability"][0]["topic"] == "home/hall/state"
    pub.write(None, {"frame": 5, "people": [{**person, "gestures": ["waving"]}]})
    assert sub.wait_for(lambda: len(sub.on("/signals/waving")) >= 4, timeout=10)
    pub.close()
    probe = Subscriber(broker.port, "home/hall/signals/#")
    assert probe.wait_for(lambda: len(probe.messages) >= len(SIGNAL_FLAGS), timeout=5)
    assert {m[1] for m in probe.messages} == {b"OFF"} and all(m[2] for m in probe.messages)   # retained
    probe.close()
    sub.close()


@needs_broker
def test_every_record_in_order_schema_valid_with_retained_state_and_discovery(broker, film_video, tmp_path, capsys):
    sub = Subscriber(broker.port, "building/#")
    ha = Subscriber(broker.port, "homeassistant/#")
    out = tmp_path / "k.jsonl"
    assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--mqtt", broker.url(),
                 "--camera", "kitchen", "--mqtt-qos", "1", "--mqtt-discovery"]) == 0
    err = capsys.readouterr().err
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert sub.wait_for(lambda: len(sub.on("/keypoints")) >= len(lines), timeout=10)
    records = [json.loads(payload) for _, payload, _ in sub.on("building/kitchen/keypoints")]
    assert records == lines and [r["frame"] for r in records] == list(range(12))   # every record, in order
    v = validator()
    for r in records:
        v.validate(r)
    assert "12 records sent, 0 dropped, 0 lost in transit" in err
    # the retained state: a newcomer learns at once that the camera has gone offline, and what it saw last
    state = retained(broker.port, "building/kitchen/state")
    assert state["state"] == "offline" and state["camera"] == "kitchen" and state["frame"] == 11
    assert state["people"] == len(lines[-1]["people"])
    online = [json.loads(p) for _, p, _ in sub.on("/state")]
    assert online[0]["state"] == "online" and online[-1]["state"] == "offline"
    assert ha.wait_for(lambda: ha.messages, timeout=5)
    topic, payload, _ = ha.messages[0]
    config = json.loads(payload)
    assert topic == "homeassistant/sensor/shadowpose_kitchen/people/config"
    assert config["state_topic"] == "building/kitchen/state" and config["unique_id"] == "shadowpose_kitchen_people"
    assert config["value_template"] == "{{ value_json.people }}"
    assert config["availability"][0]["topic"] == "building/kitchen/state"
    assert retained(broker.port, topic) == config        # Home Assistant finds it whenever it starts
    sub.close()
    ha.close()


@needs_broker
def test_the_last_will_says_offline_when_the_process_is_killed(broker, tmp_path):
    sub = Subscriber(broker.port, "building/lab/state")
    with run_process("--source", str(frame_folder(tmp_path / "frames", 400)), "--mqtt", broker.url(),
                     "--camera", "lab") as proc:
        assert sub.wait_for(lambda: any(json.loads(p)["state"] == "online" and json.loads(p)["frame"] is not None
                                        for _, p, _ in sub.messages), timeout=60), proc.stderr
        proc.send_signal(signal.SIGKILL)    # no goodbye: the broker publishes the client's last will
        proc.wait(10)
        assert sub.wait_for(lambda: json.loads(sub.messages[-1][1])["state"] == "offline", timeout=10)
    assert retained(broker.port, "building/lab/state")["state"] == "offline"
    sub.close()


@needs_broker
def test_the_broker_restarted_mid_run_the_run_finishes_and_counts_the_drops(broker, tmp_path):
    frames = 200
    sub = Subscriber(broker.port, "building/hall/keypoints")
    with run_process("--source", str(frame_folder(tmp_path / "frames", frames)), "--mqtt", broker.url(),
                     "--camera", "hall", "--mqtt-queue", "4") as proc:
        assert sub.wait_for(lambda: len(sub.messages) >= 5, timeout=60), "no record before the restart"
        broker.kill()
        killed_at = json.loads(sub.messages[-1][1])["frame"]
        time.sleep(1.5)
        assert proc.poll() is None, "the run should outlast the broker's absence"
        broker.start()
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = err.strip().splitlines()[-1]
    m = re.search(r"(\d+) frames in .*--mqtt \S+: (\d+) records sent, (\d+) dropped, (\d+) lost in transit, "
                  r"reconnects (\d+)", summary)
    assert m, summary
    n, sent, dropped, lost, reconnects = map(int, m.groups())
    assert n == frames and sent + dropped + lost == frames
    assert dropped > 0 and reconnects >= 1
    assert sub.wait_for(lambda: json.loads(sub.messages[-1][1])["frame"] == frames - 1, timeout=10)
    after = [json.loads(p)["frame"] for _, p, _ in sub.messages if json.loads(p)["frame"] > killed_at]
    assert after and after == sorted(after)            # records again after the restart, still in order
    assert retained(broker.port, "building/hall/state")["state"] == "offline"   # republished after the restart
    sub.close()


@needs_broker
def test_a_refused_login_is_one_line_and_a_right_one_publishes(tmp_path, film_video, monkeypatch, capsys):
    broker = Broker(tmp_path, users={"cam": "right-password"}).start()
    try:
        monkeypatch.setenv("SHADOWPOSE_MQTT_PASSWORD", "wrong-password")
        out = tmp_path / "k.jsonl"
        t0 = time.perf_counter()
        assert main(["run", "--source", str(film_video), "--jsonl", str(out), "--mqtt", broker.url(user="cam")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "the broker refused the connection" in err[0], err
        assert not out.exists() and time.perf_counter() - t0 < 10
        monkeypatch.delenv("SHADOWPOSE_MQTT_PASSWORD")
        (tmp_path / "pw").write_text("right-password\n")
        sub = Subscriber(broker.port, "building/#", user="cam", password="right-password")
        assert main(["run", "--source", str(film_video), "--max-frames", "3", "--mqtt", broker.url(user="cam"),
                     "--mqtt-password-file", str(tmp_path / "pw")]) == 0
        assert sub.wait_for(lambda: len(sub.on("building/covered/keypoints")) == 3, timeout=10)
        sub.close()
        # without --camera the camera is named after the source, in the topics and in the state
        assert retained(broker.port, "building/covered/state", user="cam", password="right-password")["camera"] \
            == "covered"
    finally:
        broker.kill()


@needs_broker
@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command for a test certificate")
def test_tls_a_certificate_not_trusted_is_one_line_and_a_trusted_one_works(tmp_path, film_video, capsys):
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    procs.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-keyout", key,
               "-out", cert, "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"],
              check=True, capture_output=True, timeout=60)
    broker = Broker(tmp_path, tls=(cert, key)).start()
    try:
        url = broker.url(scheme="mqtts")
        assert main(["run", "--source", str(film_video), "--mqtt", url]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "TLS failed" in err[0] and "CERTIFICATE_VERIFY_FAILED" in err[0], err
        assert main(["run", "--source", str(film_video), "--max-frames", "2", "--mqtt", url,
                     "--mqtt-ca", str(cert)]) == 0
        assert "2 records sent" in capsys.readouterr().err
    finally:
        broker.kill()


@needs_broker
def test_the_people_per_room_example_of_stream_md_counts_two_cameras(broker, film_video, second_film_video, tmp_path):
    from conftest import REPO

    text = (REPO / "docs" / "STREAM.md").read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "people_per_room" in b)
    script = tmp_path / "people_per_room.py"
    script.write_text(code)
    with procs.started([sys.executable, script, "127.0.0.1", broker.port, "--prefix", "building", "--seconds", "20"],
                       stop_signal=signal.SIGKILL, grace_s=0, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                       text=True) as consumer:
        time.sleep(1.0)   # subscribed
        sub = Subscriber(broker.port, "building/+/keypoints")
        # one run for both cameras: each camera's records and retained state under its own name
        assert main(["run", "--source", f"kitchen={film_video}", "--source", f"hall={second_film_video}",
                     "--mqtt", broker.url()]) == 0
        assert sub.wait_for(lambda: len(sub.messages) >= 24, timeout=10)
        for room in ("kitchen", "hall"):
            mine = [json.loads(p) for _, p, _ in sub.on(f"building/{room}/keypoints")]
            assert [r["frame"] for r in mine] == list(range(12)) and {r["camera"] for r in mine} == {room}
        sub.close()
        lines: list[str] = []
        deadline = time.time() + 20
        while time.time() < deadline and not any("kitchen: offline" in x and "hall: offline" in x for x in lines):
            line = consumer.stdout.readline()
            if not line:
                break
            lines.append(line)
    assert any(re.search(r"^[12] people in view: .*kitchen: 1", x) for x in lines), lines
    assert any("hall: 1" in x for x in lines), lines
    assert any("kitchen: offline" in x and "hall: offline" in x for x in lines), lines


@needs_broker
def test_a_camera_that_ends_goes_offline_while_the_others_go_on(broker, film_video, tmp_path):
    sub = Subscriber(broker.port, "building/#")
    folder = frame_folder(tmp_path / "hall", 60)
    assert main(["run", "--source", f"kitchen={film_video}", "--source", f"hall={folder}", "--mqtt", broker.url()]) == 0
    assert sub.wait_for(lambda: any(json.loads(p)["state"] == "offline" for _, p, _ in sub.on("hall/state")))
    topics = [(t, json.loads(p)) for t, p, _ in sub.messages if t.endswith(("/state", "/keypoints"))]
    kitchen_off = next(k for k, (t, m) in enumerate(topics) if t == "building/kitchen/state" and m["state"] == "offline")
    last_hall = max(k for k, (t, _) in enumerate(topics) if t == "building/hall/keypoints")
    assert kitchen_off < last_hall                      # offline at its end, not at the run's
    assert topics[kitchen_off][1]["frame"] == 11 and "error" not in topics[kitchen_off][1]
    sub.close()


@needs_broker
def test_a_camera_that_cannot_open_says_so_in_its_retained_state(broker, film_video):
    assert main(["run", "--source", f"kitchen={film_video}", "--source", "porch=http://127.0.0.1:9/x.mjpg",
                 "--retries", "0", "--mqtt", broker.url()]) == 0
    porch, kitchen = retained(broker.port, "building/porch/state"), retained(broker.port, "building/kitchen/state")
    assert porch["state"] == "offline" and porch["error"].startswith("cannot open: http://127.0.0.1:9/x.mjpg")
    assert kitchen["state"] == "offline" and kitchen["frame"] == 11 and "error" not in kitchen


@needs_broker
def test_no_output_ever_shows_the_password(tmp_path, film_video):
    """Issue 41: a password given in the URL was refused — and echoed on standard error. Every
    way a password reaches `run` (the URL, the environment, a file; right, wrong, on a broker that
    speaks no TLS; with --debug's tracebacks) is run here, and every output is searched for it:
    standard output and error, the files written, and every message the broker was sent."""
    secret, wrong, in_url = "s3cret-Pass-41", "wr0ng-Pass-41", "in-Url-Pass-41"
    odd = "sl/ash#Odd?Pass-41"   # a password whose "/", "#" and "?" make the URL's parts other than they seem
    broker = Broker(tmp_path, users={"cam": secret}).start()
    password_file = tmp_path / "pw"
    password_file.write_text(secret + "\n")
    outputs = tmp_path / "out"
    outputs.mkdir()
    sub = Subscriber(broker.port, "#", user="cam", password=secret)
    url = broker.url(user="cam")
    cases = [  # (arguments, environment's password, exit status)
        (["--mqtt", url.replace("cam@", f"cam:{in_url}@")], None, 2),
        (["--debug", "--mqtt", url.replace("cam@", f"cam:{in_url}@")], None, 1),   # --debug: the traceback
        (["--mqtt", url.replace("cam@", f"cam:{odd}@")], None, 2),
        (["--mqtt", url], wrong, 2),
        (["--debug", "--mqtt", url], wrong, 1),
        (["--mqtt", url.replace("mqtt://", "mqtts://"), "--mqtt-password-file", password_file], None, 2),
        (["--mqtt", broker.url(), "--mqtt-password-file", password_file], None, 2),
        (["--mqtt", url, "--mqtt-password-file", password_file, "--max-frames", "3", "--jsonl",
          outputs / "k.jsonl", "--mcap", outputs / "r.mcap", "--mcap-json", outputs / "j.mcap"], None, 0),
        (["--mqtt", url, "--max-frames", "2", "--mqtt-discovery", "homeassistant"], secret, 0),
    ]
    try:
        seen = []
        for args, env_password, status in cases:
            env = {k: v for k, v in os.environ.items() if k != "SHADOWPOSE_MQTT_PASSWORD"}
            if env_password:
                env["SHADOWPOSE_MQTT_PASSWORD"] = env_password
            debug = args[0] == "--debug"
            cmd = [sys.executable, "-m", "shadowpose.cli", *(["--debug"] if debug else []), "run", "--source",
                   film_video, *args[debug:]]
            done = procs.run(cmd, capture_output=True, text=True, env=env, timeout=120)
            assert done.returncode == status, (args, done.stderr[-2000:])
            seen.append(done.stdout + done.stderr)
        assert sub.wait_for(lambda: any(t.endswith("/keypoints") for t, _, _ in sub.messages), timeout=10)
        sub.close()
        seen += [payload.decode(errors="replace") + topic for topic, payload, _ in sub.messages]
        seen += [recorded_text(p) for p in outputs.iterdir()]
        assert len(list(outputs.iterdir())) == 3
        for text in seen:
            for password in (secret, wrong, in_url, odd, "ash#Odd"):
                assert password not in text, f"the password {password!r} was shown: {text[-1500:]}"
        assert "cam:***@" in seen[0]   # the refused URL is named, masked
    finally:
        broker.kill()


def recorded_text(path: Path) -> str:
    """A file's text as a reader gets it: an MCAP recording's messages decompressed (its chunks are
    zstd: the raw bytes would hide a password), any other file as written."""
    if path.suffix != ".mcap":
        return path.read_bytes().decode(errors="replace")
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        parts = [channel.topic for channel in reader.get_summary().channels.values()]
        parts += [message.data.decode(errors="replace") for _, _, message in reader.iter_messages()]
    assert len(parts) > 3, path
    return "\n".join(parts)
