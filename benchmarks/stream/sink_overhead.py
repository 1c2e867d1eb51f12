"""What `run --mqtt` and `run --mcap` cost the pipeline, and how big a recording grows.

Usage (nothing else running: the pipeline, the sinks' threads and the broker share the cores):
    flock /tmp/shadowpose-cpu.lock .venv/bin/python benchmarks/stream/sink_overhead.py \\
        [--video ../shared/data/videos/indoor_walk_1person.mp4] [--out bench_out/stream_sinks] [--rounds 3]

Makes a 640x480 covered-camera video (2 layers, seed 0) from the clear video once, starts a
mosquitto broker of its own on a free loopback port (Debian's package), then runs the
pipeline (`run`'s defaults) over the video once per configuration and round, the
configurations interleaved so that a slow spell of the machine hits them alike:

- no output (the records are made, nothing is written): the baseline;
- `--mqtt` (QoS 0, to the local broker; nobody subscribes, so the broker discards them);
- `--mcap` (ROS 2 messages) and `--mcap` + `--mcap-json`;
- `--mqtt` + `--mcap` + `--mcap-json` + `--jsonl`.

The sinks are fed exactly as `cmd_run` feeds them. Prints a Markdown table: the median
frames/s over the rounds (first 5 frames of each run not timed), the cost against the
baseline's median, the CPU time per frame of all the process's threads (the sinks' network
and sender threads included; on a CPU-bound machine it is what frames/s pays), the mean time
the consuming thread spent in the sinks' write() per frame,
and the sizes of the recordings with their extrapolation to an hour at 30 frames/s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stream_speed import film_video_640  # noqa: E402  (the same 640x480 covered video)

from shadowpose.stream.mcap_writer import JsonRecorder, McapRecorder  # noqa: E402
from shadowpose.stream.mqtt import MqttPublisher  # noqa: E402
from shadowpose.stream.pipeline import Pipeline  # noqa: E402
from shadowpose.stream.sinks import DeferSignals, JsonlSink, StreamClock  # noqa: E402

CONFIGS = {
    "no output (baseline)": (),
    "--mqtt": ("mqtt",),
    "--mcap": ("mcap",),
    "--mcap --mcap-json": ("mcap", "mcap_json"),
    "--mqtt --mcap --mcap-json --jsonl": ("mqtt", "mcap", "mcap_json", "jsonl"),
}
WARM_UP = 5


def start_broker(folder: Path) -> tuple[subprocess.Popen, int]:
    mosquitto = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = folder / "mosquitto.conf"
    config.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n"
                      + ("user root\n" if os.geteuid() == 0 else ""))
    proc = subprocess.Popen([mosquitto, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return proc, port
        except OSError:
            time.sleep(0.05)
    raise SystemExit("mosquitto did not start")


def run_once(film: Path, kinds: tuple[str, ...], port: int, folder: Path) -> dict:
    pipe = Pipeline()
    clock = StreamClock()
    sinks = []
    if "mqtt" in kinds:
        sinks.append(MqttPublisher(f"mqtt://127.0.0.1:{port}/bench", "walk").start())
    if "mcap" in kinds:
        sinks.append(McapRecorder(folder / "run.mcap", clock=clock))
    if "mcap_json" in kinds:
        sinks.append(JsonRecorder(folder / "records.mcap", clock=clock))
    if "jsonl" in kinds:
        sinks.append(JsonlSink(folder / "k.jsonl"))
    stamps, write_s, cpu, people = [], [], [], 0
    try:
        for r in pipe.stream(str(film)):
            record = r.to_json()
            t0 = time.perf_counter()
            with DeferSignals():
                for sink in sinks:
                    sink.write(r, record)
            t1 = time.perf_counter()
            stamps.append(t1)
            cpu.append(time.process_time())   # every thread's CPU time: the sinks' own threads count too
            write_s.append(t1 - t0)
            people += bool(record["people"])
    finally:
        for sink in sinks:
            sink.close()
    fps = (len(stamps) - WARM_UP - 1) / (stamps[-1] - stamps[WARM_UP])
    out = {"fps": fps, "write_us": 1e6 * statistics.mean(write_s[WARM_UP:]), "frames": len(stamps),
           "cpu_ms": 1e3 * (cpu[-1] - cpu[WARM_UP]) / (len(cpu) - WARM_UP - 1),
           "with_person": people / len(stamps), "summaries": [s.summary() for s in sinks]}
    for name in ("run.mcap", "records.mcap"):
        if (folder / name).exists():
            out[name] = (folder / name).stat().st_size
            out[name + " chunks"] = chunk_bytes(folder / name)
    return out


def chunk_bytes(path: Path) -> int:
    """The bytes of a recording's chunks and their message indexes: what grows with the frames
    (the header, the definitions and the summary at the end are a fixed few kB)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return sum(c.chunk_length + c.message_index_length for c in summary.chunk_indexes)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default="../shared/data/videos/indoor_walk_1person.mp4")
    ap.add_argument("--out", default="bench_out/stream_sinks")
    ap.add_argument("--rounds", type=int, default=3, help="runs per configuration, interleaved (the median is kept)")
    args = ap.parse_args()
    if not Path(args.video).is_file():
        raise SystemExit(f"{args.video}: no such video (the shared data)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    film = film_video_640(Path(args.video), out)
    print(f"input: {film} (640x480, 2 layers), {os.cpu_count()} cores, {args.rounds} rounds\n")
    with tempfile.TemporaryDirectory() as tmp:
        broker, port = start_broker(Path(tmp))
        try:
            results: dict[str, list[dict]] = {name: [] for name in CONFIGS}
            for round_ in range(args.rounds):
                for name, kinds in CONFIGS.items():
                    r = run_once(film, kinds, port, Path(tmp))
                    results[name].append(r)
                    print(f"round {round_ + 1} {name}: {r['fps']:.2f} frames/s, CPU {r['cpu_ms']:.1f} ms/frame, "
                          f"sinks {r['write_us']:.0f} us/frame; "
                          + "; ".join(x for x in r["summaries"] if x), file=sys.stderr)
        finally:
            broker.kill()
            broker.wait()
    base = statistics.median(r["fps"] for r in results["no output (baseline)"])
    base_cpu = statistics.median(r["cpu_ms"] for r in results["no output (baseline)"])
    print("| outputs | frames/s (median; all rounds) | frames/s against no output | CPU per frame (all threads; "
          "median) | CPU against no output | sinks' write() per frame |")
    print("|---|---|---|---|---|---|")
    for name, rs in results.items():
        fps, cpu = statistics.median(r["fps"] for r in rs), statistics.median(r["cpu_ms"] for r in rs)
        every = ", ".join(f"{r['fps']:.1f}" for r in rs)
        first = name.startswith("no output")
        cost = "—" if first else f"{100 * (fps / base - 1):+.1f} %"
        cpu_cost = "—" if first else f"{100 * (cpu / base_cpu - 1):+.1f} %"
        print(f"| {name} | {fps:.1f} ({every}) | {cost} | {cpu:.1f} ms | {cpu_cost} | "
              f"{statistics.mean(r['write_us'] for r in rs):.0f} µs |")
    last = results["--mcap --mcap-json"][-1]
    hour = 30 * 3600
    print(f"\nrecording of {last['frames']} frames, a person in {100 * last['with_person']:.0f} % of them:")
    for name in ("run.mcap", "records.mcap"):
        per_frame = last[name + " chunks"] / last["frames"]
        print(f"- {name}: {last[name] / 1e3:.1f} kB in all, {per_frame:.0f} B per frame in its chunks → "
              f"{per_frame * hour / 1e6:.0f} MB per hour at 30 frames/s (extrapolated)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
