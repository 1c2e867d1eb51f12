"""Metrics.

- Pose twin metrics (the paper's DR and SmAP, and keypoint recall KR): :mod:`.pose`.
- Accuracy against ground truth (COCO OKS AP, PCK): :mod:`.groundtruth`.
- Image quality (SSEQ, Shadow Ratio, BRISQUE, PSNR, SSIM): :mod:`.quality`, :mod:`.sseq`.
"""

from .groundtruth import PckResult, coco_oks_ap, pck
from .pose import TwinCounts, keypoint_threshold, match_people, twin_counts
from .quality import brisque, psnr, shadow_ratio, sseq, ssim
from .sseq import sseq_features

__all__ = [
    "PckResult", "TwinCounts", "brisque", "coco_oks_ap", "keypoint_threshold", "match_people", "pck", "psnr",
    "shadow_ratio", "sseq", "sseq_features", "ssim", "twin_counts",
]
