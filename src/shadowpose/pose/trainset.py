"""Training samples for the film-adapted pose network: photos (with keypoints where they
are labelled) through freshly sampled film of random severity.

A sample is made from a generator seeded by (seed, epoch, index) only — the basis of exact
resumption, as in :mod:`shadowpose.enhance.trainset`:

1. the photo at a random size (long side ``long_side`` = (low, high) px), and with
   probability ``small_person_prob`` shrunk a further 2–3 times (the paper's 4 m case: far
   people) onto a canvas of the photo's mean colour;
2. a random horizontal flip (labelled keypoints flipped and their left/right swapped);
3. a film of ``layers`` (0 = the camera alone) of a family drawn with ``families``' weights
   (:class:`shadowpose.film.families.FamilySampler`; by default the default simulator alone at
   a severity drawn from ``severity``, :func:`shadowpose.film.severity_ranges`), or drawn from
   ``ranges`` (a fitted film spec's),
   rendered on the whole canvas, as a camera would see it (none on a covered footage frame:
   it has the user's real film already);
4. with probability ``camera_degrade``, the film image once more through a generic camera
   (:func:`degrade_camera`: blur, lost resolution, noise, JPEG at random strengths) —
   domain randomisation beyond the film model, so the network does not learn the
   simulator's own habits;
5. the same random ``crop`` x ``crop`` window of the film and the clear image, and the
   ground-truth heatmaps of the labelled keypoints in it at the network's stride.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from ..checks import check_image
from ..data import coco_id_from_name, in_split
from ..errors import InputError
from ..film import FilmRanges, simulate
from ..film.families import FamilySampler
from ..io import iter_image_paths, load_image, read_json
from ..io.files import resolved
from .formats import CocoGroundTruth
from .keypoints import FLIP_COCO18_INDEX, NUM_COCO18
from .openpose import MAP_OFFSET, NET_STRIDE

#: σ (network-input pixels) of a ground-truth keypoint's Gaussian; the original network's
#: peaks have about this width.
GT_SIGMA = 7.0

#: The COCO-18 index of each LSP joint, in LSP's order (head top has no COCO-18 part).
LSP_TO_COCO18_INDEX: tuple[int, ...] = (10, 9, 8, 11, 12, 13, 4, 3, 2, 5, 6, 7, 1, -1)
LSP_JOINT_NAMES = ("right_ankle", "right_knee", "right_hip", "left_hip", "left_knee", "left_ankle",
                   "right_wrist", "right_elbow", "right_shoulder", "left_shoulder", "left_elbow",
                   "left_wrist", "neck", "head_top")


#: :func:`degrade_camera`'s ranges: Gaussian blur σ (px), down-scaling factor, noise σ (8-bit
#: code values), JPEG quality. Generic camera degradations in the manner of Real-ESRGAN's
#: synthetic pipeline (Wang et al., ICCVW 2021), drawn uniformly.
CAMERA_BLUR_SIGMA = (0.0, 1.5)
CAMERA_DOWNSCALE = (1.0, 2.0)
CAMERA_NOISE = (0.0, 4.0)
CAMERA_JPEG_QUALITY = (40, 95)


def degrade_camera(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``rgb`` (HxWx3 uint8) through a random generic camera: a Gaussian blur, a down- and
    up-scaling (lost resolution), Gaussian noise on the 8-bit signal and JPEG, each at a
    strength drawn from the ``CAMERA_*`` ranges. Returns HxWx3 uint8 of the same size."""
    check_image(rgb, "rgb", min_size=8)
    h, w = rgb.shape[:2]
    out = rgb
    sigma = rng.uniform(*CAMERA_BLUR_SIGMA)
    if sigma > 0.3:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    factor = rng.uniform(*CAMERA_DOWNSCALE)
    if factor > 1.05:
        small = cv2.resize(out, (max(8, round(w / factor)), max(8, round(h / factor))), interpolation=cv2.INTER_AREA)
        out = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    noise = rng.normal(0.0, rng.uniform(*CAMERA_NOISE), out.shape)
    out = np.clip(out + noise, 0, 255).astype(np.uint8)
    quality = int(rng.integers(CAMERA_JPEG_QUALITY[0], CAMERA_JPEG_QUALITY[1] + 1))
    ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("OpenCV could not JPEG-encode the image")
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


#: tags of a sample's random streams ([seed, tag, epoch, index]): the sample itself, the
#: generic camera and the film family, which have their own so that runs without them draw what
#: they always drew.
#: (The epoch sampler's [seed, 7919, epoch] is a different stream: its seed has 3 entries.)
SAMPLE_STREAM = 104729
CAMERA_STREAM = 7919
FAMILY_STREAM = 6007


@dataclass
class Sample:
    """A training photo (at most ``long_side`` px) and its labelled people.

    ``people`` is (P, 18, 3) COCO-18 keypoints (v > 0: labelled) in the photo's pixels, or
    None when the photo has no labels (the teacher alone supervises it). ``covered``: the
    image is a frame of covered footage already (the user's film): no film is simulated on
    it, and its dense targets come from the network being adapted (:mod:`.pseudo`). ``empty``: a
    covered frame with nobody in view (``adapt --empty``): its target is no person anywhere.
    """

    image: np.ndarray
    people: np.ndarray | None
    name: str
    covered: bool = False
    empty: bool = False


def _fit(img: np.ndarray, long_side: int) -> tuple[np.ndarray, float]:
    s = min(1.0, long_side / max(img.shape[:2]))
    if s < 1.0:
        img = cv2.resize(img, (round(img.shape[1] * s), round(img.shape[0] * s)), interpolation=cv2.INTER_AREA)
    return img, s


def coco_samples(root: str | Path, long_side: int, split: str = "train") -> list[Sample]:
    """The photos of a COCO folder (``images/`` + ``person_keypoints.json``) in ``split``."""
    root = Path(root)
    gt = CocoGroundTruth(root / "person_keypoints.json")
    out = []
    for p in iter_image_paths([root / "images"]):
        image_id = gt.image_id_by_name.get(p.name)
        if image_id is None or not in_split(image_id, split):
            continue
        out.append(_coco_sample(gt, image_id, p, long_side, p.name))
    return out


def _coco_sample(gt: CocoGroundTruth, image_id: int, path: Path, long_side: int, name: str) -> Sample:
    """One photo of a COCO file at most ``long_side`` pixels, its people's keypoints scaled with it."""
    img, s = _fit(load_image(path), long_side)
    people = [person.keypoints for person in gt.people(image_id)]
    kp = np.stack(people).astype(np.float32) if people else np.zeros((0, NUM_COCO18, 3), np.float32)
    kp[..., :2] *= s
    return Sample(img, kp, name)


def labels_file_samples(path: str | Path, long_side: int) -> tuple[list[Sample], list[Sample]]:
    """The images of a COCO person-keypoints file (any folder layout: each ``file_name``
    relative to the file's folder, else to its ``images/``), at most ``long_side`` pixels:
    (those with person annotations, labelled; those with none: no one in view, as COCO's
    images without people). A listed image that is missing or does not decode is an
    :class:`InputError` naming it."""
    path = Path(path)
    gt = CocoGroundTruth(path)
    out, empty = [], []
    for image_id, entry in gt.images.items():
        name = str(entry.get("file_name", ""))
        candidates = [path.parent / name, path.parent / "images" / name]
        image_path = next((p for p in candidates if p.is_file()), None)
        if not name or image_path is None:
            raise InputError(f"{path}: image {name or image_id!r} not found next to it (nor under images/)")
        sample = _coco_sample(gt, image_id, image_path, long_side, str(image_path))
        (out if gt.annotations(image_id) else empty).append(sample)
    return out, empty


def lspet_people(joints_xyv: Sequence[Sequence[float]]) -> np.ndarray:
    """LSP's 14 joints [x, y, visible] → (1, 18, 3) COCO-18 (v = 1 for a labelled joint).

    LSPET marks occluded joints visible = 0 but still gives their position; those count as
    unlabelled here (the AMT labels of occluded joints are guesses).
    """
    j = np.asarray(joints_xyv, np.float32)
    if j.shape != (14, 3):
        raise ValueError(f"LSP joints must be 14 x [x, y, visible], got shape {j.shape}")
    kp = np.zeros((NUM_COCO18, 3), np.float32)
    for src, dst in enumerate(LSP_TO_COCO18_INDEX):
        if dst >= 0 and j[src, 2] > 0:
            kp[dst] = (j[src, 0], j[src, 1], 1.0)
    return kp[None]


def lspet_samples(root: str | Path, long_side: int, holdout_every: int = 25,
                  part: str = "train") -> list[Sample]:
    """The photos of an LSPET folder (``images/`` + ``joints.json``): ``part="train"``
    leaves out every ``holdout_every``-th photo, ``part="val"`` is those photos."""
    root = Path(root)
    doc = read_json(root / "joints.json")
    if not isinstance(doc, dict) or not isinstance(doc.get("images"), list):
        raise InputError(f"{root / 'joints.json'}: not an LSPET joints file (needs an 'images' list)")
    out = []
    for k, entry in enumerate(doc["images"]):
        if (k % holdout_every == holdout_every - 1) != (part == "val"):
            continue
        try:
            people = lspet_people(entry["joints_xyv"])
            path = root / "images" / entry["file_name"]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{root / 'joints.json'}: image entry {k} is malformed ({exc})") from None
        img, s = _fit(load_image(path), long_side)
        people[..., :2] *= s
        out.append(Sample(img, people, path.name))
    return out


def folder_samples(dirs: Sequence[str | Path], long_side: int, exclude_test_split_of: Sequence[str | Path] = ()
                   ) -> list[Sample]:
    """Unlabelled photos of ``dirs`` (COCO test-split photos dropped from the folders in
    ``exclude_test_split_of``)."""
    guarded = {resolved(d) for d in exclude_test_split_of}
    out = []
    for p in iter_image_paths(dirs):
        if resolved(p.parent) in guarded:
            image_id = coco_id_from_name(p)
            if image_id is None or not in_split(image_id, "train"):
                continue
        out.append(Sample(_fit(load_image(p), long_side)[0], None, p.name))
    return out


def negative_samples(dirs: Sequence[str | Path], long_side: int, repeat: int = 1) -> list[Sample]:
    """Photos without people (hard negatives: a false peak there is never a guessed part),
    labelled as holding no one, each ``repeat`` times; a photo whose file name is a number
    divisible by 5 (RESIDE's scene ids, COCO's ids) is left out, for evaluation as in the
    COCO split (:mod:`shadowpose.data.split`)."""
    out = []
    for p in iter_image_paths(dirs):
        image_id = coco_id_from_name(p)
        if image_id is not None and not in_split(image_id, "train"):
            continue
        sample = Sample(_fit(load_image(p), long_side)[0], np.zeros((0, NUM_COCO18, 3), np.float32), p.name)
        out.extend([sample] * repeat)
    return out


def video_samples(paths: Sequence[str | Path], long_side: int, every: int = 15) -> list[Sample]:
    """Every ``every``-th frame of each video, unlabelled."""
    out = []
    for path in paths:
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            raise InputError(f"{path}: cannot open the video")
        k = 0
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            if k % every == 0:
                out.append(Sample(_fit(np.ascontiguousarray(bgr[:, :, ::-1]), long_side)[0], None,
                                  f"{Path(path).stem}_{k:05d}"))
            k += 1
        cap.release()
        if k == 0:
            raise InputError(f"{path}: no decodable frame")
    return out


def gt_heatmaps(people: np.ndarray, height: int, width: int, sigma: float = GT_SIGMA) -> np.ndarray:
    """(18, height/8, width/8) float32 Gaussian part maps (max over people) of (P, 18, 3)
    keypoints in network-input pixels; map cell c's centre is input pixel 8c + MAP_OFFSET."""
    h, w = height // NET_STRIDE, width // NET_STRIDE
    ys = NET_STRIDE * np.arange(h, dtype=np.float32) + MAP_OFFSET
    xs = NET_STRIDE * np.arange(w, dtype=np.float32) + MAP_OFFSET
    maps = np.zeros((NUM_COCO18, h, w), np.float32)
    for kp in people:
        for k in np.nonzero(kp[:, 2] > 0)[0]:
            gy = np.exp(-((ys - kp[k, 1]) ** 2) / (2 * sigma ** 2))
            gx = np.exp(-((xs - kp[k, 0]) ** 2) / (2 * sigma ** 2))
            np.maximum(maps[k], gy[:, None] * gx[None, :], out=maps[k])
    return maps


class PoseFilmSamples(torch.utils.data.Dataset):
    """Items ``(film, clear, gt_maps, has_gt, covered, empty)``: (3, crop, crop) float RGB in [0, 1]
    twice, (18, crop/8, crop/8) ground-truth part maps, whether the photo is labelled, and
    whether it is a covered footage frame (then film and clear are the same crop of it), and
    whether that frame is one with nobody in view (its target: no person).

    Index with ``(epoch, i)`` (:class:`shadowpose.runs.EpochBatchSampler`).
    See the module docstring for what an item is.
    """

    def __init__(self, samples: Sequence[Sample], crop: int = 224, long_side: tuple[int, int] = (320, 480),
                 layers: Sequence[int] = (0, 1, 2, 3), severity: tuple[float, float] = (1.0, 1.0),
                 small_person_prob: float = 0.25, seed: int = 0, camera_degrade: float = 0.0,
                 ranges: FilmRanges | None = None, families: FamilySampler | None = None) -> None:
        if crop % 16:
            raise ValueError(f"crop must be a multiple of 16, got {crop}")
        self.samples = list(samples)
        self.crop, self.long_side, self.layers = int(crop), tuple(long_side), tuple(layers)
        self.severity, self.small_person_prob, self.seed = tuple(severity), float(small_person_prob), int(seed)
        self.camera_degrade = float(camera_degrade)
        self.ranges = ranges   # a fitted film's ranges (film spec) instead of the families'
        # the film families (default: the default simulator alone, at the severities given)
        self.families = families or FamilySampler({"default": 1.0}, {"default": {"severity": list(self.severity)}})

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, key: tuple[int, int]):
        epoch, i = key
        rng = np.random.default_rng([self.seed, SAMPLE_STREAM, int(epoch), int(i)])
        sample = self.samples[i]
        img = sample.image
        people = sample.people.copy() if sample.people is not None else np.zeros((0, NUM_COCO18, 3), np.float32)
        # 1. size, and far people on a mean-colour canvas
        s = rng.uniform(*self.long_side) / max(img.shape[:2])
        small = rng.uniform() < self.small_person_prob
        shrink = rng.uniform(1 / 3, 1 / 2)
        h, w = img.shape[:2]
        canvas_wh = (max(self.crop, round(w * s)), max(self.crop, round(h * s)))
        if small:
            s *= shrink
        size = (max(1, round(w * s)), max(1, round(h * s)))
        scaled = cv2.resize(img, size, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
        canvas = np.empty((canvas_wh[1], canvas_wh[0], 3), np.uint8)
        canvas[:] = img.reshape(-1, 3).mean(axis=0).astype(np.uint8)
        ox = int(rng.integers(0, canvas_wh[0] - size[0] + 1))
        oy = int(rng.integers(0, canvas_wh[1] - size[1] + 1))
        canvas[oy:oy + size[1], ox:ox + size[0]] = scaled
        people[..., 0] = people[..., 0] * (size[0] / w) + ox
        people[..., 1] = people[..., 1] * (size[1] / h) + oy
        # 2. flip
        if rng.uniform() < 0.5:
            canvas = np.ascontiguousarray(canvas[:, ::-1])
            people[..., 0] = canvas.shape[1] - 1 - people[..., 0]
            people = people[:, list(FLIP_COCO18_INDEX)]
        # 3. film: a family drawn from a stream of its own (a run on one family draws what runs
        # drew before families existed), rendered from the sample's stream
        n_layers = int(rng.choice(self.layers))
        if sample.covered or self.ranges is not None:
            rng.uniform(*self.severity)   # drawn as it always was: the rest of the sample's stream stays
            film = canvas if sample.covered else simulate(canvas, n_layers, rng, ranges=self.ranges)
        else:
            family = self.families.pick(np.random.default_rng([self.seed, FAMILY_STREAM, int(epoch), int(i)]))
            film = self.families.render(family, canvas, n_layers, rng)
        # 4. a generic camera on top, from a generator of its own: the other draws (and the
        # samples of runs without it) stay as they were
        camera = np.random.default_rng([self.seed, CAMERA_STREAM, int(epoch), int(i)])
        if self.camera_degrade and camera.uniform() < self.camera_degrade and not sample.covered:
            film = degrade_camera(film, camera)
        # 5. crop
        y0 = int(rng.integers(0, canvas.shape[0] - self.crop + 1))
        x0 = int(rng.integers(0, canvas.shape[1] - self.crop + 1))
        people[..., 0] -= x0
        people[..., 1] -= y0
        inside = (people[..., 0] >= 0) & (people[..., 0] < self.crop) & (people[..., 1] >= 0) & \
            (people[..., 1] < self.crop)
        people[..., 2] *= inside
        maps = gt_heatmaps(people, self.crop, self.crop)

        def tensor(im: np.ndarray) -> torch.Tensor:
            window = im[y0:y0 + self.crop, x0:x0 + self.crop].transpose(2, 0, 1)
            return torch.from_numpy(np.ascontiguousarray(window)).float() / 255.0

        return (tensor(film), tensor(canvas), torch.from_numpy(maps), torch.tensor(sample.people is not None),
                torch.tensor(sample.covered), torch.tensor(sample.empty))


def load_samples(desc: str, loaders: Sequence, progress: bool = False) -> list[Sample]:
    """Run the sample loaders (callables returning lists of samples) with one progress bar."""
    out: list[Sample] = []
    for load in tqdm(loaders, desc=desc, disable=not progress or None, file=sys.stderr, unit="source"):
        out.extend(load())
    if not out:
        raise InputError("no training photos (check the [data] folders of the config)")
    return out
