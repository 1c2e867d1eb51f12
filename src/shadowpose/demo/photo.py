"""The demo's photo: what shadowpose reports from a film image, beside the paper's pipeline.

One clear photo is seen through 1, 2 and 3 layers of simulated film. Two methods read each
film image, and both are scored against the original network's keypoints on the clear photo
(the reference: what a camera without film would have given):

- **shadowpose**: the pose network trained on film images reads the film image itself
  (`run`'s network and box, :data:`shadowpose.stream.pipeline.RUN_BACKEND`); no enhanced image
  ever exists;
- **the paper's pipeline** (Xia et al.): the default enhancer restores the film image, then
  the original OpenPose network runs on the enhanced image.

Scores: keypoint recall KR (:func:`shadowpose.metrics.pose.twin_counts`) and PCK@0.1 with the
reference's people as the labels (:func:`shadowpose.metrics.groundtruth.pck`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import atomic_path
from ..io.reports import fmt
from ..pose.draw import blank_canvas, draw_people
from ..pose.keypoints import Person

LAYER_COUNTS = (1, 2, 3)
#: the layer count of the main figure (the paper's main setting)
MAIN_LAYERS = 2
FILM_SEED = 0
#: the two methods, in the order the figures show them
METHODS = ("shadowpose", "paper")
METHOD_LABELS = {"shadowpose": "shadowpose (film network on the film image)",
                 "paper": "the paper's pipeline (enhancer + original network)"}
#: PCK's labelled people: the reference's, when it found at least this many keypoints
PCK_MIN_KEYPOINTS = 4


@dataclass
class Reading:
    """One method's people on one film image, with its scores against the reference."""

    people: list[Person]
    kr: float | None
    pck: float
    image: np.ndarray   # what the method's network saw (the film image, or the enhanced one)

    @property
    def keypoints(self) -> int:
        return sum(p.num_parts for p in self.people)


@dataclass
class PhotoComparison:
    clear: np.ndarray
    reference: list[Person]
    films: dict[int, np.ndarray]                 # layers → film image
    readings: dict[int, dict[str, Reading]]     # layers → method → reading

    def scores(self) -> dict:
        """Layers → method → {kr, pck, keypoints}: the numbers of the figures."""
        return {str(n): {m: {"kr": r.kr, "pck": r.pck, "keypoints": r.keypoints} for m, r in by.items()}
                for n, by in self.readings.items()}


def compare(clear: np.ndarray, film_estimator, original_estimator, enhancer,
            layer_counts=LAYER_COUNTS, seed: int = FILM_SEED) -> PhotoComparison:
    """Both methods on ``clear`` (HxWx3 uint8 RGB) through each layer count of simulated film.

    ``film_estimator`` and ``original_estimator`` have ``predict(rgb) -> list[Person]``;
    ``enhancer`` has ``enhance(rgb) -> rgb``. The reference is ``original_estimator`` on ``clear``.
    """
    from ..film import simulate
    from ..metrics.groundtruth import PckGroundTruth, pck
    from ..metrics.pose import keypoint_threshold, twin_counts

    reference = original_estimator.predict(clear)
    labelled = [p.keypoints for p in reference if p.num_parts >= PCK_MIN_KEYPOINTS]
    truth = PckGroundTruth({0: np.stack(labelled)} if labelled else {})
    threshold = keypoint_threshold(clear.shape)

    def reading(people: list[Person], seen: np.ndarray) -> Reading:
        # every reference person scores (the demo photo's astronaut is a half-body portrait)
        score = pck(truth, {0: people}, min_keypoints=PCK_MIN_KEYPOINTS, min_box_height=0.0)
        return Reading(people, twin_counts(reference, people, threshold).kr, score.pck, seen)

    films, readings = {}, {}
    for n in layer_counts:
        film = films[n] = simulate(clear, n, seed)
        enhanced = enhancer.enhance(film)
        readings[n] = {"shadowpose": reading(film_estimator.predict(film), film),
                       "paper": reading(original_estimator.predict(enhanced), enhanced)}
    return PhotoComparison(clear, reference, films, readings)


def _score_label(r: Reading) -> str:
    return f"KR {fmt(r.kr, 2)}   PCK@0.1 {fmt(r.pck, 2)}   ({r.keypoints} keypoints)"


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)
    return path


def _axes_off(ax) -> None:
    ax.set_xticks([])
    ax.set_yticks([])


def main_figure(path: Path, comparison: PhotoComparison, layers: int = MAIN_LAYERS,
                backends: tuple[str, str] = ("", "")) -> Path:
    """``path`` (PNG): the clear photo / the film image / shadowpose's skeletons on it / the same
    on a blank canvas (what is kept) / the paper's pipeline — the product first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    film, ours, paper = comparison.films[layers], *(comparison.readings[layers][m] for m in METHODS)
    h, w = comparison.clear.shape[:2]
    panels = [
        (draw_people(comparison.clear, comparison.reference), "the clear photo: what the camera never sees",
         f"reference: the original network ({sum(p.num_parts for p in comparison.reference)} keypoints)"),
        (film, f"what the camera sees: {layers} layers of film", "the only image shadowpose reads"),
        (draw_people(film, ours.people), "shadowpose: the film network reads the film image", _score_label(ours)),
        (draw_people(blank_canvas(h, w), ours.people), "what shadowpose keeps: keypoints only", "(no image is stored)"),
        (draw_people(paper.image, paper.people), "the paper's pipeline: enhanced + original network",
         _score_label(paper)),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.4 * len(panels), 4.0))
    for ax, (img, title, label) in zip(axes, panels):
        ax.imshow(img)
        _axes_off(ax)
        ax.set_title(title, fontsize=8.5)
        ax.set_xlabel(label, fontsize=8.5)
    for k in (2, 3):   # the product's panels framed
        for spine in axes[k].spines.values():
            spine.set_edgecolor("tab:green")
            spine.set_linewidth(3)
    ours_b, paper_b = backends
    fig.suptitle(f"shadowpose demo — scores against the reference on the clear photo "
                 f"(shadowpose: {ours_b}; paper: {paper_b})", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def layers_figure(path: Path, comparison: PhotoComparison) -> Path:
    """``path`` (PNG): each layer count side by side — shadowpose on the film image (top row),
    the paper's pipeline (bottom row) — and both methods' KR by layers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = sorted(comparison.readings)
    fig = plt.figure(figsize=(3.2 * (len(counts) + 1.3), 6.6))
    grid = fig.add_gridspec(2, len(counts) + 1, width_ratios=[1] * len(counts) + [1.3])
    for col, n in enumerate(counts):
        for row, method in enumerate(METHODS):
            r = comparison.readings[n][method]
            ax = fig.add_subplot(grid[row, col])
            ax.imshow(draw_people(r.image, r.people))
            _axes_off(ax)
            ax.set_xlabel(_score_label(r), fontsize=8)
            if row == 0:
                ax.set_title(f"{n} layer{'s' if n > 1 else ''} of film", fontsize=10)
            if col == 0:
                ax.set_ylabel(METHOD_LABELS[method].replace(" (", "\n("), fontsize=8)
    ax = fig.add_subplot(grid[:, -1])
    for method, style in zip(METHODS, ("o-", "s--")):
        ax.plot(counts, [comparison.readings[n][method].kr or 0.0 for n in counts], style,
                label=METHOD_LABELS[method].split(" (")[0])
    ax.set_xticks(counts)
    ax.set_xlabel("layers of film")
    ax.set_ylabel("keypoint recall KR (vs the clear photo)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.suptitle("what the film costs: 1, 2 and 3 layers (one photo; the test split's numbers are in docs/benchmarks/pose.md)",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
