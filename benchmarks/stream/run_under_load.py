"""`shadowpose run` as a user runs it, on an idle machine and beside other processes.

Usage (nothing else of yours running: the neighbours are the only load wanted):
    .venv/bin/python benchmarks/stream/run_under_load.py [--video ../shared/data/videos/indoor_walk_1person.mp4]
        [--frames 216] [--repeats 3] [--loads idle cpu1 run] [--out bench_out/run_under_load]

Makes a 640x480 covered-camera video (2 layers, seed 0, the first --frames frames of --video), then
times whole `shadowpose run` processes over it, the configurations side by side in every round
(the machine's speed drifts by ±30 % between minutes):

- `defaults`: `run --source VIDEO` (openpose-film-fast on ONNX Runtime, no enhancer);
- `paper`: `run --backend openpose --enhancer default` (the paper's pipeline: enhancer, then
  the original network on cv2.dnn);
- `defaults --realtime`: the video played at its frame rate as a camera would deliver it, for
  the capture-to-result latency (p50 / p95) and the share of frames dropped;
- `--quality balanced`, `--quality accurate`: the other named points of the accuracy/speed
  frontier (benchmarks/stream/quality_frontier.py).

Loads: `idle`; `cpuN`: N CPU-bound neighbour processes (`while True: pass`); `run`: a second
`shadowpose run` with the defaults, restarted in a loop, as the neighbour. For each it prints
the median over --repeats of: the wall time from spawning the process to its exit, frames per
second end to end (frames / that wall time, start-up included), the steady frames/s and the
time to the first record that the run's summary line reports, the pose stage's ms per frame, and
(realtime) the latency and drop rate; and the cores the run kept busy against those the rest of
the machine did meanwhile (CPU seconds per second: the neighbours show there, and so would a
measurement disturbed by somebody else's job). Loopback only, bounded in time.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from stream_speed import film_video_640   # a sibling script: the same covered video

SHADOWPOSE = [sys.executable, "-m", "shadowpose.cli"]
CONFIGS = {
    "defaults": [],
    "paper": ["--backend", "openpose", "--enhancer", "default"],
    "defaults --realtime": ["--realtime"],
    "--quality balanced": ["--quality", "balanced"],
    "--quality accurate": ["--quality", "accurate"],
    "--quality balanced --realtime": ["--quality", "balanced", "--realtime"],
    "--quality balanced --realtime --pose-workers 2": ["--quality", "balanced", "--realtime", "--pose-workers", "2"],
    "defaults --realtime --pose-workers 2": ["--realtime", "--pose-workers", "2"],
    # one frame at a time whatever happens (a live source's rule before the second frame joined when behind)
    "defaults --realtime --pose-workers 1": ["--realtime", "--pose-workers", "1"],
    "--quality balanced --realtime --pose-workers 1": ["--quality", "balanced", "--realtime", "--pose-workers", "1"],
    # larger boxes for the 2-stage network, and the 6-stage network's first 4 stages (issue 40's candidates)
    **{f"fast {box}{live}": ["--backend", "openpose-film-fast", "--net-resolution", box, "--box", "oriented",
                             "--zoom", "1", *(["--realtime"] if live else [])]
       for box in ("352x272", "384x288") for live in ("", " --realtime")},
    "film-4 320x240": ["--backend", "openpose-film-4", "--net-resolution", "320x240", "--box", "oriented", "--zoom", "1"],
    "film-4 320x240 --realtime": ["--backend", "openpose-film-4", "--net-resolution", "320x240", "--box", "oriented",
                                  "--zoom", "1", "--realtime"],
    # the whole frame at a box, then each frame cropped to where its people were, at 256x192 (shadowpose.stream.zoom)
    **{f"{name} {whole} zoom{live}": ["--backend", backend, "--net-resolution", whole, "--box", "oriented",
                                      "--zoom", "1.75", "--zoom-resolution", "256x192", *(["--realtime"] if live else [])]
       for name, backend, whole in (("fast", "openpose-film-fast", "352x272"), ("film-4", "openpose-film-4", "320x240"),
                                    ("film-4", "openpose-film-4", "352x272"), ("film", "openpose-film", "352x272"))
       for live in ("", " --realtime")},
    **{f"fast 352x272 zoom every {n}{live}": ["--backend", "openpose-film-fast", "--net-resolution", "352x272",
                                              "--zoom", "1.75", "--zoom-resolution", "256x192", "--zoom-whole-every",
                                              str(n), *(["--realtime"] if live else [])]
       for n in (10, 20, 30) for live in ("", " --realtime")},
}
SUMMARY = re.compile(r"(?P<frames>\d+) frames in (?P<wall>[\d.]+) s \((?P<fps>[\d.]+) frames/s[^)]*\); dropped (?P<dropped>\d+) "
                     r"\((?P<drop_pct>[\d.]+) %\).*?(latency p50 (?P<p50>[\d.]+) ms, p95 (?P<p95>[\d.]+) ms)?"
                     r"(; first record after (?P<first>[\d.]+) s)?; per frame: .*?pose (?P<pose>[\d.]+) ms")


def busy_cpu_s() -> float:
    """CPU seconds the whole machine has spent busy since boot (all cores), from /proc/stat."""
    with open("/proc/stat", encoding="ascii") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    idle = fields[3] + fields[4]   # idle + iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def start_load(load: str, film: Path, out: Path) -> list[subprocess.Popen]:
    if load == "idle":
        return []
    if load.startswith("cpu"):
        return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
                for _ in range(int(load[3:] or 1))]
    if load == "run":   # a second pipeline, restarted whenever it ends
        loop = f"while true; do {' '.join(SHADOWPOSE)} run --source {film} --jsonl /dev/null 2>/dev/null; done"
        return [subprocess.Popen(["bash", "-c", loop], start_new_session=True, cwd=out)]
    raise SystemExit(f"unknown load {load!r}: idle, cpuN or run")


def stop_load(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


def one_run(film: Path, extra: list[str], folder: Path) -> dict:
    """One whole `shadowpose run` process: its wall time, its CPU time, the machine's CPU time
    meanwhile, and what its summary line says."""
    err_path = folder / "run.err"
    busy0, t0 = busy_cpu_s(), time.perf_counter()
    with open(err_path, "w", encoding="utf-8") as err:
        proc = subprocess.Popen([*SHADOWPOSE, "run", "--source", str(film), "--jsonl", str(folder / "run.jsonl"), *extra],
                                stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    busy = busy_cpu_s() - busy0
    text = err_path.read_text(encoding="utf-8")
    if status != 0:
        raise SystemExit(f"run failed ({status}): {text[-500:]}")
    m = SUMMARY.search(text)
    if not m:
        raise SystemExit(f"no summary line in: {text[-500:]}")
    out = {k: float(v) for k, v in m.groupdict().items() if v is not None}
    own = usage.ru_utime + usage.ru_stime
    out.update(process_wall_s=wall, e2e_fps=out["frames"] / wall, own_cpu=own / wall,
               other_cpu=max(0.0, busy - own) / wall)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", default="../shared/data/videos/indoor_walk_1person.mp4")
    ap.add_argument("--frames", type=int, default=216, help="frames of the video used (default 216)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds: every configuration once per round (default 3)")
    ap.add_argument("--loads", nargs="+", default=["idle", "cpu1", "run"], help="idle, cpuN, run (default: all three)")
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--out", default="bench_out/run_under_load")
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    film = film_video_640(Path(args.video), out, args.frames)
    subprocess.run([*SHADOWPOSE, "run", "--source", str(film), "--max-frames", "1", "--jsonl", str(out / "warm.jsonl")],
                   check=True, capture_output=True)   # the ONNX export is cached once, as on a user's machine
    print(f"input: {film} ({args.frames} frames, 640x480, 2 layers); {args.repeats} rounds; os.cpu_count() = "
          f"{os.cpu_count()}\n")
    print("| load | configuration | process wall s | frames/s end to end | steady frames/s | first record s | "
          "pose ms/frame | latency p50 / p95 ms | dropped | CPU/s: the run / the rest |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for load in args.loads:
        rows: dict[str, list[dict]] = {c: [] for c in args.configs}
        procs = start_load(load, film, out)
        try:
            time.sleep(1.0)   # the neighbours running before the clock starts
            for _ in range(args.repeats):
                for name in args.configs:
                    rows[name].append(one_run(film, CONFIGS[name], out))
        finally:
            stop_load(procs)
        for name, runs in rows.items():
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            latency = f"{med['p50']:.0f} / {med['p95']:.0f}" if "p50" in med else "–"
            print(f"| {load} | {name} | {med['process_wall_s']:.2f} | {med['e2e_fps']:.1f} | {med['fps']:.1f} | "
                  f"{med.get('first', float('nan')):.2f} | {med['pose']:.1f} | {latency} | {med['drop_pct']:.1f} % | "
                  f"{med['own_cpu']:.2f} / {med['other_cpu']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
