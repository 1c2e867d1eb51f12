"""``shadowpose adapt``'s checks of its inputs, the cheap ones first (issue 41).

Every bad input is one :class:`~shadowpose.errors.InputError` line within 3 s: the checks
here import neither torch nor the film fit (importing torch alone takes 2 s on two CPU
cores), read no more of the footage than :data:`GLANCE_FRAMES` frames, and run before
:meth:`.adapt.Adapt.check` reads the whole footage:

- :func:`check_minutes`: ``--minutes`` above 0 and at most :data:`MAX_MINUTES`;
- :func:`glance_labels`: a ``--labels`` file that is missing, not COCO keypoints, names an
  image that is not there, lists footage frames (by path: the footage's folders are listed,
  its videos not opened), holds fewer than :data:`MIN_LABELLED_FRAMES` frames with a person
  PCK counts, or frames that look unfiltered;
- :func:`glance_footage`: footage paths that are not there or of no known kind, too few frames
  (when counting them is cheap), frames under :data:`MIN_FRAME_SIDE` pixels, and footage
  that looks unfiltered — the test the labels' frames get
  (:func:`shadowpose.film.unfiltered.unfiltered_share`, numpy) — refused, or warned
  of from :data:`UNFILTERED_WARN_SHARE`;
- :func:`check_empty_footage` (after the cheap ones: it runs the network): ``--empty`` footage,
  covered frames with nobody in view — frames in which the base network finds people are named
  in a warning (false people on the real film, or someone who walked in: the user looks);
  footage with people in every frame, or of fewer than two frames, is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..io import is_image_path, iter_image_paths, load_image
from ..film.unfiltered import FIT_LONG_SIDE, UNFILTERED_SHARE, fit_size, unfiltered_share
from ..io.files import not_there, resolved

#: ``--minutes`` at most this (24 h): a longer run gains nothing measured (the unknown-film
#: protocol's curve was flat from the 12th minute of training, docs/benchmarks/your-own-film.md),
#: and a typo (``--minutes 1e9``) is refused rather than started.
MAX_MINUTES = 24 * 60.0
#: Footage frames under this many pixels on their shorter side are refused: the pose network's
#: maps are an eighth of the frame and PCK counts people at least 60 px tall, so such a frame holds no
#: one to learn from, and the fit, which enlarges every frame to 256 px, would take the
#: enlargement's blur for the film's (24 random 8x8 images fitted a 3-layer film, issue 41).
MIN_FRAME_SIDE = 64
#: The frames looked at before the footage is read: images spread evenly over the footage's
#: images, and each video's first frames.
GLANCE_FRAMES = 40
#: Footage is refused when at least :data:`~shadowpose.film.unfiltered.UNFILTERED_SHARE` (70 %) of
#: those frames look unfiltered, as the labels' frames are, and warned of from this share:
#: clear photo sets measured 43–72 % (COCO 57–60 %, LSPET 43 %, SOTS rooms 72 %), one layer of
#: each of the three film models on them 0–40 % — so a light film's footage can warn, and clear
#: photos may pass silently below it (LSPET).
UNFILTERED_WARN_SHARE = 0.5
#: Without labelled photos: held-out --clear photos in which the original network finds people,
#: at least (so twice as many --clear photos), and the keypoint score that labels a part there.
MIN_JUDGED_PHOTOS, LABEL_SCORE = 8, 0.3
#: With --labels: at least this many labelled frames with a person PCK counts (6 labelled
#: keypoints, a box 60 px high); on 48 such photos the 95 % rule passed no worse network, on 17
#: or 31 it passed two worse ones of six (docs/benchmarks/your-own-film.md "Your own film"), so fewer than
#: RECOMMENDED_LABELLED is warned of.
MIN_LABELLED_FRAMES, RECOMMENDED_LABELLED = 10, 50
#: With --labels: frames listed with no person (no one in view) replace the fitted-film rooms
#: in the empty-room rule when there are at least this many (the user's room, the real film).
MIN_EMPTY_FRAMES = 5
#: ``--empty``: at most this many frames are read (spread evenly over the footage); half are held out
#: to judge the empty-room rule on, and fewer than MIN_EMPTY_FRAMES held out are warned of.
MAX_EMPTY_FRAMES = 60
#: PCK's count of a labelled person, as :func:`shadowpose.pose.train.prediction_counts` judges.
PCK_MIN_KEYPOINTS, PCK_MIN_BOX_HEIGHT = 6, 60


def check_minutes(minutes: float) -> None:
    """``--minutes``: a number above 0 and at most :data:`MAX_MINUTES`."""
    if not (isinstance(minutes, (int, float)) and math.isfinite(minutes) and 0 < minutes <= MAX_MINUTES):
        raise InputError(f"--minutes must be above 0 and at most {MAX_MINUTES:g} (24 h), got {minutes:g}")


# ---------------------------------------------------------------- --labels

@dataclass
class LabelsGlance:
    """What :func:`glance_labels` found: frames with a person PCK counts, and frames listed with no one."""

    judged: int
    labelled: int
    empty: int


def glance_labels(labels: Path, footage: Sequence[str], long_side: int) -> LabelsGlance:
    """The ``--labels`` file's problems, each one :class:`InputError` naming it, cheapest first:
    no such file, not COCO keypoints, a listed image not there (nothing decoded yet), a listed
    frame that is also footage (trained on: it would judge nothing), fewer than
    :data:`MIN_LABELLED_FRAMES` frames with a person PCK counts (at ``long_side``, as
    :func:`~.trainset.labels_file_samples` scales them), frames that look unfiltered."""
    from ..film.video import is_video_path
    from .formats import CocoGroundTruth

    labels = Path(labels)
    if not labels.is_file():
        raise InputError(f"{labels}: no such labels file (give COCO person keypoints of covered frames)")
    gt = CocoGroundTruth(labels)
    listed: list[tuple[int, Path]] = []
    for image_id, entry in gt.images.items():   # as labels_file_samples finds them
        name = str(entry.get("file_name", ""))
        image_path = next((p for p in (labels.parent / name, labels.parent / "images" / name) if p.is_file()), None)
        if not name or image_path is None:
            raise InputError(f"{labels}: image {name or image_id!r} not found next to it (nor under images/)")
        listed.append((image_id, image_path))
    # the footage's images, expanded as footage_index expands them (its videos are not opened)
    frames = {resolved(q) for p in map(Path, footage) if p.exists() and not is_video_path(p)
              for q in iter_image_paths([p])}
    both = [p for _, p in listed if resolved(p) in frames]
    if both:
        raise InputError(f"{labels}: {both[0]} is also footage ({len(both)} frame{'s' if len(both) != 1 else ''} in all); keep the labelled "
                         "frames out of FOOTAGE — adapt judges on them, and a frame trained on judges nothing")
    images = {image_id: load_image(p) for image_id, p in listed}   # a corrupt one: one line naming it
    people = {}
    for image_id, image in images.items():
        kp = [person.keypoints for person in gt.people(image_id)]
        scaled = np.array(kp, np.float32).reshape(-1, 18, 3)
        scaled[..., :2] *= min(1.0, long_side / max(image.shape[:2]))   # trainset._fit's scale
        people[image_id] = scaled
    judged = _frames_pck_counts(people)
    with_people = sum(bool(gt.annotations(i)) for i in images)
    if judged < MIN_LABELLED_FRAMES:
        raise InputError(f"{labels}: {judged} of {with_people} labelled frames hold a person PCK scores "
                         f"(6 labelled keypoints, a box 60 px high); adapt judges on at least {MIN_LABELLED_FRAMES} "
                         f"({RECOMMENDED_LABELLED} recommended)")
    share = unfiltered_share([fit_size(im) for im in images.values()])
    if share >= UNFILTERED_SHARE:
        raise InputError(f"{labels}: its frames look unfiltered ({share:.0%}); label frames of the camera "
                         "covered by its film")
    return LabelsGlance(judged, with_people, len(images) - with_people)


def _frames_pck_counts(people: dict[int, np.ndarray]) -> int:
    """How many frames hold a person PCK counts (:data:`PCK_MIN_KEYPOINTS` labelled keypoints, a
    box :data:`PCK_MIN_BOX_HEIGHT` px high), as :func:`~.train.prediction_counts` counts them."""
    from ..metrics.groundtruth import PckGroundTruth, pck

    gt = PckGroundTruth(people)
    return sum(pck(gt, {i: []}, min_keypoints=PCK_MIN_KEYPOINTS, min_box_height=PCK_MIN_BOX_HEIGHT).n_labelled > 0
               for i in people)


# ---------------------------------------------------------------- the footage, before it is read

@dataclass
class FootageGlance:
    """The frames :func:`glance_footage` looked at (at the fitting size), and the warnings."""

    frames: list[np.ndarray]
    warnings: list[str] = field(default_factory=list)


def glance_footage(footage: Sequence[str], min_frames: int, n: int = GLANCE_FRAMES) -> FootageGlance:
    """Look at up to ``n`` frames of the footage (images spread evenly over its images, and each
    video's first frames) before it is read; each problem one :class:`InputError`: a path that is
    not there or neither an image, a folder of images nor a video (as
    :func:`~shadowpose.film.footage.footage_index` says), a video that does not open or holds no
    frame, fewer than ``min_frames`` frames (where they were all counted: images, and videos
    shorter than their share of ``n``), an image that does not decode, frames under
    :data:`MIN_FRAME_SIDE` px, footage that looks unfiltered."""
    from ..film.video import is_video_path

    images: list[Path] = []
    videos: list[Path] = []
    for raw in footage:
        p = Path(raw)
        if not p.exists():
            raise InputError(not_there(p))
        if p.is_file() and is_video_path(p):
            videos.append(p)
        elif p.is_dir() or is_image_path(p):
            images += iter_image_paths([p])
        else:
            raise InputError(f"{p}: neither an image, a folder of images nor a video")
    per_video = max(min_frames, n // max(1, len(videos)))
    seen: list[tuple[str, tuple[int, int], np.ndarray]] = []   # (name, its height and width, at the fitting size)
    counted = len(images)
    complete = True   # every frame counted
    for path in videos:
        got = _first_frames(path, per_video)
        counted += len(got)
        complete &= len(got) < per_video
        seen += [(f"{path} frame {k}", shape, frame) for k, (shape, frame) in enumerate(got)]
    if complete and counted < min_frames:
        raise InputError(f"{', '.join(map(str, footage))}: {counted} frame{'s' if counted != 1 else ''}; "
                         f"adapt needs at least {min_frames} frames of covered footage")
    pick = np.unique(np.linspace(0, len(images) - 1, min(n, len(images))).round().astype(int)) if images else []
    seen = [(str(images[i]), *_sized(load_image(images[i]))) for i in pick] + seen
    if len(seen) > n:
        seen = [seen[i] for i in np.unique(np.linspace(0, len(seen) - 1, n).round().astype(int))]
    small = [(name, shape) for name, shape, _ in seen if min(shape) < MIN_FRAME_SIDE]
    if small:
        name, (h, w) = small[0]
        raise InputError(f"{name}: {w}x{h} pixels; adapt needs footage frames at least "
                         f"{MIN_FRAME_SIDE} px on the shorter side ({len(small)} of the {len(seen)} frames looked "
                         "at are smaller)")
    frames = [f for _, _, f in seen]
    share = unfiltered_share(frames)
    looks = (f"{share:.0%} of the {len(frames)} frames looked at have a near-black dark channel and sharp edges, "
             f"as clear photos have")
    if share >= UNFILTERED_SHARE:
        raise InputError(f"{', '.join(map(str, footage))}: looks unfiltered ({looks}); adapt needs footage of the "
                         "camera covered by its film")
    out = FootageGlance(frames)
    if share >= UNFILTERED_WARN_SHARE:
        out.warnings.append(f"the footage may be unfiltered ({looks}; refused from {UNFILTERED_SHARE:.0%}): "
                            "if the camera was not covered, stop — adapt would fit a film that is not there")
    small_fit = [shape for _, shape, _ in seen if max(shape) < FIT_LONG_SIDE]
    if small_fit:
        h, w = min(small_fit, key=max)
        out.warnings.append(f"{len(small_fit)} of the {len(seen)} footage frames looked at are smaller than the "
                            f"fit's {FIT_LONG_SIDE} px (the smallest {w}x{h}): enlarged, their blur is partly the "
                            "enlargement's, and the fitted film may come out heavier than yours")
    return out


def _sized(rgb: np.ndarray) -> tuple[tuple[int, int], np.ndarray]:
    return (int(rgb.shape[0]), int(rgb.shape[1])), fit_size(rgb)


def _first_frames(path: Path, k: int) -> list[tuple[tuple[int, int], np.ndarray]]:
    """A video's first ``k`` frames (their height and width, RGB at the fitting size), or an
    :class:`InputError` as the footage's reader says."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open as a video")
    out = []
    try:
        while len(out) < k:
            ok, bgr = cap.read()
            if not ok:
                break
            out.append(_sized(np.ascontiguousarray(bgr[:, :, ::-1])))
    finally:
        cap.release()
    if not out:
        raise InputError(f"{path}: no decodable frame")
    return out


@dataclass
class EmptyFootage:
    """``--empty``'s frames (at the trainer's size), their names, and the people the base network found in each."""

    names: list[str]
    frames: list[np.ndarray]
    found: list[int]
    warnings: list[str] = field(default_factory=list)

    @property
    def clean(self) -> int:
        return sum(1 for n in self.found if not n)


def check_empty_footage(empty: Sequence[str], footage: Sequence[str], base: str, long_side: int) -> EmptyFootage:
    """Read ``--empty`` (covered footage of the room with nobody in view) and find the frames in
    which the shipped ``base`` network sees people: named in a warning, and kept — in an empty
    room they are its false people, what the negatives are for and what the empty-room rule must
    count (leaving them out would judge the shipped network on the frames it gets right); all of
    them, or fewer than two frames, an :class:`InputError`. Footage given both as ``FOOTAGE`` and
    ``--empty`` is refused."""
    from ..film.footage import read_named_frames
    from . import create_estimator

    mine = {resolved(p) for p in footage}
    both = [str(p) for p in empty if resolved(p) in mine]
    if both:
        raise InputError(f"{both[0]}: given as FOOTAGE and as --empty; --empty is footage of the room with nobody "
                         "in view, apart from the footage adapt learns the film from")
    named = read_named_frames(empty, MAX_EMPTY_FRAMES, long_side=long_side, min_frames=1)
    estimator = create_estimator(base)
    found = [len(estimator.predict(frame)) for _, frame in named]
    out = EmptyFootage([n for n, _ in named], [f for _, f in named], found)
    with_people = [name for name, n in zip(out.names, found) if n]
    where = ", ".join(map(str, empty))
    if len(found) < 2:
        raise InputError(f"{where}: {len(found)} frame; --empty needs at least 2 (half train, half judge)")
    if out.clean == 0:
        raise InputError(f"{where}: the shipped {base} finds people in {len(with_people)} of its {len(found)} frames; "
                         "--empty takes covered footage of the room with nobody in view")
    if with_people:
        shown = ", ".join(with_people[:5]) + (f" and {len(with_people) - 5} more" if len(with_people) > 5 else "")
        out.warnings.append(f"--empty: the shipped {base} finds people in {len(with_people)} of {len(found)} frames "
                            f"({shown}): used as empty all the same (its false people); if someone is in view there, "
                            "take those frames out")
    if len(found) // 2 < MIN_EMPTY_FRAMES:
        out.warnings.append(f"--empty: {len(found)} frames, half of them judged: fewer than {MIN_EMPTY_FRAMES} judged "
                            "make the empty-room rule noisy (a few seconds more footage)")
    return out
