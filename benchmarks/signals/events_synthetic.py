"""The signals' events on synthetic motions with exact truth, clean and with the film's keypoint noise.

Usage (about 15 minutes, most of them the 3 hours of standing clips; nothing else running):
    .venv/bin/python benchmarks/signals/events_synthetic.py [--people 60] [--fps 20] [--seed 0]
        [--noise benchmarks/signals/noise_model.json]

No shared video shows a fall, a wave or someone sitting down, so these are measured on
synthetic people (:mod:`shadowpose.signals.synthetic`: stature and proportions from the
priors' spread, 3-5.5 m from a 640x480 camera (nearer, this camera's view ends above the knees) with a 60° lens 1.4 m high, the body turned
-40..40°) whose joints move between poses (linearly in 3D, the clip's ``--fps``), projected,
then noised as `keypoint_noise.py` measured through 2 and 3 layers (independently per frame)
and smoothed by `run`'s One-Euro filter, as the pipeline does before the signals:

- **right hand raised**: arms down 2 s, the right hand up within 0.4 s, held 2 s, down;
- **waving**: the right hand raised, then waved at 2 Hz for 2 s;
- **sitting**: standing 2 s, sitting down within 1 s, seated 4 s, up again;
- **fall**: standing 2 s, on the floor within 0.8 s, lying 12 s (``--long-lie-s 10``);
- **lying down**: standing 2 s, sitting 3 s, lying down within 2.5 s, lying 4 s — not a fall;
- **standing**: standing 30 s with the arms down and a slight sway — every event here is false;
  ``--standing-hours`` of such clips (default 3: with no false event in 3 hours, the rate is
  below 1 per hour at 95 % confidence).

Per event: the share of clips where it came between the motion's start and 2 s after its end
(a long lie: within 2 s of its 10 s), the median latency from the motion's end (negative: the
state changed before the motion was over; a wave's motion is the waving), and false events per
hour (an event of another kind, or one in the standing clips). Writes nothing; prints the
table of docs/benchmarks/signals.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from geometry import add_noise, load_noise  # noqa: E402

from shadowpose.signals import SignalTracker  # noqa: E402
from shadowpose.signals.camera import Camera  # noqa: E402
from shadowpose.signals.synthetic import Body  # noqa: E402
from shadowpose.stream.tracking import KeypointSmoother  # noqa: E402

CAM = Camera.from_fov(60.0, height_m=1.4)
SIZED = CAM.for_size(640, 480)
#: clip → [(seconds, pose or (from, to) poses to move between)]; the event it should give, and when
#: its motion starts and ends (s)
CLIPS = {
    "right_hand_raised": ([(2.0, "down"), (0.4, ("down", "raised")), (2.0, "raised"), (0.4, ("raised", "down")),
                           (1.0, "down")], "right_hand_raised", 2.0, 2.4),
    "waving": ([(2.0, "down"), (0.4, ("down", "raised")), (2.0, "wave"), (1.0, "down")], "waving", 2.4, 2.4),
    "sitting": ([(2.0, "standing"), (1.0, ("standing", "sitting")), (4.0, "sitting"), (1.0, ("sitting", "standing")),
                 (1.0, "standing")], "sitting", 2.0, 3.0),
    "fall": ([(2.0, "standing"), (0.8, ("standing", "lying")), (12.0, "lying")], "fall", 2.0, 2.8),
    "lying down": ([(2.0, "standing"), (3.0, "sitting"), (2.5, ("sitting", "lying")), (4.0, "lying")], "lying",
                   5.0, 7.5),
    "standing": ([(30.0, "standing")], None, None, None),
}


def joints(body: Body, pose: str, where: dict, t: float) -> np.ndarray:
    """The person's 18 joints in the optical frame for a named pose (metres)."""
    kw = dict(where)
    if pose in ("down", "standing"):
        sway = 0.02 * math.sin(2 * math.pi * 0.3 * t)
        kw["x"] = kw["x"] + sway
    elif pose == "raised":
        kw["arms"] = "wave_right"
    elif pose == "wave":
        kw.update(arms="wave_right", phase=2 * math.pi * 2.0 * t)
    elif pose in ("sitting", "lying"):
        kw["posture"] = pose
    return body.keypoints(SIZED, world=True, **kw)


def clip_keypoints(body: Body, plan, where: dict, fps: float):
    """(times, (18, 3) pixel keypoints) of a clip."""
    times, out, t = [], [], 0.0
    for seconds, pose in plan:
        n = max(1, round(seconds * fps))
        for k in range(n):
            if isinstance(pose, tuple):
                a, b = (joints(body, p, where, t) for p in pose)
                w = (k + 1) / n
                world = (1 - w) * a + w * b
            else:
                world = joints(body, pose, where, t)
            kp = np.zeros((18, 3), np.float32)
            front = world[:, 2] > 0.05
            kp[front, :2] = SIZED.project(world[front])
            kp[front, 2] = 1
            inside = (kp[:, 0] >= 0) & (kp[:, 0] < 640) & (kp[:, 1] >= 0) & (kp[:, 1] < 480)
            kp[~inside] = 0
            # the head's points that face away are not seen (as the synthetic camera's rule)
            ref = body.keypoints(SIZED, **{k2: v for k2, v in where.items()})
            kp[[0, 14, 15, 16, 17]] *= (ref[[0, 14, 15, 16, 17], 2:3] > 0)
            times.append(t)
            out.append(kp)
            t += 1 / fps
    return times, out


def sample_clip(plan, rng, fps: float):
    """One synthetic person (the priors' spread) somewhere in the camera's view doing ``plan``:
    (times, keypoints) of :func:`clip_keypoints`."""
    body = Body.sample(rng)
    where = dict(x=float(rng.uniform(-0.5, 0.5)), z=float(rng.uniform(3.0, 5.5)), body_yaw=float(rng.uniform(-40, 40)))
    return clip_keypoints(body, plan, where, fps)


def run_clip(times, kps, model, rng) -> list[tuple[float, str]]:
    tracker, smoother, events = SignalTracker(camera=CAM, long_lie_s=10.0), KeypointSmoother(), []
    for t, kp in zip(times, kps):
        if model is not None:
            kp = add_noise(kp, model, rng)
        kp = smoother(1, kp, t)
        people, evs = tracker.update(t, 640, 480, [1], [kp])
        events += [(t, e["event"]) for e in evs]
        if people and people[0].posture in ("sitting", "lying"):
            events.append((t, f"posture:{people[0].posture}"))
    return events


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--people", type=int, default=60)
    ap.add_argument("--fps", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", default=str(Path(__file__).with_name("noise_model.json")))
    ap.add_argument("--standing-hours", type=float, default=3.0, help="hours of the standing clips (default 3)")
    args = ap.parse_args()
    noise = load_noise(args.noise)
    rng = np.random.default_rng(args.seed)
    conditions = {"clean": None, "2 layers": noise[2], "3 layers": noise[3]}
    rows = []
    for clip, (plan, want, start, end) in CLIPS.items():
        stats = {c: {"found": 0, "latency": [], "false": 0, "seconds": 0.0, "long_lie": 0} for c in conditions}
        people = args.people if want is not None else max(1, round(args.standing_hours * 3600 / plan[0][0]))
        for _ in range(people):
            times, kps = sample_clip(plan, rng, args.fps)
            for c, model in conditions.items():
                s = stats[c]
                events = run_clip(times, kps, model, rng)
                s["seconds"] += times[-1] + 1 / args.fps
                names = [e for _, e in events if not e.startswith("posture:")]
                if want in ("sitting", "lying"):
                    first = next((t for t, e in events if e == f"posture:{want}"), None)
                else:
                    first = next((t for t, e in events if e == want), None)
                if first is not None and start <= first <= end + 2.0:
                    s["found"] += 1
                    s["latency"].append(first - end)
                allowed = {want, "right_hand_raised", "engaged"} if want == "waving" else {want, "engaged"}
                if clip == "fall":
                    allowed |= {"long_lie"}
                    if any(e == "long_lie" and abs(t - (end + 10.0)) <= 2.0 for t, e in events):
                        s["long_lie"] += 1
                s["false"] += sum(1 for e in names if e not in allowed)
        for c, s in stats.items():
            rows.append((clip, c, s, people))
    print("| motion | keypoints | event found (by 2 s after the motion) | median latency after the motion (s) | "
          "false events / hour | long lie within 2 s of 10 s |")
    print("|---|---|---|---|---|---|")
    for clip, c, s, n in rows:
        lat = f"{np.median(s['latency']):.2f}" if s["latency"] else "–"
        ll = f"{s['long_lie'] / n:.2f}" if clip == "fall" else ""
        found = f"{s['found'] / n:.2f}" if CLIPS[clip][1] else "–"
        hours = s["seconds"] / 3600
        print(f"| {clip} | {c} | {found} | {lat} | {s['false'] / hours:.1f} ({s['false']} in {hours:.2f} h) | {ll} |")
    print(json.dumps({"people": args.people, "fps": args.fps, "seed": args.seed}), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
