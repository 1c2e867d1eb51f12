"""`run --loop --serve` stopped by SIGINT / SIGTERM at random moments: exit statuses, hangs and their stacks.

Usage (nothing else running; a covered clip such as `make demo`'s):
    .venv/bin/python benchmarks/stream/early_stops.py demo_output/covered_clip.mp4 \
        [--stops 40] [--after 0 0.4] [--seed 23]

Each stop starts `shadowpose run --source CLIP --loop --serve PORT` (every other pair with
`--mcap` too), reads the command's first line on standard error (the server is up; the pose
network is loading), waits a random time within ``--after`` seconds, and sends SIGINT or
SIGTERM (alternately). The run must exit 130 / 143 within 20 s, with no traceback and no
`terminate called`; a run that does not is sent SIGUSR1 (faulthandler prints every thread's
stack) and killed. Prints each failure with its standard error and, last, `failed N of M`;
exits 1 if any failed. tests/test_stop_stress.py is the suite's shorter version (0–4 s).
"""

from __future__ import annotations

import argparse
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import procs  # noqa: E402  (the tests' child processes: own session, killed in a finally)

#: the command, with every thread's stack printed on SIGUSR1
RUN = ("import faulthandler, signal, sys; faulthandler.register(signal.SIGUSR1, all_threads=True); "
       "from shadowpose.cli import main; sys.argv[0] = 'shadowpose'; sys.exit(main())")
EXPECTED = {signal.SIGINT: 130, signal.SIGTERM: 143}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("clip", help="a covered video")
    ap.add_argument("--stops", type=int, default=40)
    ap.add_argument("--after", type=float, nargs=2, default=(0.0, 0.4), metavar=("LOW", "HIGH"),
                    help="seconds after the first line, drawn uniformly (default 0 0.4)")
    ap.add_argument("--seed", type=int, default=23)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.stops):
            sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
            extra = ["--serve", str(free_port())] + ([] if k % 4 < 2 else ["--mcap", str(Path(tmp) / f"r{k}.mcap")])
            with procs.started([sys.executable, "-c", RUN, "run", "--source", args.clip, "--loop", *extra],
                               stop_signal=signal.SIGKILL, grace_s=0, stderr=subprocess.PIPE, text=True) as proc:
                first = proc.stderr.readline()
                delay = rng.uniform(*args.after)
                time.sleep(delay)
                proc.send_signal(sig)
                try:
                    status: int | str = proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.send_signal(signal.SIGUSR1)
                    time.sleep(1)
                    proc.kill()
                    status = "a hang (killed after 20 s)"
                err = first + proc.stderr.read()
            if status != EXPECTED[sig] or "Traceback" in err or "terminate called" in err:
                failed += 1
                print(f"--- stop {k}: {signal.Signals(sig).name} {delay:.2f} s after the first line, "
                      f"{' '.join(extra[::2])}: exit {status}\n{err[-6000:]}", flush=True)
    print(f"failed {failed} of {args.stops}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
