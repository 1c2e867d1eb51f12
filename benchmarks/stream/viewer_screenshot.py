"""The live viewer's screenshot for docs/STREAM.md: recorded keypoints replayed through `--serve`.

    .venv/bin/shadowpose run --source ../shared/data/videos/indoor_1person.avi --max-frames 40 --jsonl kp.jsonl
    .venv/bin/python benchmarks/stream/viewer_screenshot.py kp.jsonl [--out docs/figures/viewer.png]

Replays the records (in a loop, at 15 frames/s) through `LiveServer` — the server `shadowpose
run --serve` starts — and takes headless Chromium's screenshot of the page.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import threading
import time
from pathlib import Path

from shadowpose.stream.server import LiveServer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", type=Path, help="a JSON-lines file written by `shadowpose run --jsonl`")
    ap.add_argument("--out", type=Path, default=Path("docs/figures/viewer.png"))
    args = ap.parse_args()
    records = [json.loads(line) for line in args.records.read_text().splitlines() if line.strip()]
    server = LiveServer().start()
    done = threading.Event()

    def replay():
        while not done.is_set():
            for rec in records:
                server.publish(rec)
                time.sleep(1 / 15)

    threading.Thread(target=replay, daemon=True).start()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1000,600", "--timeout=8000", f"--screenshot={args.out.resolve()}", server.url],
                   capture_output=True, timeout=300)
    done.set()
    server.stop()
    print(args.out)


if __name__ == "__main__":
    main()
