"""Multi-person grouping from part heatmaps and part-affinity fields (PAFs).

A pure-numpy implementation of the bottom-up parsing of Cao et al., "OpenPose: Realtime
Multi-Person 2D Pose Estimation using Part Affinity Fields", TPAMI 43(1), 2019, §3:

1. part candidates: local maxima of the (smoothed) heatmaps above a threshold (§3.1);
2. limb candidates: every pair of candidates of a limb's two parts, scored by the line
   integral of the limb's PAF along the segment between them (§3.3, eq. 10), sampled at
   ``num_samples`` points, with a penalty for limbs longer than half the map's height;
3. for each limb, a greedy maximum-weight bipartite matching (§3.4, eq. 13–14);
4. assembly of people by chaining matched limbs that share a part (§3.4), then
   discarding people with too few parts or a low mean score.

Everything here works in the coordinates of the maps it is given (pixels of the heatmap),
so it can be tested with synthetic maps and no network.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from .keypoints import LIMB_PAF_CHANNELS, LIMBS, NUM_COCO18


@dataclass(frozen=True)
class PafConfig:
    """Thresholds of the grouping (defaults follow OpenPose and tf-pose-estimation).

    Attributes:
        peak_threshold: minimum heatmap value of a part candidate.
        peak_sigma: Gaussian smoothing of the heatmaps before peak finding, in map pixels
            (0 disables it).
        paf_sample_threshold: a PAF sample supports a limb when its projection on the
            limb's direction exceeds this.
        paf_min_support: fraction of the samples that must support a limb.
        num_samples: points sampled along each candidate limb.
        min_parts: a person needs at least this many parts.
        min_mean_score: and at least this mean score per part (peak and limb scores).
    """

    peak_threshold: float = 0.1
    peak_sigma: float = 1.0
    paf_sample_threshold: float = 0.05
    paf_min_support: float = 0.8
    num_samples: int = 10
    min_parts: int = 4
    min_mean_score: float = 0.4

    @classmethod
    def from_metadata(cls, grouping: dict | None) -> PafConfig:
        """The defaults with a weights file's recommended overrides (its ``grouping``
        metadata: a JSON object of these fields, e.g. ``{"min_mean_score": 0.55}``): a
        network trained on film calibrates its maps differently from the original, so the
        thresholds that keep false people out belong with its weights.

        Raises:
            ValueError: a field that does not exist or a value of the wrong kind.
        """
        if grouping is None:
            return cls()
        if not isinstance(grouping, dict):
            raise ValueError(f"grouping must be an object of PafConfig fields, got {grouping!r}")
        fields = {f.name: f.type for f in dataclasses.fields(cls)}
        unknown = sorted(set(grouping) - set(fields))
        if unknown:
            raise ValueError(f"unknown grouping field(s) {', '.join(unknown)} (known: {', '.join(fields)})")
        out = {}
        for k, v in grouping.items():
            kind = int if fields[k] in (int, "int") else float
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (kind is int and (v != int(v) or v < 1)):
                raise ValueError(f"grouping field {k} must be a finite number ≥ 0 (a whole number ≥ 1 for "
                                 f"counts), got {v!r}")
            out[k] = kind(v)
        return cls(**out)


def find_peaks(heatmaps: np.ndarray, threshold: float = 0.1, sigma: float = 1.0) -> list[np.ndarray]:
    """Find part candidates as local maxima of each heatmap.

    Args:
        heatmaps: float array (P, H, W), one map per part, values about [0, 1].
        threshold: minimum (unsmoothed) heatmap value of a peak.
        sigma: Gaussian smoothing (map pixels) applied before non-maximum suppression.

    Returns:
        P arrays of shape (n_p, 3): x, y (map pixels, with sub-pixel refinement by a
        quadratic fit through the 3x3 neighbourhood) and the heatmap value at the peak,
        in row-major order of the map.
    """
    hm = np.asarray(heatmaps, np.float32)
    n_parts, h, w = hm.shape
    # All parts at once, as one (H, W, P) image: OpenCV filters every channel alike (the same
    # numbers as one map at a time), and per-map calls cost more in Python than in filtering.
    hwc = np.ascontiguousarray(hm.transpose(1, 2, 0))
    sm = cv2.GaussianBlur(hwc, (0, 0), sigma).reshape(hwc.shape) if sigma > 0 else hwc   # (one map: OpenCV drops the axis)
    # A pixel is a peak when it equals the max of its 3x3 neighbourhood (ties: keep all,
    # nearby duplicates then lose the greedy limb matching to the best one). Replicating the
    # border adds no new value to a window, so the max is that of the pixels inside the map.
    dil = cv2.dilate(sm, _SQUARE3, borderType=cv2.BORDER_REPLICATE).reshape(hwc.shape)
    flat = np.flatnonzero(hwc > threshold)                 # few pixels: the rest is not looked at
    flat = flat[sm.ravel()[flat] >= dil.ravel()[flat]]
    ys, rest = np.divmod(flat, w * n_parts)
    xs, part = np.divmod(rest, n_parts)
    order = np.lexsort((xs, ys, part))                     # part-major, then row-major
    ys, xs, part = ys[order], xs[order], part[order]
    xm, xp = np.maximum(xs - 1, 0), np.minimum(xs + 1, w - 1)
    ym, yp = np.maximum(ys - 1, 0), np.minimum(ys + 1, h - 1)
    c = sm[ys, xs, part]
    dx = _quadratic_offset(sm[ys, xm, part], c, sm[ys, xp, part])
    dy = _quadratic_offset(sm[ym, xs, part], c, sm[yp, xs, part])
    found = np.stack([xs + dx, ys + dy, hwc[ys, xs, part]], axis=1).astype(np.float32)
    ends = np.cumsum(np.bincount(part, minlength=n_parts)).tolist()
    return [found[s:e] for s, e in zip([0, *ends[:-1]], ends)]


_SQUARE3 = np.ones((3, 3), np.uint8)


def _quadratic_offset(left: np.ndarray, centre: np.ndarray, right: np.ndarray) -> np.ndarray:
    denom = left - 2 * centre + right
    curved = denom < 0
    off = np.zeros_like(denom)
    np.divide(0.5 * (left - right), denom, out=off, where=curved)
    return np.clip(off, -0.5, 0.5)


def score_limb_candidates(
    cand_a: np.ndarray,
    cand_b: np.ndarray,
    paf_x: np.ndarray,
    paf_y: np.ndarray,
    cfg: PafConfig = PafConfig(),
) -> np.ndarray:
    """Score every (a, b) pair of candidates as a limb by the PAF line integral.

    Args:
        cand_a: (na, >=2) candidates of the limb's first part (x, y in map pixels).
        cand_b: (nb, >=2) candidates of its second part.
        paf_x, paf_y: (H, W) the limb's PAF components.

    Returns:
        (na, nb) float array: the mean PAF projection along the segment plus the length
        penalty min(0.5·H/|ab| − 1, 0); pairs that fail the support criterion, or have
        zero length, are −inf.
    """
    return score_limbs([(cand_a, cand_b, 0, 1)], np.stack([paf_x, paf_y]), cfg)[0]


def score_limbs(limbs: list[tuple[np.ndarray, np.ndarray, int, int]], pafs: np.ndarray,
                cfg: PafConfig = PafConfig()) -> list[np.ndarray]:
    """:func:`score_limb_candidates` of many limbs in one vectorised pass.

    Args:
        limbs: per limb (candidates of its first part (na, >=2), of its second (nb, >=2),
            its PAF's x channel, its y channel) — channels of ``pafs``.
        pafs: (C, H, W) PAF stack.

    Returns:
        per limb, its (na, nb) scores (the same numbers as one limb at a time).
    """
    h, w = pafs.shape[1:]
    sizes = [(len(a), len(b)) for a, b, _, _ in limbs]
    counts = [na * nb for na, nb in sizes]
    if sum(counts) == 0:
        return [np.full(s, -np.inf, np.float32) for s in sizes]
    # every (a, b) pair of every limb, flattened in each limb's (na, nb) row-major order
    a = np.concatenate([np.repeat(ca[:, :2], len(cb), axis=0) for ca, cb, _, _ in limbs]).astype(np.float32)
    b = np.concatenate([np.tile(cb[:, :2], (len(ca), 1)) for ca, cb, _, _ in limbs]).astype(np.float32)
    ch_x = np.repeat([cx for _, _, cx, _ in limbs], counts)
    ch_y = np.repeat([cy for _, _, _, cy in limbs], counts)
    d = b - a                                           # (N, 2)
    norm = np.linalg.norm(d, axis=1)                    # (N,)
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = d / norm[:, None]
        penalty = np.minimum(0.5 * h / norm - 1.0, 0.0)
    t = np.linspace(0.0, 1.0, cfg.num_samples, dtype=np.float32)
    pts = a[:, None, :] + t[None, :, None] * d[:, None, :]             # (N, S, 2)
    xi = np.clip(np.rint(pts[..., 0]).astype(np.int64), 0, w - 1)
    yi = np.clip(np.rint(pts[..., 1]).astype(np.int64), 0, h - 1)
    proj = pafs[ch_x[:, None], yi, xi] * unit[:, None, 0] + pafs[ch_y[:, None], yi, xi] * unit[:, None, 1]
    score = proj.mean(axis=1) + penalty
    support = (proj > cfg.paf_sample_threshold).mean(axis=1)
    ok = (norm > 1e-6) & (support >= cfg.paf_min_support) & (score > 0)
    flat = np.where(ok, score, -np.inf).astype(np.float32)
    ends = np.cumsum(counts).tolist()
    return [flat[s:e].reshape(shape) for s, e, shape in zip([0, *ends[:-1]], ends, sizes)]


def match_limbs(scores: np.ndarray) -> list[tuple[int, int, float]]:
    """Greedy bipartite matching: take pairs by decreasing score, each candidate once.

    Args:
        scores: (na, nb) from :func:`score_limb_candidates` (−inf = impossible).

    Returns:
        list of (index in a, index in b, score).
    """
    if scores.size == 0:
        return []
    flat = np.argsort(-scores, axis=None, kind="stable")
    used_a: set[int] = set()
    used_b: set[int] = set()
    out: list[tuple[int, int, float]] = []
    limit = min(scores.shape)
    for idx in flat:
        i, j = divmod(int(idx), scores.shape[1])
        s = float(scores[i, j])
        if not np.isfinite(s):
            break
        if i in used_a or j in used_b:
            continue
        used_a.add(i)
        used_b.add(j)
        out.append((i, j, s))
        if len(out) == limit:
            break
    return out


def group_people(
    heatmaps: np.ndarray, pafs: np.ndarray, cfg: PafConfig = PafConfig()
) -> list[tuple[np.ndarray, float]]:
    """Assemble people from COCO-18 part heatmaps and PAFs.

    Args:
        heatmaps: (18, H, W) part heatmaps in COCO-18 order (no background channel).
        pafs: (38, H, W) PAFs, channel pairs as in ``keypoints.LIMB_PAF_CHANNELS``.

    Returns:
        list of (keypoints (18, 3) in map pixels with the peak value as confidence,
        person score = mean over its parts of the peak and limb scores), ordered by
        decreasing score.
    """
    if heatmaps.shape[0] != NUM_COCO18 or pafs.shape[0] != 2 * len(LIMBS):
        raise ValueError(f"expected 18 heatmaps and 38 PAFs, got {heatmaps.shape[0]} and {pafs.shape[0]}")
    peaks = find_peaks(heatmaps, cfg.peak_threshold, cfg.peak_sigma)

    # Each person: part -> candidate index (-1 missing), plus the running score sum.
    people_parts: list[np.ndarray] = []
    people_score: list[float] = []

    all_scores = score_limbs([(peaks[pa], peaks[pb], cx, cy) for (pa, pb), (cx, cy) in zip(LIMBS, LIMB_PAF_CHANNELS)],
                             pafs, cfg)
    for k, ((pa, pb), scores) in enumerate(zip(LIMBS, all_scores)):
        for i, j, s in match_limbs(scores):
            owners = [n for n, parts in enumerate(people_parts) if parts[pa] == i or parts[pb] == j]
            if len(owners) == 1:
                n = owners[0]
                parts = people_parts[n]
                if parts[pb] != j:
                    if parts[pb] == -1:
                        parts[pb] = j
                        people_score[n] += float(peaks[pb][j, 2]) + s
                    # else: the person already has another pb (a redundant limb disagrees).
                if parts[pa] == -1:
                    parts[pa] = i
                    people_score[n] += float(peaks[pa][i, 2]) + s
            elif len(owners) == 2:
                n1, n2 = owners
                p1, p2 = people_parts[n1], people_parts[n2]
                if not np.any((p1 >= 0) & (p2 >= 0)):
                    # Disjoint fragments of one person joined by this limb: merge them.
                    merged = np.where(p1 >= 0, p1, p2)
                    people_parts[n1] = merged
                    people_score[n1] += people_score[n2] + s
                    del people_parts[n2], people_score[n2]
                else:
                    # Overlapping: attach the limb's free end to the owner of the other end,
                    # unless that keypoint already belongs to the other person.
                    for n, other in ((n1, n2), (n2, n1)):
                        parts, taken = people_parts[n], people_parts[other]
                        if parts[pa] == i and parts[pb] == -1 and taken[pb] != j:
                            parts[pb] = j
                            people_score[n] += float(peaks[pb][j, 2]) + s
                        elif parts[pb] == j and parts[pa] == -1 and taken[pa] != i:
                            parts[pa] = i
                            people_score[n] += float(peaks[pa][i, 2]) + s
            elif not owners and k < 17:
                # The two shoulder-ear links (k = 17, 18) only join existing people.
                parts = np.full(NUM_COCO18, -1, np.int64)
                parts[pa], parts[pb] = i, j
                people_parts.append(parts)
                people_score.append(float(peaks[pa][i, 2] + peaks[pb][j, 2]) + s)

    people: list[tuple[np.ndarray, float]] = []
    for parts, total in zip(people_parts, people_score):
        count = int((parts >= 0).sum())
        if count < cfg.min_parts or total / count < cfg.min_mean_score:
            continue
        kp = np.zeros((NUM_COCO18, 3), np.float32)
        for p in np.nonzero(parts >= 0)[0]:
            kp[p] = peaks[p][parts[p]]
        people.append((kp, total / count))
    people.sort(key=lambda t: -t[1])
    return people
