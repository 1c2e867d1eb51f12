"""Resumable training runs: configs, checkpoints, the CSV log, the epoch sampler, torchrun set-up, SIGTERM.

Shared by the enhancer trainer (:mod:`shadowpose.enhance.train`) and the film-adapted pose
trainer (:mod:`shadowpose.pose.train`). A run folder holds ``ckpt/step_<n>.safetensors``
(weights), ``ckpt/step_<n>.optim.pt`` (optimiser state, loaded with ``weights_only=True``)
and ``ckpt/latest.json`` (the step, epoch and position; written last and atomically, so it
always names a complete checkpoint), plus ``metrics.csv``; ``model.safetensors`` when the run
has finished, ``stopped.safetensors`` while it is stopped part-way (see :func:`write_run_weights`).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, NonNegativeInt, ValidationError

from .errors import InputError, Terminated
from .io import atomic_path, write_json
from .io.files import not_there, resolved


def read_toml(path: str | os.PathLike, _seen: tuple[Path, ...] = ()) -> dict:
    """A training config file as a dict of sections; a missing or malformed file is an InputError.

    A config may inherit: ``base = "fast.toml"`` (a path relative to the config's folder)
    takes every setting of that config, and the file's own settings replace them one by one,
    so an experiment is the lines it changes.
    """
    import tomllib

    p = Path(path)
    if not p.is_file():
        raise InputError(not_there(p, "config file"))
    if resolved(p) in _seen:
        raise InputError(f"{p}: inherits from itself (base = … forms a loop)")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid TOML ({str(exc).splitlines()[0]})") from None
    base = doc.pop("base", None)
    if base is None:
        return doc
    if not isinstance(base, str):
        raise InputError(f"{p}: base must be a path to another config, got {base!r}")
    merged = read_toml(p.parent / base, (*_seen, resolved(p)))
    for section, values in doc.items():
        if isinstance(values, dict) and isinstance(merged.get(section), dict):
            merged[section] = {**merged[section], **values}
        else:
            merged[section] = values
    return merged


#: pydantic settings of every training config: exact types (a string is no number, a number
#: no list) and no settings beyond the declared ones.
STRICT = {"strict": True, "extra": "forbid"}


def config_from_doc(cls, doc: dict, source: str | os.PathLike, sections: dict[str, tuple[str, ...]]):
    """Build the config dataclass ``cls`` from a TOML document of ``sections`` (section →
    its settings), naming the file, the section, the key and the value of the first problem.

    ``cls`` is a pydantic dataclass (types and ranges checked on construction) that may have
    a ``check()`` method for rules across settings (raising ``ValueError("key: message")``).
    Unknown sections and settings are refused, as is a setting in another section than its own.
    """
    flat, where, cfg = {}, {}, None
    for section, values in doc.items():
        if section not in sections:
            raise InputError(f"{source}: unknown section [{section}] (the sections are "
                             f"{', '.join(f'[{s}]' for s in sections)})")
        if not isinstance(values, dict):
            raise InputError(f"{source}: {section} must be a [{section}] table, got {values!r}")
        for key, value in values.items():
            if key not in sections[section]:
                home = next((s for s, keys in sections.items() if key in keys), None)
                raise InputError(f"{source}: [{section}] has no setting {key!r}"
                                 + (f" (it belongs in [{home}])" if home else ""))
            flat[key], where[key] = value, section
    try:
        cfg = cls(**flat)
        if hasattr(cfg, "check"):
            cfg.check()
    except ValidationError as exc:
        err = exc.errors()[0]
        key = str(err["loc"][0]) if err["loc"] else "?"
        value = flat.get(key, err.get("input"))
        raise InputError(f"{source}: [{where.get(key, '?')}] {key} = {value!r}: {err['msg']}") from None
    except ValueError as exc:
        key, _, msg = str(exc).partition(": ")
        raise InputError(f"{source}: [{where.get(key, _home(sections, key))}] {key} = {flat.get(key, getattr(cfg, key, '?'))!r}: "
                         f"{msg}") from None
    return cfg


def _home(sections: dict[str, tuple[str, ...]], key: str) -> str:
    return next((s for s, keys in sections.items() if key in keys), "?")


def read_run_config(run: Path) -> dict | None:
    """The effective settings a run folder was started with (``config.json``), or None."""
    from .io import read_json

    path = Path(run) / "config.json"
    if not path.exists():
        return None
    doc = read_json(path)
    if not isinstance(doc, dict):
        raise InputError(f"{path}: damaged (not the settings of a run); delete the run folder or choose another --out")
    return doc


def check_device(device: str) -> None:
    """Raise ``ValueError("device: …")`` when a training config's ``device`` is not on this machine."""
    if not device.startswith("cuda"):
        return
    if not torch.cuda.is_available():
        raise ValueError("device: CUDA is not available on this machine (no GPU, or a PyTorch built "
                         "without CUDA); use device = \"cpu\"")
    index = int(device.partition(":")[2] or 0)
    if index >= torch.cuda.device_count():
        raise ValueError(f"device: there is no GPU {index} (this machine has {torch.cuda.device_count()})")


def init_distributed() -> tuple[int, int]:
    """(rank, world size); initialises torch.distributed (gloo) under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("gloo")
    rank = torch.distributed.get_rank() if world > 1 else 0
    return rank, world


class CheckpointRecord(BaseModel):
    """ckpt/latest.json: where a run is (exact types: the step names the checkpoint's files)."""

    model_config = ConfigDict(extra="allow", strict=True)
    step: NonNegativeInt
    epoch: NonNegativeInt
    batch: NonNegativeInt
    elapsed_s: float = Field(ge=0, allow_inf_nan=False)


def torch_load(path: str | os.PathLike, what: str):
    """``torch.load(path, weights_only=True)``, a file that is not such a tensor file (garbage,
    a pickle with code, a truncated file) being a one-line InputError naming it as ``what``."""
    import pickle
    import zipfile

    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # its notes on a garbage file's pickle protocol: the error says it
            return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file ({what})") from None
    except (pickle.UnpicklingError, EOFError, RuntimeError, ValueError, zipfile.BadZipFile, OSError,
            AttributeError, ImportError, IndexError, KeyError, TypeError) as exc:
        # torch.load's errors for a bad file come from pickle, zipfile and its own checks
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:120]
        raise InputError(f"{path}: not a {what} ({detail})") from None


class Checkpoints:
    """step_<n>.safetensors / step_<n>.optim.pt / latest.json in RUN_DIR/ckpt.

    Args:
        run_dir: the run folder.
        save_model: writes a model's weights to a path (safetensors with the metadata
            that makes the file self-describing).
        compact: store the optimiser's moment estimates as bfloat16 (half the size, for a
            checkpoint that is committed; a resumed run is then exact up to that rounding).
    """

    def __init__(self, run_dir: Path, save_model: Callable[[Path, torch.nn.Module], object],
                 compact: bool = False) -> None:
        self.dir = Path(run_dir) / "ckpt"
        self.save_model = save_model
        self.compact = compact

    def latest(self) -> dict | None:
        p = self.dir / "latest.json"
        if not p.is_file():
            return None
        try:
            state = json.loads(p.read_bytes().decode("utf-8"))
            return {**state, **CheckpointRecord.model_validate(state).model_dump()}
        except (ValueError, TypeError, ValidationError):   # not UTF-8, not JSON, not a record
            raise InputError(f"{p}: damaged (not a checkpoint record); delete the run folder or choose another --out") \
                from None

    def save(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer, state: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        step = state["step"]
        self.save_model(self.dir / f"step_{step}.safetensors", model)
        with atomic_path(self.dir / f"step_{step}.optim.pt") as tmp:
            torch.save(compact_state(optimizer.state_dict()) if self.compact else optimizer.state_dict(), tmp)
        old = self.latest()
        write_json(self.dir / "latest.json", state)  # the switch to the new checkpoint
        if old and old["step"] != step:
            for suffix in (".safetensors", ".optim.pt"):
                (self.dir / f"step_{old['step']}{suffix}").unlink(missing_ok=True)

    def load(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer) -> dict:
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        state = self.latest()
        weights = self.dir / f"step_{state['step']}.safetensors"
        optim = self.dir / f"step_{state['step']}.optim.pt"
        try:
            model.load_state_dict(load_file(str(weights)))
            optimizer.load_state_dict(torch_load(optim, "PyTorch optimiser state"))
        except InputError as exc:
            raise InputError(f"{self.dir}: checkpoint of step {state['step']} cannot be loaded ({exc})") from None
        except (OSError, RuntimeError, SafetensorError, ValueError, KeyError, TypeError, IndexError) as exc:
            raise InputError(f"{self.dir}: checkpoint of step {state['step']} cannot be loaded "
                             f"({str(exc).splitlines()[0]})") from None
        return state


def compact_state(state: dict) -> dict:
    """An optimiser state dict with its per-parameter tensors as bfloat16 (``load_state_dict``
    casts them back to the parameters' dtype)."""
    def small(t):
        return t.to(torch.bfloat16) if torch.is_tensor(t) and t.is_floating_point() and t.dim() > 0 else t

    return {**state, "state": {k: {n: small(t) for n, t in v.items()} for k, v in state["state"].items()}}


class CsvLog:
    """The run's metrics.csv: one row per logged step, columns ``fields``."""

    def __init__(self, path: Path, fields: Sequence[str]) -> None:
        self.path, self.fields = Path(path), list(fields)

    def truncate(self, step: int) -> None:
        """Drop rows past ``step`` (written after the checkpoint a resumed run starts from)."""
        if not self.path.exists():
            return
        try:
            with open(self.path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= step]
        except (ValueError, KeyError, TypeError, csv.Error, UnicodeDecodeError):
            raise InputError(f"{self.path}: damaged log (rows without a step number)") from None
        with atomic_path(self.path) as tmp:
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
                w.writeheader()
                w.writerows(rows)

    def append(self, row: dict) -> None:
        new = not self.path.exists()
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow({k: (round(v, 6) if isinstance(v, float) else v) for k, v in row.items()})


#: A run folder's weights: the finished run's (tools that skip finished runs look for it) and a
#: stopped run's last complete step (usable as it stands; removed when the run finishes).
FINAL_WEIGHTS = "model.safetensors"
STOPPED_WEIGHTS = "stopped.safetensors"


def write_run_weights(run: Path, state: dict, stopped: bool, write: Callable[[Path], object]) -> None:
    """``write(path)`` the run's weights: ``FINAL_WEIGHTS`` when it finished (and the stopped
    file goes), ``STOPPED_WEIGHTS`` when it stopped part-way (nothing before the first step)."""
    if stopped and state["step"] == 0:
        return
    write(Path(run) / (STOPPED_WEIGHTS if stopped else FINAL_WEIGHTS))
    if not stopped:
        (Path(run) / STOPPED_WEIGHTS).unlink(missing_ok=True)


class EpochBatchSampler(torch.utils.data.Sampler):
    """Batches of ``(epoch, index)`` keys: a fresh permutation per epoch (seeded by
    (seed, epoch)), this rank's share of it, from ``start`` = (epoch, batch) on."""

    def __init__(self, n: int, batch_size: int, seed: int = 0, rank: int = 0, world: int = 1,
                 start: tuple[int, int] = (0, 0)) -> None:
        self.n, self.batch_size, self.seed, self.rank, self.world = n, batch_size, seed, rank, world
        self.start = start

    def batches_per_epoch(self) -> int:
        return (self.n // self.world) // self.batch_size

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        epoch, first = self.start
        while True:
            perm = np.random.default_rng([self.seed, 7919, epoch]).permutation(self.n)
            mine = perm[self.rank::self.world][: (self.n // self.world)]
            for b in range(first, self.batches_per_epoch()):
                yield [(epoch, int(i)) for i in mine[b * self.batch_size:(b + 1) * self.batch_size]]
            epoch, first = epoch + 1, 0

    def __len__(self) -> int:  # endless; DataLoader only needs this for its progress
        return 2**31


def quiet_worker(worker_id: int) -> None:
    """A DataLoader worker ignores SIGTERM and Ctrl-C: a terminal's Ctrl-C and a service
    manager's SIGTERM reach the whole process group, and the main process alone stops the run
    (checkpoint, then exit 130 / 143) and then ends its workers. Without this a worker dies
    of the signal (or of the main process's SIGTERM handler it inherited) and the main process
    prints "DataLoader worker … killed by signal" tracebacks.

    And a batch handed over while the main process stops: the worker shares a tensor's memory
    through multiprocessing's resource sharer, whose thread reports a connection the main
    process dropped mid-hand-over (its signal arrived then) through ``sys.excepthook`` as a
    traceback (CI saw one). That connection error is expected there and is dropped; any other
    exception is reported as before."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.excepthook = _without_hand_over_hang_ups(sys.excepthook)


def _without_hand_over_hang_ups(report: Callable) -> Callable:
    """``report`` (an excepthook) except for connection errors raised in multiprocessing's
    resource sharer, which mean only that the receiving process went away."""
    def excepthook(exc_type, exc, tb):
        in_sharer = any(f.f_code.co_filename.endswith(os.path.join("multiprocessing", "resource_sharer.py"))
                        for f, _ in traceback.walk_tb(tb))
        if in_sharer and issubclass(exc_type, (EOFError, OSError)):
            return
        report(exc_type, exc, tb)
    return excepthook


def epoch_loader(data, cfg, rank: int, world: int, state: dict):
    """A DataLoader over ``data`` in :class:`EpochBatchSampler` order from the run's position
    (``state``'s epoch and batch), and the batches per epoch."""
    sampler = EpochBatchSampler(len(data), cfg.batch_size, cfg.seed, rank, world, (state["epoch"], state["batch"]))
    if sampler.batches_per_epoch() == 0:
        raise InputError(f"{len(data)} training samples are fewer than one batch of {cfg.batch_size} per process")
    loader = torch.utils.data.DataLoader(data, batch_sampler=sampler, num_workers=cfg.num_workers,
                                         persistent_workers=cfg.num_workers > 0, worker_init_fn=quiet_worker)
    return loader, sampler.batches_per_epoch()


def train_loop(loader, compute_loss: Callable, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
               ckpts: Checkpoints, log: CsvLog, state: dict, cfg, rank: int, world: int, bar,
               batches_per_epoch: int, extra_row: Callable[[dict], dict | None] | None = None,
               save_final: Callable[[dict, bool], None] | None = None) -> None:
    """The steps of a run, shared by both trainers: ``compute_loss(batch) -> (loss, parts,
    images)``, then the update, the bookkeeping of ``state`` (step, epoch, batch, elapsed_s),
    the CSV row every ``cfg.log_every`` steps (with ``extra_row(state)``'s columns when it
    returns some), a checkpoint every ``cfg.checkpoint_every`` steps and at the end, and the
    ``cfg.max_steps`` / ``cfg.max_minutes`` budget (the same stop on every torchrun process),
    then ``save_final(state, stopped=False)`` on rank 0 (the run's weights file).
    Ctrl-C or SIGTERM (one process): a checkpoint of the last complete step and
    ``save_final(state, stopped=True)``, then the exception goes on; a SIGTERM during a weight
    update takes effect when it ends (a Ctrl-C there keeps only the last periodic checkpoint)."""
    t_start, seen, elapsed0 = time.perf_counter(), 0, state["elapsed_s"]
    updating = terminate_after_update = False

    def on_sigterm(signum, frame):
        """Stop as Ctrl-C does (checkpoint, then exit 143); during a weight update, right after it,
        so the checkpoint holds a complete step even when no earlier one exists."""
        nonlocal terminate_after_update
        if updating:
            terminate_after_update = True
        else:
            raise Terminated

    previous_sigterm = signal.signal(signal.SIGTERM, on_sigterm) if rank == 0 else None
    model.train()
    try:
        for batch in loader:
            if state["step"] >= cfg.max_steps:
                break
            loss, parts, n_images = compute_loss(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            updating = True   # weights and step counter disagree until the counter moves on
            optimizer.step()
            seen += n_images
            state["batch"] += 1
            if state["batch"] >= batches_per_epoch:
                state["epoch"], state["batch"] = state["epoch"] + 1, 0
            state["step"] += 1
            state["elapsed_s"] = elapsed0 + time.perf_counter() - t_start
            updating = False
            if terminate_after_update:
                raise Terminated
            bar.update(1)
            row = None
            if rank == 0 and state["step"] % cfg.log_every == 0:
                row = {"step": state["step"], "epoch": state["epoch"], "loss": float(loss.detach()), **parts,
                       "images_per_s": seen * world / max(1e-9, time.perf_counter() - t_start),
                       "elapsed_s": state["elapsed_s"]}
            extra = extra_row(state) if rank == 0 and extra_row is not None else None
            if extra:
                row = {**(row or {"step": state["step"], "epoch": state["epoch"], "elapsed_s": state["elapsed_s"]}),
                       **extra}
            if row is not None:
                log.append(row)
                bar.set_postfix(loss=f"{float(loss.detach()):.4f}",
                                **{k: f"{v:.3f}" for k, v in (extra or {}).items()})
            out_of_time = bool(cfg.max_minutes) and state["elapsed_s"] >= cfg.max_minutes * 60
            if world > 1:  # every process must stop at the same step, or one waits forever
                flag = torch.tensor([1 if out_of_time else 0])
                torch.distributed.all_reduce(flag, op=torch.distributed.ReduceOp.MAX)
                out_of_time = bool(flag.item())
            if state["step"] % cfg.checkpoint_every == 0 or out_of_time or state["step"] >= cfg.max_steps:
                if world > 1:
                    torch.distributed.barrier()
                if rank == 0:
                    ckpts.save(model, optimizer, dict(state))
            if out_of_time:
                break
    except KeyboardInterrupt:
        # keep what was learnt since the last checkpoint, then stop
        if rank == 0 and world == 1 and not updating:
            ckpts.save(model, optimizer, dict(state))
            if save_final is not None:
                save_final(dict(state), True)
        raise
    finally:
        bar.close()
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)
    if rank == 0 and (ckpts.latest() is None or ckpts.latest()["step"] != state["step"]):
        ckpts.save(model, optimizer, dict(state))
    if rank == 0 and save_final is not None:
        save_final(dict(state), False)

