"""The signals' geometry against exact truth: distance, zone, head yaw and pointing of
synthetic people, clean and with the keypoint noise the film causes.

Usage (about a minute; nothing else running for the timing line):
    .venv/bin/python benchmarks/signals/geometry.py [--people 1500] [--noise benchmarks/signals/noise_model.json]
        [--seed 0] [--json bench_out/signals_geometry.json]

People (:mod:`shadowpose.signals.synthetic`): stature and proportions from the priors'
spread (1.70 ± 0.09 m, each segment ± 4 %), 1-6 m from a 640x480 camera with a 60° field of
view, 1.2 m high, tilted 10° down, anywhere across its view; the body turned -70..70° from
the camera, the head a further -30..30°; arms down, or (one in four) pointing with the right
arm 60-120° up from down and -60..60° to the side. Keypoints are the projections of the
skeleton's joints (a face point hidden when it faces away from the camera more than 0.2,
an ear more than 0.5 — not the estimator's own 0.35), then, for "2 layers" and "3 layers",
each keypoint dropped and displaced as `keypoint_noise.py` measured for `run`'s network
through the film (per keypoint, by the torso's size in the network's input), independently
in every frame, and smoothed by `run`'s One-Euro filter as the pipeline does. Each person is
seen for 2 s at 10 frames/s standing still, through :class:`~shadowpose.signals.SignalTracker`
(with and without the camera's height: the floor cue). Reported per condition: the median
relative distance error on the first frame and after 2 s (the Kalman track) at 1-5 m, by metre; zone agreement of people more than 0.2 m
from a border; the head yaw's mean absolute error for |yaw| < 60° and the share of frames
with a yaw; pointing: the share of pointing people the gesture finds, its ray's angle to the
true arm direction, and the 3D ray's error for every pointing arm (its geometry alone).
Independent noise per frame makes the 2 s numbers optimistic for video, where a film's
error persists from frame to frame: the first-frame numbers are the safe ones.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from shadowpose.signals import SignalTracker
from shadowpose.signals import priors
from shadowpose.signals.camera import Camera
from shadowpose.signals.gestures import pointing_ray_3d
from shadowpose.signals.hysteresis import ZONES
from shadowpose.signals.synthetic import Body, line_of_sight_yaw
from shadowpose.stream.tracking import KeypointSmoother

FRAMES, FPS = 20, 10.0
NET_SCALE = 256 / 640     # the frame in run's 256x192 work box
FACE_HIDDEN_NZ, EAR_HIDDEN_NZ = 0.2, 0.5


def load_noise(path: str) -> dict:
    doc = json.loads(Path(path).read_text())
    edges = [e if e is not None else math.inf for e in doc["size_bins_net_px"]]
    return {int(n): (edges, bins) for n, bins in doc["layers"].items()}


def add_noise(kp: np.ndarray, model, rng: np.random.Generator) -> np.ndarray:
    """Keypoints dropped and displaced as the film does (``model``: one layer count's bins)."""
    edges, bins = model
    out = kp.copy()
    sh, hp = kp[[2, 5], :2].mean(0), kp[[8, 11], :2].mean(0)
    unit = float(np.hypot(*(sh - hp)))
    b = next(k for k, e in enumerate(edges) if unit * NET_SCALE < e)
    entry = bins[b] if bins[b]["sd"] is not None else next(x for x in bins if x["sd"] is not None)
    drop = np.nan_to_num(np.array(entry["dropout"], float), nan=0.5)
    sd = np.nan_to_num(np.array(entry["sd"], float), nan=0.1)
    found = out[:, 2] > 0
    out[found, :2] += rng.normal(0, 1, (found.sum(), 2)) * sd[found] * unit
    lost = found & (rng.random(18) < drop)
    out[lost] = 0
    return out


def plain_zone(d: float) -> str:
    return next(name for name, limit in ZONES if d <= limit)


def angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))))))


def simulate(people: int, noise: dict, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    cams = {"size priors": Camera.from_fov(60.0, tilt_deg=10.0), "size + floor": Camera.from_fov(60.0, 1.2, 10.0)}
    draw = Camera.from_fov(60.0, 1.2, 10.0).for_size(640, 480)
    conditions = {"clean": None, "2 layers": noise.get(2), "3 layers": noise.get(3)}
    rows = {(c, n): [] for c in cams for n in conditions}
    cost = []
    for _ in range(people):
        body = Body.sample(rng)
        z = float(rng.uniform(1.0, 6.0))
        x = float(rng.uniform(-0.7, 0.7)) * z * math.tan(math.radians(30.0))
        body_yaw, head_yaw = float(rng.uniform(-70, 70)), float(rng.uniform(-30, 30))
        pointing = rng.random() < 0.25
        pose = dict(arms="point", point_elevation_deg=float(rng.uniform(60, 120)),
                    point_azimuth_deg=float(rng.uniform(-60, 60))) if pointing else {}
        clean = body.keypoints(draw, x, z, body_yaw, head_yaw, hidden_nz=(FACE_HIDDEN_NZ, EAR_HIDDEN_NZ), **pose)
        world = body.keypoints(draw, x, z, body_yaw, head_yaw, world=True, **pose)
        truth_d = float(np.linalg.norm(world[[2, 5, 8, 11]].mean(0)))
        truth_yaw = line_of_sight_yaw(x, z, body_yaw, head_yaw)
        truth_dir = world[priors.R_WRIST] - world[priors.R_SHOULDER]
        for cname, cam in cams.items():
            for nname, model in conditions.items():
                tracker, smoother = SignalTracker(camera=cam), KeypointSmoother()
                first = None
                t0 = time.perf_counter()
                for f in range(FRAMES):
                    kp = clean if model is None else add_noise(clean, model, rng)
                    kp = smoother(1, kp, f / FPS)
                    (sig,), _ = tracker.update(f / FPS, 640, 480, [1], [kp])
                    if f == 0:
                        first = sig
                cost.append((time.perf_counter() - t0) / FRAMES)
                ray = None   # the 3D ray of the arm known to point (its geometry, apart from the gesture's detection)
                sized = cam.for_size(640, 480)
                if pointing and sig.position is not None and kp[priors.R_SHOULDER, 2] > 0 and kp[priors.R_WRIST, 2] > 0:
                    s_px, w_px = kp[priors.R_SHOULDER, :2], kp[priors.R_WRIST, :2]
                    u, v = sized.undistort(s_px[None])[0]
                    facing = sig.yaw is None or abs(sig.yaw) < 90
                    _, ray = pointing_ray_3d(s_px, w_px, sized, sized.ray(u, v) * sig.position[2], facing)
                rows[(cname, nname)].append(dict(d=truth_d, first=first.distance, last=sig.distance, zone=sig.zone,
                                                 yaw=truth_yaw, yaw_est=first.yaw, pointing=pointing,
                                                 ray=sig.pointing, ray_known=ray, truth_dir=truth_dir))
    return {"rows": rows, "cost_ms": 1e3 * float(np.median(cost))}


def summarise(rows: list[dict]) -> dict:
    near = [r for r in rows if r["d"] <= 5.0]
    rel = lambda key: [abs(r[key] / r["d"] - 1) for r in near if r[key] is not None]
    out = {"coverage": sum(r["first"] is not None for r in near) / len(near),
           "median_rel_first": float(np.median(rel("first"))) if rel("first") else None,
           "median_rel_1s": float(np.median(rel("last"))) if rel("last") else None, "by_metre": {}}
    for m in range(1, 6):
        band = [r for r in rows if m <= r["d"] < m + 1]
        errs = [abs(r["first"] / r["d"] - 1) for r in band if r["first"] is not None]
        out["by_metre"][f"{m}-{m + 1} m"] = float(np.median(errs)) if errs else None
    away = [r for r in rows if all(abs(r["d"] - limit) > 0.2 for _, limit in ZONES[:-1])]
    out["zone_agreement"] = sum(r["zone"] == plain_zone(r["d"]) for r in away) / len(away)
    frontal = [r for r in rows if abs(r["yaw"]) < 60]
    with_yaw = [r for r in frontal if r["yaw_est"] is not None]
    out["yaw_coverage"] = len(with_yaw) / len(frontal)
    out["yaw_mae"] = float(np.mean([abs((r["yaw_est"] - r["yaw"] + 180) % 360 - 180) for r in with_yaw])) if with_yaw else None
    pts = [r for r in rows if r["pointing"]]
    found = [r for r in pts if r["ray"] is not None and r["ray"]["arm"] == "right" and r["ray"]["direction"] is not None]
    out["pointing_found"] = len(found) / len(pts) if pts else None
    out["pointing_3d_median_deg"] = float(np.median([angle(np.array(r["ray"]["direction"]), r["truth_dir"])
                                                     for r in found])) if found else None
    known = [r for r in pts if r["ray_known"] is not None]
    out["ray_median_deg"] = float(np.median([angle(r["ray_known"], r["truth_dir"]) for r in known])) if known else None
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--people", type=int, default=1500)
    ap.add_argument("--noise", default=str(Path(__file__).with_name("noise_model.json")))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    result = simulate(args.people, load_noise(args.noise), args.seed)
    summary = {f"{c} | {n}": summarise(r) for (c, n), r in result["rows"].items()}
    print("| cues | keypoints | position given | median rel. distance error 1-5 m, first frame / after 2 s | "
          "by metre 1-2 / 2-3 / 3-4 / 4-5 / 5-6 m (first frame) | zone agreement (> 0.2 m from a border) | "
          "yaw MAE, abs(yaw) < 60 (share with a yaw) | pointing: found as the gesture, median 3D error | "
          "3D ray of every pointing arm: median error |")
    print("|---|---|---|---|---|---|---|---|---|")
    pct = lambda v: "–" if v is None else f"{100 * v:.1f} %"
    for key, s in summary.items():
        cues, noise = key.split(" | ")
        by = " / ".join(pct(v) for v in s["by_metre"].values())
        print(f"| {cues} | {noise} | {pct(s['coverage'])} | {pct(s['median_rel_first'])} / {pct(s['median_rel_1s'])} | "
              f"{by} | {pct(s['zone_agreement'])} | {s['yaw_mae']:.1f}° ({pct(s['yaw_coverage'])}) | "
              f"{pct(s['pointing_found'])}, {s['pointing_3d_median_deg']:.0f}° | {s['ray_median_deg']:.0f}° |")
    print(f"signals per person per frame: {result['cost_ms']:.3f} ms (median; one thread)", file=sys.stderr)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"summary": summary, "cost_ms": result["cost_ms"],
                                               "args": vars(args)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
