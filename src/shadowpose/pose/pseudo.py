"""Confident pseudo-labels on the user's own covered footage (self-training for ``adapt``).

The footage has the user's real film and no labels. A *teacher that sees more than the
student* labels it: the shipped film network with test-time augmentation (the whole frame,
and its mirror image: :class:`~.openpose.OpenPoseEstimator`'s ``flip``), keeping only the
parts it is sure of (score ≥ ``PSEUDO_SCORE``) of people with at least ``PSEUDO_PARTS`` such
parts besides the neck; the student then sees random crops, sizes and mirror images of the
same frames (:class:`~.trainset.PoseFilmSamples` with ``Sample.covered``: no simulated film
on top). Selecting by confidence is what naive self-training lacked (10 minutes of the shipped
network learning its own mirror-averaged maps on every pixel lowered PCK, issue 31); pseudo-
labelling with a stronger (augmented) teacher and confidence thresholds follows FixMatch
(Sohn et al., NeurIPS 2020) and, for keypoints, Xie et al., "An Empirical Study of the
Collapsing Problem in Semi-Supervised 2D Human Pose Estimation" (ICCV 2021).

The labels file holds keypoints only, and each frame's SHA-256 so that a trainer reading the
footage again can tell it is the same footage: **no footage frame is written**.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import read_json, write_json
from .keypoints import NECK, NUM_COCO18
from .trainset import Sample

#: A pseudo-labelled part: the teacher's keypoint score at least this. The shipped film
#: network's scores are low on film (median 0.35 on the second film model's footage, 2
#: layers); its parts of score ≥ 0.3 were within PCK@0.1 of LSPET's labels 57 % of the time
#: through 2 simulated layers (all parts: 53 %; ≥ 0.5: 64 %, but then no person of that footage
#: keeps six parts).
PSEUDO_SCORE = 0.3
#: A pseudo-labelled person: at least this many confident parts besides the neck.
PSEUDO_PARTS = 6
#: Every this-many-th footage frame is held out of training (to judge agreement on).
HELD_OUT_EVERY = 5


def frame_digest(frame: np.ndarray) -> str:
    """SHA-256 of a frame's pixels and shape (identifies the frame; is not a copy of it)."""
    h = hashlib.sha256(str(frame.shape).encode())
    h.update(np.ascontiguousarray(frame).tobytes())
    return h.hexdigest()


def confident_people(people, min_score: float = PSEUDO_SCORE, min_parts: int = PSEUDO_PARTS) -> np.ndarray:
    """(P, 18, 3) float32 labels [x, y, 2] of the confident parts (others 0) of the people
    (:class:`~.keypoints.Person`) with at least ``min_parts`` confident parts besides the neck."""
    kept = []
    for person in people:
        kp = np.asarray(person.keypoints, np.float32)
        sure = kp[:, 2] >= min_score
        if np.delete(sure, NECK).sum() >= min_parts:
            kept.append(np.where(sure[:, None], np.c_[kp[:, :2], np.full(len(kp), 2.0, np.float32)], 0.0))
    return np.stack(kept).astype(np.float32) if kept else np.zeros((0, NUM_COCO18, 3), np.float32)


def label_footage(frames: Sequence[np.ndarray], estimator, progress=None) -> list[dict]:
    """Per frame ``{"sha256", "people"}`` (confident people as nested lists), by ``estimator``
    (an :class:`~.openpose.OpenPoseEstimator`, usually with ``flip=True``)."""
    out = []
    for i, frame in enumerate(frames):
        people = confident_people(estimator.predict(frame))
        out.append({"sha256": frame_digest(frame), "people": np.round(people, 2).tolist()})
        if progress is not None and (i + 1) % 20 == 0:
            progress(f"pseudo-labels: {i + 1}/{len(frames)} frames")
    return out


def write_labels(path: Path, footage: Sequence[str], max_frames: int, long_side: int, labels: list[dict],
                 **about) -> None:
    """The labels file: where the footage is and how its frames were read, and each frame's labels."""
    write_json(path, {"footage": [str(p) for p in footage], "max_frames": int(max_frames),
                      "long_side": int(long_side), "held_out_every": HELD_OUT_EVERY, "frames": labels, **about},
               indent=None)


def labelled_frames(doc: dict, part: str = "train") -> list[int]:
    """The indices of a labels file's frames in ``part`` (see :func:`footage_samples`), from the
    labels alone (no frame is read)."""
    every = int(doc["held_out_every"])
    return [i for i, entry in enumerate(doc["frames"])
            if entry["people"] and ((i % every == every - 1) == (part == "held_out"))]


def footage_samples(labels_path: str | Path, part: str = "train") -> list[Sample]:
    """The labelled footage frames as covered samples: ``part="train"`` the frames the trainer
    may see (those with a confident person, every ``held_out_every``-th frame left out),
    ``"held_out"`` the held-out frames with one. The frames are read again from the footage
    the labels file names and checked against its checksums.

    Raises:
        InputError: the labels file is not one, or the footage changed since it was labelled.
    """
    doc, frames, people = _checked_frames(labels_path)
    return [Sample(frames[i], people[i], f"footage{i}", covered=True) for i in labelled_frames(doc, part)]


#: ``adapt --empty``: every this-many-th empty frame is held out of training, to judge the
#: empty-room rule on (the real film, frames no candidate learned).
EMPTY_HELD_OUT_EVERY = 2


def write_empty_frames(path: Path, footage: Sequence[str], max_frames: int, long_side: int,
                       frames: Sequence[np.ndarray], found: Sequence[int], **about) -> None:
    """The file of ``adapt --empty``'s frames (checksums and the people the base network found
    in each), in the labels file's format: no frame is written."""
    write_json(path, {"footage": [str(p) for p in footage], "max_frames": int(max_frames), "long_side": int(long_side),
                      "held_out_every": EMPTY_HELD_OUT_EVERY, "empty": True,
                      "frames": [{"sha256": frame_digest(f), "people": [], "found": int(n)}
                                 for f, n in zip(frames, found)], **about}, indent=None)


def empty_samples(path: str | Path, part: str = "train") -> list[Sample]:
    """The frames of an empty-frames file (:func:`write_empty_frames`) as covered samples with
    nobody in view (their target: no person; the frames in which the base network found people
    too — in an empty room those are its false people): ``part="train"`` all but every
    ``held_out_every``-th of them, ``"held_out"`` those."""
    doc, frames, _ = _checked_frames(path)
    every = int(doc["held_out_every"])
    chosen = [i for i in range(len(frames)) if (i % every == every - 1) == (part == "held_out")]
    return [Sample(frames[i], np.zeros((0, NUM_COCO18, 3), np.float32), f"empty{i}", covered=True, empty=True)
            for i in chosen]


def _checked_frames(labels_path: str | Path) -> tuple[dict, list[np.ndarray], list[np.ndarray]]:
    """A labels file, its footage's frames read again (checked against the file's checksums)
    and each frame's people."""
    from ..film.footage import read_frames

    path = Path(labels_path)
    doc = read_json(path)
    try:
        footage, entries = doc["footage"], doc["frames"]
        frames = read_frames(footage, int(doc["max_frames"]), long_side=int(doc["long_side"]), min_frames=1)
        int(doc["held_out_every"])   # checked here, read by labelled_frames
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not a footage labels file ({exc})") from None
    if len(frames) != len(entries):
        raise InputError(f"{path}: labels {len(entries)} frames, the footage has {len(frames)} now; label it again")
    people = []
    for i, (frame, entry) in enumerate(zip(frames, entries)):
        try:
            digest = entry["sha256"]
            people.append(np.asarray(entry["people"], np.float32).reshape(-1, NUM_COCO18, 3))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{path}: frame entry {i} is malformed ({exc})") from None
        if frame_digest(frame) != digest:
            raise InputError(f"{path}: frame {i} of {', '.join(footage)} changed since it was labelled; label it again")
    return doc, frames, people
