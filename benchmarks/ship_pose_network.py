"""Ship a film-adapted pose network: a run's weights → the package's weights file.

    python benchmarks/ship_pose_network.py training/openpose-film [--latest] [--out FILE] [--alpha A]

writes ``src/shadowpose/pose/models/openpose-film.safetensors`` (float16, 3.9 MB; ``--out``
for ``openpose-film-fast.safetensors``) from the run's best validated weights
(``best.safetensors``: chosen on held-out LSPET photos, never on the test split;
``--latest``: its last checkpoint, or a record run's ``model.safetensors``), with the run's
provenance in its metadata (steps, minutes, film and severity versions, run folder, α).
``--alpha A`` ships the weight-space ensemble (1 − A)·original + A·run (WiSE-FT;
``benchmarks/weight_interpolation.py`` measures the choice). Prints the file's SHA-256 for
``FILM_SHA256`` (or ``FILM_FAST_SHA256``) in ``src/shadowpose/pose/__init__.py``: the
registry entry that checks it on every load.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shadowpose.io.files import sha256_of
from shadowpose.pose import MODELS_DIR
from shadowpose.pose.torch_openpose import interpolate_with_original, load_weights, save_weights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a pose training run folder (training/openpose-film)")
    ap.add_argument("--out", type=Path, default=MODELS_DIR / "openpose-film.safetensors")
    ap.add_argument("--latest", action="store_true", help="the last checkpoint instead of the best validated step")
    ap.add_argument("--alpha", type=float, default=1.0,
                    help="ship (1 - ALPHA) x the original network + ALPHA x the run's weights (WiSE-FT)")
    args = ap.parse_args()
    if not 0.0 <= args.alpha <= 1.0:
        ap.error(f"--alpha must be in [0, 1], got {args.alpha}")
    if (args.run / "ckpt" / "latest.json").is_file():
        state = json.loads((args.run / "ckpt" / "latest.json").read_text())
        weights = args.run / "ckpt" / f"step_{state['step']}.safetensors"
    else:   # a record run: its final weights, with the steps and minutes in their metadata
        weights = args.run / "model.safetensors"
        meta = load_weights(weights)[1]
        state = {"step": int(meta["steps"]), "elapsed_s": float(meta["train_minutes"]) * 60}
    if not args.latest and (args.run / "best.safetensors").is_file():
        best = json.loads((args.run / "best.json").read_text())
        weights, state = args.run / "best.safetensors", {**state, "step": best["step"]}
        print(f"best validated step {best['step']}: LSPET PCK clear {best['val_clear_pck']:.3f}, "
              f"2-layer film {best['val_film2_pck']:.3f}")
    net, meta = load_weights(weights)
    if args.alpha != 1.0:
        net = interpolate_with_original(net, args.alpha)
        print(f"weight-space ensemble: {1 - args.alpha:g} x original + {args.alpha:g} x {weights}")
    config = json.loads((args.run / "config.json").read_text())
    provenance = {k: meta[k] for k in ("film_version", "severity_version", "severity", "shadowpose_version") if k in meta}
    save_weights(args.out, net, half=True, **provenance, steps=state["step"],
                 train_minutes=round(state["elapsed_s"] / 60, 2),   # of the whole run so far
                 batch_size=config["batch_size"],
                 crop=config["crop"], seed=config["seed"], run=str(args.run),
                 **({"alpha": args.alpha} if args.alpha != 1.0 else {}))
    print(f"{args.out}: step {state['step']}, {state['elapsed_s'] / 60:.1f} min; sha256 {sha256_of(args.out)}")


if __name__ == "__main__":
    main()
