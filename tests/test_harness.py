"""The test harness itself: the suite started as a script's background job leaves nothing behind (issue 38).

A fresh clone's ``nohup make test &`` from a script runs pytest with SIGINT ignored (POSIX shells
ignore it for background jobs, and an ignored signal stays ignored across ``exec``). There, three
tests once failed because their children never took Ctrl-C, and two ROS nodes ran on for 15
minutes after the suite. This test runs the suite's tests that rely on Ctrl-C reaching a child —
and one that fails with its child still running — in a pytest started under a parent that
ignores SIGINT, then looks for any process that inherited the run's mark.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import procs
from test_ros import _ros_missing

TESTS = Path(__file__).resolve().parent
#: the mark of everything the child suite starts: its own variable, since tests/procs.py gives
#: each of the child suite's children a mark of its own in ``procs.MARK_VAR``
HARNESS_VAR = "SHADOWPOSE_HARNESS_RUN"

#: the process-starting tests whose children are stopped by a signal, as they are named in the suite
SIGNAL_TESTS = [
    "test_stream.py::test_ctrl_c_stops_cleanly_with_a_summary",
    "test_mcap.py::test_sigterm_leaves_a_complete_readable_file",
    "test_mcap.py::test_a_signal_while_a_frame_is_written_waits_for_the_frame",
]
ROS_TESTS = ["test_ros.py::test_the_node_waits_for_a_restarted_roscore_and_registers_again",
             "test_ros.py::test_the_node_publishes_ros4hri_bodies_from_a_covered_camera_topic"]

FAILING_TEST = '''
import signal, subprocess, sys
import procs

def test_fails_with_its_children_running():
    with procs.started([sys.executable, "-c", "import time; time.sleep(600)"]):
        with procs.started([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)"]):
            assert False, "a failing test"
'''

IGNORE_SIGINT_THEN_EXEC = textwrap.dedent("""
    import os, signal, sys
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # as a shell does for `cmd &` in a script
    os.execv(sys.executable, [sys.executable, *sys.argv[1:]])
""")


def test_the_suite_under_an_ignored_sigint_passes_and_leaves_no_process(tmp_path):
    failing = tmp_path / "test_failing_harness_case.py"
    failing.write_text(FAILING_TEST)
    selected = [str(TESTS / t) for t in SIGNAL_TESTS + ([] if _ros_missing() else ROS_TESTS)]
    mark = uuid.uuid4().hex
    env = {**os.environ, HARNESS_VAR: mark, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    log = tmp_path / "suite.log"   # a file, not a pipe: a child left running would hold a pipe open
    with open(log, "w") as sink:
        child = procs.start([sys.executable, "-c", IGNORE_SIGINT_THEN_EXEC, "-m", "pytest", "-q", "-p",
                             "no:cacheprovider", "--rootdir", TESTS.parent, *selected, failing],
                            env=env, cwd=TESTS.parent, stdout=sink, stderr=subprocess.STDOUT)
    try:
        child.wait(timeout=600)
        out = log.read_text()
        left = []
        deadline = time.monotonic() + 5   # a process that is exiting right now gets a moment
        while (left := procs.marked(mark, HARNESS_VAR)) and time.monotonic() < deadline:
            time.sleep(0.2)
        described = [Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                     for pid in left if Path(f"/proc/{pid}/cmdline").exists()]
    finally:
        procs.stop(child, signal.SIGKILL, grace_s=0)
        procs.kill(child.pid, mark, HARNESS_VAR)
    assert not left, f"left running after the suite: {described}"
    # the signal tests pass; the failing one fails, and only it
    summary = out.strip().splitlines()[-1]
    assert child.returncode == 1, out[-3000:]
    assert f"1 failed, {len(selected)} passed" in summary, out[-3000:]
    assert "test_fails_with_its_children_running" in out
