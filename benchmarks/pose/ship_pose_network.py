"""Ship a film-adapted pose network: a run's weights (or several runs' soup) → the package's weights file.

    python benchmarks/pose/ship_pose_network.py training/openpose-film [--latest] [--out FILE] [--alpha A]
    python benchmarks/pose/ship_pose_network.py RUN1 RUN2 --latest --alpha A1 A2 --out FILE [--grouping FIELD=VALUE ...]

writes ``src/shadowpose/pose/models/openpose-film.safetensors`` (float16, 3.9 MB, or ``--float32``; ``--out``
for ``openpose-film-fast.safetensors``) from the run's best validated weights
(``best.safetensors``: chosen on held-out LSPET photos, never on the test split;
``--latest``: its last checkpoint, or a record run's ``model.safetensors``), with the run's
provenance in its metadata (steps, minutes, film and severity versions, run folder, α).
``--alpha A`` ships the weight-space ensemble (1 − A)·original + A·run (WiSE-FT;
``benchmarks/pose/weight_interpolation.py`` measures the choice); several runs with one α each
ship the soup (1 − ΣA)·original + Σ A_i·run_i (``torch_openpose.weight_soup``; runs
fine-tuned from the same start). ``--grouping min_mean_score=0.55`` records the grouping
thresholds the network is to be run with (``PafConfig.from_metadata``: the estimator uses
them unless told otherwise). Prints the file's SHA-256 for ``FILM_SHA256`` (or
``FILM_FAST_SHA256``) in ``src/shadowpose/pose/__init__.py``: the registry entry that
checks it on every load.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shadowpose.io.files import sha256_of
from shadowpose.pose import MODELS_DIR
from shadowpose.pose.paf import PafConfig
from shadowpose.pose.torch_openpose import load_weights, save_weights, weight_soup


def run_weights(run: Path, latest: bool) -> tuple[Path, dict]:
    """The weights file a run ships (see the module docstring) and its state (step, elapsed_s)."""
    if (run / "ckpt" / "latest.json").is_file():
        state = json.loads((run / "ckpt" / "latest.json").read_text())
        weights = run / "ckpt" / f"step_{state['step']}.safetensors"
    else:   # a record run: its final weights, with the steps and minutes in their metadata
        weights = run / "model.safetensors"
        meta = load_weights(weights)[1]
        state = {"step": int(meta["steps"]), "elapsed_s": float(meta["train_minutes"]) * 60}
    if not latest and (run / "best.safetensors").is_file():
        best = json.loads((run / "best.json").read_text())
        weights, state = run / "best.safetensors", {**state, "step": best["step"]}
        print(f"{run}: best validated step {best['step']}: LSPET PCK clear {best['val_clear_pck']:.3f}, "
              f"2-layer film {best['val_film2_pck']:.3f}")
    return weights, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="pose training run folders (training/openpose-film)")
    ap.add_argument("--out", type=Path, default=MODELS_DIR / "openpose-film.safetensors")
    ap.add_argument("--latest", action="store_true", help="the last checkpoint instead of the best validated step")
    ap.add_argument("--alpha", type=float, nargs="+", default=None,
                    help="one per run: ship (1 - sum) x the original network + ALPHA_i x run i (default 1: the run)")
    ap.add_argument("--float32", action="store_true",
                    help="store float32 (twice the size) instead of float16: the exact weights that were evaluated")
    ap.add_argument("--grouping", nargs="+", default=[], metavar="FIELD=VALUE",
                    help="grouping thresholds recorded with the weights (PafConfig fields, e.g. min_mean_score=0.55)")
    args = ap.parse_args()
    if any("=" not in kv for kv in args.grouping):
        ap.error("--grouping takes FIELD=VALUE, e.g. min_mean_score=0.55")
    try:
        grouping = {k: float(v) for k, v in (kv.split("=", 1) for kv in args.grouping)}
        PafConfig.from_metadata(grouping)
    except ValueError as exc:
        ap.error(f"--grouping: {exc}")
    alphas = args.alpha or ([1.0] if len(args.runs) == 1 else [])
    picked = [run_weights(run, args.latest) for run in args.runs]
    nets = [load_weights(w) for w, _ in picked]
    net = nets[0][0]
    if alphas != [1.0]:
        try:   # weight_soup checks one α per run, each ≥ 0, summing to at most 1
            net = weight_soup([n for n, _ in nets], alphas)
        except ValueError as exc:
            ap.error(f"--alpha: {exc}")
        print(f"weight-space ensemble: {1 - sum(alphas):g} x original + "
              + " + ".join(f"{a:g} x {w}" for a, (w, _) in zip(alphas, picked)))
    meta = nets[0][1]
    config = json.loads((args.runs[0] / "config.json").read_text())
    provenance = {k: meta[k] for k in ("film_version", "severity_version", "severity", "shadowpose_version") if k in meta}
    steps = sum(s["step"] for _, s in picked)   # a soup's budget is what all of its runs cost
    minutes = round(sum(s["elapsed_s"] for _, s in picked) / 60, 2)   # of the whole runs so far
    if len(args.runs) == 1:
        mix = {"alpha": alphas[0]} if alphas != [1.0] else {}
    else:
        mix = {"soup": [{"run": str(r), "step": s["step"], "alpha": a} for r, (_, s), a in zip(args.runs, picked, alphas)]}
    save_weights(args.out, net, half=not args.float32, **provenance, steps=steps, train_minutes=minutes,
                 batch_size=config["batch_size"], crop=config["crop"], seed=config["seed"],
                 run=" + ".join(map(str, args.runs)), **mix, **({"grouping": grouping} if grouping else {}))
    print(f"{args.out}: {steps} steps, {minutes:.1f} min; sha256 {sha256_of(args.out)}")


if __name__ == "__main__":
    main()
