"""The sweeps behind two of the signals' rules: sitting (threshold, dwell) and waving (reversals,
swing, averaging), each variant against the film's false triggers and its own recall.

Usage (about 6 minutes each, one core; `sitting` needs through_film.py's cached keypoints):
    .venv/bin/python benchmarks/signals/rule_sweeps.py sitting [--records bench_out/signals_film/records]
    .venv/bin/python benchmarks/signals/rule_sweeps.py waving

- **sitting**: the thighs' extent below which a person sits (:data:`~shadowpose.signals.posture.SITTING_BELOW`)
  and how long sitting down needs (:data:`~shadowpose.signals.posture.SIT_DWELL_S`): the false
  sitting onsets on the covered runs of the shared clips (nobody sits in them; the signals from
  the cached keypoints, as through_film.py computes them), and on synthetic people
  (events_synthetic.py's clips, 2 and 3 layers of the film's keypoint noise) the share of 30
  sitting down found, its median latency after the motion, and the false onsets in 40 standing
  clips of 30 s.
- **waving**: :data:`~shadowpose.signals.gestures.WAVE_REVERSALS`, ``WAVE_SWING`` and
  ``WAVE_SMOOTH_S``: the share of 60 synthetic waves found (clean, 2, 3 layers) and the false
  waves on 60 raised hands held still and 20 standing clips of 30 s.

Each variant patches the module's constants for its run only; prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import events_synthetic as es  # noqa: E402  (the synthetic motions and the film's noise)
from through_film import with_signals  # noqa: E402

from shadowpose.signals import gestures, posture  # noqa: E402

NOISE = Path(__file__).with_name("noise_model.json")
SITTING = [(0.45, 0.3), (0.45, 0.6), (0.45, 1.0), (0.40, 0.3), (0.40, 0.6), (0.35, 0.3), (0.35, 0.6)]
WAVING = [(3, 0.25, 0.10), (3, 0.20, 0.10), (3, 0.20, 0.15), (3, 0.22, 0.15), (2, 0.30, 0.10), (2, 0.35, 0.15),
          (3, 0.25, 0.20)]


def onsets(events: list[tuple[float, str]], name: str) -> list[float]:
    """The times a per-frame flag (``events_synthetic.run_clip``'s ``posture:NAME``) turned on."""
    out, last = [], -1e9
    for t, e in events:
        if e == name:
            if t - last > 0.1:
                out.append(t)
            last = t
    return out


def clips(name: str, n: int, rng) -> list:
    return [es.sample_clip(es.CLIPS[name][0], rng, 20.0) for _ in range(n)]


def sitting(records: Path) -> None:
    cached = {p.stem: [json.loads(line) for line in p.read_text().splitlines()]
              for p in sorted(records.glob("*.jsonl")) if not p.stem.endswith("_clear")}
    if not cached:
        raise SystemExit(f"{records}: no cached runs (run benchmarks/signals/through_film.py first)")
    noise = es.load_noise(NOISE)
    rng = np.random.default_rng(0)
    sit, stand = clips("sitting", 30, rng), clips("standing", 40, rng)
    _, _, start, end = es.CLIPS["sitting"]
    print("| sitting below (torso) | sitting down needs (s) | false sitting onsets on the covered clips | "
          "synthetic sitting down found, 2 / 3 layers | its latency, 2 / 3 layers (s) | false onsets standing |")
    print("|---|---|---|---|---|---|")
    keep = posture.SITTING_BELOW, posture.SIT_DWELL_S
    try:
        for below, dwell in SITTING:
            posture.SITTING_BELOW, posture.SIT_DWELL_S = below, dwell
            false_film = 0
            for rs in cached.values():
                last = None
                for r in with_signals(rs, 60.0):
                    p = max(r["people"], key=lambda q: q["score"])["posture"] if r["people"] else None
                    false_film += p == "sitting" and last == "standing"
                    last = p if p is not None else last
            found, latency, false_synth = [], [], 0
            for layers in (2, 3):
                g = np.random.default_rng([1, layers])
                firsts = [next(iter(onsets(es.run_clip(t, k, noise[layers], g), "posture:sitting")), None)
                          for t, k in sit]
                hits = [f for f in firsts if f is not None and start <= f <= end + 2.0]
                found.append(len(hits) / len(sit))
                latency.append(float(np.median([f - end for f in hits])) if hits else float("nan"))
                false_synth += sum(len(onsets(es.run_clip(t, k, noise[layers], g), "posture:sitting")) for t, k in stand)
            print(f"| {below:.2f} | {dwell:.1f} | {false_film} | {found[0]:.2f} / {found[1]:.2f} | "
                  f"{latency[0]:.2f} / {latency[1]:.2f} | {false_synth} |", flush=True)
    finally:
        posture.SITTING_BELOW, posture.SIT_DWELL_S = keep


def waving() -> None:
    noise = es.load_noise(NOISE)
    rng = np.random.default_rng(0)
    waves, raised, stand = clips("waving", 60, rng), clips("right_hand_raised", 60, rng), clips("standing", 20, rng)
    _, _, start, end = es.CLIPS["waving"]
    print("| reversals | swing (torso) | averaged over (s) | found clean / 2 / 3 layers | false waves clean / 2 / 3 layers |")
    print("|---|---|---|---|---|")
    keep = gestures.WAVE_REVERSALS, gestures.WAVE_SWING, gestures.WAVE_SMOOTH_S
    try:
        for reversals, swing, smooth in WAVING:
            gestures.WAVE_REVERSALS, gestures.WAVE_SWING, gestures.WAVE_SMOOTH_S = reversals, swing, smooth
            found, false = [], []
            for layers in (None, 2, 3):
                model = noise[layers] if layers else None
                g = np.random.default_rng([2, layers or 0])
                hits = sum(any(e == "waving" and start <= t <= end + 2.0 for t, e in es.run_clip(ti, k, model, g))
                           for ti, k in waves)
                found.append(hits / len(waves))
                false.append(sum(sum(e == "waving" for _, e in es.run_clip(ti, k, model, g)) for ti, k in raised + stand))
            print(f"| {reversals} | {swing:.2f} | {smooth:.2f} | {' / '.join(f'{x:.2f}' for x in found)} | "
                  f"{' / '.join(map(str, false))} |", flush=True)
    finally:
        gestures.WAVE_REVERSALS, gestures.WAVE_SWING, gestures.WAVE_SMOOTH_S = keep


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rule", choices=("sitting", "waving"))
    ap.add_argument("--records", default="bench_out/signals_film/records")
    args = ap.parse_args()
    sitting(Path(args.records)) if args.rule == "sitting" else waving()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
