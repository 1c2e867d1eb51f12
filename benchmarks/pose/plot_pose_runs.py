"""Validation curves of the film-adapted pose network's runs: held-out LSPET PCK@0.1 by step.

    .venv/bin/python benchmarks/pose/plot_pose_runs.py training/openpose-film-r1 \\
        training/openpose-film@openpose-film-r1 training/openpose-film-r3@openpose-film-r1 \\
        training/openpose-film-2stage --out docs/figures/openpose_film_training.png

``RUN@START``: the run continues the run named START (its steps count on from START's last
step); a run without ``@`` starts at step 0 from the original network. Two panels: the
held-out photos clear, and the same photos through a fixed 2-layer film; one colour per run.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from shadowpose.io.reports import save_figure


def read_rows(run: Path) -> list[dict]:
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="RUN[@START]")
    ap.add_argument("--out", type=Path, default=Path("docs/figures/openpose_film_training.png"))
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, panels = plt.subplots(1, 3, figsize=(10.5, 3.4), gridspec_kw={"width_ratios": [1, 1, 0.45]})
    axes, key = list(panels[:2]), panels[2]
    axes[1].sharey(axes[0])
    last_step: dict[str, int] = {}
    for k, spec in enumerate(args.runs):
        path, _, start = spec.partition("@")
        run = Path(path)
        every = read_rows(run)
        offset = last_step[start] if start else 0
        last_step[run.name] = offset + (int(every[-1]["step"]) if every else 0)
        rows = [r for r in every if r.get("val_clear_pck")]
        steps = [offset + int(r["step"]) for r in rows]
        for ax, column in zip(axes, ("val_clear_pck", "val_film2_pck")):
            ax.plot(steps, [float(r[column]) for r in rows], "o-", ms=3, color=f"C{k}", label=run.name)
    for ax, title in zip(axes, ("clear photos", "through 2-layer film")):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("training step (batch 8)\nstep 0 = the original network")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("PCK@0.1, 60 held-out LSPET photos")
    handles, labels = axes[0].get_legend_handles_labels()
    key.axis("off")   # the legend in a panel of its own: inside a plot it hides the curves
    key.legend(handles, labels, fontsize=7, loc="center left")
    print(save_figure(fig, args.out, "openpose-film runs: validation during training"))


if __name__ == "__main__":
    main()
