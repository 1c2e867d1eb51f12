"""Training a film-adapted pose network: ``shadowpose train --config configs/openpose-film.toml``.

Privileged-information distillation (the student sees the film image, the teacher the
clear one, as in ExLPose, CVPR 2023, and clean-teacher distillation under corruption,
AdvMix, CVPR 2021):

- **student**: the PyTorch mobilenet_thin port (:mod:`shadowpose.pose.torch_openpose`),
  initialised from the original weights (``num_stages`` < 6: a faster student from the
  first stages); it sees the film image;
- **teacher**: the frozen original network on the clear twin;
- **target**: the teacher's heatmaps and PAFs; on labelled photos (COCO keypoints, LSPET
  joints) each part's heatmap is max(teacher, ground-truth Gaussian), so the student can
  find what the teacher misses;
- **loss**: every stage's maps (intermediate supervision, as OpenPose is trained) against
  the target, squared error weighted by ``1 + foreground × the target's strongest part
  heatmap`` at each pixel (plain MSE lets the peaks collapse: where the film hides a part
  the cheapest guess is a low, blurred map), plus ``anchor`` × Σ(θ − θ₀)² pulling the
  weights toward the run's starting ones θ₀ (L2-SP: the original network, or ``init``'s
  weights; a resumed run anchors to the same θ₀) so clear images keep working. The background
  channel is not supervised (grouping does not read it). ``symmetric`` (default) weights by
  the larger of the target's and the student's strongest heatmap, so a false peak costs as
  much as a missed one; ``false_peaks = "background"`` does so only away from people (more
  than ``PERSON_MARGIN`` map pixels from where the target's heatmaps or PAFs show one), so
  the student may still guess a hidden part of a person it sees — the guess the ground truth
  rewards — but not spray peaks on empty walls.
- **covered footage** (``footage_labels``, :mod:`.pseudo`): the user's own covered frames
  with confident pseudo-labels; no film is simulated on them, and their target is the
  starting network's maps on the same crop (the original network cannot read film), each
  pseudo-labelled part's heatmap raised to its Gaussian (self-training). With
  ``footage_teacher = "mean"`` the covered frames' teacher is instead a **mean teacher**
  (Tarvainen & Valpola, NeurIPS 2017): an exponential moving average of the student
  (``teacher_decay`` per step) on the frame and its mirror image, maps averaged — a teacher
  that adapts with the student and sees more than it. A resumed run's mean teacher restarts
  from the resumed weights (it is not checkpointed).
- **the user's empty room** (``empty_labels``, :func:`.pseudo.empty_samples`): covered frames
  with nobody in view (``adapt --empty``): hard negatives on the real film, their target no
  person anywhere (zero heatmaps and PAFs).
- **film families** (``film_families``, ``film_options``; :mod:`shadowpose.film.families`): the
  film of each photo is drawn from a family picked with these weights (domain randomisation
  across simulators; the default family alone is what every shipped network learned).
- **watching**: every ``val_every`` steps the student's PCK@0.1 on held-out LSPET photos,
  clear and through 2-layer film, is logged beside the loss (the loss alone hides a
  collapse), and the best validated weights are kept as ``best.safetensors`` (``best.json``).

Run folder, resume, SIGTERM and torchrun as :mod:`shadowpose.enhance.train`. The config
(TOML; paths relative to the working directory)::

    [model]
    arch = "mobilenet-thin"       # what makes this a pose run
    num_stages = 6                # 1..6 refinement stages of the student
    init = ""                     # start from these pose weights ("" = the original network)
    trainable = "all"             # or "trunk:K": only the first convolution and K trunk blocks learn
    [data]
    coco_dirs = ["../shared/data/coco_person"]   # images/ + person_keypoints.json (train split)
    lspet_dirs = ["../shared/data/lspet"]        # images/ + joints.json (val photos left out)
    clear_dirs = ["../shared/data/coco_extra"]   # unlabelled photos
    exclude_test_split = []                      # clear_dirs whose COCO test ids are dropped
    negative_dirs = []                           # photos without people (numbered ids % 5 == 0 left out)
    negative_repeat = 1                          # … each drawn this many times per epoch
    videos = []                                  # unlabelled frames of these videos …
    video_every = 15                             # … every n-th frame
    footage_labels = ""                          # covered footage's pseudo-labels (shadowpose.pose.pseudo) …
    footage_repeat = 1                           # … each labelled frame drawn this many times per epoch
    footage_teacher = "start"                    # … their teacher: the starting network, or "mean"
    teacher_decay = 0.99                         # … the mean teacher's average per step
    empty_labels = ""                            # covered frames with nobody in view (adapt --empty's file) …
    empty_repeat = 1                             # … each drawn this many times per epoch (target: no person)
    long_side = [320, 480]
    crop = 224
    layers = [0, 1, 2, 3]
    severity = [1.0, 1.6]         # the default family's severity scale (shadowpose.film.severity_ranges)
    film = ""                     # or a film spec file (shadowpose adapt): films drawn from its ranges
    film_families = {default = 1.0}   # film families drawn per image with these weights (shadowpose.film.families)
    film_options = {}             # … and their options, e.g. {randomised = {glare = 0}}
    small_person_prob = 0.25
    camera_degrade = 0.0          # share of film images also put through a generic camera (trainset.degrade_camera)
    [train]
    batch_size = 8
    lr = 2e-5
    max_steps = 100000
    max_minutes = 0
    checkpoint_every = 100
    log_every = 10
    val_every = 200
    val_photos = 60
    seed = 0
    num_workers = 1
    threads = 2
    device = "cpu"
    [loss]
    foreground = 20.0
    intermediate = 1.0            # weight of stages 1 … n − 1 (the last stage has 1)
    ground_truth = true
    anchor = 0.02
    symmetric = true
    false_peaks = "everywhere"    # with symmetric: or "background" (away from people only)
"""

from __future__ import annotations

import copy
import os
import shutil
import sys
from dataclasses import asdict, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import Field, NonNegativeInt, PositiveInt
from pydantic.dataclasses import dataclass as pydantic_dataclass
from tqdm import tqdm

from .. import __version__
from ..errors import InputError
from ..film import FILM_VERSION, MAX_SEVERITY, SEVERITY_VERSION, simulate
from ..io import read_json, write_json
from ..io.files import sha256_of
from ..runs import (
    FINAL_WEIGHTS, STRICT, Checkpoints, CsvLog, check_device, config_from_doc, epoch_loader, init_distributed,
    read_run_config,
    train_loop, write_run_weights,
)
from .keypoints import NUM_COCO18
from .torch_openpose import ARCH, NUM_STAGES, TRUNK, MobilenetThin, frozen, save_weights
from .trainset import (
    PoseFilmSamples, Sample, coco_samples, folder_samples, load_samples, lspet_samples, negative_samples,
    video_samples,
)

CSV_FIELDS = ["step", "epoch", "loss", "maps", "anchor", "val_clear_pck", "val_film2_pck", "images_per_s",
              "elapsed_s"]
#: false_peaks = "background": a pixel counts as near a person within this many map pixels
#: (stride 8: 32 image pixels) of a target heatmap or PAF above PERSON_EVIDENCE
PERSON_MARGIN = 4
PERSON_EVIDENCE = 0.05
#: Settings a resumed run may change (they do not change what is learnt at each step). Not
#: ``init``: its weights are the anchor's θ₀ for the whole run (and its checksum is recorded).
RESUMABLE_CHANGES = {"max_steps", "max_minutes", "checkpoint_every", "log_every", "val_every", "num_workers",
                     "threads", "device"}


#: The sections of a pose config file and their settings.
SECTIONS = {
    "model": ("arch", "num_stages", "init", "trainable"),
    "data": ("coco_dirs", "lspet_dirs", "clear_dirs", "exclude_test_split", "negative_dirs",
             "negative_repeat", "videos", "video_every", "footage_labels", "footage_repeat", "footage_teacher",
             "teacher_decay", "empty_labels", "empty_repeat", "long_side",
             "crop", "layers", "severity", "film", "film_families", "film_options", "small_person_prob",
             "camera_degrade"),
    "train": ("batch_size", "lr", "max_steps", "max_minutes", "checkpoint_every", "log_every", "val_every",
              "val_photos", "seed", "num_workers", "threads", "device"),
    "loss": ("foreground", "intermediate", "ground_truth", "anchor", "symmetric", "false_peaks"),
}
Weight = Annotated[float, Field(ge=0, allow_inf_nan=False)]


@pydantic_dataclass(config=STRICT)
class PoseTrainConfig:
    """A pose training run's settings (the module docstring lists them); types and ranges are
    checked on construction, rules across settings by :meth:`check`."""

    arch: Literal["mobilenet-thin"] = ARCH
    num_stages: Annotated[int, Field(ge=1, le=NUM_STAGES)] = NUM_STAGES
    init: str = ""
    coco_dirs: list[str] = field(default_factory=list)
    lspet_dirs: list[str] = field(default_factory=list)
    clear_dirs: list[str] = field(default_factory=list)
    exclude_test_split: list[str] = field(default_factory=list)
    negative_dirs: list[str] = field(default_factory=list)
    negative_repeat: PositiveInt = 1
    videos: list[str] = field(default_factory=list)
    video_every: PositiveInt = 15
    footage_labels: str = ""
    footage_repeat: PositiveInt = 1
    footage_teacher: Literal["start", "mean"] = "start"
    teacher_decay: Annotated[float, Field(gt=0, lt=1)] = 0.99
    empty_labels: str = ""
    empty_repeat: PositiveInt = 1
    long_side: Annotated[list[PositiveInt], Field(min_length=2, max_length=2)] = field(default_factory=lambda: [320, 480])
    crop: Annotated[int, Field(ge=16, multiple_of=16)] = 224
    layers: Annotated[list[Annotated[int, Field(ge=0, le=3)]], Field(min_length=1)] = \
        field(default_factory=lambda: [0, 1, 2, 3])
    severity: Annotated[list[Annotated[float, Field(gt=0, le=MAX_SEVERITY)]], Field(min_length=2, max_length=2)] = \
        field(default_factory=lambda: [1.0, 1.6])
    film: str = ""
    film_families: dict[str, float] = field(default_factory=lambda: {"default": 1.0})
    film_options: dict[str, dict[str, float | list[float]]] = field(default_factory=dict)
    small_person_prob: Annotated[float, Field(ge=0, le=1)] = 0.25
    camera_degrade: Annotated[float, Field(ge=0, le=1)] = 0.0
    batch_size: PositiveInt = 8
    lr: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 2e-5
    max_steps: PositiveInt = 100000
    max_minutes: Weight = 0.0
    checkpoint_every: PositiveInt = 100
    log_every: PositiveInt = 10
    val_every: NonNegativeInt = 200
    val_photos: NonNegativeInt = 60
    seed: NonNegativeInt = 0
    num_workers: NonNegativeInt = 1
    threads: PositiveInt = 2
    device: Annotated[str, Field(pattern=r"^(cpu|cuda(:\d+)?)$")] = "cpu"
    foreground: Weight = 20.0
    intermediate: Weight = 1.0
    ground_truth: bool = True
    anchor: Weight = 0.02
    symmetric: bool = True
    false_peaks: Literal["everywhere", "background"] = "everywhere"
    trainable: Annotated[str, Field(pattern=r"^(all|trunk:\d+)$")] = "all"

    def check(self) -> None:
        """Rules across settings; ``ValueError("key: message")``."""
        if self.long_side[0] > self.long_side[1]:
            raise ValueError("long_side: give [low, high] with low ≤ high")
        if self.severity[0] > self.severity[1]:
            raise ValueError("severity: give [low, high] with low ≤ high")
        if self.crop > self.long_side[1]:
            raise ValueError(f"crop: larger than the photos' long side ({self.long_side[1]})")
        if (trunk_blocks(self.trainable) or 0) > len(TRUNK) - 1:
            raise ValueError(f"trainable: the trunk has {len(TRUNK) - 1} blocks, got {self.trainable!r}")
        if not (self.coco_dirs or self.lspet_dirs or self.clear_dirs or self.videos or self.footage_labels
                or self.empty_labels):
            raise ValueError("coco_dirs: no training photos (give coco_dirs, lspet_dirs, clear_dirs, videos or "
                             "footage_labels)")
        if self.film and set(self.film_families) != {"default"}:
            raise ValueError("film: a film spec draws its own films; film_families must then be the default alone")
        if "severity" in self.film_options.get("default", {}):
            raise ValueError("film_options: the default family's severity is [data] severity")
        from ..film.families import check_family_options, check_family_weights

        for where, check in (("film_families", lambda: check_family_weights(self.film_families)),
                             ("film_options", lambda: [check_family_options(name, options)
                                                       for name, options in self.film_options.items()])):
            try:
                check()
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        check_device(self.device)

    def families(self):
        """The run's :class:`~shadowpose.film.families.FamilySampler` (the default family at ``severity``)."""
        from ..film.families import FamilySampler

        options = {**self.film_options, "default": {**self.film_options.get("default", {}),
                                                    "severity": list(self.severity)}}
        return FamilySampler(self.film_families, options)

    @classmethod
    def from_dict(cls, doc: dict, source: str) -> "PoseTrainConfig":
        return config_from_doc(cls, doc, source, SECTIONS)


class DistillLoss(torch.nn.Module):
    """Foreground-weighted squared error of every stage's maps against the target, plus the
    L2-SP pull toward the student's weights at construction, θ₀ (see the module docstring)."""

    def __init__(self, student: MobilenetThin, foreground: float, intermediate: float, anchor: float,
                 symmetric: bool = True, false_peaks: str = "everywhere") -> None:
        super().__init__()
        self.foreground, self.intermediate, self.anchor = float(foreground), float(intermediate), float(anchor)
        self.symmetric = bool(symmetric)
        self.background_only = false_peaks == "background"
        self.start = [p.detach().clone() for p in student.parameters()]

    def forward(self, stages: list[torch.Tensor], target: torch.Tensor, student: MobilenetThin
                ) -> tuple[torch.Tensor, dict]:
        keep = [c for c in range(target.shape[1]) if c != NUM_COCO18]   # not the background
        t = target[:, keep]
        heat = target[:, :NUM_COCO18].amax(dim=1, keepdim=True)
        away = None
        if self.symmetric and self.background_only:   # 1 where no person is near in the target
            evidence = torch.maximum(heat, target[:, NUM_COCO18 + 1:].abs().amax(dim=1, keepdim=True))
            near = F.max_pool2d(evidence, 2 * PERSON_MARGIN + 1, stride=1, padding=PERSON_MARGIN)
            away = (near < PERSON_EVIDENCE).to(heat.dtype)
        maps = 0.0
        for n, out in enumerate(stages):
            w_n = 1.0 if n == len(stages) - 1 else self.intermediate
            if not w_n:
                continue
            # symmetric: a false peak costs as much as a missed one (weighting by the target
            # alone made the student spray low-cost heat: more parts found, more of them wrong)
            peak = heat
            if self.symmetric:
                student_peak = out[:, :NUM_COCO18].detach().amax(dim=1, keepdim=True)
                peak = torch.maximum(heat, student_peak if away is None else student_peak * away)
            weight = 1.0 + self.foreground * peak
            maps = maps + w_n * (weight * (out[:, keep] - t) ** 2).mean()
        anchor = sum(((p - p0) ** 2).sum() for p, p0 in zip(student.parameters(), self.start))
        loss = maps + self.anchor * anchor
        return loss, {"maps": float(maps.detach()), "anchor": float(anchor.detach())}


def targets(teacher: MobilenetThin, clear: torch.Tensor, gt: torch.Tensor, has_gt: torch.Tensor,
            use_gt: bool) -> torch.Tensor:
    """The teacher's maps on the clear images, each labelled part's heatmap raised to the
    ground-truth Gaussian where ``use_gt`` (shapes: (B, 3, H, W) RGB [0, 1]; (B, 18, H/8, W/8))."""
    with torch.no_grad():
        t = teacher.forward_rgb(clear)
        if use_gt and bool(has_gt.any()):
            labelled = has_gt.view(-1, 1, 1, 1).to(t.dtype)
            t[:, :NUM_COCO18] = torch.maximum(t[:, :NUM_COCO18], gt * labelled)
    return t


class MirrorAveraged(torch.nn.Module):
    """A network's maps averaged with those of the mirrored input turned back
    (:func:`~shadowpose.pose.openpose.mirror_maps_torch`): ``forward_rgb`` as the network's."""

    def __init__(self, net: MobilenetThin) -> None:
        super().__init__()
        self.net = net

    def forward_rgb(self, rgb01: torch.Tensor) -> torch.Tensor:
        from .openpose import mirror_maps_torch

        return 0.5 * (self.net.forward_rgb(rgb01) + mirror_maps_torch(self.net.forward_rgb(rgb01.flip(-1))))


class MeanTeacher:
    """An exponential moving average of the student's learning parameters (Tarvainen &
    Valpola 2017): ``update()`` after each step, ``net`` the averaged network (eval mode,
    frozen), read with its mirror image (:class:`MirrorAveraged`)."""

    def __init__(self, student: MobilenetThin, learning: list[torch.nn.Parameter], decay: float) -> None:
        self.net = frozen(copy.deepcopy(student))
        ids = {id(p) for p in learning}
        pairs = zip(self.net.parameters(), student.parameters())
        self.pairs = [(t, s) for t, s in pairs if id(s) in ids]
        self.decay = decay
        self.reader = MirrorAveraged(self.net)

    @torch.no_grad()
    def update(self) -> None:
        for t, s in self.pairs:
            t.mul_(self.decay).add_(s.detach(), alpha=1.0 - self.decay)

    def forward_rgb(self, rgb01: torch.Tensor) -> torch.Tensor:
        return self.reader.forward_rgb(rgb01)


def batch_targets(teacher: MobilenetThin, self_teacher, film: torch.Tensor,
                  clear: torch.Tensor, gt: torch.Tensor, has_gt: torch.Tensor, covered: torch.Tensor,
                  use_gt: bool, empty: torch.Tensor | None = None) -> torch.Tensor:
    """:func:`targets` of a batch: the teacher on the clear twins, and for the covered footage
    frames (``covered``, (B,) bool) ``self_teacher`` (anything with ``forward_rgb``: the
    starting network, or a :class:`MeanTeacher`) on the frames themselves — the original
    network cannot read film, and the frames have no clear twin. The covered frames with nobody
    in view (``empty``, (B,) bool) get no person anywhere: zero part heatmaps and PAFs (the
    background channel, which no loss reads, is left as the teacher gave it)."""
    if self_teacher is None or not bool(covered.any()):
        target = targets(teacher, clear, gt, has_gt, use_gt)
    else:
        target = None
        for who, net, image in ((~covered, teacher, clear), (covered, self_teacher, film)):
            if bool(who.any()):
                part = targets(net, image[who], gt[who], has_gt[who], use_gt)
                target = part.new_zeros((len(film), *part.shape[1:])) if target is None else target
                target[who] = part
    if empty is not None and bool(empty.any()):
        target[empty, :NUM_COCO18] = 0.0
        target[empty, NUM_COCO18 + 1:] = 0.0
    return target


class Validation:
    """PCK@0.1 of a network on held-out labelled photos, clear and through 2-layer film
    (one fixed film per photo; or ``layers`` of a film spec's ``ranges``), at the backend's
    default net resolution."""

    def __init__(self, samples: list[Sample], seed: int = 0, ranges=None, layers: int = 2) -> None:
        from ..metrics.groundtruth import PckGroundTruth

        self.samples = samples
        self.gt = PckGroundTruth({i: s.people for i, s in enumerate(samples)})
        extra = {"ranges": ranges} if ranges is not None else {}
        self.film = [simulate(s.image, layers, np.random.default_rng([seed, 2, i]), **extra)
                     for i, s in enumerate(samples)]

    def __call__(self, net: MobilenetThin, **estimator_options) -> tuple[float, float]:
        """(clear PCK, 2-layer film PCK); ``estimator_options`` go to the
        :class:`~shadowpose.pose.openpose.OpenPoseEstimator` (e.g. test-time augmentation)."""
        clear, film = self.counts(net, **estimator_options)
        return pck_of_counts(clear), pck_of_counts(film)

    def counts(self, net: MobilenetThin, estimator=None, **estimator_options) -> tuple[np.ndarray, np.ndarray]:
        """Per photo (clear, film): (P, 2) int arrays of [keypoints found, keypoints labelled]
        (PCK over the photos is their column sums' ratio: :func:`pck_of_counts`), for paired
        comparisons of two networks photo by photo. ``estimator``: one already built on
        ``net`` (else one is built with ``estimator_options``)."""
        from .openpose import OpenPoseEstimator

        was_training = net.training
        net.eval()
        est = estimator if estimator is not None else OpenPoseEstimator(weights=net, **estimator_options)
        out = [photo_counts(self.gt, images, est) for images in ([s.image for s in self.samples], self.film)]
        net.train(was_training)
        return out[0], out[1]


def photo_counts(gt, images, estimator) -> np.ndarray:
    """(P, 2) int [keypoints found, keypoints labelled] of ``estimator`` on each image, image i
    scored against ``gt``'s image i (a :class:`~shadowpose.metrics.groundtruth.PckGroundTruth`;
    PCK@0.1 of people with ≥ 6 labelled keypoints and a box ≥ 60 px high)."""
    return prediction_counts(gt, [estimator.predict(image) for image in images])


def prediction_counts(gt, predictions) -> np.ndarray:
    """:func:`photo_counts` of predictions already made (image i's people: ``predictions[i]``)."""
    from ..metrics.groundtruth import pck

    rows = [pck(gt, {i: people}, min_keypoints=6, min_box_height=60) for i, people in enumerate(predictions)]
    return np.array([(r.n_correct, r.n_labelled) for r in rows], np.int64).reshape(-1, 2)


def pck_of_counts(counts: np.ndarray) -> float:
    """PCK from per-photo [found, labelled] counts (0 when nothing is labelled)."""
    counts = np.asarray(counts).reshape(-1, 2)
    labelled = int(counts[:, 1].sum())
    return float(counts[:, 0].sum() / labelled) if labelled else 0.0


def trunk_blocks(trainable: str) -> int | None:
    """The K of a ``trainable = "trunk:K"`` setting, None for ``"all"``."""
    return None if trainable == "all" else int(trainable.split(":")[1])


def trainable_parameters(student: MobilenetThin, trainable: str = "all") -> list[torch.nn.Parameter]:
    """Let ``trainable``'s parameters learn and freeze the rest; returns those that learn.

    ``"all"``, or ``"trunk:K"``: the first convolution and the first K trunk blocks only
    (surgical fine-tuning: for a shift of the input's low-level statistics, such as a new
    film, tuning the first layers adapts better and forgets less than tuning all of them;
    Lee et al., "Surgical Fine-Tuning Improves Adaptation to Distribution Shifts", ICLR 2023).
    """
    k = trunk_blocks(trainable)
    if k is None:
        chosen = dict(student.named_parameters())
    else:
        prefixes = ("conv0.",) + tuple(f"trunk.{i}." for i in range(k))
        chosen = {n: p for n, p in student.named_parameters() if n.startswith(prefixes)}
    for name, p in student.named_parameters():
        p.requires_grad_(name in chosen)
    return list(chosen.values())


def _samples(cfg: PoseTrainConfig, progress: bool) -> tuple[list[Sample], list[Sample]]:
    hi = max(cfg.long_side)
    loaders = [lambda d=d: coco_samples(d, hi) for d in cfg.coco_dirs]
    loaders += [lambda d=d: lspet_samples(d, hi) for d in cfg.lspet_dirs]
    if cfg.clear_dirs:
        loaders.append(lambda: folder_samples(cfg.clear_dirs, hi, cfg.exclude_test_split))
    if cfg.negative_dirs:
        loaders.append(lambda: negative_samples(cfg.negative_dirs, hi, cfg.negative_repeat))
    if cfg.videos:
        loaders.append(lambda: video_samples(cfg.videos, hi, cfg.video_every))
    if cfg.footage_labels:
        from .pseudo import footage_samples

        loaders.append(lambda: footage_samples(cfg.footage_labels) * cfg.footage_repeat)
    if cfg.empty_labels:
        from .pseudo import empty_samples

        loaders.append(lambda: empty_samples(cfg.empty_labels) * cfg.empty_repeat)
    train_set = load_samples("loading photos", loaders, progress)
    val = [s for d in cfg.lspet_dirs for s in lspet_samples(d, hi, part="val")][: cfg.val_photos]
    return train_set, val


def _check_resumable(run: Path, saved: dict, effective: dict) -> None:
    """Refuse to resume ``run`` (its config.json: ``saved``) with settings that change what
    is learnt; ``init`` by its checksum (any spelling of its path), or by its path for a run
    started before the checksum was recorded (with a warning)."""
    defaults = asdict(PoseTrainConfig())   # a setting added after the run started counts as its default
    by_checksum = "init_sha256" in saved
    if by_checksum and saved["init_sha256"] != effective["init_sha256"]:
        raise InputError(f"{effective['init']}: is not the init {run} started from (its SHA-256 differs from "
                         f"init_sha256 in {run / 'config.json'}); restore that file or start a new run")
    ignore = RESUMABLE_CHANGES | ({"init", "init_sha256"} if by_checksum else {"init_sha256"})
    changed = sorted(k for k in set(saved) | set(effective)
                     if k not in ignore and saved.get(k, defaults.get(k)) != effective.get(k))
    if changed:
        raise InputError(f"{run}: was started with other settings ({', '.join(changed)}); "
                         f"resume with the same ones (see {run / 'config.json'})")
    if not by_checksum and effective["init"]:
        print(f"shadowpose: warning: {run} was started before init's checksum was recorded; "
              f"assuming {effective['init']} holds the weights it started from", file=sys.stderr)


def _best_score(run: Path) -> float:
    """The score of the run's best validated step (best.json; -1 before the first)."""
    path = run / "best.json"
    if not path.is_file():
        return -1.0
    best = read_json(path)
    score = best.get("score") if isinstance(best, dict) else None
    if isinstance(score, bool) or not isinstance(score, (int, float)) or score != score:
        raise InputError(f"{path}: damaged (no score of a validated step); delete it to keep the next "
                         "validated step as the best")
    return float(score)


def train_pose(cfg: PoseTrainConfig, run_dir: str | os.PathLike, resume: bool = False, progress: bool = True,
               config_path: str | os.PathLike | None = None) -> Path:
    """Train (or resume) a film-adapted pose network; returns the final weights' path."""
    try:
        cfg.check()
    except ValueError as exc:
        raise InputError(f"pose training config: {exc}") from None
    run = Path(run_dir)
    provenance = {"film_version": FILM_VERSION, "severity_version": SEVERITY_VERSION,
                  "severity": list(cfg.severity), "shadowpose_version": __version__}
    ckpts = Checkpoints(run, lambda path, model: save_weights(path, model, **provenance), compact=True)
    rank, world = init_distributed()
    if ckpts.latest() is not None and not resume:
        raise InputError(f"{run}: already holds a run; pass --resume to continue it or choose another --out")
    if resume and ckpts.latest() is None:
        raise InputError(f"{run}: no checkpoint to resume from")
    if cfg.init and not Path(cfg.init).is_file():
        raise InputError(f"{cfg.init}: no such weights file (the config's init; a resumed run needs it too: "
                         "its weights are the anchor's)")
    effective = {**asdict(cfg), "world_size": world, "severity_version": SEVERITY_VERSION,
                 "init_sha256": sha256_of(cfg.init) if cfg.init else ""}
    saved = read_run_config(run) if resume else None
    if saved is not None:
        _check_resumable(run, saved, effective)
    student = None
    if cfg.init:   # also when resuming: the checkpoint replaces the weights, not the anchor's θ₀
        from .torch_openpose import load_weights

        student, _ = load_weights(cfg.init)   # refused before anything is written
        if student.num_stages != cfg.num_stages:
            raise InputError(f"{cfg.init}: has {student.num_stages} stages, the config asks for {cfg.num_stages}")
    if resume:
        _best_score(run)   # a damaged best.json is refused now, not at the first validation
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    device = torch.device(cfg.device)

    spec = None
    if cfg.film:
        from ..film.spec import read_film_spec

        spec = read_film_spec(cfg.film)
    # the photos load (and a missing or damaged folder is refused) before the run folder exists
    train_samples, val_samples = _samples(cfg, progress and rank == 0)
    if rank == 0:
        run.mkdir(parents=True, exist_ok=True)
        if config_path is not None and not (run / "config.toml").exists():
            shutil.copyfile(config_path, run / "config.toml")
        write_json(run / "config.json", effective, indent=1)
    data = PoseFilmSamples(train_samples, cfg.crop, tuple(cfg.long_side), cfg.layers, tuple(cfg.severity),
                           cfg.small_person_prob, cfg.seed, cfg.camera_degrade, spec.ranges if spec else None,
                           cfg.families())
    validation = None
    if val_samples and rank == 0 and cfg.val_every:
        validation = Validation(val_samples, cfg.seed, **({"ranges": spec.ranges, "layers": spec.layers} if spec else {}))
    teacher = MobilenetThin.from_graph().to(device)
    if student is None:
        student = MobilenetThin.from_graph(num_stages=cfg.num_stages)
    student = student.to(device)
    learning = trainable_parameters(student, cfg.trainable)
    self_teacher = None   # covered footage: the starting network's maps (the original cannot read film)
    if cfg.footage_labels and cfg.footage_teacher == "start":
        self_teacher = frozen(copy.deepcopy(student))
    criterion = DistillLoss(student, cfg.foreground, cfg.intermediate, cfg.anchor, cfg.symmetric, cfg.false_peaks)
    optimizer = torch.optim.Adam(learning, lr=cfg.lr)
    state = {"step": 0, "epoch": 0, "batch": 0, "elapsed_s": 0.0}
    if resume:
        state = ckpts.load(student, optimizer)
    mean_teacher = None
    if cfg.footage_labels and cfg.footage_teacher == "mean":   # from the (resumed) student's weights
        self_teacher = mean_teacher = MeanTeacher(student, learning, cfg.teacher_decay)
    net = torch.nn.parallel.DistributedDataParallel(student) if world > 1 else student
    loader, batches_per_epoch = epoch_loader(data, cfg, rank, world, state)
    log = CsvLog(run / "metrics.csv", CSV_FIELDS)
    if rank == 0:
        log.truncate(state["step"])
    bar = tqdm(total=cfg.max_steps, initial=state["step"], desc="train pose", unit="step",
               disable=not progress or rank != 0 or None, file=sys.stderr)

    def compute_loss(batch):
        film, clear, gt, has_gt, covered, empty = (t.to(device) for t in batch)
        if mean_teacher is not None:
            mean_teacher.update()   # the average of the student's weights up to the last step
        target = batch_targets(teacher, self_teacher, film, clear, gt, has_gt, covered, cfg.ground_truth, empty)
        stages = net(film.flip(1) * 255.0, all_stages=True)   # RGB [0, 1] → BGR 0..255
        loss, parts = criterion(stages, target, student)
        return loss, parts, len(film)

    def validate(state: dict, every: int = cfg.val_every) -> dict | None:
        if validation is None or state["step"] % every:
            return None
        clear_pck, film_pck = validation(student)
        if clear_pck + film_pck > _best_score(run):   # the loss alone hides a drift: keep the best validated step
            save_weights(run / "best.safetensors", student, **provenance, steps=state["step"])
            write_json(run / "best.json", {"score": clear_pck + film_pck, "step": state["step"],
                                           "val_clear_pck": clear_pck, "val_film2_pck": film_pck})
        return {"val_clear_pck": clear_pck, "val_film2_pck": film_pck}

    if rank == 0 and validation is not None and state["step"] == 0:   # where the run starts: the first "best"
        log.append({"step": 0, "epoch": 0, "elapsed_s": 0.0, **validate(state, every=1)})

    def save_final(state: dict, stopped: bool) -> None:
        write_run_weights(run, state, stopped, lambda path: save_weights(
            path, student, **provenance, steps=state["step"], train_minutes=round(state["elapsed_s"] / 60, 2),
            batch_size=cfg.batch_size * world, crop=cfg.crop, seed=cfg.seed, init=cfg.init, stopped=stopped))

    train_loop(loader, compute_loss, student, optimizer, ckpts, log, state, cfg, rank, world, bar,
               batches_per_epoch, extra_row=validate, save_final=save_final)
    if world > 1:
        torch.distributed.barrier()
    return run / FINAL_WEIGHTS
