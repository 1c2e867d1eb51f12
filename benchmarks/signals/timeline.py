"""The signals against hand labels of the shared videos, clear and through the film.

Usage (after benchmarks/signals/through_film.py, whose cached keypoints it reads; the signals
are computed from them afresh, as through_film does, with its lens):
    .venv/bin/python benchmarks/signals/timeline.py [--records bench_out/signals_film/records]
        [--labels benchmarks/signals/labels.json] [--fov 60]

``labels.json`` holds the labels and the rule each follows (written down there): when the
person is in view, their posture, which way they face (toward the camera, in profile to the
left or right), and the gestures by REP-155's names — none in these clips, whose motions are
walking, dumbbell lateral raises (arms to shoulder height) and a hand to the mouth: the
footage "without the gesture" on which false triggers are counted. For the clear run and each
film: the posture's agreement with the label (frames labelled and with the person found), the
facing's (toward: |yaw| < 45; side_left: yaw < -45; side_right: yaw > 45; among frames with a
yaw, and the share of labelled frames that have one), the frames with any gesture on, and
gesture onsets per hour (all false here).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from through_film import with_signals  # noqa: E402  (the signals from the cached keypoints, as through_film computes them)


def label_at(intervals: list, t: float) -> str | None:
    return next((name for name, a, b in intervals if a <= t < b), None)


def score(records: list[dict], labels: dict) -> dict:
    posture_ok = posture_n = facing_ok = facing_n = facing_frames = gesture_frames = frames = onsets = 0
    for r in records:
        t = r["time"]
        if not any(a <= t < b for a, b in labels["present"]):
            continue
        frames += 1
        p = max(r["people"], key=lambda q: q["score"], default=None)
        onsets += sum(1 for e in r["events"] if e["event"] not in ("fall", "long_lie", "engaged"))
        want = label_at(labels["posture"], t)
        if p is not None and want and p["posture"] != "unknown":
            posture_n += 1
            posture_ok += p["posture"] == want
        face = label_at(labels["facing"], t)
        if face:
            facing_frames += 1
            if p is not None and p["yaw"] is not None:
                facing_n += 1
                y = p["yaw"]
                facing_ok += {"toward": abs(y) < 45, "side_left": y < -45, "side_right": y > 45}[face]
        if p is not None and p["gestures"]:
            gesture_frames += 1
    hours = frames / 30 / 3600
    return {"frames": frames, "posture": (posture_ok, posture_n), "facing": (facing_ok, facing_n, facing_frames),
            "gesture_frames": gesture_frames, "onsets": onsets, "hours": hours}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--records", default="bench_out/signals_film/records")
    ap.add_argument("--labels", default=str(Path(__file__).with_name("labels.json")))
    ap.add_argument("--fov", type=float, default=60.0, help="the lens through_film assumed (default 60)")
    args = ap.parse_args()
    labels = json.loads(Path(args.labels).read_text())["videos"]
    totals: dict[str, dict] = {}
    for stem, lab in labels.items():
        for path in sorted(Path(args.records).glob(f"{stem}_*.jsonl")):
            film = path.stem[len(stem) + 1:]
            s = score(with_signals([json.loads(line) for line in path.read_text().splitlines()], args.fov), lab)
            acc = totals.setdefault(film, {"frames": 0, "posture": [0, 0], "facing": [0, 0, 0], "gesture_frames": 0,
                                           "onsets": 0, "hours": 0.0})
            acc["frames"] += s["frames"]
            acc["gesture_frames"] += s["gesture_frames"]
            acc["onsets"] += s["onsets"]
            acc["hours"] += s["hours"]
            for k in ("posture", "facing"):
                acc[k] = [a + b for a, b in zip(acc[k], s[k])]
    if not totals:
        raise SystemExit(f"{args.records}: no records (run benchmarks/signals/through_film.py first)")
    print("| run | labelled frames | posture agrees | facing agrees (frames with a yaw) | frames with a gesture | "
          "gesture onsets / hour (all false) |")
    print("|---|---|---|---|---|---|")
    order = sorted(totals, key=lambda f: (f != "clear", f))
    for film in order:
        a = totals[film]
        pk, pn = a["posture"]
        fk, fn, ff = a["facing"]
        print(f"| {film} | {a['frames']} | {pk / pn:.3f} ({pn}) | {fk / fn if fn else float('nan'):.3f} "
              f"({fn / ff if ff else 0:.2f}) | {a['gesture_frames'] / a['frames']:.3f} | {a['onsets'] / a['hours']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
