"""Metrics: accuracy against ground truth (OKS AP, PCK); more in later modules."""

from .groundtruth import PckResult, coco_oks_ap, pck

__all__ = ["PckResult", "coco_oks_ap", "pck"]
