"""``shadowpose adapt``'s budget and state folder: what ``--minutes`` covers and what ``--resume`` finds.

**The budget** covers the whole command — the checks, the film fit, the pseudo-labels, the
shipped network's judgement, the fine-tuning and the judging of its candidates — counted over
resumptions (``STATE/budget.json``: the seconds used so far, charged as each stage ends and on
Ctrl-C). A stage starts only within the budget and stops at its own deadline: the fit and the
trainer at their shares of what is left, the pseudo-labels between two frames, a judgement
between two images (:func:`with_deadline`). What a stage cannot stop inside — one image, one
training step and the validation after it, writing the weights, misjudging how long the
trainer needs before its first step — is the overrun, at most :func:`overrun_allowance`:
:data:`OVERRUN_S` seconds or :data:`OVERRUN_SHARE` of ``--minutes``, whichever is more.

**The state folder** keeps each stage's result as it ends, each file written atomically
(:func:`shadowpose.io.write_json`): ``film.json`` and ``fit.json`` (the fit),
``pseudo_labels.json``, ``judged_shipped.json``, ``run/`` (the trainer's checkpoints every 25
steps and its weights), ``judged_<candidate>.json``, ``ship.json``. ``--resume`` skips every
stage whose file is there and goes on with the first that is not — the trainer from its last
checkpoint — within what is left of ``--minutes`` (a larger ``--minutes`` on resuming gives the
run more). The inputs the run started with are recorded; resuming with others is refused.

For tests and benchmarks, ``SHADOWPOSE_ADAPT_STOP_AFTER=STAGE`` (one of :data:`STAGES`) stops
the command as Ctrl-C does right after that stage's result is kept.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..io import read_json, write_json

#: The stages, in order (their names in budget.json, the progress lines and ``SHADOWPOSE_ADAPT_STOP_AFTER``).
STAGES = ("checks", "fit", "pseudo-labels", "judge shipped", "fine-tune", "judge candidates")
#: The overrun: at most this many seconds past ``--minutes``, or this share of it if more.
OVERRUN_S, OVERRUN_SHARE = 30.0, 0.05
#: The environment variable that stops adapt (as Ctrl-C) after the stage it names.
STOP_AFTER_VAR = "SHADOWPOSE_ADAPT_STOP_AFTER"
BUDGET_FILE = "budget.json"


def overrun_allowance(total_s: float) -> float:
    """The most a run of ``total_s`` seconds' budget may go past it."""
    return max(OVERRUN_S, OVERRUN_SHARE * total_s)


class OutOfTime(Exception):
    """The budget ran out inside a stage (a judgement's deadline passed); not a user error."""


@dataclass
class Budget:
    """``--minutes`` for the whole command, counted over resumptions (see the module docstring)."""

    path: Path
    total_s: float
    used_before_s: float = 0.0          # charged by the earlier runs of this state folder
    stages: dict = field(default_factory=dict)   # finished stage → {"seconds": …, …}
    inputs: dict = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)

    @classmethod
    def open(cls, state: Path, minutes: float, inputs: dict, resume: bool) -> "Budget":
        """A new budget, or with ``resume`` the state folder's (its inputs must be ``inputs``,
        and some of it must be left); each problem one :class:`InputError` naming the file."""
        path = Path(state) / BUDGET_FILE
        budget = cls(path, minutes * 60.0, inputs=inputs)
        if not resume:
            return budget
        if not path.is_file():
            raise InputError(f"{state}: no adapt run to resume")
        doc = read_json(path)
        try:
            used = float(doc["used_s"])
            stages = dict(doc.get("stages", {}))
            before = doc.get("inputs")
            if not used >= 0:
                raise ValueError(f"used_s {used}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{path}: damaged ({exc}); delete {state} to start again") from None
        if isinstance(before, dict):
            changed = [k for k in inputs if k in before and before[k] != inputs[k]]
            if changed:
                raise InputError(f"{state}: was started with other {', '.join(changed)} ({path}); resume with the "
                                 "same ones, or delete it to start again")
        if used >= budget.total_s:
            raise InputError(f"{state}: its run has used {used / 60:.1f} of --minutes {minutes:g} already; resume "
                             "with a larger --minutes to go on")
        budget.used_before_s, budget.stages = used, stages
        return budget

    def used(self) -> float:
        return self.used_before_s + time.perf_counter() - self.started

    def left(self) -> float:
        return self.total_s - self.used()

    def deadline(self, overrun: bool = False) -> float:
        """The ``time.perf_counter()`` at which the budget (with ``overrun``: and its allowance) is spent."""
        return time.perf_counter() + self.left() + (overrun_allowance(self.total_s) if overrun else 0.0)

    def save(self) -> None:
        write_json(self.path, {"minutes": round(self.total_s / 60.0, 4), "used_s": round(self.used(), 1),
                               "overrun_allowance_s": round(overrun_allowance(self.total_s), 1),
                               "stages": self.stages, "inputs": self.inputs}, indent=1)

    def finished(self, stage: str, since: float, **about) -> None:
        """``stage`` has ended and its result is kept (it started at ``used()`` = ``since``):
        charged, recorded, and the stop of ``SHADOWPOSE_ADAPT_STOP_AFTER`` if it names it."""
        self.stages[stage] = {"seconds": round(self.used() - since, 1), **about}
        self.save()
        if os.environ.get(STOP_AFTER_VAR) == stage:
            raise KeyboardInterrupt(f"{STOP_AFTER_VAR}={stage}")

    def line(self) -> str:
        """The budget as a progress line's tail: what is left of it."""
        return f"{max(0.0, self.left()):.0f} s of {self.total_s:.0f} s left"


def with_deadline(estimator, deadline: float, what: str):
    """``estimator`` (with ``predict``) that raises :class:`OutOfTime` (saying ``what`` ran out)
    before an image once ``time.perf_counter()`` is past ``deadline``; counts its images."""
    predict = estimator.predict

    def checked(rgb):
        if time.perf_counter() > deadline:
            raise OutOfTime(what)
        checked.images += 1
        return predict(rgb)

    checked.images = 0
    estimator.predict = checked
    return estimator


__all__ = ["BUDGET_FILE", "Budget", "OVERRUN_S", "OVERRUN_SHARE", "OutOfTime", "STAGES", "STOP_AFTER_VAR",
           "overrun_allowance", "with_deadline"]
