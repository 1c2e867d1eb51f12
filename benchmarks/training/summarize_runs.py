"""Small, committed summaries of training runs: training/<run>/summary.json and a table.

Usage (after benchmarks/enhance/evaluate_networks.py has evaluated the runs with labels equal to
their folder names, e.g. ``--model fast-20min=fast:training/fast-20min/model.safetensors``):

    .venv/bin/python benchmarks/training/summarize_runs.py [--runs training] [--eval bench_out/eval] [RUN ...]

A summary holds what the reproduction report needs without retraining: the architecture,
the loss weights and data settings, the budget (steps, minutes, crop, batch), the mean loss
of the last 100 logged steps, and the test-split metrics by layers (KR, DR, SmAP) of each
backend that evaluated it.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from shadowpose.enhance.weights import read_metadata
from shadowpose.io import write_json

SETTINGS = ("arch", "kwargs", "init", "crop", "batch_size", "lr", "max_minutes", "seed", "layers",
            "structural", "perceptual", "edge", "pose", "feature_net")


def summarize(run: Path, eval_dir: Path) -> dict | None:
    weights = run / "model.safetensors"
    if not weights.is_file():
        return None
    meta = read_metadata(weights)
    cfg = json.loads((run / "config.json").read_text())
    rows = list(csv.DictReader(open(run / "metrics.csv", newline="")))
    tail = [float(r["loss"]) for r in rows[-10:]]
    out = {
        "run": run.name,
        "weights": str(weights),
        "settings": {k: cfg.get(k) for k in SETTINGS if k in cfg},
        "budget": {"steps": meta.get("steps"), "minutes": meta.get("train_minutes"),
                   "images": (meta.get("steps") or 0) * (meta.get("batch_size") or 0)},
        "final_loss": round(sum(tail) / len(tail), 4) if tail else None,
        "eval": {},
    }
    for backend in ("openpose", "mediapipe"):
        m = eval_dir / f"{run.name}-{backend}" / "metrics.json"
        if m.is_file():
            res = json.loads(m.read_text())
            out["eval"][backend] = {
                "pair_dir": res["pair_dir"], "film_version": res["film_version"],
                "by_layers": {n: {k: round(g[k], 6) for k in ("kr", "dr", "smap")} for n, g in res["by_layers"].items()},
            }
    write_json(run / "summary.json", out, indent=1)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_named", nargs="*", metavar="RUN")
    ap.add_argument("--runs", default="training")
    ap.add_argument("--eval", default="bench_out/eval")
    args = ap.parse_args()
    root = Path(args.runs)
    runs = [root / r for r in args.runs_named] if args.runs_named else sorted(p for p in root.iterdir() if p.is_dir())
    print("| run | arch | losses (SL/PL/EL/pose) | budget | backend | KR 1/2/3 | DR 2 | SmAP 2 |")
    print("|---|---|---|---|---|---|---|---|")
    for run in runs:
        s = summarize(run, Path(args.eval))
        if s is None:
            continue
        st, b = s["settings"], s["budget"]
        losses = "/".join(f"{st.get(k, 0):g}" for k in ("structural", "perceptual", "edge", "pose"))
        budget = f"{b['minutes']:.0f} min, {b['steps']} steps, {st['crop']}² crops"
        for backend, e in s["eval"].items():
            g = e["by_layers"]
            kr = "/".join(f"{g[n]['kr']:.3f}" for n in sorted(g, key=int))
            print(f"| {s['run']} | {st['arch']} | {losses} | {budget} | {backend} | {kr} | "
                  f"{g['2']['dr']:.3f} | {g['2']['smap']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
