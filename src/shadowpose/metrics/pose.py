"""Pose metrics between a clear image and its film ("shadow") or enhanced twin.

The paper (Xia et al., "Image Enhancement Metrics") runs the same pose estimator on the
clear image and on its twin, and counts keypoints:

- N_c: keypoints detected on the clear image;
- N_e: keypoints detected on the twin;
- N_te: keypoints of N_e within a threshold (L2) of the same body part of the same person
  on the clear image.

and defines the detection rate DR = N_e / N_c and SmAP = N_te / N_e. DR alone rewards
hallucinated keypoints (it can exceed 1), so we add **keypoint recall** KR = N_te / N_c —
the share of the clear image's keypoints recovered in place — and report it first.

Implemented as the paper's text says, not as its released code did (the code compared
x only, with an 8 px threshold, counted parts missing in both images as correct, and
dropped frames whose enhanced image had no person):

- counts are summed over the data set, not averaged per image;
- people are matched one to one between the two images by the Hungarian algorithm,
  maximising the number of keypoints within the threshold (ties: smaller mean distance);
  the keypoints of an unmatched twin person count in N_e and never in N_te;
- the threshold is 10 px in the network's 256x256 frame, i.e. by default 10/256 of the
  image's longer side (configurable; absolute pixels allowed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..pose.keypoints import Person

#: The paper's threshold: 10 px at the 256 px network input.
PAPER_THRESHOLD_PX = 10.0
PAPER_FRAME_PX = 256.0


def keypoint_threshold(image_shape: tuple[int, ...], relative: float | None = PAPER_THRESHOLD_PX / PAPER_FRAME_PX,
                       pixels: float | None = None) -> float:
    """The match threshold in pixels for an image of ``image_shape`` (H, W, …).

    Args:
        relative: threshold as a fraction of the image's longer side (default 10/256).
        pixels: an absolute threshold instead (takes precedence).
    """
    if pixels is not None:
        thr = float(pixels)
    elif relative is None:
        raise ValueError("give a relative or an absolute threshold")
    else:
        thr = float(relative) * max(image_shape[0], image_shape[1])
    if not thr > 0:
        raise ValueError(f"the keypoint threshold must be positive, got {thr}")
    return thr


@dataclass
class TwinCounts:
    """Keypoint counts of clear/twin image pairs; add them up over a data set.

    Attributes:
        n_c, n_e, n_te: as in the module docstring. n_images: image pairs counted.
    """

    n_c: int = 0
    n_e: int = 0
    n_te: int = 0
    n_images: int = 0

    def __add__(self, other: "TwinCounts") -> "TwinCounts":
        return TwinCounts(self.n_c + other.n_c, self.n_e + other.n_e, self.n_te + other.n_te,
                          self.n_images + other.n_images)

    @property
    def dr(self) -> float | None:
        """Detection rate N_e / N_c (None when N_c = 0)."""
        return self.n_e / self.n_c if self.n_c else None

    @property
    def smap(self) -> float | None:
        """SmAP = N_te / N_e (None when N_e = 0)."""
        return self.n_te / self.n_e if self.n_e else None

    @property
    def kr(self) -> float | None:
        """Keypoint recall N_te / N_c (None when N_c = 0)."""
        return self.n_te / self.n_c if self.n_c else None

    def summary(self) -> dict:
        """kr, dr, smap and the counts, as a JSON-ready dict."""
        return {"kr": self.kr, "dr": self.dr, "smap": self.smap, **asdict(self)}


def match_people(clear: Sequence[Person], twin: Sequence[Person], threshold: float) -> list[tuple[int, int, int]]:
    """One-to-one matching of twin people to clear people.

    Returns:
        (clear index, twin index, number of the twin's keypoints within ``threshold`` of
        the same part of that clear person), for matched pairs that share at least one
        present part.
    """
    if not clear or not twin:
        return []
    kc = np.stack([p.keypoints for p in clear])          # (nc, 18, 3)
    kt = np.stack([p.keypoints for p in twin])           # (nt, 18, 3)
    both = (kc[:, None, :, 2] > 0) & (kt[None, :, :, 2] > 0)            # (nc, nt, 18)
    dist = np.linalg.norm(kc[:, None, :, :2] - kt[None, :, :, :2], axis=3)
    within = both & (dist <= threshold)
    hits = within.sum(axis=2)
    shared = both.sum(axis=2)
    mean_dist = np.where(shared > 0, (dist * both).sum(axis=2) / np.maximum(shared, 1), np.inf)
    # Maximise the hits; among equal totals prefer closer pairs. The tie-breakers of all
    # pairs together stay below one hit: each is < 1 / (number of pairs + 1).
    n_pairs = min(len(clear), len(twin))
    tie = np.minimum(mean_dist / threshold, 1e3) / (1e3 * (n_pairs + 1))
    # Pairs sharing no part cost 0 (not a penalty: the solver must pair min(nc, nt) people
    # and would otherwise trade real hits to avoid them); they are dropped below.
    cost = np.where(shared > 0, -hits + tie, 0.0)
    rows, cols = linear_sum_assignment(cost)
    return [(int(i), int(j), int(hits[i, j])) for i, j in zip(rows, cols) if shared[i, j] > 0]


def twin_counts(clear: Sequence[Person], twin: Sequence[Person], threshold: float) -> TwinCounts:
    """N_c, N_e, N_te of one image pair (``threshold`` in pixels)."""
    n_c = sum(p.num_parts for p in clear)
    n_e = sum(p.num_parts for p in twin)
    n_te = sum(h for _, _, h in match_people(clear, twin, threshold))
    return TwinCounts(n_c, n_e, n_te, 1)
