"""What a body's size is, before it is seen: the priors the distance and the head's yaw come from.

Segment lengths are fractions of stature between the joint centres that the keypoints mark
(Drillis & Contini 1966, "Body segment parameters", the proportions biomechanics uses;
shoulder width is the distance between the shoulder joints, not the bony breadth). Stature:
adults, men and women pooled (mean 1.70 m, sd 0.09 m: NCD-RisC 2016 gives 1.62-1.78 m for the
two sexes' means across high-income countries); each segment varies about its proportion by
:data:`PROPORTION_SD` of its length. Children and wheelchair users are outside these priors:
their distances come out too far (docs/SIGNALS.md).
"""

from __future__ import annotations

STATURE_M, STATURE_SD_M = 1.70, 0.09
#: the spread of one segment's length about its share of stature (relative sd)
PROPORTION_SD = 0.04

#: COCO-18 keypoints (see :data:`shadowpose.pose.keypoints.COCO18_NAMES`)
NOSE, NECK, R_SHOULDER, R_ELBOW, R_WRIST, L_SHOULDER, L_ELBOW, L_WRIST = range(8)
R_HIP, R_KNEE, R_ANKLE, L_HIP, L_KNEE, L_ANKLE, R_EYE, L_EYE, R_EAR, L_EAR = range(8, 18)

#: length cues: name → (keypoints at one end, keypoints at the other, share of stature); an
#: end of several keypoints is their midpoint. Every cue is shortened by foreshortening, never
#: lengthened, which is how :func:`shadowpose.signals.position.estimate_depth` picks among them.
SEGMENTS: dict[str, tuple[tuple[int, ...], tuple[int, ...], float]] = {
    "torso": ((R_SHOULDER, L_SHOULDER), (R_HIP, L_HIP), 0.288),      # shoulder joints to hip joints
    "shoulders": ((R_SHOULDER,), (L_SHOULDER,), 0.210),
    "right_upper_arm": ((R_SHOULDER,), (R_ELBOW,), 0.186),
    "left_upper_arm": ((L_SHOULDER,), (L_ELBOW,), 0.186),
    "right_forearm": ((R_ELBOW,), (R_WRIST,), 0.146),
    "left_forearm": ((L_ELBOW,), (L_WRIST,), 0.146),
    "right_thigh": ((R_HIP,), (R_KNEE,), 0.245),
    "left_thigh": ((L_HIP,), (L_KNEE,), 0.245),
    "right_shank": ((R_KNEE,), (R_ANKLE,), 0.246),
    "left_shank": ((L_KNEE,), (L_ANKLE,), 0.246),
    "right_eye_ear": ((R_EYE,), (R_EAR,), 0.047),
    "left_eye_ear": ((L_EYE,), (L_EAR,), 0.047),
}
TORSO_M = SEGMENTS["torso"][2] * STATURE_M
SHOULDERS_M = SEGMENTS["shoulders"][2] * STATURE_M
ARM_M = (SEGMENTS["right_upper_arm"][2] + SEGMENTS["right_forearm"][2]) * STATURE_M
#: how far a keypoint seen through the film strays, in torso lengths (sd in x and in y): what
#: `run`'s network does at 2 layers on people 20-40 px tall in its input (0.057; 0.03-0.10 from
#: 1 to 3 layers: benchmarks/signals/keypoint_noise.py). The depth and yaw weigh their cues by it;
#: chosen from that measurement, and 0.03-0.08 gave distance errors within 1.5 points of each
#: other (benchmarks/signals/geometry.py, seed 0)
KEYPOINT_SD_TORSO = 0.06
#: the ankle keypoint's height above the floor when standing (m)
ANKLE_HEIGHT_M = 0.08

#: the head seen from above, facing the camera (yaw 0): (x to the image's right, z away from the
#: camera) in metres from the midpoint of the ears, for nose, right eye, left eye, right ear, left ear
HEAD_POINTS = (NOSE, R_EYE, L_EYE, R_EAR, L_EAR)
HEAD_TEMPLATE_M = ((0.0, -0.105), (-0.032, -0.080), (0.032, -0.080), (-0.075, 0.0), (0.075, 0.0))
#: the outward direction of each of those points' surface (x, z): which of them the camera can see
HEAD_NORMALS = ((0.0, -1.0), (0.0, -1.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 0.0))
