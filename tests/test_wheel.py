"""shadowpose installed as a user installs it (issue 38): the sdist and the wheel built as a
release is (``python -m build``: the wheel from the sdist), their metadata checked as PyPI
would (``twine check``), the wheel installed into a fresh virtual environment outside the
checkout, and the installed package's commands run from another folder: ``models list``,
``demo``, and ``run`` on the demo's covered clip with the live viewer and an MCAP recording
(package data: the viewer page, the ROS 2 message definitions).

The fresh environment gets its dependencies from the test's own environment (a ``.pth`` line
naming its site-packages, whose own ``.pth`` files — the checkout's editable install among
them — are not read), so nothing is downloaded; shadowpose itself comes only from the wheel.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

import procs
from test_demo import check_demo_output

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    pytest.importorskip("build", reason="needs the dev extra's build (pip install -e '.[dev]')")
    out = tmp_path_factory.mktemp("dist")
    # --no-isolation: the build backend from this environment (setuptools, wheel), nothing fetched
    done = procs.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", out, REPO],
                     capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def installed(dist, tmp_path_factory) -> Path:
    """The ``bin`` folder of a fresh virtual environment with only the wheel installed."""
    venv = tmp_path_factory.mktemp("venv")
    procs.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True, timeout=120)
    purelib = Path(subprocess.check_output([venv / "bin" / "python", "-c",
                                            "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True).strip())
    (purelib / "_shadowpose_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    wheel = next(dist.glob("shadowpose-*.whl"))
    done = procs.run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "--no-deps",
                      "--no-index", "--quiet", wheel], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return venv / "bin"


def test_sdist_and_wheel_pass_twine_check_with_licence_and_extras(dist):
    pytest.importorskip("twine", reason="needs the dev extra's twine")
    files = sorted(dist.iterdir(), key=lambda p: p.suffix)
    assert [p.suffix for p in files] == [".gz", ".whl"], files
    done = procs.run([sys.executable, "-m", "twine", "check", "--strict", *files], capture_output=True, text=True,
                     timeout=120)
    assert done.returncode == 0 and done.stdout.count("PASSED") == 2, done.stdout + done.stderr
    with zipfile.ZipFile(files[1]) as whl:
        names = whl.namelist()
        metadata = whl.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "License-Expression: MIT" in metadata and "Provides-Extra: dev" in metadata
    for data in ("shadowpose/stream/viewer.html", "shadowpose/stream/schema.json",
                 "shadowpose/pose/models/openpose-film-fast.safetensors", "shadowpose/film/calibration.json"):
        assert data in names
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)


def test_the_installed_wheel_runs_outside_the_checkout(installed, tmp_path, openpose_model_path):
    where = tmp_path / "elsewhere"
    where.mkdir()
    python, shadowpose = installed / "python", installed / "shadowpose"

    def cli(*args, timeout=300):
        return procs.run([shadowpose, *args], capture_output=True, text=True, cwd=where, timeout=timeout)

    origin = procs.run([python, "-c", "import shadowpose; print(shadowpose.__file__)"], capture_output=True,
                       text=True, cwd=where, timeout=60)
    assert origin.returncode == 0 and Path(origin.stdout.strip()).is_relative_to(installed.parent), origin
    assert not Path(origin.stdout.strip()).is_relative_to(REPO)

    listed = cli("models", "list")
    assert listed.returncode == 0 and "openpose-film-fast" in listed.stdout, listed.stderr

    demo = cli("demo", "--out", "demo")
    assert demo.returncode == 0, demo.stderr[-3000:]
    check_demo_output(where / "demo", demo.stdout)

    port = free_port()
    with procs.started([shadowpose, "run", "--source", "demo/covered_clip.mp4", "--loop", "--serve", str(port),
                        "--mcap", "run.mcap", "--jsonl", "run.jsonl"], stop_signal=signal.SIGINT, cwd=where,
                       stderr=subprocess.PIPE, text=True) as proc:
        deadline, page = time.monotonic() + 120, None
        while page is None and time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as response:
                    page = response.read().decode()
            except OSError:
                time.sleep(0.5)
        assert page is not None and "<canvas" in page, proc.stderr.read() if proc.poll() is not None else "no page"
        while (not (where / "run.jsonl").is_file() or len((where / "run.jsonl").read_text().splitlines()) < 5) \
                and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 130, proc.stderr.read()
        assert "frames/s" in proc.stderr.read()

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(where / "run.mcap", "rb") as f:
        messages = [(channel.topic, ros) for _, channel, _, ros in
                    make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    records = [json.loads(line) for line in (where / "run.jsonl").read_text().splitlines()]
    assert len(records) >= 5 and any(r["people"] for r in records)
    tracked = [ros for topic, ros in messages if topic == "/humans/bodies/tracked"]
    assert tracked and any(list(m.ids) for m in tracked)
