"""The child processes of the tests: one way to start them and one way to stop them (issue 38).

Every test that starts a process goes through here, so a failing test leaves nothing running:

- a child starts in a session (and process group) of its own, with a mark of its own in its
  environment (``SHADOWPOSE_TEST_PROC``) that everything it starts inherits — roscore's
  rosmaster and rosout call ``setsid`` and leave its group, the environment they keep;
- it is stopped in a ``finally`` (:func:`started`'s exit, :func:`run` after a timeout or an
  error): ``stop_signal`` (SIGTERM, or SIGINT where the test is about Ctrl-C) to its group, up
  to ``grace_s`` seconds for it to exit, then SIGKILL to the group and to every process that
  carries its mark, and it is waited for.

A test that stops its child itself (to check the exit status after a signal) does so inside
the ``with``; the exit then only makes sure. Children get the signals' dispositions of the
test process: where pytest was started with SIGINT ignored (a script's background job), so
are they, and the command's entry point must restore Ctrl-C itself (``shadowpose`` does).

    with procs.started([sys.executable, "-m", "shadowpose.cli", "run", ...],
                       stop_signal=signal.SIGINT, stderr=subprocess.PIPE, text=True) as proc:
        ...
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
import uuid
from collections.abc import Iterator, Sequence

#: the environment variable that marks a test's child and everything it starts
MARK_VAR = "SHADOWPOSE_TEST_PROC"
#: seconds a child has to exit after ``stop_signal`` before SIGKILL
GRACE_S = 10.0


def marked(mark: str, var: str = MARK_VAR) -> list[int]:
    """The pids of the live processes whose environment has ``var=mark`` (this one excepted).
    Reads /proc; elsewhere (or for processes that cannot be read) finds nothing."""
    needle = f"{var}={mark}".encode()
    found = []
    try:
        pids = [int(name) for name in os.listdir("/proc") if name.isdigit()]
    except OSError:
        return []
    for pid in pids:
        if pid == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/environ", "rb") as f:
                if needle in f.read().split(b"\0"):
                    found.append(pid)
        except OSError:   # gone meanwhile, or another user's
            pass
    return found


def kill(pid: int, mark: str | None = None, var: str = MARK_VAR) -> None:
    """SIGKILL to ``pid``'s process group and to every process marked ``mark``; waits (up to
    5 s) until no marked process is left. Nothing is waited for as a child: the caller waits."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)
    if mark is None:
        return
    deadline = time.monotonic() + 5
    while True:
        left = marked(mark, var)
        for other in left:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(other, signal.SIGKILL)
        if not left or time.monotonic() > deadline:
            return
        time.sleep(0.05)


def session(env: dict | None = None) -> tuple[dict, str]:
    """Keywords for ``subprocess.Popen`` or ``asyncio.create_subprocess_exec``: a session of
    its own and a new mark in the environment (``env``, default this process's). Returns them
    and the mark, for :func:`kill`."""
    mark = uuid.uuid4().hex
    return {"start_new_session": True, "env": {**(os.environ if env is None else env), MARK_VAR: mark}}, mark


def start(args: Sequence, **popen) -> subprocess.Popen:
    """``subprocess.Popen(args, **popen)`` in a session of its own, marked (see :func:`session`);
    stop it with :func:`stop` in a ``finally``, or use :func:`started`."""
    keywords, mark = session(popen.pop("env", None))
    proc = subprocess.Popen([str(a) for a in args], **keywords, **popen)
    proc.shadowpose_mark = mark
    return proc


def stop(proc: subprocess.Popen, stop_signal: int = signal.SIGTERM, grace_s: float = GRACE_S) -> int:
    """Stop a child of :func:`start` and everything it started: ``stop_signal`` to its group
    (unless it has exited), ``grace_s`` seconds, SIGKILL to the group and its marked processes,
    then wait. Returns its exit status."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, stop_signal)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(grace_s)
    # the group once more, and what left it: grandchildren may outlive the leader
    kill(proc.pid, getattr(proc, "shadowpose_mark", None))
    return proc.wait()


@contextlib.contextmanager
def started(args: Sequence, stop_signal: int = signal.SIGTERM, grace_s: float = GRACE_S,
            **popen) -> Iterator[subprocess.Popen]:
    """``with started(args, ...) as proc:`` — :func:`start`, and :func:`stop` at the exit, however it is left."""
    proc = start(args, **popen)
    try:
        yield proc
    finally:
        stop(proc, stop_signal, grace_s)
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


def run(args: Sequence, timeout: float = 300, check: bool = False, capture_output: bool = False,
        **popen) -> subprocess.CompletedProcess:
    """``subprocess.run`` for tests: the child in a session of its own, and after a timeout (or
    any other exception, Ctrl-C included) its whole group and marked processes killed —
    ``subprocess.run`` kills the child only, not what it started (torchrun's workers)."""
    if capture_output:
        popen.update(stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    with started(args, stop_signal=signal.SIGKILL, grace_s=0, **popen) as proc:
        out, err = proc.communicate(timeout=timeout)
    done = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    if check:
        done.check_returncode()
    return done
