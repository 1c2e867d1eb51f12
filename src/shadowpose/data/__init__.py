"""Data: the fixed COCO split (:mod:`.split`), datasets of clear / film image pairs
(:mod:`.pairs`), and the registration of a rig's two views (:mod:`.registration`)."""

from .pairs import Pair, PairFolder, ResidePairs, RigPairs, open_pairs
from .registration import Registration, register
from .split import SPLITS, TEST_SPLIT_MODULUS, coco_id_from_name, in_split, split_of

__all__ = ["SPLITS", "TEST_SPLIT_MODULUS", "Pair", "PairFolder", "Registration", "ResidePairs", "RigPairs",
           "coco_id_from_name", "in_split", "open_pairs", "register", "split_of"]
