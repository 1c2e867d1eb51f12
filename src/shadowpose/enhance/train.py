"""``shadowpose train``: train an enhancement network on clear photos through simulated film.

A run is a folder:

    RUN_DIR/
      config.toml            the configuration it was started with (a copy)
      metrics.csv            step, epoch, loss and its parts, images/s, elapsed time
      ckpt/step_<n>.*        the latest checkpoint: weights (safetensors), optimiser state,
                             progress; ``ckpt/latest.json`` names it (written atomically)
      model.safetensors      the final weights, self-describing (see weights.py)
      stopped.safetensors    while stopped part-way: its last complete step (metadata stopped: true)

``--resume`` continues a killed run exactly: the data of every step is a function of
(seed, epoch, index) only, and the checkpoint holds the weights, the optimiser state and
the position in the epoch. Runs on the CPU, one GPU (``device = "cuda"``), or several
processes with torchrun (gloo on CPUs: ``torchrun --nproc-per-node 2 -m shadowpose.cli train
…``): each process takes its share of every epoch and gradients are averaged.

The configuration (TOML; paths relative to the working directory)::

    [model]
    arch = "fast"                 # fast (= default), minires, minires-ref, aodnet, mbllen
    kwargs = {}                   # passed to the network's constructor
    init = ""                     # start from these weights (safetensors; "" = random init)
    [data]
    clear_dirs = ["../shared/data/coco_person/images", "../shared/data/coco_extra"]
    exclude_test_split = ["../shared/data/coco_person/images"]   # drop COCO ids % 5 == 0 here
    pair_dirs = []                # instead of clear_dirs: fixed pairs (pair folders, RESIDE
                                  # hazy/ + clear/, or rig pairs), e.g. haze pre-training
    long_side = 480               # photos are kept at most this large
    crop = 256
    layers = [1, 2, 3]
    severity = [1.0, 1.0]         # film severity drawn from this range (film.severity_ranges; 1 = default)
    [train]
    batch_size = 8
    lr = 1e-4                     # Adam
    max_steps = 20000
    max_minutes = 0               # wall-clock budget of the whole run (0: none)
    checkpoint_every = 200
    log_every = 10
    seed = 0
    num_workers = 1
    threads = 2
    device = "cpu"
    [loss]
    structural = 1.0
    perceptual = 1.0
    edge = 1.0
    feature_net = "efficientnet-lite0"   # or "resnet50:PATH" (torchvision state dict), or "none"
    pose = 0.0                    # pose-consistency weight (losses.py; 0 = the paper's loss)
    pose_weights = ""             # the pose network the pose term trains for ("" = the original)
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import asdict, field, replace
from pathlib import Path
from typing import Annotated, Any

import torch
from pydantic import Field, NonNegativeInt, PositiveInt
from pydantic.dataclasses import dataclass as pydantic_dataclass
from tqdm import tqdm

from .. import __version__
from ..errors import InputError
from ..film import FILM_VERSION, MAX_LAYERS, MAX_SEVERITY
from ..io import write_json
from ..runs import (
    FINAL_WEIGHTS, STRICT, Checkpoints, CsvLog, config_from_doc, epoch_loader, init_distributed, read_run_config,
    read_toml, train_loop, write_run_weights,
)
from .losses import LossWeights, PaperLoss
from .nets import create_model
from .trainset import FilmPairs, FixedPairs, training_images
from .weights import save_weights

CSV_FIELDS = ["step", "epoch", "loss", "structural", "perceptual", "edge", "pose", "images_per_s", "elapsed_s"]


#: The sections of a config file and their settings.
SECTIONS = {
    "model": ("arch", "kwargs", "init"),
    "data": ("clear_dirs", "exclude_test_split", "pair_dirs", "long_side", "crop", "layers", "severity"),
    "train": ("batch_size", "lr", "max_steps", "max_minutes", "checkpoint_every", "log_every", "seed",
              "num_workers", "threads", "device"),
    "loss": ("structural", "perceptual", "edge", "feature_net", "pose", "pose_weights"),
}
Layers = Annotated[list[Annotated[int, Field(ge=0, le=MAX_LAYERS)]], Field(min_length=1)]
Device = Annotated[str, Field(pattern=r"^(cpu|cuda(:\d+)?)$")]
Weight = Annotated[float, Field(ge=0, allow_inf_nan=False)]


@pydantic_dataclass(config=STRICT)
class TrainConfig:
    """An enhancer training run's settings (the module docstring lists them); types and
    ranges are checked on construction, rules across settings by :meth:`check`."""

    arch: str = "fast"
    kwargs: dict[str, Any] = field(default_factory=dict)
    init: str = ""
    clear_dirs: list[str] = field(default_factory=list)
    exclude_test_split: list[str] = field(default_factory=list)
    pair_dirs: list[str] = field(default_factory=list)
    long_side: PositiveInt = 480
    crop: PositiveInt = 256
    layers: Layers = field(default_factory=lambda: [1, 2, 3])
    severity: Annotated[list[Annotated[float, Field(gt=0, le=MAX_SEVERITY)]], Field(min_length=2, max_length=2)] = \
        field(default_factory=lambda: [1.0, 1.0])
    batch_size: PositiveInt = 8
    lr: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-4
    max_steps: PositiveInt = 20000
    max_minutes: Weight = 0.0
    checkpoint_every: PositiveInt = 200
    log_every: PositiveInt = 10
    seed: NonNegativeInt = 0
    num_workers: NonNegativeInt = 1
    threads: PositiveInt = 2
    device: Device = "cpu"
    structural: Weight = 1.0
    perceptual: Weight = 1.0
    edge: Weight = 1.0
    feature_net: str = "efficientnet-lite0"
    pose: Weight = 0.0
    pose_weights: str = ""

    def check(self) -> None:
        """Rules across settings; ``ValueError("key: message")``."""
        import inspect

        from ..runs import check_device
        from .losses import FEATURE_NETS
        from .nets import ARCHITECTURES, check_architecture

        if self.arch not in ARCHITECTURES and self.arch != "default":
            raise ValueError(f"arch: unknown architecture (choose from {', '.join(ARCHITECTURES.names())})")
        params = inspect.signature(ARCHITECTURES.get("fast" if self.arch == "default" else self.arch).factory).parameters
        unknown = sorted(set(self.kwargs) - set(params) - {"self"})
        if unknown:
            raise ValueError(f"kwargs: {self.arch} takes no argument {', '.join(unknown)} "
                             f"(it takes {', '.join(p for p in params if p != 'self') or 'none'})")
        try:
            check_architecture(self.arch, self.kwargs, self.crop)
        except ValueError as exc:
            raise ValueError(f"kwargs: {exc}") from None
        check_device(self.device)
        if self.feature_net.partition(":")[0] not in FEATURE_NETS:
            raise ValueError(f"feature_net: unknown perceptual network (choose from {', '.join(FEATURE_NETS.names())})")
        if not (self.structural or self.perceptual or self.edge or self.pose):
            raise ValueError("structural: every loss weight is 0 (structural, perceptual, edge, pose): nothing to learn")
        if self.severity[0] > self.severity[1]:
            raise ValueError("severity: give [low, high] with low ≤ high")
        if self.crop > self.long_side:
            raise ValueError(f"crop: larger than long_side = {self.long_side} (a crop must fit in the photo)")
        if self.pair_dirs and self.clear_dirs:
            raise ValueError("pair_dirs: give clear_dirs (film simulated on the fly) or pair_dirs (fixed pairs), "
                             "not both")
        if not self.pair_dirs and not self.clear_dirs:
            raise ValueError("clear_dirs: no training photos (give clear_dirs or pair_dirs)")

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "TrainConfig":
        return config_from_doc(cls, read_toml(path), path, SECTIONS)


#: Settings a resumed run may change (they do not change what is learnt at each step).
RESUMABLE_CHANGES = {"max_steps", "max_minutes", "checkpoint_every", "log_every", "num_workers", "threads", "device"}


def _load_init(model: torch.nn.Module, cfg: TrainConfig) -> None:
    """Start ``model`` from the config's ``init`` weights; weights of another shape (other
    ``kwargs``) are a one-line error naming the file."""
    from .weights import load_model

    start, meta = load_model(cfg.init, expected_arch=cfg.arch)
    try:
        model.load_state_dict(start.state_dict())
    except RuntimeError:
        raise InputError(f"{cfg.init}: the config's init holds a {meta.get('arch')} network with kwargs "
                         f"{meta.get('kwargs') or {}}, which does not fit kwargs = {cfg.kwargs}") from None


def train(config: str | os.PathLike | TrainConfig, run_dir: str | os.PathLike, resume: bool = False,
          progress: bool = True, arch: str | None = None) -> Path:
    """Train (or resume) a run; returns the final weights' path. See the module docstring.

    Args:
        arch: overrides the configuration's architecture.
    """
    cfg = config if isinstance(config, TrainConfig) else TrainConfig.from_toml(config)
    if arch:
        # the config's network arguments are its own architecture's
        cfg = replace(cfg, arch=arch, kwargs=cfg.kwargs if arch == cfg.arch else {})
    try:
        cfg.check()
    except ValueError as exc:
        raise InputError(f"training config: {exc}") from None
    run = Path(run_dir)
    ckpts = Checkpoints(run, lambda path, model: save_weights(path, model, cfg.arch, cfg.kwargs))
    rank, world = init_distributed()
    if ckpts.latest() is not None and not resume:
        raise InputError(f"{run}: already holds a run; pass --resume to continue it or choose another --out")
    if resume and ckpts.latest() is None:
        raise InputError(f"{run}: no checkpoint to resume from")
    effective = {**asdict(cfg), "world_size": world}
    if resume:
        saved = read_run_config(run)
        if saved is not None:
            # a setting added to shadowpose after the run started counts as its default
            defaults = {**asdict(TrainConfig()), "world_size": 1}
            changed = sorted(k for k in set(saved) | set(effective)
                             if k not in RESUMABLE_CHANGES and saved.get(k, defaults.get(k)) != effective.get(k))
            if changed:
                raise InputError(f"{run}: was started with other settings ({', '.join(changed)}); "
                                 f"resume with the same ones (see {run / 'config.json'})")
    # everything that can be refused is checked before anything is written or loaded at length
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)   # the network's initial weights
    model = create_model(cfg.arch, **cfg.kwargs)
    if cfg.init and not resume:
        _load_init(model, cfg)
    criterion = PaperLoss(LossWeights(cfg.structural, cfg.perceptual, cfg.edge, cfg.pose), cfg.feature_net,
                          pose_weights=cfg.pose_weights or None)
    if rank == 0:
        run.mkdir(parents=True, exist_ok=True)
        if not isinstance(config, TrainConfig) and not (run / "config.toml").exists():
            shutil.copyfile(config, run / "config.toml")
        write_json(run / "config.json", effective, indent=1)
    device = torch.device(cfg.device)
    if device.type == "cuda" and world > 1:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))

    if cfg.pair_dirs:
        data = FixedPairs(cfg.pair_dirs, cfg.long_side, cfg.crop, cfg.seed, progress=progress and rank == 0)
    else:
        paths = training_images(cfg.clear_dirs, cfg.exclude_test_split)
        data = FilmPairs(paths, cfg.long_side, cfg.crop, cfg.layers, cfg.seed, progress=progress and rank == 0,
                         severity=tuple(cfg.severity))
    model = model.to(device)
    criterion = criterion.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    state = {"step": 0, "epoch": 0, "batch": 0, "elapsed_s": 0.0}
    if resume:
        state = ckpts.load(model, optimizer)
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model)
    loader, batches_per_epoch = epoch_loader(data, cfg, rank, world, state)

    log = CsvLog(run / "metrics.csv", CSV_FIELDS)
    if rank == 0:
        log.truncate(state["step"])
    bar = tqdm(total=cfg.max_steps, initial=state["step"], desc=f"train {cfg.arch}", unit="step",
               disable=not progress or rank != 0 or None, file=sys.stderr)

    def compute_loss(batch):
        shadow, clear = (t.to(device) for t in batch)
        # three-module networks return every module's output, each with its own loss
        outputs = net(shadow, all_outputs=True) if hasattr(model, "forward_all") else net(shadow)
        loss, parts = criterion(outputs, clear)
        return loss, parts, len(shadow)

    def save_final(state: dict, stopped: bool) -> None:
        write_run_weights(run, state, stopped, lambda path: save_weights(
            path, model, cfg.arch, cfg.kwargs, film_version=FILM_VERSION, steps=state["step"],
            train_minutes=round(state["elapsed_s"] / 60, 2), batch_size=cfg.batch_size * world, crop=cfg.crop,
            shadowpose_version=__version__, seed=cfg.seed, stopped=stopped))

    train_loop(loader, compute_loss, model, optimizer, ckpts, log, state, cfg, rank, world, bar,
               batches_per_epoch, save_final=save_final)
    if world > 1:
        torch.distributed.barrier()
    return run / FINAL_WEIGHTS
