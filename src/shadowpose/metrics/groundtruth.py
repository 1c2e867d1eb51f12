"""Accuracy of a pose estimator against COCO ground truth: OKS AP and PCK.

- OKS AP: COCO's keypoint average precision (object keypoint similarity averaged over
  thresholds 0.50:0.05:0.95), computed by pycocotools' ``COCOeval`` (Lin et al., ECCV 2014;
  Ronchi & Perona, ICCV 2017).
- PCK (percentage of correct keypoints; Yang & Ramanan, TPAMI 2013): a labelled keypoint
  counts as correct if the matched detection has that part within ``alpha`` × the larger
  side of the person's ground-truth box. People are matched one-to-one (Hungarian
  assignment maximising the number of correct keypoints); an unmatched person's keypoints
  are all wrong. By default only people with ≥ 10 labelled keypoints and a box at least
  120 px high are scored, so PCK measures localisation on clearly visible people.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..pose.formats import CocoGroundTruth, to_coco_results
from ..pose.keypoints import Person, coco18_to_coco17


def coco_oks_ap(gt: CocoGroundTruth, predictions: Mapping[int, Sequence[Person]]) -> dict[str, float]:
    """COCO keypoint AP of ``predictions`` (image id → people) on those images.

    Returns:
        dict with ``ap`` (AP@[.50:.95]), ``ap50``, ``ap75``, ``ap_m``, ``ap_l``, ``ar``;
        AP is 0 when there are no detections at all.
    """
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    image_ids = sorted(int(i) for i in predictions)
    results = to_coco_results((i, predictions[i]) for i in image_ids)
    keys = ("ap", "ap50", "ap75", "ap_m", "ap_l", "ar")
    if not results:
        return dict.fromkeys(keys, 0.0)
    with contextlib.redirect_stdout(io.StringIO()):  # pycocotools prints progress
        coco_gt = COCO()
        coco_gt.dataset = gt.data
        coco_gt.createIndex()
        coco_dt = coco_gt.loadRes(results)
        ev = COCOeval(coco_gt, coco_dt, "keypoints")
        ev.params.imgIds = image_ids
        ev.params.catIds = [1]   # people: a file's other categories have no keypoints
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    s = ev.stats
    return {"ap": float(s[0]), "ap50": float(s[1]), "ap75": float(s[2]), "ap_m": float(s[3]),
            "ap_l": float(s[4]), "ar": float(s[5])}


@dataclass
class PckResult:
    """PCK over a set of images.

    Attributes:
        pck: n_correct / n_labelled.
        n_correct: labelled keypoints found within the threshold.
        n_labelled: labelled keypoints of the scored people.
        n_people: scored people; n_matched: of them matched to a detection.
        n_reported: keypoints the matched detections report where their person has a label;
            precision = n_correct / n_reported (the share of those reports that are right: a
            network that guesses parts it cannot see loses precision, not PCK).
        mean_offset: mean (x, y) of detection − ground truth over the correct keypoints
            (a systematic offset shows a coordinate-mapping error).
    """

    pck: float
    n_correct: int
    n_labelled: int
    n_people: int
    n_matched: int
    mean_offset: tuple[float, float]
    n_reported: int = 0
    precision: float = 0.0


class PckGroundTruth:
    """Labelled people that are not a COCO file (e.g. LSPET joints), for :func:`pck`.

    Args:
        people: image id → (P, 18, 3) COCO-18 keypoints (v > 0: labelled); each person's box
            is the box around its labelled keypoints.
    """

    def __init__(self, people: Mapping[int, np.ndarray]) -> None:
        self._anns: dict[int, list[dict]] = {}
        for image_id, kps in people.items():
            for kp in np.asarray(kps, np.float32).reshape(-1, 18, 3):
                lab = kp[kp[:, 2] > 0]
                if not len(lab):
                    continue
                x0, y0 = lab[:, :2].min(axis=0)
                x1, y1 = lab[:, :2].max(axis=0)
                self._anns.setdefault(int(image_id), []).append({
                    "keypoints": coco18_to_coco17(kp).reshape(-1).tolist(),
                    "bbox": [float(x0), float(y0), float(x1 - x0), float(y1 - y0)], "iscrowd": 0})

    def annotations(self, image_id: int) -> list[dict]:
        return self._anns.get(int(image_id), [])


def pck(
    gt: CocoGroundTruth,
    predictions: Mapping[int, Sequence[Person]],
    alpha: float = 0.1,
    min_keypoints: int = 10,
    min_box_height: float = 120.0,
) -> PckResult:
    """PCK@``alpha`` of ``predictions`` (image id → people) against COCO ground truth.

    Only non-crowd people with at least ``min_keypoints`` labelled keypoints and a box at
    least ``min_box_height`` px high are scored; the threshold of each person is
    ``alpha`` × max(box width, box height). Keypoints are compared in COCO-17.
    """
    n_correct = n_labelled = n_people = n_matched = n_reported = 0
    offsets: list[np.ndarray] = []
    for image_id, dets in predictions.items():
        targets = []
        for a in gt.annotations(image_id):
            kp = np.asarray(a["keypoints"], np.float32).reshape(17, 3)
            x, y, w, h = a["bbox"]
            if a.get("iscrowd", 0) or (kp[:, 2] > 0).sum() < min_keypoints or h < min_box_height:
                continue
            targets.append((kp, alpha * max(w, h)))
        if not targets:
            continue
        det17 = [coco18_to_coco17(d.keypoints) for d in dets]
        # correct[i, j, k]: keypoint k of target i is found by detection j within threshold.
        correct = np.zeros((len(targets), len(det17), 17), bool)
        reported = np.zeros_like(correct)
        for i, (kp, thr) in enumerate(targets):
            for j, d in enumerate(det17):
                dist = np.hypot(d[:, 0] - kp[:, 0], d[:, 1] - kp[:, 1])
                reported[i, j] = (kp[:, 2] > 0) & (d[:, 2] > 0)
                correct[i, j] = reported[i, j] & (dist <= thr)
        n_people += len(targets)
        n_labelled += int(sum((kp[:, 2] > 0).sum() for kp, _ in targets))
        if det17:
            rows, cols = linear_sum_assignment(-correct.sum(axis=2))
            for i, j in zip(rows, cols):
                hits = correct[i, j]
                if hits.any():
                    n_matched += 1
                    n_correct += int(hits.sum())
                    n_reported += int(reported[i, j].sum())
                    offsets.append((det17[j][hits, :2] - targets[i][0][hits, :2]))
    off = np.concatenate(offsets).mean(axis=0) if offsets else np.zeros(2)
    return PckResult(
        pck=n_correct / n_labelled if n_labelled else 0.0,
        n_correct=n_correct, n_labelled=n_labelled, n_people=n_people, n_matched=n_matched,
        n_reported=n_reported, precision=n_correct / n_reported if n_reported else 0.0,
        mean_offset=(float(off[0]), float(off[1])),
    )
