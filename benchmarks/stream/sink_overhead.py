"""What `run --mqtt` and `run --mcap` cost the pipeline, and how big a recording grows.

Usage (nothing else running: the pipeline, the outputs' threads and the broker share the cores):
    flock /tmp/shadowpose-cpu.lock .venv/bin/python benchmarks/stream/sink_overhead.py \\
        [--video ../shared/data/videos/indoor_walk_1person.mp4] [--out bench_out/stream_sinks] [--passes 3]

Makes a 640x480 covered-camera video (2 layers, seed 0) from the clear video once and starts
a mosquitto broker of its own on a free loopback port (Debian's package; nobody subscribes, so
it discards the records). Then, for each set of outputs — `--mqtt` (QoS 0), `--mcap`,
`--mcap --mcap-json`, and all of them with `--jsonl` — it runs the pipeline (`run`'s
defaults) over the video, writing the outputs in every other block of 20 frames, exactly as
`cmd_run` writes them: frames/s with and without them side by side in the same run, so that
the machine's drifting speed (here ±20 % between runs) hits both alike.

Then each set of outputs alone is fed the run's records (5 times over) and its CPU time is
measured (this process's, so the outputs' own threads count, and the broker's): the cost
without the noise of a whole pipeline. Last, recordings of the run's one-person frames alone (and of its
empty frames) give the MCAP sizes per frame with one person in view (and with nobody),
extrapolated to an hour at 30 frames/s.
Prints Markdown.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mqtt_throughput  # noqa: E402  (its broker)
from stream_speed import film_video_640  # noqa: E402  (the same 640x480 covered video)

from shadowpose.stream.mcap_writer import JsonRecorder, McapRecorder  # noqa: E402
from shadowpose.stream.mqtt import MqttPublisher  # noqa: E402
from shadowpose.stream.pipeline import Pipeline  # noqa: E402
from shadowpose.stream.sinks import DeferSignals, JsonlSink, StreamClock  # noqa: E402

CONFIGS = {
    "--mqtt": ("mqtt",),
    "--mcap": ("mcap",),
    "--mcap --mcap-json": ("mcap", "mcap_json"),
    "--mqtt --mcap --mcap-json --jsonl": ("mqtt", "mcap", "mcap_json", "jsonl"),
}
WARM_UP = 5
#: frames per block (sinks on, sinks off, …) and the first frames of a block not counted
BLOCK, SETTLE = 20, 4


def start_broker(folder: Path) -> tuple[subprocess.Popen, int]:
    return mqtt_throughput.start_broker(folder, extra="")


def open_sinks(kinds: tuple[str, ...], port: int, folder: Path, camera: str = "walk") -> list:
    clock = StreamClock()
    sinks = []
    if "mqtt" in kinds:
        sinks.append(MqttPublisher(f"mqtt://127.0.0.1:{port}/bench", camera).start())
    if "mcap" in kinds:
        sinks.append(McapRecorder(folder / f"{camera}.mcap", clock=clock))
    if "mcap_json" in kinds:
        sinks.append(JsonRecorder(folder / f"{camera}.json.mcap", clock=clock))
    if "jsonl" in kinds:
        sinks.append(JsonlSink(folder / f"{camera}.jsonl"))
    return sinks


def alternating(film: Path, kinds: tuple[str, ...], port: int, folder: Path, block: int = BLOCK) -> dict:
    """One pass over the video, the sinks written in every other block of ``block`` frames:
    frames/s with them and without them, side by side in the same run (a drift of the
    machine's speed hits both alike). The first frames of each block are not counted (the
    queues between the stages hold frames of the block before)."""
    pipe = Pipeline()
    sinks = open_sinks(kinds, port, folder)
    guard = DeferSignals().install()
    time_in = {True: 0.0, False: 0.0}
    frames_in = {True: 0, False: 0}
    records = []
    last = None
    try:
        for i, r in enumerate(pipe.stream(str(film))):
            on = (i // block) % 2 == 1
            record = r.to_json()
            with guard:   # as cmd_run does
                if on:
                    for sink in sinks:
                        sink.write(r, record)
            now = time.perf_counter()
            if last is not None and i >= WARM_UP and i % block >= SETTLE:
                time_in[on] += now - last
                frames_in[on] += 1
            last = now
            records.append(record)
    finally:
        guard.uninstall()
        for sink in sinks:
            sink.close()
    fps = {on: frames_in[on] / time_in[on] for on in (True, False)}
    return {"with": fps[True], "without": fps[False], "records": records,
            "summaries": [x for x in (s.summary() for s in sinks) if x]}


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (its /proc entry): the broker's share."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def replay(records: list[dict], kinds: tuple[str, ...], port: int, broker_pid: int, folder: Path,
           repeats: int = 5) -> tuple[float, float]:
    """CPU ms per frame of the sinks alone, fed the run's records ``repeats`` times (this
    process's CPU time, so the sinks' own threads count), and the broker's CPU ms per frame."""
    sinks = []
    if "mqtt" in kinds:
        sinks.append(MqttPublisher(f"mqtt://127.0.0.1:{port}/bench", "replay", queue_size=10**6).start())
    clock = StreamClock()
    if "mcap" in kinds:
        sinks.append(McapRecorder(folder / "replay.mcap", clock=clock))
    if "mcap_json" in kinds:
        sinks.append(JsonRecorder(folder / "replay.json.mcap", clock=clock))
    if "jsonl" in kinds:
        sinks.append(JsonlSink(folder / "replay.jsonl"))
    n = repeats * len(records)
    t0, b0 = time.process_time(), cpu_s(broker_pid)
    for k in range(repeats):
        for record in records:
            record = {**record, "time": record["time"] + k * 1000.0}
            for sink in sinks:
                sink.write(None, record)
    for sink in sinks:
        sink.close()   # the queue drained, the files finished: all of their work is counted
    return 1e3 * (time.process_time() - t0) / n, 1e3 * (cpu_s(broker_pid) - b0) / n


def recording_sizes(records: list[dict], folder: Path) -> dict[tuple[int, str], tuple[int, int, int]]:
    """(people in the frame, recording) → (frames, chunk bytes, file bytes) of a recording of
    just the run's frames with that many people (0 and 1), by each recorder."""
    out = {}
    for people in (0, 1):
        frames = [r for r in records if len(r["people"]) == people]
        for kind, recorder_class in (("--mcap", McapRecorder), ("--mcap-json", JsonRecorder)):
            path = folder / f"size_{people}.mcap"
            recorder = recorder_class(path)
            for record in frames:
                recorder.write(None, record)
            recorder.close()
            if frames:
                out[people, kind] = (len(frames), chunk_bytes(path), path.stat().st_size)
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
    ap.add_argument("--passes", type=int, default=3, help="passes over the video per configuration")
    args = ap.parse_args()
    if not Path(args.video).is_file():
        raise SystemExit(f"{args.video}: no such video (the shared data)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    film = film_video_640(Path(args.video), out)
    print(f"input: {film} (640x480, 2 layers), {os.cpu_count()} cores, {args.passes} passes per configuration, "
          f"blocks of {BLOCK} frames\n")
    with tempfile.TemporaryDirectory() as tmp:
        broker, port = start_broker(Path(tmp))
        try:
            results: dict[str, list[dict]] = {name: [] for name in CONFIGS if CONFIGS[name]}
            for pass_ in range(args.passes):
                for name in results:
                    r = alternating(film, CONFIGS[name], port, Path(tmp))
                    results[name].append(r)
                    print(f"pass {pass_ + 1} {name}: {r['with']:.2f} frames/s with, {r['without']:.2f} without; "
                          + "; ".join(r["summaries"]), file=sys.stderr)
            records = results["--mqtt"][-1]["records"]
            standalone = {name: replay(records, kinds, port, broker.pid, Path(tmp)) for name, kinds in CONFIGS.items()
                          if kinds}
            sizes = recording_sizes(records, Path(tmp))
        finally:
            broker.kill()
            broker.wait()
    without = statistics.median(r["without"] for rs in results.values() for r in rs)
    frame_ms = 1e3 / without
    print("| outputs | frames/s with them (each pass) | without them, same passes | with against without (all "
          "frames of the passes) | CPU per frame of the outputs alone (their threads; + the broker's) | that against "
          f"a frame at {without:.1f} frames/s ({frame_ms:.0f} ms) |")
    print("|---|---|---|---|---|---|")
    for name, rs in results.items():
        on = ", ".join(f"{r['with']:.1f}" for r in rs)
        off = ", ".join(f"{r['without']:.1f}" for r in rs)
        ratio = statistics.mean(r["with"] for r in rs) / statistics.mean(r["without"] for r in rs)
        cpu_ms, broker_ms = standalone[name]
        extra = f" + {broker_ms:.2f} ms" if broker_ms else ""
        print(f"| {name} | {on} | {off} | {100 * (ratio - 1):+.1f} % | {cpu_ms:.2f} ms{extra} | "
              f"{100 * (cpu_ms + broker_ms) / frame_ms:.1f} % |")
    hour = 30 * 3600
    print("\n| frames recorded | recording | frames | bytes per frame (in the chunks) | file (with definitions, index) | "
          "per hour at 30 frames/s (extrapolated) |")
    print("|---|---|---|---|---|---|")
    for (people, kind), (frames, chunk, total) in sorted(sizes.items()):
        print(f"| the run's {people}-person frames | {kind} | {frames} | {chunk / frames:.0f} B | {total / 1e3:.1f} kB | "
              f"{chunk / frames * hour / 1e6:.0f} MB |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
