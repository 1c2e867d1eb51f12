"""``shadowpose run --mqtt mqtt://[USER@]HOST[:PORT]/PREFIX``: the records on an MQTT broker.

Topics of a camera named ``CAMERA`` (``--camera``, by default the source's name):

- ``PREFIX/CAMERA/keypoints`` — every frame's record, the same JSON as ``--jsonl``
  (``schema.json``), QoS 0 (``--mqtt-qos 1``: at least once), not retained;
- ``PREFIX/CAMERA/state`` — retained, QoS 1: ``{"state": "online", "people": 2, "fps": 24.9,
  "frame": 311, "camera": "kitchen", "updated": 1760000000.1}``, published when the number
  of people changes and at least every :data:`STATE_PERIOD_S` seconds; ``"offline"`` when the
  run ends, and the same by the broker (the client's last will) when the process dies or its
  network goes;
- ``PREFIX/CAMERA/signals/NAME`` — retained, QoS 1, ``ON`` or ``OFF``: whether anyone in
  view is doing what :data:`SIGNAL_FLAGS` names (waving, a hand raised, engaged with the
  camera, fallen and still lying, in a long lie), published when it changes (and all of
  them at each connection; ``OFF`` when the run ends);
- with Home Assistant discovery (``--mqtt-discovery [PREFIX]``, default ``homeassistant``),
  ``homeassistant/sensor/shadowpose_CAMERA/people/config`` (retained): a "People in view"
  sensor, and ``homeassistant/binary_sensor/shadowpose_CAMERA/NAME/config`` for each signal
  ("Someone waving", "Fall detected" …): they appear in Home Assistant by themselves,
  available while the state is online.

The pipeline never waits for the network: :meth:`MqttPublisher.write` puts the record in a
bounded queue (:data:`QUEUE_SIZE`; when it is full the oldest record is dropped and
counted) and returns; paho-mqtt's network thread and a sender thread do the rest. A broker
that is down at start or goes away is retried with capped exponential backoff
(:data:`RECONNECT_DELAY_S`); what could not be sent is counted in the summary. A malformed
URL, a host name that does not resolve, a login the broker refuses and a TLS failure are
one-line errors (:class:`~shadowpose.errors.InputError`) from :meth:`MqttPublisher.start`,
before the pipeline starts. The password never appears on the command line: it comes from
the environment variable :data:`PASSWORD_ENV` or a file (``--mqtt-password-file``).
"""

from __future__ import annotations

import json
import os
import socket
import ssl
import sys
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlsplit

from ..errors import InputError
from .camera_names import camera_name, safe_camera_name  # noqa: F401  (re-exported: the names were born here)

PASSWORD_ENV = "SHADOWPOSE_MQTT_PASSWORD"
DEFAULT_PREFIX = "shadowpose"
HA_DISCOVERY_PREFIX = "homeassistant"
PORTS = {"mqtt": 1883, "mqtts": 8883}
#: records waiting while the broker is slow or away (a few seconds at camera rate); then the oldest go
QUEUE_SIZE = 256
#: records handed to the client library and not yet on the wire (QoS 0) or acknowledged (QoS 1)
MAX_IN_FLIGHT = 32
#: reconnect backoff: the first retry after 0.5 s, doubling to at most 8 s (as a network camera's)
RECONNECT_DELAY_S = (0.5, 8.0)
#: how long start() waits for the broker's answer, and close() for the queue to drain
CONNECT_TIMEOUT_S = 5.0
FLUSH_TIMEOUT_S = 3.0
#: the retained state is refreshed at least this often (s), and whenever the number of people changes
STATE_PERIOD_S = 5.0
KEEPALIVE_S = 30
INSTALL_HINT = "pip install paho-mqtt (the version in constraints.txt)"
#: the retained binary signals: topic level → (Home Assistant's name, device class, icon)
SIGNAL_FLAGS = {
    "waving": ("Someone waving", None, "mdi:hand-wave"),
    "hand_raised": ("Hand raised", None, "mdi:hand-back-right"),
    "engaged": ("Someone engaged", "occupancy", "mdi:account-eye"),
    "fall": ("Fall detected", "safety", "mdi:human-handsdown"),
    "long_lie": ("Long lie", "problem", "mdi:bed-clock"),
}


def signal_flags(record: dict) -> dict[str, bool]:
    """A record's retained signals (:data:`SIGNAL_FLAGS`): whether anyone in it waves, has a
    hand raised, is engaged, has fallen (and still lies), is in a long lie.

    >>> signal_flags({"people": [{"gestures": ["waving"], "engagement": "engaged"}]})
    {'waving': True, 'hand_raised': False, 'engaged': True, 'fall': False, 'long_lie': False}
    """
    people = record.get("people", [])
    gestures = {g for p in people for g in p.get("gestures", ())}
    return {"waving": "waving" in gestures,
            "hand_raised": bool(gestures & {"left_hand_raised", "right_hand_raised", "both_hands_raised"}),
            "engaged": any(p.get("engagement") == "engaged" for p in people),
            "fall": any(p.get("fallen") for p in people),
            "long_lie": any(p.get("long_lie") for p in people)}


@dataclass(frozen=True)
class MqttTarget:
    """A parsed ``--mqtt`` URL."""

    url: str
    tls: bool
    host: str
    port: int
    user: str | None
    prefix: str


def parse_mqtt_url(url: str) -> MqttTarget:
    """``mqtt://[USER@]HOST[:PORT]/PREFIX`` or ``mqtts://…`` (TLS) → :class:`MqttTarget`.

    The port defaults to 1883 (8883 with TLS), the prefix to ``shadowpose``. A password in the
    URL is refused: command lines are visible to every user of the machine.

    >>> t = parse_mqtt_url("mqtts://cam@broker.local/building/floor2")
    >>> t.tls, t.host, t.port, t.user, t.prefix
    (True, 'broker.local', 8883, 'cam', 'building/floor2')
    """
    where = f"--mqtt {masked_url(url)}"   # a password given in the URL is never repeated
    parts = urlsplit(url)
    if parts.scheme not in PORTS or not url.startswith(f"{parts.scheme}://"):
        raise InputError(f"{where}: give mqtt://[USER@]HOST[:PORT]/PREFIX or mqtts://… (TLS)")
    if parts.password is not None:
        raise InputError(f"{where}: no password in the URL (every user sees command lines); "
                         f"set {PASSWORD_ENV} or give --mqtt-password-file FILE")
    try:
        port = parts.port
    except ValueError:
        port = -1
    if port is not None and not 1 <= port <= 65535:   # (urlsplit reads ":0" as port 0, not as no port)
        raise InputError(f"{where}: the port must be a number 1..65535")
    if not parts.hostname:
        raise InputError(f"{where}: no broker host")
    if parts.query or parts.fragment:
        raise InputError(f"{where}: no '?' or '#' in the URL (the topic prefix is its path)")
    prefix = parts.path.strip("/") or DEFAULT_PREFIX
    if any(c in prefix for c in "+#\0") or "//" in prefix:
        raise InputError(f"{where}: the topic prefix {prefix!r} may not contain '+', '#' or empty levels")
    return MqttTarget(url, parts.scheme == "mqtts", parts.hostname, port or PORTS[parts.scheme],
                      unquote(parts.username) if parts.username else None, prefix)


def masked_url(url: str) -> str:
    """``url`` with the password of its user part, if any, replaced by ``***`` — for messages:
    a secret is never printed.

    >>> masked_url("mqtt://cam:hunter2@broker/x")
    'mqtt://cam:***@broker/x'
    """
    scheme, sep, rest = url.partition("://")
    if not sep:
        return url
    # up to the last "@" of the whole URL, not of its host part: a password may hold "/", "?" or "#"
    # (then the URL's parts are not what they seem, and its message must not show it either)
    user, at, after = rest.rpartition("@")
    if not at or ":" not in user:
        return url
    return f"{scheme}://{user.split(':', 1)[0]}:***@{after}"


def read_password(password_file: str | Path | None = None) -> str | None:
    """The broker password: the first line of ``password_file``, else ``$SHADOWPOSE_MQTT_PASSWORD``, else None."""
    if password_file is not None:
        try:
            text = Path(password_file).read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"--mqtt-password-file {password_file}: cannot read ({exc.strerror or exc})") from None
        lines = text.splitlines()
        if not lines or not lines[0]:
            raise InputError(f"--mqtt-password-file {password_file}: the first line (the password) is empty")
        return lines[0]
    return os.environ.get(PASSWORD_ENV) or None


def check_ca_file(ca_file: str | Path) -> None:
    """``--mqtt-ca``'s file holds at least one PEM (or DER) CA certificate that OpenSSL loads,
    else one line naming the option and the file."""
    where = f"--mqtt-ca {ca_file}"
    try:
        ssl.create_default_context().load_verify_locations(cafile=str(ca_file))
    except ssl.SSLError as exc:
        raise InputError(f"{where}: not a CA certificate OpenSSL can read (PEM: -----BEGIN CERTIFICATE-----; "
                         f"{exc.reason or 'no certificate found'})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None


def _import_paho():
    try:
        import paho.mqtt.client as mqtt
    except ImportError:
        raise InputError(f"--mqtt needs paho-mqtt: {INSTALL_HINT}") from None
    return mqtt


class MqttPublisher:
    """Publishes a run's records and state to an MQTT broker; a :class:`~shadowpose.stream.sinks.Sink`.

    Args:
        target: a URL or a parsed :class:`MqttTarget`.
        camera: the camera's name (a topic level).
        password: for the URL's user (see :func:`read_password`).
        qos: 0 or 1 for the records (the state is always QoS 1).
        discovery_prefix: publish Home Assistant discovery under this prefix (None: no).
        ca_file: a CA certificate (PEM) to trust for ``mqtts://`` besides the system's.
        queue_size: records kept while the broker is away; beyond that the oldest are dropped.

    ``start()`` connects (see the module docstring); ``write(result, record)`` never blocks;
    ``close()`` sends what it can within :data:`FLUSH_TIMEOUT_S`, publishes the offline state
    and disconnects. Counts: ``sent`` (on the wire, or acknowledged with QoS 1), ``dropped``
    (never sent: the queue was full, or the broker still away at the end), ``lost`` (handed to
    the connection when it broke, QoS 0), ``reconnects``.
    """

    def __init__(self, target: str | MqttTarget, camera: str, password: str | None = None, qos: int = 0,
                 discovery_prefix: str | None = None, ca_file: str | Path | None = None,
                 queue_size: int = QUEUE_SIZE, reconnect_delay_s: tuple[float, float] = RECONNECT_DELAY_S) -> None:
        self._client = None
        self.target = parse_mqtt_url(target) if isinstance(target, str) else target
        self.camera = camera
        if qos not in (0, 1):
            raise InputError(f"--mqtt-qos {qos}: 0 (at most once) or 1 (at least once)")
        if password is not None and self.target.user is None:
            raise InputError(f"--mqtt {self.target.url}: a password needs a user (mqtt://USER@HOST/…)")
        if ca_file is not None and not Path(ca_file).is_file():
            raise InputError(f"--mqtt-ca {ca_file}: no such file")
        if ca_file is not None and not self.target.tls:
            raise InputError(f"--mqtt-ca {ca_file}: only for mqtts:// (TLS) URLs")
        if ca_file is not None:
            check_ca_file(ca_file)
        if int(queue_size) < 1:
            raise InputError(f"--mqtt-queue {queue_size}: at least 1")
        self.password, self.qos, self.ca_file = password, int(qos), ca_file
        self.discovery_prefix = discovery_prefix.strip("/") if discovery_prefix else None
        self.queue_size, self.reconnect_delay_s = int(queue_size), reconnect_delay_s
        self.sent = self.dropped = self.lost = self.reconnects = 0
        self._queue: deque[str] = deque()
        self._cond = threading.Condition()
        self._handed = self._acked = 0          # records given to paho, and confirmed by on_publish
        self._record_mids: set[int] = set()
        self._connects = 0
        self._connected = False
        self._announce = False                  # (re)connected: state and discovery to (re)publish
        self._state: dict = {"state": "online", "people": 0, "fps": 0.0, "frame": None}
        self._state_due = 0.0
        self._state_dirty = False
        self._flags = dict.fromkeys(SIGNAL_FLAGS, False)
        self._flags_dirty: set[str] = set()
        self._arrivals: deque[float] = deque(maxlen=30)
        self._stopping = False
        self._sender: threading.Thread | None = None
        self._first: threading.Event = threading.Event()
        self._refused: str | None = None
        self._warned_refused = False
        self._started = False   # start() has stopped waiting for the broker's first answer
        #: why the camera stopped before the run ended (several cameras: it failed), in the offline state
        self.stopped_by: str | None = None

    @property
    def camera(self) -> str:
        return self._camera

    @camera.setter
    def camera(self, name: str) -> None:
        """The topics' camera level (may be set until :meth:`start`)."""
        if self._client is not None:
            raise RuntimeError("the camera's name is fixed once the client started")
        self._camera = camera_name(name)

    @property
    def keypoints_topic(self) -> str:
        return f"{self.target.prefix}/{self.camera}/keypoints"

    @property
    def state_topic(self) -> str:
        return f"{self.target.prefix}/{self.camera}/state"

    def signal_topic(self, name: str) -> str:
        """The retained ON/OFF topic of one of :data:`SIGNAL_FLAGS`."""
        return f"{self.target.prefix}/{self.camera}/signals/{name}"

    # -- connection -----------------------------------------------------------------------

    def _make_client(self):
        mqtt = _import_paho()
        client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"shadowpose-{self.camera}-{uuid.uuid4().hex[:8]}",
                             protocol=mqtt.MQTTv311, clean_session=True)
        if self.target.user is not None:
            client.username_pw_set(self.target.user, self.password)
        if self.target.tls:
            context = ssl.create_default_context()
            if self.ca_file is not None:
                context.load_verify_locations(cafile=str(self.ca_file))
            client.tls_set_context(context)
        client.will_set(self.state_topic, json.dumps({**self._state, "state": "offline", "camera": self.camera}),
                        qos=1, retain=True)
        client.reconnect_delay_set(*self.reconnect_delay_s)
        client.on_connect, client.on_disconnect, client.on_publish = self._on_connect, self._on_disconnect, self._on_publish
        return client

    def start(self) -> "MqttPublisher":
        """Connect (wait up to :data:`CONNECT_TIMEOUT_S` for the broker's answer) and start the
        network and sender threads. A broker that does not answer yet is retried in the
        background (a warning says so); a bad host, a refused login or a TLS failure raise
        :class:`~shadowpose.errors.InputError`."""
        client = self._client = self._make_client()
        where = f"--mqtt {self.target.url}"
        answered = True
        try:
            client.connect(self.target.host, self.target.port, KEEPALIVE_S)
        except ssl.SSLError as exc:   # before OSError: an SSLError is one
            raise InputError(f"{where}: TLS failed ({exc.reason or exc})") from None
        except (ConnectionResetError, BrokenPipeError) as exc:
            if self.target.tls:   # something listens, and dropped the TLS handshake: not a TLS port
                raise InputError(f"{where}: TLS failed: the broker at port {self.target.port} closed the connection "
                                 f"during the TLS handshake ({exc.strerror or exc}); is it a TLS port? "
                                 "(mqtt:// for a broker without TLS)") from None
            raise InputError(f"{where}: the broker closed the connection at once ({exc.strerror or exc})") from None
        except socket.gaierror:
            raise InputError(f"{where}: unknown host {self.target.host!r}") from None
        except (OSError, TimeoutError) as exc:
            print(f"shadowpose: warning: {where}: no broker answers yet ({exc.strerror or exc}); "
                  "the records wait in a bounded queue and go out once it does", file=sys.stderr)
            client.connect_async(self.target.host, self.target.port, KEEPALIVE_S)
            answered = False
        client.loop_start()
        # the broker took the connection: wait for its answer to the login (not when nobody listens)
        if answered and self._first.wait(CONNECT_TIMEOUT_S) and self._refused:
            client.loop_stop()
            client.disconnect()
            raise InputError(f"{where}: the broker refused the connection ({self._refused})")
        self._started = True
        self._sender = threading.Thread(target=self._send_loop, name="shadowpose-mqtt", daemon=True)
        self._sender.start()
        return self

    def _on_connect(self, client, userdata, flags, reason_code, properties=None) -> None:
        if reason_code.is_failure:
            if not self._started:     # at start: a refused login is the user's to fix, now
                self._refused = str(reason_code)
                self._first.set()
            elif not self._warned_refused:   # later (a password changed on the broker): say so once, retry
                self._warned_refused = True
                print(f"shadowpose: warning: --mqtt {self.target.url}: the broker refused the connection "
                      f"({reason_code}); retrying", file=sys.stderr)
            return
        with self._cond:
            if self.qos == 0:   # QoS 0 records still on the old connection were lost with it
                self.lost += self._handed - self._acked
                self._acked = self._handed
                self._record_mids.clear()
            self._connects += 1
            if self._connects > 1:
                self.reconnects += 1
            self._connected, self._announce = True, True
            self._cond.notify_all()
        self._first.set()

    def _on_disconnect(self, client, userdata, flags, reason_code, properties=None) -> None:
        with self._cond:
            self._connected = False

    def _on_publish(self, client, userdata, mid, reason_code=None, properties=None) -> None:
        with self._cond:
            if mid in self._record_mids:
                self._record_mids.discard(mid)
                self._acked += 1
                self.sent += 1
                self._cond.notify_all()

    # -- the pipeline's side --------------------------------------------------------------

    def write(self, result, record: dict) -> None:
        """Queue one record (never blocks; a full queue loses its oldest record)."""
        payload = json.dumps(record, separators=(",", ":"))
        now = time.monotonic()
        with self._cond:
            if len(self._queue) >= self.queue_size:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(payload)
            self._arrivals.append(now)
            people = len(record["people"])
            fps = (len(self._arrivals) - 1) / (self._arrivals[-1] - self._arrivals[0]) \
                if len(self._arrivals) > 1 and self._arrivals[-1] > self._arrivals[0] else 0.0
            if people != self._state["people"] or now >= self._state_due:
                self._state_dirty = True
                self._state_due = now + STATE_PERIOD_S
            self._state.update(people=people, fps=round(fps, 2), frame=record["frame"])
            for name, on in signal_flags(record).items():
                if on != self._flags[name]:
                    self._flags[name] = on
                    self._flags_dirty.add(name)
            self._cond.notify_all()

    # -- the sender thread ----------------------------------------------------------------

    def _state_payload(self, state: str = "online") -> str:
        extra = {"error": self.stopped_by} if state == "offline" and self.stopped_by else {}
        return json.dumps({**self._state, "state": state, "camera": self.camera, "updated": round(time.time(), 3),
                           **extra}, separators=(",", ":"))

    def _device(self) -> tuple[dict, dict]:
        from importlib.metadata import PackageNotFoundError, version

        try:
            release = version("shadowpose")
        except PackageNotFoundError:
            release = "unknown"
        object_id = f"shadowpose_{self.camera}"
        return ({"identifiers": [object_id], "name": f"shadowpose {self.camera}", "manufacturer": "shadowpose",
                 "model": "film-covered camera", "sw_version": release},
                {"name": "shadowpose", "sw_version": release})

    def _availability(self) -> list[dict]:
        return [{"topic": self.state_topic, "value_template": "{{ value_json.state }}",
                 "payload_available": "online", "payload_not_available": "offline"}]

    def discovery(self) -> tuple[str, dict]:
        """Home Assistant's discovery topic and config for this camera's "People in view" sensor."""
        device, origin = self._device()
        object_id = f"shadowpose_{self.camera}"
        config = {
            "name": "People in view", "unique_id": f"{object_id}_people", "icon": "mdi:account-multiple",
            "state_topic": self.state_topic, "value_template": "{{ value_json.people }}",
            "state_class": "measurement", "json_attributes_topic": self.state_topic,
            "availability": self._availability(), "device": device, "origin": origin,
        }
        return f"{self.discovery_prefix}/sensor/{object_id}/people/config", config

    def signal_discovery(self) -> list[tuple[str, dict]]:
        """Home Assistant's discovery topics and configs of the binary sensors (:data:`SIGNAL_FLAGS`)."""
        device, origin = self._device()
        object_id = f"shadowpose_{self.camera}"
        out = []
        for name, (title, device_class, icon) in SIGNAL_FLAGS.items():
            config = {"name": title, "unique_id": f"{object_id}_{name}", "icon": icon,
                      "state_topic": self.signal_topic(name), "payload_on": "ON", "payload_off": "OFF",
                      "availability": self._availability(), "device": device, "origin": origin}
            if device_class:
                config["device_class"] = device_class
            out.append((f"{self.discovery_prefix}/binary_sensor/{object_id}/{name}/config", config))
        return out

    def _send_loop(self) -> None:
        client = self._client
        while True:
            with self._cond:
                while not (self._stopping or (self._connected and (
                        self._announce or self._state_dirty or self._flags_dirty
                        or (self._queue and self._handed - self._acked < MAX_IN_FLIGHT)))):
                    self._cond.wait(0.5)
                if self._stopping:
                    return
                announce, self._announce = self._announce, False
                state = self._state_dirty or announce
                self._state_dirty = False
                flags = {n: self._flags[n] for n in (SIGNAL_FLAGS if announce else self._flags_dirty)}
                self._flags_dirty = set()
                payload = self._queue.popleft() if self._queue and self._handed - self._acked < MAX_IN_FLIGHT else None
                if payload is not None:
                    self._handed += 1
            # paho takes its own locks here (and calls back into on_publish under them): never
            # call it while holding ours
            if announce and self.discovery_prefix:
                for topic, config in [self.discovery(), *self.signal_discovery()]:
                    client.publish(topic, json.dumps(config), qos=1, retain=True)
            if state:
                client.publish(self.state_topic, self._state_payload(), qos=1, retain=True)
            for name, on in flags.items():
                client.publish(self.signal_topic(name), "ON" if on else "OFF", qos=1, retain=True)
            if payload is not None:
                info = client.publish(self.keypoints_topic, payload, qos=self.qos)
                with self._cond:
                    if info.rc == 0 and not info.is_published():
                        self._record_mids.add(info.mid)
                    elif info.rc == 0:   # already written (the network thread was quick)
                        self._acked += 1
                        self.sent += 1
                    else:                # the connection went between our check and the call
                        self._handed -= 1
                        self._requeue(payload)

    def _requeue(self, payload: str) -> None:
        if len(self._queue) >= self.queue_size:
            self.dropped += 1
        else:
            self._queue.appendleft(payload)

    # -- the end --------------------------------------------------------------------------

    def close(self, timeout: float = FLUSH_TIMEOUT_S) -> None:
        """Send what is queued (up to ``timeout`` s), publish the offline state, disconnect."""
        if self._client is None or self._stopping:
            return
        deadline = time.monotonic() + timeout
        with self._cond:
            while (self._queue or self._handed > self._acked) and time.monotonic() < deadline:
                self._cond.wait(0.05)
            self._stopping = True
            self.dropped += len(self._queue)
            self._queue.clear()
            self._cond.notify_all()
        if self._sender is not None:
            self._sender.join(5)
        if self._connected:
            for name in SIGNAL_FLAGS:   # nobody is seen doing anything once the camera is off
                self._client.publish(self.signal_topic(name), "OFF", qos=1, retain=True)
            info = self._client.publish(self.state_topic, self._state_payload("offline"), qos=1, retain=True)
            try:
                info.wait_for_publish(min(2.0, max(0.2, deadline - time.monotonic() + 1.0)))
            except (RuntimeError, ValueError):
                pass
        self._client.disconnect()
        self._client.loop_stop()
        with self._cond:
            self.lost += max(0, self._handed - self._acked)
            self._handed = self._acked

    def summary(self) -> str:
        return (f"--mqtt {self.target.url}: {self.sent} records sent, {self.dropped} dropped, {self.lost} lost "
                f"in transit, reconnects {self.reconnects}")
