"""Numbers reported by Xia, Tang, Hu & Hoffman, "Privacy-Preserving Pose Estimation for
Human-Robot Interaction", for side-by-side comparison in reports (never used in computation).

Keys: number of film layers. DR / SmAP are the paper's pose metrics on enhanced images.
The recommended Shadow Ratio range lives beside the metric (:data:`shadowpose.metrics.quality.RECOMMENDED_SR`).
"""

from ..metrics.quality import RECOMMENDED_SR  # noqa: F401  (re-exported: a number of the paper)

SSEQ_CLEAR = {1: 42.77, 2: 42.76, 3: 39.07}
SSEQ_SHADOW = {1: 52.61, 2: 58.48, 3: 57.76}
SHADOW_RATIO = {1: 0.230, 2: 0.368, 3: 0.478}

#: enhancer name in shadowpose → {layers: (DR, SmAP)} as reported.
POSE = {
    "minires": {2: (0.959, 0.901), 3: (0.954, 0.887)},
    "aodnet": {2: (0.730, 0.049), 3: (0.582, 0.062)},
    "mbllen": {2: (0.605, 0.069), 3: (0.531, 0.044)},
}
