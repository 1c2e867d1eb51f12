"""`run` stopped by Ctrl-C or SIGTERM at random moments exits 130 / 143, every time, with no
abort (issue 41: once in 7 stops `run --serve` printed `terminate called without an active
exception` and exited 134 — a C++ thread still running when the interpreter exited).

Each stop starts a fresh `run --loop` on a covered clip, waits for its first line on standard
error (the command has started: from there it owns the signals), then a seeded random 0–4 s
more — the networks loading, the first frames, the stream — and sends SIGINT or SIGTERM.
Before that first line the interpreter is still importing, and the operating system's default
action for the signal applies, as for any program.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time

import procs
from test_mqtt import MOSQUITTO, Broker, free_port, paho

STOPS = 30
EXPECTED = {signal.SIGINT: 130, signal.SIGTERM: 143}


def stop_at_random(args: list, rng: random.Random, sig: int) -> tuple[int, str, float]:
    """Start ``run`` with ``args``, send ``sig`` at a random moment; its exit status, standard error, the moment."""
    with procs.started([sys.executable, "-m", "shadowpose.cli", "run", *map(str, args)], stop_signal=signal.SIGKILL,
                       stderr=subprocess.PIPE, text=True) as proc:
        first = first_line(proc, timeout_s=120)   # the command's first line: it has started
        if first is None:
            return None, "no first line within 120 s", 0.0
        delay = rng.uniform(0.0, 4.0)
        time.sleep(delay)
        proc.send_signal(sig)
        try:
            status = proc.wait(30)
        except subprocess.TimeoutExpired:
            status = None   # a hang: the exit of `started` kills it
        return status, first + proc.stderr.read() if status is not None else first, delay


def first_line(proc, timeout_s: float) -> str | None:
    """The child's first line on standard error, or None when none came within ``timeout_s`` (a
    read without a deadline would hang the suite on a child that never starts)."""
    import threading

    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(proc.stderr.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    return got[0] if got else None


def test_run_stops_cleanly_at_random_moments(film_video, tmp_path):
    rng = random.Random(41)
    broker = Broker(tmp_path).start() if MOSQUITTO and paho else None
    try:
        failures = []
        for k in range(STOPS):
            sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
            args = ["--source", film_video, "--loop"]
            if k % 4 < 2 or broker is None:
                args += ["--serve", str(free_port())]
            else:
                args += ["--mqtt", broker.url(f"stress{k}"), "--mcap", tmp_path / f"run{k}.mcap"]
            status, err, delay = stop_at_random(args, rng, sig)
            if status != EXPECTED[sig] or "terminate called" in err or "Traceback" in err:
                failures.append(f"stop {k} ({signal.Signals(sig).name} after {delay:.2f} s, {args[3]}): "
                                f"exit {status}\n{err[-1500:]}")
        assert not failures, "\n\n".join(failures)
    finally:
        if broker is not None:
            broker.kill()
