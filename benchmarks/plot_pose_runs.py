"""Validation curves of the film-adapted pose network's runs: held-out LSPET PCK@0.1 by step.

    .venv/bin/python benchmarks/plot_pose_runs.py training/openpose-film-r1 training/openpose-film \\
        --out docs/figures/openpose_film_training.png

Runs given in order continue one another (a run's steps count on from the previous run's
last); the curves are the clear photos and the same photos through a fixed 2-layer film.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from shadowpose.io.reports import save_figure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/openpose_film_training.png"))
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    offset = 0
    for run in args.runs:
        with open(run / "metrics.csv", newline="") as f:
            every = list(csv.DictReader(f))
        rows = [r for r in every if r.get("val_clear_pck")]
        steps = [offset + int(r["step"]) for r in rows]
        ax.plot(steps, [float(r["val_clear_pck"]) for r in rows], "o-", color="tab:blue",
                label="clear" if offset == 0 else None)
        ax.plot(steps, [float(r["val_film2_pck"]) for r in rows], "s-", color="tab:orange",
                label="2-layer film" if offset == 0 else None)
        ax.axvline(offset, color="grey", lw=0.6, ls=":")
        ax.text(offset, ax.get_ylim()[0], f" {run.name}", fontsize=7, va="bottom")
        offset += int(every[-1]["step"]) if every else 0
    ax.set_xlabel("training step (batch 8)")
    ax.set_ylabel("PCK@0.1, 60 held-out LSPET photos")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    print(save_figure(fig, args.out, "openpose-film: validation during training (step 0 = the original network)"))


if __name__ == "__main__":
    main()
