"""``shadowpose adapt``: learn the user's film from unlabeled covered footage, then the network for it.

1. **Identify the film** (:func:`shadowpose.film.fit.identify`): the simulator's film fitted to
   the footage's statistics on clear photos (the user's ``--clear`` photos of the scene, or the
   photos bundled with scikit-image), by two methods judged by a held-out distance; saved as a
   film spec (``STATE/film.json``), its statistics before/after in ``STATE/fit.json``.
2. **Judge the shipped network** on held-out photos through the fitted film: LSPET validation
   photos (PCK@0.1 against their labels, on the film and on the clear photo) and held-out empty
   rooms (SOTS indoor, ids divisible by 5: people reported per room). Without LSPET under
   ``--data`` (a user's machine), every other ``--clear`` photo is held out instead and
   labelled by the original network on the clear photo (its confident keypoints: the
   teacher's view, so PCK there is agreement with the original); held-out photos in which it
   finds no one, and scikit-image's photos without people, are the empty rooms when SOTS is
   absent too.
2b. **Pseudo-label the footage** (:mod:`.pseudo`): the shipped network with its mirror image
   labels each footage frame's confident parts (keypoints and frame checksums only, in
   ``STATE/pseudo_labels.json``); every ``pseudo.HELD_OUT_EVERY``-th frame is held out, and each candidate's
   agreement with those labels on the real film is judged and reported beside the rules.
3. **Fine-tune** the shipped network's input layers (the first convolution and three trunk
   blocks; ``AdaptSizes.trainable``) with the pose trainer (:mod:`.train`): the teacher on
   the clear twin, ground-truth maps on the labelled photos, hard negatives (the training rooms),
   the L2 anchor to the shipped weights, the film drawn from the fitted spec (and some images with
   no film, for the clear photos' sake), and the pseudo-labelled footage frames (about
   ``AdaptSizes.footage_share`` of the images; no film simulated on them, their targets the
   shipped network's own maps raised to the confident parts' Gaussians: self-training).
4. **Ship rules**: candidates (the last step, the best validated step, and the last step's
   weight averages with the shipped network at ``WISE_ALPHAS``: WiSE-FT) are judged as in 2.;
   one is written only if it is better on the fitted film (with ``CONFIDENCE``, by a paired
   bootstrap over the validation photos) — or, when the user gave ``labels`` (frames of
   their own covered camera with keypoints, COCO format), better on *those* frames, the real
   film, with the same confidence — loses at most ``MAX_CLEAR_LOSS``
   PCK on clear photos and reports no more people in empty rooms than the shipped network.
   Otherwise nothing is written and the rule that failed is said: the shipped network stays
   the better choice.

``--minutes`` bounds the whole command, the checks and the fit included, counted over
resumptions (:mod:`.adapt_state`: each stage within what is left, the overrun at most
:func:`~.adapt_state.overrun_allowance`, 30 s or 5 % of ``--minutes``, whichever is more; at
most :data:`~.adapt_checks.MAX_MINUTES`); the state folder ``OUT.adapt/`` keeps each stage's
result as it ends (film spec and fit statistics, pseudo-labels, the shipped network's
judgement, the training run's checkpoints, the candidates' judgements), and ``--resume`` goes
on from the first stage not kept. Bad input is refused before any work, the checks that need
no footage before it is read (:mod:`.adapt_checks`). The fitted film is not the user's: over the 42 candidates of the unknown-film
protocol, the fitted-film judgement ranked networks by their real-film KR gain with Spearman
ρ +0.26, 48 labelled photos through the real film with +0.42, and the 95 % rule on those 48
passed 4 candidates, none worse on the test split, the best network measured among them
(docs/benchmarks/your-own-film.md "Your own film") — hence ``labels``; the frames it lists with no one in
view (at least ``MIN_EMPTY_FRAMES``) are then the empty rooms, on the real film too.

``empty`` (``--empty EMPTY_FOOTAGE``): a few seconds of the covered camera with nobody in view —
what every user can record. Frames in which the shipped network finds people are named in a
warning and kept — its false people on the real film (:func:`~.adapt_checks.check_empty_footage`);
half the frames are hard negatives of the run (covered frames whose target is no person: :func:`~.pseudo.empty_samples`) and half the
empty rooms of the empty-room rule (the user's room through the real film); with them every
layer learns (``AdaptSizes.empty_share``, ``all_layers_lr``). No footage
frame is written anywhere (not into the weights, the state or a cache) unless ``figure`` names
a file for that purpose.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..assets import bundled_photos
from ..io import check_output_file, iter_image_paths, load_image, read_json, write_json
from ..io.files import resolved
from .adapt_checks import (LABEL_SCORE, MAX_EMPTY_FRAMES, MIN_EMPTY_FRAMES, MIN_JUDGED_PHOTOS, MIN_LABELLED_FRAMES,
                           RECOMMENDED_LABELLED, LabelsGlance, check_empty_footage, check_minutes, glance_footage,
                           glance_labels)
from .adapt_state import STAGES, Budget, OutOfTime, overrun_allowance, with_deadline

#: The bases adapt starts from: backend name → its number of stages.
BASES = {"openpose-film": 6, "openpose-film-fast": 2}
#: The weight averages judged beside the run's own weights: α × adapted + (1 − α) × shipped
#: (WiSE-FT); a smaller α keeps more of the shipped network (its clear photos, its empty rooms).
WISE_ALPHAS = (0.5, 0.25)
#: Ship rule: better on the fitted film with this confidence (a paired bootstrap over the photos).
CONFIDENCE = 0.95
#: Ship rule: at most this much PCK lost on clear photos against the shipped network.
MAX_CLEAR_LOSS = 0.02
#: Share of the budget (and bounds, seconds) spent identifying the film; never more than
#: FIT_MOST_OF_LEFT of what is left of it.
FIT_SHARE, FIT_SECONDS, FIT_MOST_OF_LEFT = 0.12, (10.0, 150.0), 0.5
#: Share of the budget the pseudo-labels may take at most (never more than half of what is
#: left): the frames not labelled by then are not trained on (labelled coarse to fine over the footage).
PSEUDO_SHARE = 0.15
#: The trainer's start before its first step, besides loading its photos (``AdaptSizes.load_s_per_photo``)
#: and validating its starting point, and the writing of the weights at the end (seconds).
TRAINER_START_S, WRITE_S = 5.0, 5.0
#: Fewer seconds of training than this are not started.
MIN_TRAIN_S = 10.0


@dataclass
class AdaptSizes:
    """How much data each stage uses (the defaults are the command's; tests shrink them)."""

    max_frames: int = 120
    min_frames: int = 20
    fit_photos: int = 8          # clear photos used for the fit (the bundled set has 5)
    val_photos: int = 40         # LSPET validation photos judged
    rooms: int = 10              # held-out empty rooms judged
    crop: int = 224
    long_side: tuple[int, int] = (320, 480)
    batch_size: int = 8
    # Only the input layers learn (surgical fine-tuning): with every layer learning, 80 steps
    # lost validation PCK at every rate tried (5e-6 … 3e-5); docs/benchmarks/your-own-film.md "adapt's recipe"
    trainable: str = "trunk:3"
    lr: float = 5e-5
    val_every: int = 100
    # Self-training on the footage (shadowpose.pose.pseudo): the share of training images that
    # are pseudo-labelled covered frames (0: the fitted film on clear photos only)
    footage_share: float = 0.25
    # … and their teacher: "start" (the starting network) or "mean" (the student's moving
    # average with its mirror image, shadowpose.pose.train.MeanTeacher)
    footage_teacher: str = "start"
    # The fitted film is trained at its layer count and this many layers either side (1..3): the
    # fit trades layer count for per-layer strength (3 layers for 2-layer footage in three of
    # four runs, docs/benchmarks/your-own-film.md "Your own film"), and the count it picks is a draw
    layer_spread: int = 1
    fit_seconds: tuple[float, float] = FIT_SECONDS   # bounds of the identification's time
    # With --empty: the share of training images that are its frames, and the rate when every
    # layer learns (the unknown-film protocol's "all-layers" recipe)
    empty_share: float = 0.1
    all_layers_lr: float = 1.5e-5
    # The identification's methods (shadowpose.film.fit.METHODS; by default not the adversarial
    # fit: it won the held-out distance on one family of three, where the real film's renders
    # said it was the furthest — docs/benchmarks/your-own-film.md "Which fit finds the film")
    fit_methods: tuple[str, ...] | None = None   # None: shadowpose.film.fit.DEFAULT_METHODS
    load_s_per_photo: float = 0.012   # the trainer's photo loading, taken off its time budget
    # Limits in steps besides the budget's seconds (runs that must repeat exactly, whatever the
    # machine's speed: the tests): the fit's (gradient steps per layer count, search rounds)
    # and the trainer's steps
    fit_steps: tuple[int, int] | None = None
    train_steps: int = 100000


@dataclass
class AdaptResult:
    written: Path | None
    chosen: str | None
    reasons: list[str]
    judged: dict
    spec_path: Path | None   # None: the budget ran out before the film was fitted
    minutes: float


@dataclass
class Adapt:
    """One ``shadowpose adapt`` (see the module docstring); :meth:`check` before :meth:`run`."""

    footage: list[str]
    out: Path
    minutes: float = 20.0
    clear: list[str] = field(default_factory=list)
    base: str = "openpose-film"
    resume: bool = False
    data: Path = Path("../shared/data")
    figure: Path | None = None
    labels: Path | None = None   # COCO keypoints of covered frames of the user's camera (judged on)
    empty: list[str] = field(default_factory=list)   # covered footage of the room with nobody in view
    progress: bool = True
    seed: int = 0
    sizes: AdaptSizes = field(default_factory=AdaptSizes)

    def __post_init__(self) -> None:
        self.out, self.data = Path(self.out), Path(self.data)
        self.state = self.out.with_name(self.out.name + ".adapt")
        self.frames: list[np.ndarray] | None = None
        self.clear_photos: list[np.ndarray] | None = None
        self.clear_train: list[str] = []          # --clear photos the trainer may see
        self.judged_photos = None                 # without LSPET: held-out clear photos labelled by the original
        self.empty_scenes = None                  # without SOTS: photos in which the original finds no one
        self.labelled = None                      # with labels: the user's labelled covered frames
        self.empty_frames = None                  # … and those with no one in view (their empty rooms)
        self.empty_footage = None                 # --empty: its frames and the people found in each
        self.labels = Path(self.labels) if self.labels is not None else None
        self.budget: Budget | None = None         # --minutes, counted over resumptions (check() opens it)
        self.warnings: list[str] = []             # said once every check has passed

    # ------------------------------------------------------------ before any work
    def check(self) -> None:
        """Every bad input, one :class:`InputError` each, before any work (nothing written),
        cheapest first (:mod:`.adapt_checks`): the options and the state folder, the
        ``--labels`` file, the ``--clear`` photos, a glance at the footage (its kind, its frames'
        number, size and whether they look unfiltered), the held-out clear photos the original
        network must find people in, and last the whole footage read. The budget's clock starts here."""
        from . import shipped_weights

        started = time.perf_counter()
        check_minutes(self.minutes)
        if self.base not in BASES:
            raise InputError(f"--base must be one of {', '.join(BASES)}, got {self.base!r}")
        if self.out.exists():
            raise InputError(f"{self.out}: already exists; adapt never overwrites weights (choose another --out)")
        if self.out.suffix != ".safetensors":
            raise InputError(f"{self.out}: name the weights file *.safetensors")
        check_output_file(self.out)
        if self.state.exists() and not self.resume:
            raise InputError(f"{self.state}: holds an earlier adapt run; pass --resume to continue it, or delete it")
        self.budget = Budget.open(self.state, self.minutes, self._inputs(), self.resume)
        self.budget.started = started
        shipped_weights(self.base)
        clear = iter_image_paths(self.clear) if self.clear else []
        labelled = self.has_lspet()
        if not labelled and len(clear) < 2 * MIN_JUDGED_PHOTOS:
            given = f"{len(clear)} --clear photos" if clear else "no --clear photos"
            raise InputError(f"{self.data / 'lspet' / 'joints.json'}: missing, and {given}: adapt's ship rules judge "
                             f"on labelled photos; give at least {2 * MIN_JUDGED_PHOTOS} clear photos of the scene "
                             f"with people in view (--clear; half are held out), or --data DIR holding lspet/")
        glanced = glance_labels(self.labels, self.footage, max(self.sizes.long_side)) if self.labels else None
        self.clear_photos = [load_image(p) for p in clear] if clear else bundled_photos()
        if len(self.clear_photos) < 2:
            raise InputError(f"{self.clear[0]}: give at least 2 clear photos (--clear)")
        self.warnings += glance_footage(self.footage, self.sizes.min_frames).warnings
        self.clear_train = [str(p) for p in (clear if labelled else clear[0::2])]
        if not labelled:
            self._judged_clear_photos()
        from ..film.footage import read_frames

        self.frames = read_frames(self.footage, self.sizes.max_frames, min_frames=self.sizes.min_frames)
        if self.labels is not None:
            self.labelled, self.empty_frames = self._check_labels(glanced)
        if self.empty:
            self.empty_footage = check_empty_footage(self.empty, self.footage, self.base, max(self.sizes.long_side))
            self.warnings += self.empty_footage.warnings
        for text in self.warnings:
            print(f"shadowpose: warning: {text}", file=sys.stderr, flush=True)
        self.warnings = []

    def _inputs(self) -> dict:
        """What a resumed run must be given again (budget.json's ``inputs``)."""
        return {"footage": [str(resolved(p)) for p in self.footage], "clear": [str(resolved(p)) for p in self.clear],
                "labels": str(resolved(self.labels)) if self.labels else None, "base": self.base, "seed": self.seed,
                **({"empty": [str(resolved(p)) for p in self.empty]} if self.empty else {})}

    def _judged_clear_photos(self) -> None:
        """Without LSPET: every other --clear photo held out and labelled by the original
        network; refused as soon as fewer than ``MIN_JUDGED_PHOTOS`` of them can hold people."""
        held_out = self.clear_photos[1::2]
        self.judged_photos, empty = photos_labelled_by_the_original(held_out, max(self.sizes.long_side),
                                                                    need=MIN_JUDGED_PHOTOS)
        if len(self.judged_photos) < MIN_JUDGED_PHOTOS:
            raise InputError(f"{', '.join(self.clear)}: the original network finds people in at most "
                             f"{len(held_out) - self.judged_photos.missed} of the {len(held_out)} held-out clear "
                             f"photos; adapt needs {MIN_JUDGED_PHOTOS} to judge on (more photos with people in view, "
                             "or --data DIR holding lspet/)")
        self.judged_photos = list(self.judged_photos)[: self.sizes.val_photos]
        if not (self.data / "sots_indoor" / "clear").is_dir():
            _, more = photos_labelled_by_the_original(bundled_photos()[1:], max(self.sizes.long_side))
            self.empty_scenes = (empty + more)[: self.sizes.rooms]

    def _check_labels(self, glanced: LabelsGlance | None = None) -> tuple[list, list]:
        """The user's labelled frames and their frames with no one in view
        (:func:`~.trainset.labels_file_samples`; the latter only if at least
        ``MIN_EMPTY_FRAMES``, else none), after :func:`~.adapt_checks.glance_labels` (each
        problem an :class:`InputError`: not a COCO keypoints file, a listed image missing,
        frames that are also footage, too few people to judge on, unfiltered frames)."""
        from .trainset import labels_file_samples

        if glanced is None:
            glanced = glance_labels(self.labels, self.footage, max(self.sizes.long_side))
        samples, empty = labels_file_samples(self.labels, max(self.sizes.long_side))
        if glanced.judged < RECOMMENDED_LABELLED:
            self.warnings.append(f"{glanced.judged} labelled frames: with fewer than {RECOMMENDED_LABELLED} the "
                                 "judgement is noisy (docs/benchmarks/your-own-film.md \"Your own film\")")
        if empty and len(empty) < MIN_EMPTY_FRAMES:
            self.warnings.append(f"{len(empty)} frames with no one in view: fewer than {MIN_EMPTY_FRAMES}, so the "
                                 "empty-room rule judges on rooms through the fitted film")
        return samples, (empty if len(empty) >= MIN_EMPTY_FRAMES else [])

    def has_lspet(self) -> bool:
        return (self.data / "lspet" / "joints.json").is_file()

    # ------------------------------------------------------------ the work
    def run(self) -> AdaptResult:
        """The stages within the budget (:mod:`.adapt_state`), each one's result kept as it ends."""
        if self.frames is None:
            self.check()
        budget = self.budget
        self.state.mkdir(parents=True, exist_ok=True)
        for text in self.warnings:
            print(f"shadowpose: warning: {text}", file=sys.stderr, flush=True)
        self.warnings = []
        kept = [s for s in STAGES if s in budget.stages]
        self._say(f"budget: --minutes {self.minutes:g} for the whole command (at most "
                  f"{overrun_allowance(budget.total_s):.0f} s over); {budget.line()}"
                  + (f"; resumed after {', '.join(kept)}" if kept else ""))
        budget.save()
        spec_path, judged = None, {}
        self._write_empty_frames()
        try:
            spec_path = self._identify()
            labels = self._pseudo_label() if self.sizes.footage_share > 0 else None
            judge, shipped_net, grouping = self._judge_setup(spec_path, labels)
            shipped = self._judge_shipped(judge, shipped_net)
            judged = {"shipped": shipped}
            t_judge = max(1.0, shipped.pop("seconds", 10.0))
            final = self._fine_tune(spec_path, t_judge)
            result = self._ship(judge, shipped, shipped_net, grouping, final, spec_path, t_judge)
        except OutOfTime as exc:
            budget.save()
            result = AdaptResult(None, None, [f"--minutes {self.minutes:g} ran out {exc} (raise --minutes; "
                                              f"{budget.used():.0f} s used)"], judged, spec_path, 0.0)
        except KeyboardInterrupt:
            budget.save()
            raise
        budget.save()
        result.minutes = round(budget.used() / 60.0, 2)
        return result

    def _write_empty_frames(self) -> None:
        """``--empty``'s frames as a file of checksums and the people found in each (no frame):
        what the trainer reads them again by, and the judge's held-out half."""
        from .pseudo import write_empty_frames

        if self.empty_footage is not None and not self.empty_path.is_file():
            write_empty_frames(self.empty_path, [str(Path(p).resolve()) for p in self.empty], MAX_EMPTY_FRAMES,
                               max(self.sizes.long_side), self.empty_footage.frames, self.empty_footage.found,
                               base=self.base)

    @property
    def empty_path(self) -> Path:
        return self.state / "empty_frames.json"

    def _stage(self, name: str) -> float:
        """Say that stage ``name`` starts and what is left of the budget; returns ``budget.used()``."""
        self._say(f"[{STAGES.index(name) + 1}/{len(STAGES)} {name}] {self.budget.line()}")
        return self.budget.used()

    def _fit_photos(self) -> list[np.ndarray]:
        """At most ``sizes.fit_photos`` clear photos, spread evenly over those given."""
        n = len(self.clear_photos)
        idx = np.unique(np.linspace(0, n - 1, min(n, self.sizes.fit_photos)).round().astype(int))
        return [self.clear_photos[i] for i in idx]

    def _say(self, text: str) -> None:
        if self.progress:
            print(f"adapt: {text}", file=sys.stderr, flush=True)

    def _identify(self) -> Path:
        from ..film.fit import DEFAULT_METHODS, identify

        path = self.state / "film.json"
        if path.is_file():
            self._say(f"film spec {path} (fitted before)")
            return path
        since = self._stage("fit")
        seconds = min(float(np.clip(FIT_SHARE * self.budget.total_s, *self.sizes.fit_seconds)),
                      FIT_MOST_OF_LEFT * self.budget.left())
        if seconds < 1.0:
            raise OutOfTime("before the film was fitted")
        steps = {} if self.sizes.fit_steps is None else dict(zip(("max_steps", "max_rounds"), self.sizes.fit_steps))
        self._say(f"identify film: {len(self.frames)} frames, {len(self.clear_photos)} clear photos, {seconds:.0f} s")
        ident = identify(self.frames, self._fit_photos(), seconds=seconds, seed=self.seed,
                         methods=self.sizes.fit_methods or DEFAULT_METHODS, progress=self._say, **steps)
        write_json(self.state / "fit.json", {"before": ident.before, "after": ident.after,
                                             "methods": ident.methods, "statistics": ident.statistics}, indent=1)
        if self.figure is not None:
            fit_figure(self.frames, self._fit_photos(), ident, self.figure)
            self._say(f"figure: {self.figure}")
        ident.spec.write(path)   # last: its presence says the stage is done
        print(fit_report(ident), flush=True)
        self.budget.finished("fit", since, layers=ident.spec.layers)
        return path

    def _pseudo_label(self) -> Path:
        """Confident pseudo-labels of the footage frames by the shipped network with its mirror
        image (:mod:`.pseudo`; keypoints and frame checksums only), at the trainer's photo size,
        coarse to fine over the footage until ``PSEUDO_SHARE`` of the budget is spent (the
        frames left have no label: not trained on)."""
        from ..film.footage import read_frames
        from . import shipped_weights
        from .openpose import OpenPoseEstimator
        from .paf import PafConfig
        from .pseudo import frame_digest, label_footage, write_labels
        from .torch_openpose import load_weights

        path = self.state / "pseudo_labels.json"
        if path.is_file():
            return path
        since = self._stage("pseudo-labels")
        deadline = time.perf_counter() + min(PSEUDO_SHARE * self.budget.total_s, 0.5 * self.budget.left())
        hi = max(self.sizes.long_side)
        frames = read_frames(self.footage, self.sizes.max_frames, long_side=hi, min_frames=1)
        net, meta = load_weights(shipped_weights(self.base))
        est = OpenPoseEstimator(weights=net, paf=PafConfig.from_metadata(meta.get("grouping")), flip=True)
        self._say(f"pseudo-label {len(frames)} footage frames ({self.base}, with its mirror image)")
        labels: list[dict | None] = [None] * len(frames)
        t0, done = time.perf_counter(), 0
        for i in coarse_to_fine(len(frames)):
            if time.perf_counter() > deadline:
                break
            labels[i] = label_footage([frames[i]], est)[0]
            done += 1
            if self.progress and done % 20 == 0:
                self._say(f"pseudo-labels: {done}/{len(frames)} frames")
        s_per_image = (time.perf_counter() - t0) / max(1, 2 * done)   # the frame and its mirror image
        if done < len(frames):
            self._say(f"pseudo-labels: {done} of {len(frames)} frames labelled within {PSEUDO_SHARE:.0%} of the "
                      "budget; the others are not trained on")
        labels = [x if x is not None else {"sha256": frame_digest(f), "people": []} for x, f in zip(labels, frames)]
        write_labels(path, [str(Path(p).resolve()) for p in self.footage], self.sizes.max_frames, hi, labels,
                     teacher=self.base, flip=True)
        found = sum(bool(x["people"]) for x in labels)
        self._say(f"pseudo-labels: a confident person in {found} of {len(frames)} frames")
        self.budget.finished("pseudo-labels", since, frames=done, of=len(frames), s_per_image=round(s_per_image, 4))
        return path

    def _judge_setup(self, spec_path: Path, labels: Path | None = None):
        from ..film.spec import read_film_spec
        from .trainset import lspet_samples
        from . import shipped_weights
        from .paf import PafConfig
        from .torch_openpose import load_weights

        spec = read_film_spec(spec_path)
        hi = max(self.sizes.long_side)
        if self.judged_photos is not None:
            val = self.judged_photos
        else:
            val = lspet_samples(self.data / "lspet", hi, part="val")[: self.sizes.val_photos]
        if self.empty_scenes is not None:
            rooms = self.empty_scenes
        else:
            rooms = _held_out_rooms(self.data / "sots_indoor" / "clear", hi)[: self.sizes.rooms]
        footage = []
        if labels is not None:
            from .pseudo import footage_samples

            footage = footage_samples(labels, part="held_out")
        net, meta = load_weights(shipped_weights(self.base))
        grouping = meta.get("grouping")
        empty, seen = self.empty_frames or (), "labels"
        if self.empty:   # the held-out half of --empty: the user's room through the real film
            from .pseudo import empty_samples

            empty, seen = empty_samples(self.empty_path, part="held_out"), "empty footage"
        return (Judge(val, rooms, spec, PafConfig.from_metadata(grouping), self.seed, footage, self.labelled or (),
                      empty, seen), net, grouping)

    def _judge_shipped(self, judge: "Judge", net) -> dict:
        """The shipped network's judgement (kept in ``judged_shipped.json``); not started when the
        pseudo-labels' pace says it would not end within the budget, stopped at its end."""
        if self._judged("shipped", judge) is None:
            since = self._stage("judge shipped")
            pace = self.budget.stages.get("pseudo-labels", {}).get("s_per_image")
            if pace and pace * judge.images() > self.budget.left():
                raise OutOfTime(f"before judging the shipped network (about {pace * judge.images():.0f} s for "
                                f"{judge.images()} images; {self.budget.left():.0f} s left)")
            shipped = self._cached_judgement("shipped", judge, net, self.budget.deadline())
            self.budget.finished("judge shipped", since)
            return shipped
        return self._cached_judgement("shipped", judge, net)

    def _judged(self, name: str, judge: "Judge") -> dict | None:
        """A judgement kept in the state folder, if it was made on the same photos and frames."""
        path = self.state / f"judged_{name}.json"
        if path.is_file():
            cached = read_json(path)
            if isinstance(cached, dict) and (cached.get("labelled_frames", 0), cached.get("rooms")) == \
                    (len(judge.labelled), len(judge.rooms)):
                return cached   # else --labels changed: judged again
        return None

    def _cached_judgement(self, name: str, judge: "Judge", net, deadline: float | None = None) -> dict:
        cached = self._judged(name, judge)
        if cached is not None:
            return cached
        self._say(f"judge {name} on held-out fitted-film photos" + (" and your labelled frames" if judge.labelled else ""))
        t0 = time.perf_counter()
        j = judge(net, deadline=deadline, what=f"while judging {name}")
        j["seconds"] = time.perf_counter() - t0
        write_json(self.state / f"judged_{name}.json", j, indent=1)
        labelled = f", labelled frames PCK {j['labelled_pck']:.3f}" if "labelled_pck" in j else ""
        self._say(f"{name}: film PCK {j['film_pck']:.3f}{labelled}, clear PCK {j['clear_pck']:.3f}, "
                  f"{j['false_people']:.2f} people per empty room")
        return dict(j)

    def _fine_tune(self, spec_path: Path, t_judge: float) -> Path | None:
        """The trainer's run within what is left once its candidates' judging (``t_judge`` each)
        and writing are set aside; its weights, or None when too little is left to start it."""
        from ..runs import FINAL_WEIGHTS

        final = self.state / "run" / FINAL_WEIGHTS
        if final.is_file():   # a resumed run's, judged whatever the time
            return final
        since = self._stage("fine-tune")
        reserve = (2 + len(WISE_ALPHAS)) * t_judge + WRITE_S   # judging every candidate, and writing
        final = self._train(spec_path, self.budget.left() - reserve, t_judge)
        if final is not None:
            self.budget.finished("fine-tune", since)
        return final

    def _train(self, spec_path: Path, seconds: float, t_judge: float = 0.0) -> Path | None:
        import torch

        from ..film.spec import read_film_spec
        from ..runs import FINAL_WEIGHTS
        from . import shipped_weights
        from .train import PoseTrainConfig, train_pose

        run = self.state / "run"
        if (run / FINAL_WEIGHTS).is_file():
            return run / FINAL_WEIGHTS
        spec = read_film_spec(spec_path)
        d = self.data
        have = lambda p: p.exists()  # noqa: E731
        cfg = PoseTrainConfig(
            num_stages=BASES[self.base], init=str(shipped_weights(self.base)),
            coco_dirs=[str(d / "coco_person")] if have(d / "coco_person" / "person_keypoints.json") else [],
            lspet_dirs=[str(d / "lspet")] if self.has_lspet() else [],
            clear_dirs=([str(d / "coco_extra")] if have(d / "coco_extra") else []) + self.clear_train,
            exclude_test_split=[str(d / "coco_extra")] if have(d / "coco_extra") else [],
            negative_dirs=[str(d / "sots_indoor" / "clear")] if have(d / "sots_indoor" / "clear") else [],
            negative_repeat=2,
            long_side=list(self.sizes.long_side), crop=self.sizes.crop,
            layers=training_layers(spec.layers, self.sizes.layer_spread),
            film=str(spec_path), batch_size=self.sizes.batch_size, lr=self.sizes.lr, max_minutes=1.0,
            max_steps=self.sizes.train_steps, trainable=self.sizes.trainable,
            checkpoint_every=25, log_every=5, val_every=self.sizes.val_every, val_photos=min(30, self.sizes.val_photos),
            seed=self.seed, num_workers=1, threads=2, device="cuda" if torch.cuda.is_available() else "cpu",
            foreground=20.0, anchor=0.02, symmetric=True, false_peaks="background")
        folders = [Path(x) / "images" for x in cfg.coco_dirs] + [Path(x) for x in cfg.clear_dirs + cfg.negative_dirs]
        photos = sum(len(list(x.iterdir())) if x.is_dir() else 1 for x in folders if x.exists())
        photos += len(read_json(d / "lspet" / "joints.json").get("images", [])) if self.has_lspet() else 0
        resume = (run / "ckpt" / "latest.json").is_file()
        # what the trainer spends outside its steps' clock: starting, loading its photos, validating
        # where it starts (a fresh run), and at most one validation past its last step
        validation = 0.0
        if cfg.lspet_dirs and cfg.val_every:
            validation = t_judge * cfg.val_photos / max(1, self.sizes.val_photos + self.sizes.rooms / 2)
        seconds -= TRAINER_START_S + self.sizes.load_s_per_photo * photos + validation * (1 if resume else 2)
        if seconds < MIN_TRAIN_S:
            return None
        for key, value in {**self._footage_settings(photos), **self._empty_settings(photos)}.items():
            setattr(cfg, key, value)
        done = float(read_json(run / "ckpt" / "latest.json").get("elapsed_s", 0.0)) if resume else 0.0
        cfg.max_minutes = max(0.05, (done + seconds) / 60.0)   # the trainer counts its time over resumptions
        self._say(f"fine-tune {self.base} on the fitted film for {seconds / 60:.1f} min "
                  f"({'resumed' if resume else 'from the shipped weights'})")
        return train_pose(cfg, run, resume=resume, progress=self.progress)

    def _footage_settings(self, photos: int) -> dict:
        """The trainer's footage settings: the labels file, each labelled frame repeated so
        that about ``footage_share`` of the training images (beside ``photos`` others) are
        footage frames."""
        from .pseudo import labelled_frames

        path = self.state / "pseudo_labels.json"
        if self.sizes.footage_share <= 0 or not path.is_file():
            return {}
        n = len(labelled_frames(read_json(path)))
        if not n:
            return {}
        others, share = max(1, photos), self.sizes.footage_share
        return {"footage_labels": str(path), "footage_repeat": max(1, round(share / (1 - share) * others / n)),
                "footage_teacher": self.sizes.footage_teacher}

    def _empty_settings(self, photos: int) -> dict:
        """With ``--empty``: its training half as hard negatives on the real film (about
        ``AdaptSizes.empty_share`` of the images), and every layer learning (with those negatives
        against false people; the all-layer recipe gained the most KR in two of three unseen
        families, docs/benchmarks/your-own-film.md)."""
        from .pseudo import empty_samples

        if not self.empty or not self.empty_path.is_file():
            return {}
        n = len(empty_samples(self.empty_path))
        if not n:
            return {}
        share = self.sizes.empty_share
        return {"empty_labels": str(self.empty_path), "empty_repeat": max(1, round(share / (1 - share) * photos / n)),
                "trainable": "all", "lr": self.sizes.all_layers_lr}

    def _ship(self, judge: "Judge", shipped: dict, shipped_net, grouping, final: Path | None, spec_path: Path,
              t_judge: float) -> AdaptResult:
        """The candidates judged while the budget lasts (the last step's weights within its
        overrun allowance too), the ship rules, and the weights written if one passes."""
        from .torch_openpose import load_weights, save_weights

        judged = {"shipped": shipped}
        nets = {}
        if final is None:
            used = self.budget.used()
            return AdaptResult(None, None, [f"no time left to fine-tune: {max(0.0, self.budget.left()):.0f} s of "
                                            f"--minutes {self.minutes:g} were left after {used:.0f} s, and judging "
                                            f"the candidates takes about {(2 + len(WISE_ALPHAS)) * t_judge:.0f} s "
                                            f"beside the trainer's start (raise --minutes to "
                                            f"{suggested_minutes(used, t_judge)} or more)"], judged, spec_path, 0.0)
        tuned, info = load_weights(final)
        nets["adapted"] = tuned
        for alpha in WISE_ALPHAS:
            nets[average_name(alpha)] = average_weights(tuned, shipped_net, alpha)
        best = final.parent / "best.safetensors"
        best_step = read_json(final.parent / "best.json").get("step") if best.is_file() else None
        # step 0's "best" is the shipped network itself, and the last step is judged already
        if best_step and best_step != info.get("steps"):
            nets["best validated"] = load_weights(best)[0]
        since = self._stage("judge candidates")
        for name, net in nets.items():
            if self._judged(_file_name(name), judge) is None:
                adapted = name == "adapted"   # the one the run is for: within the overrun too
                left = self.budget.left() + (overrun_allowance(self.budget.total_s) if adapted else 0.0)
                if left < (t_judge if not adapted else 0.0):
                    break   # out of time: what was judged decides
                try:
                    judged[name] = self._cached_judgement(_file_name(name), judge, net,
                                                          self.budget.deadline(overrun=adapted))
                except OutOfTime:
                    if adapted:
                        raise
                    break
            else:
                judged[name] = self._cached_judgement(_file_name(name), judge, net)
            judged[name].pop("seconds", None)
        reasons, passing = {}, []
        for name in nets:
            if name not in judged:
                continue
            failed = ship_rules(judged[name], shipped)
            reasons[name] = failed
            if not failed:
                passing.append(name)
        write_json(self.state / "ship.json", {"judged": judged, "failed_rules": reasons}, indent=1)
        self.budget.finished("judge candidates", since, judged=[n for n in nets if n in judged])
        key = judged_pck_key(shipped)
        if not passing:
            best = max(reasons, key=lambda n: judged[n][key])
            where = "your labelled frames" if key == "labelled_pck" else "the film"
            return AdaptResult(None, None, [f"{best} (the best on {where}): " + "; ".join(reasons[best])], judged,
                               spec_path, 0.0)
        chosen = max(passing, key=lambda n: (judged[n][key], judged[n]["clear_pck"]))
        from ..film.spec import read_film_spec

        spec = read_film_spec(spec_path)
        save_weights(self.out, nets[chosen], **({"grouping": grouping} if grouping else {}), adapted_from=self.base,
                     adapt={"chosen": chosen, "judged": judged, "film_spec": spec.to_json()})
        return AdaptResult(self.out, chosen, [], judged, spec_path, 0.0)


def coarse_to_fine(n: int) -> list[int]:
    """0..n-1 in an order that covers them evenly from the start: every 16th index first (0,
    16, 32, …), then the 8ths between them, … — so that a stage stopped part-way has covered
    the whole footage, more sparsely."""
    def level(i: int) -> int:
        return 5 if i == 0 else min(5, (i & -i).bit_length() - 1)   # 16 | i: 4, 8: 3, …, odd: 0

    return sorted(range(n), key=lambda i: (-level(i), i))


def suggested_minutes(used_s: float, t_judge: float) -> int:
    """A budget that leaves a few minutes of training after what a run spent before it
    (``used_s``) and the judging of its candidates (``t_judge`` each)."""
    return math.ceil((used_s + (2 + len(WISE_ALPHAS)) * t_judge + 4 * 60.0) / 60.0)


def training_layers(fitted: int, spread: int) -> list[int]:
    """The layer counts the trainer draws from (uniformly): no film once, the fitted count
    twice, and each count within ``spread`` of it (1..3) once — ``[0, 2, 2, 2]`` was the
    recipe before ``spread`` (the fitted count three times)."""
    if spread <= 0:
        return [0] + [fitted] * 3
    return [0, fitted, fitted] + [n for n in range(max(1, fitted - spread), min(3, fitted + spread) + 1) if n != fitted]


def average_name(alpha: float) -> str:
    """The candidate name of the weight average with α = ``alpha`` (0.5: "adapted+shipped",
    as adapt has always called it)."""
    return "adapted+shipped" if alpha == 0.5 else f"{alpha:g} adapted+shipped"


def _file_name(candidate: str) -> str:
    return candidate.replace(" ", "_").replace("+", "_")


def film_gain_lower_bound(candidate_counts, shipped_counts, confidence: float = CONFIDENCE,
                          resamples: int = 2000, seed: int = 0) -> float:
    """The one-sided ``confidence`` lower bound of the candidate's PCK gain over the shipped
    network, by a paired bootstrap over the validation photos (both networks' [found,
    labelled] counts per photo, the same photos resampled for both; Efron & Tibshirani, "An
    Introduction to the Bootstrap", 1993, ch. 13's percentile interval)."""
    a, b = np.asarray(candidate_counts, float).reshape(-1, 2), np.asarray(shipped_counts, float).reshape(-1, 2)
    if len(a) != len(b) or not len(a):
        raise ValueError("the candidate and the shipped network must be judged on the same photos")
    idx = np.random.default_rng(seed).integers(0, len(a), size=(resamples, len(a)))
    labelled = np.maximum(a[idx, 1].sum(axis=1), 1.0)   # the same photos: the same labels
    gains = (a[idx, 0].sum(axis=1) - b[idx, 0].sum(axis=1)) / labelled
    return float(np.quantile(gains, 1.0 - confidence))


def judged_pck_key(judgement: dict) -> str:
    """The PCK a judgement is ranked by: the user's labelled frames' when it has them, else the fitted film's."""
    return "labelled_pck" if "labelled_counts" in judgement else "film_pck"


def ship_rules(candidate: dict, shipped: dict) -> list[str]:
    """The ship rules a candidate fails against the shipped network (empty: it may ship).
    Better on the fitted film means better with ``CONFIDENCE`` over the validation photos
    (:func:`film_gain_lower_bound` above 0) when both judgements hold per-photo counts, else
    (judgements cached by an older adapt) a higher PCK. With the user's labelled frames
    (``labelled_counts`` in both), better on *those* with ``CONFIDENCE`` instead: they are the
    real film, which the fitted film is not."""
    failed = []
    # (per-photo counts, PCK, where, what a photo is): the user's labelled frames first
    judged_on = [(k, pck, where, unit) for k, pck, where, unit in
                 (("labelled_counts", "labelled_pck", "your labelled frames", "frames"),
                  ("film_counts", "film_pck", "the fitted film", "photos")) if k in candidate and k in shipped]
    if judged_on:
        counts, pck, where, unit = judged_on[0]
        bound = film_gain_lower_bound(candidate[counts], shipped[counts])
        if bound <= 0:
            failed.append(f"not better on {where} with {CONFIDENCE:.0%} confidence (PCK {candidate[pck]:.3f} against "
                          f"{shipped[pck]:.3f}; the gain's lower bound {bound:+.3f} over {len(candidate[counts])} {unit})")
    elif candidate["film_pck"] <= shipped["film_pck"]:
        failed.append(f"no better on the fitted film (validation PCK {candidate['film_pck']:.3f}, shipped "
                      f"{shipped['film_pck']:.3f})")
    if candidate["clear_pck"] < shipped["clear_pck"] - MAX_CLEAR_LOSS:
        failed.append(f"loses more than {MAX_CLEAR_LOSS} PCK on clear photos ({candidate['clear_pck']:.3f} against "
                      f"{shipped['clear_pck']:.3f})")
    if candidate["false_people"] > shipped["false_people"]:
        where = "your empty frames" if candidate.get("rooms_seen") in ("labels", "empty footage") else "empty rooms"
        failed.append(f"more false people in {where} ({candidate['false_people']:.2f} per room against "
                      f"{shipped['false_people']:.2f})")
    return failed


class Judge:
    """A network's validation PCK on held-out photos through the fitted film and clear, the
    people it reports per held-out empty room through the fitted film, and, with the user's
    labelled frames (``labelled``: samples of their covered camera), its PCK on those; with
    their frames of no one in view (``empty``), the people it reports on those instead of the
    fitted-film rooms."""

    def __init__(self, val, rooms, spec, paf, seed: int = 0, footage=(), labelled=(), empty=(),
                 empty_seen: str = "labels") -> None:
        from ..film import simulate
        from ..metrics.groundtruth import PckGroundTruth
        from .train import Validation

        self.validation = Validation(val, seed=seed + 1, ranges=spec.ranges, layers=spec.layers)
        self.rooms_seen = empty_seen if empty else "fitted film"
        self.rooms = ([s.image for s in empty] if empty else
                      [simulate(r.image, spec.layers, np.random.default_rng([seed, 5, i]), ranges=spec.ranges)
                       for i, r in enumerate(rooms)])
        self.paf = paf
        self.footage = list(footage)   # held-out covered frames with pseudo-labels (the real film)
        self.labelled = list(labelled)
        self.labelled_gt = PckGroundTruth({i: s.people for i, s in enumerate(self.labelled)})

    def images(self) -> int:
        """The images a judgement runs the network on."""
        return 2 * len(self.validation.samples) + len(self.rooms) + len(self.labelled) + len(self.footage)

    def __call__(self, net, deadline: float | None = None, what: str = "while judging") -> dict:
        """The judgement; with ``deadline`` (a ``time.perf_counter()``), :class:`~.adapt_state.OutOfTime`
        (saying ``what``) at the first image past it."""
        from .openpose import OpenPoseEstimator
        from .train import pck_of_counts

        est = OpenPoseEstimator(weights=net, paf=self.paf)   # one network export for all
        if deadline is not None:
            with_deadline(est, deadline, what)
        clear, film = self.validation.counts(net, estimator=est)
        people = [len(est.predict(r)) for r in self.rooms]
        out = {"film_pck": pck_of_counts(film), "clear_pck": pck_of_counts(clear),
               "false_people": float(np.mean(people)) if people else 0.0, "photos": len(self.validation.samples),
               "rooms": len(self.rooms), "rooms_seen": self.rooms_seen, "film_counts": film.tolist()}
        if self.labelled:
            from .train import photo_counts

            counts = photo_counts(self.labelled_gt, [s.image for s in self.labelled], est)
            out.update(labelled_pck=pck_of_counts(counts), labelled_counts=counts.tolist(),
                       labelled_frames=len(self.labelled))
        if self.footage:
            agree, keypoints = footage_counts(self.footage, est)
            out.update(footage_agreement=pck_of_counts(agree), footage_counts=agree.tolist(),
                       footage_keypoints=keypoints)
        return out


def footage_counts(samples, estimator) -> tuple[np.ndarray, float]:
    """On the held-out footage frames (the real film), label-free, reported beside the rules:

    - per frame [keypoints found, pseudo-labelled] (P, 2): PCK@0.1 of the network's keypoints
      against the teacher's confident ones (agreement with the mirror-averaged shipped
      network, not accuracy; it does not rank networks);
    - the keypoints found per frame: what ranked the protocol's candidates best of the
      label-free measures tried (Spearman ρ +0.54 with the test-split KR gain over 42 of them,
      against +0.26 for the fitted-film judgement; docs/benchmarks/your-own-film.md "Your own film"),
      though not well enough to be a rule.
    """
    from ..metrics.groundtruth import PckGroundTruth
    from .train import prediction_counts

    predictions = [estimator.predict(s.image) for s in samples]
    gt = PckGroundTruth({i: s.people for i, s in enumerate(samples)})
    found = sum(int(p.present.sum()) for people in predictions for p in people)
    return prediction_counts(gt, predictions), found / max(1, len(samples))


def photos_labelled_by_the_original(photos: list[np.ndarray], long_side: int, need: int = 0):
    """(samples, empty): the photos in which the original network finds a person with at least
    six parts of score ≥ ``LABEL_SCORE`` besides the neck (PCK scores COCO-17), as samples
    labelled with those parts (the others unlabelled), and the photos in which it finds no
    one, as samples holding nobody; photos with only weak people are in neither. Each photo
    at most ``long_side`` pixels. With ``need``: stops as soon as the photos left could not
    make ``need`` labelled ones (``samples.missed``: the photos looked at without a labelled person)."""
    from .openpose import OpenPoseEstimator
    from .pseudo import confident_people
    from .trainset import Sample, _fit

    est = OpenPoseEstimator()
    labelled, empty = LabelledPhotos(), []
    for i, photo in enumerate(photos):
        if need and len(labelled) + len(photos) - i < need:
            break
        image = _fit(photo, long_side)[0]
        people = est.predict(image)
        kept = confident_people(people, LABEL_SCORE, min_parts=6) if people else []   # PCK scores COCO-17: no neck
        if not people:
            empty.append(Sample(image, np.zeros((0, 18, 3), np.float32), f"empty{i}"))
        if len(kept):
            labelled.append(Sample(image, kept, f"clear{i}"))
        else:
            labelled.missed += 1
    return labelled, empty


class LabelledPhotos(list):
    """:func:`photos_labelled_by_the_original`'s samples, and how many photos it looked at in vain."""

    missed = 0


def _held_out_rooms(folder: Path, long_side: int):
    """The empty rooms no training run sees (numbered ids divisible by 5)."""
    from ..data import coco_id_from_name, in_split
    from .trainset import Sample, _fit

    out = []
    for p in iter_image_paths([folder]):
        image_id = coco_id_from_name(p)
        if image_id is not None and in_split(image_id, "test"):
            out.append(Sample(_fit(load_image(p), long_side)[0], np.zeros((0, 18, 3), np.float32), p.name))
    return out


def average_weights(a, b, alpha: float):
    """θ = α·θ_a + (1 − α)·θ_b of two networks with the same stages (frozen, eval mode)."""
    from .torch_openpose import MobilenetThin, frozen

    sa, sb = a.state_dict(), b.state_dict()
    mixed = MobilenetThin(a.num_stages)
    mixed.load_state_dict({k: alpha * sa[k] + (1 - alpha) * sb[k].to(sa[k]) for k in sa})
    return frozen(mixed)


def fit_report(ident) -> str:
    """The fit as text: the methods compared and the statistics before/after (held-out halves)."""
    lines = [f"film identification (held-out distance, in frame-to-frame spreads: default film "
             f"{ident.before:.3f} → fitted {ident.after:.3f}; chosen: {ident.spec.fit.get('method')})"]
    for m, r in ident.methods.items():
        lines.append(f"  {m:8s} {r['layers']} layer(s), fit {r['fit_loss']:.3f}, held-out {r['held_out']:.3f}, "
                     f"{r['evaluations']} renders in {r['seconds']:.0f} s, JPEG {r['jpeg_quality'] or 'none'}")
    lines.append(f"  {'statistic':20s} {'footage':>9s} {'default':>9s} {'fitted':>9s}")
    for name, v in ident.statistics.items():
        lines.append(f"  {name:20s} {v['footage']:9.4f} {v['before']:9.4f} {v['after']:9.4f}")
    return "\n".join(lines)


def fit_figure(frames, clear, ident, path: Path) -> Path:
    """Footage frames beside the fitted film on clear photos (asked for with ``--figure``: it
    shows the user's covered frames), and the statistics before/after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..film import simulate
    from ..io import atomic_path

    k = min(3, len(frames), len(clear))
    fig, axes = plt.subplots(3, k + 1, figsize=(3 * (k + 1), 7.5), squeeze=False)
    for i in range(k):
        axes[0, i].imshow(frames[i * max(1, len(frames) // k)])
        axes[0, i].set_title("footage", fontsize=8)
        axes[1, i].imshow(simulate(clear[i], ident.spec.layers, rng=i, ranges=ident.spec.ranges))
        axes[1, i].set_title("fitted film on a clear photo", fontsize=8)
        axes[2, i].imshow(clear[i])
        axes[2, i].set_title("the clear photo", fontsize=8)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    gs = axes[0, k].get_gridspec()
    for ax in axes[:, k]:
        ax.remove()
    bar = fig.add_subplot(gs[:, k])
    names = list(ident.statistics)
    z = lambda key: [ident.statistics[n][key] - ident.statistics[n]["footage"] for n in names]  # noqa: E731
    y = np.arange(len(names))
    bar.barh(y - 0.2, z("before"), 0.4, label="default film")
    bar.barh(y + 0.2, z("after"), 0.4, label="fitted film")
    bar.set_yticks(y, names, fontsize=6)
    bar.axvline(0, color="k", lw=0.5)
    bar.set_title("statistic − footage's", fontsize=8)
    bar.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format=Path(path).suffix.lstrip(".") or "png")
    plt.close(fig)
    return Path(path)


__all__ = ["Adapt", "AdaptResult", "AdaptSizes", "BASES", "CONFIDENCE", "MAX_CLEAR_LOSS", "film_gain_lower_bound",
           "judged_pck_key", "ship_rules"]
