"""The CDR encoding of `--mcap`'s MarkerArray: mcap-ros2-support's generic encoder against
ours (`shadowpose.stream.marker_cdr`), side by side.

Usage (nothing else running):
    .venv/bin/python benchmarks/stream/marker_encoding.py [--repeats 2000] [--rounds 5]

The messages are the recorder's own (`McapRecorder._markers`: a DELETEALL, then per body its
limbs, joints and id label) for 0 to 3 people of random keypoints (seed 0), as `--mcap` writes
them each frame. Each round times both encoders on every message, alternating, and the median
of the rounds is printed (µs per message) with the bytes checked equal. Prints Markdown.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=2000, help="encodings per message and round")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    from mcap_ros2._dynamic import serialize_dynamic

    from shadowpose.stream.marker_cdr import encode_marker_array
    from shadowpose.stream.mcap_writer import McapRecorder, ros2_definition

    name = "visualization_msgs/MarkerArray"
    generic = serialize_dynamic(name, ros2_definition(name))[name]
    rng = np.random.default_rng(0)
    header = {"stamp": {"sec": 1766000000, "nanosec": 0}, "frame_id": "camera"}
    people = [(t, f"b{t}", np.c_[rng.uniform(0, 640, 18), rng.uniform(0, 480, 18),
                                 rng.uniform(0.2, 1, 18) * (rng.random(18) > 0.2)]) for t in (1, 2, 3)]
    print("| people | bytes | mcap-ros2-support (µs) | ours (µs) | speed-up |")
    print("|---|---|---|---|---|")
    for k in range(4):
        message = {"markers": McapRecorder._markers(people[:k], 640, 480, header)}
        assert encode_marker_array(message) == generic(message)
        times = {"generic": [], "ours": []}
        for _ in range(args.rounds):
            for label, encode in (("generic", generic), ("ours", encode_marker_array)):
                t0 = time.perf_counter()
                for _ in range(args.repeats):
                    encode(message)
                times[label].append((time.perf_counter() - t0) / args.repeats * 1e6)
        g, o = statistics.median(times["generic"]), statistics.median(times["ours"])
        print(f"| {k} | {len(generic(message))} | {g:.1f} | {o:.1f} | {g / o:.1f}× |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
