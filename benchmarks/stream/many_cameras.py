"""Several covered cameras on one box: one `shadowpose run` for all of them against one per camera.

Usage (nothing else of yours running; about 6 minutes):
    .venv/bin/python benchmarks/stream/many_cameras.py [--setups 4x10 8x5] [--seconds 20] [--repeats 2]
        [--out bench_out/many_cameras]

Makes 640x480 covered-camera clips (2 layers, seed 0) from the shared videos — the walk, fitness
and NTU clips and the four lab views, centre-cropped to 4:3, at the setup's frame rate (every
3rd frame of a 30 frames/s video for 10 frames/s; an eighth camera is the walk played from its
middle) — then, for each setup ``NxF`` (N cameras at F frames/s), plays them as cameras would
deliver them (``--realtime``) and runs, side by side in every round:

- **one process**: ``run --source c1 … --source cN --realtime --jsonl DIR/{camera}.jsonl``;
- **N processes**: ``run --source ci --realtime --jsonl …`` for each camera, all started together.

For each it prints the median over ``--repeats``: the share of the cameras' frames processed
(every frame: 100 %), the p95 capture-to-result latency of the worst camera, the CPU seconds per
processed frame (user + system of the process(es), start-up included), and the peak memory
(the one process's maximum resident set; the N processes': the sum of theirs). Every process is
killed by its group in a ``finally``.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2

from run_under_load import stop_load  # a sibling script: kill by process group

from shadowpose.film.video import simulate_video

VIDEOS = ["indoor_walk_1person.mp4", "indoor_fitness_1person.mp4", "indoor_1person.avi", "lab_1person_cam1.mp4",
          "lab_1person_cam2.mp4", "lab_1person_cam3.mp4", "lab_1person_cam4.mp4"]
SHADOWPOSE = [sys.executable, "-m", "shadowpose.cli", "run"]
CAMERA = re.compile(r"camera (?P<name>[\w-]+): (?P<frames>\d+) frames, dropped (?P<dropped>\d+)"
                    r"(, p95 (?P<p95>[\d.]+) ms)?")
SINGLE = re.compile(r"(?P<frames>\d+) frames in [\d.]+ s \([\d.]+ frames/s[^)]*\); dropped (?P<dropped>\d+) .*?"
                    r"latency p50 [\d.]+ ms, p95 (?P<p95>[\d.]+) ms")


def clip(video: Path, out: Path, fps: float, seconds: float, start_s: float = 0.0) -> Path:
    """``seconds`` of ``video`` from ``start_s`` at ``fps`` (frames picked at that rate), 640x480
    centre-cropped to 4:3, through 2 layers of film (seed 0); made once. A clip shorter than
    ``seconds`` plays the video again from its start."""
    film = out / f"{video.stem}_{start_s:g}s_{fps:g}fps_{seconds:g}s_L2.mp4"
    if film.exists():
        return film
    cap = cv2.VideoCapture(str(video))
    src_fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    clear = out / f"clear_{film.name}"
    w = cv2.VideoWriter(str(clear), cv2.VideoWriter_fourcc(*"mp4v"), fps, (640, 480))
    for k in range(round(seconds * fps)):
        f = frames[(round(start_s * src_fps) + round(k * src_fps / fps)) % len(frames)]
        h0, w0 = f.shape[:2]
        if w0 * 3 >= h0 * 4:   # wider than 4:3: crop the sides
            cw, ch = h0 * 4 // 3, h0
        else:                  # a portrait frame: crop top and bottom
            cw, ch = w0, w0 * 3 // 4
        x0, y0 = (w0 - cw) // 2, (h0 - ch) // 2
        w.write(cv2.resize(f[y0:y0 + ch, x0:x0 + cw], (640, 480), interpolation=cv2.INTER_AREA))
    w.release()
    simulate_video(clear, film, layers=2, seed=0, progress=False)
    clear.unlink()
    return film


def cameras(n: int, fps: float, seconds: float, shared: Path, out: Path) -> list[Path]:
    made = [clip(shared / name, out, fps, seconds) for name in VIDEOS[:n]]
    if n > len(VIDEOS):
        made += [clip(shared / VIDEOS[0], out, fps, seconds, start_s=6.0 * k) for k in range(1, n - len(VIDEOS) + 1)]
    return made


def start(argv: list[str], err: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=open(err, "w"), start_new_session=True)


def wait_all(procs: list[subprocess.Popen]) -> list:
    """os.wait4 each process: its exit status and resource usage (CPU, peak memory)."""
    usages = []
    for p in procs:
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        usages.append(usage)
    return usages


def one_process(films: list[Path], folder: Path) -> dict:
    err = folder / "one.err"
    argv = [*SHADOWPOSE, *[a for k, f in enumerate(films) for a in ("--source", f"c{k}={f}")], "--realtime",
            "--jsonl", str(folder / "{camera}.jsonl")]
    procs = [start(argv, err)]
    try:
        (usage,) = wait_all(procs)
    finally:
        stop_load(procs)
    text = err.read_text()
    if procs[0].returncode != 0:
        raise SystemExit(f"the one process failed: {text[-800:]}")
    per = [m.groupdict() for m in CAMERA.finditer(text)]
    if len(per) != len(films):
        raise SystemExit(f"expected {len(films)} cameras in the summary: {text[-800:]}")
    frames = sum(int(c["frames"]) for c in per)
    return {"frames": frames, "dropped": sum(int(c["dropped"]) for c in per),
            "p95": max(float(c["p95"]) for c in per), "cpu": usage.ru_utime + usage.ru_stime,
            "rss_mb": usage.ru_maxrss / 1024}


def separate(films: list[Path], folder: Path) -> dict:
    procs = [start([*SHADOWPOSE, "--source", str(f), "--realtime", "--jsonl", str(folder / f"sep{k}.jsonl")],
                   folder / f"sep{k}.err") for k, f in enumerate(films)]
    try:
        usages = wait_all(procs)
    finally:
        stop_load(procs)
    rows = []
    for k, p in enumerate(procs):
        text = (folder / f"sep{k}.err").read_text()
        m = SINGLE.search(text)
        if p.returncode != 0 or not m:
            raise SystemExit(f"camera {k}'s process failed: {text[-800:]}")
        rows.append(m.groupdict())
    return {"frames": sum(int(r["frames"]) for r in rows), "dropped": sum(int(r["dropped"]) for r in rows),
            "p95": max(float(r["p95"]) for r in rows),
            "cpu": sum(u.ru_utime + u.ru_stime for u in usages), "rss_mb": sum(u.ru_maxrss for u in usages) / 1024}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--setups", nargs="+", default=["4x10", "8x5"], help="NxF: N cameras at F frames/s")
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds of each camera's clip (default 20)")
    ap.add_argument("--repeats", type=int, default=2, help="rounds, both ways side by side in each (default 2)")
    ap.add_argument("--shared", default="../shared/data/videos")
    ap.add_argument("--out", default="bench_out/many_cameras")
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    shared = Path(args.shared)
    missing = [name for name in VIDEOS if not (shared / name).is_file()]
    if missing:
        raise SystemExit(f"{shared}: {missing[0]} is absent (the shared videos)")
    print(f"os.cpu_count() = {os.cpu_count()}; {args.repeats} rounds; clips of {args.seconds:g} s, 640x480, 2 layers\n")
    print("| cameras | how | frames processed | dropped | worst camera's p95 latency ms | CPU ms per frame | "
          "peak memory MB |")
    print("|---|---|---|---|---|---|---|")
    for setup in args.setups:
        n, fps = (float(x) for x in setup.lower().split("x"))
        films = cameras(int(n), fps, args.seconds, shared, out)
        expected = len(films) * round(args.seconds * fps)
        rows: dict[str, list[dict]] = {"one process": [], f"{int(n)} processes": []}
        for _ in range(args.repeats):
            for how, fn in (("one process", one_process), (f"{int(n)} processes", separate)):
                rows[how].append(fn(films, out))
                time.sleep(1.0)
        for how, runs in rows.items():
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            print(f"| {int(n)} at {fps:g} frames/s | {how} | {med['frames']:.0f} of {expected} "
                  f"({100 * med['frames'] / expected:.1f} %) | {med['dropped']:.0f} | {med['p95']:.0f} | "
                  f"{1000 * med['cpu'] / max(1, med['frames']):.1f} | {med['rss_mb']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
