"""The command line, including bad inputs (one-line errors, non-zero exit, no traceback)."""

import json
import sys
import time

import cv2
import pytest

from shadowpose.cli import main

import procs


def _write(path, rgb):
    cv2.imwrite(str(path), rgb[:, :, ::-1])
    return path


@pytest.fixture
def photos(tmp_path, astronaut):
    d = tmp_path / "photos"
    d.mkdir()
    _write(d / "astro.jpg", astronaut)
    _write(d / "small.png", cv2.resize(astronaut, (256, 256)))
    return d


def run_cli(*args, cwd=None):
    return procs.run([sys.executable, "-m", "shadowpose.cli", *args], capture_output=True, text=True, cwd=cwd,
                     timeout=300)


def test_pose_openpose_format(photos, tmp_path, openpose_model_path):
    out = tmp_path / "kp"
    assert main(["pose", str(photos), "--out", str(out), "-q", "--draw", str(tmp_path / "drawn")]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["astro_keypoints.json", "small_keypoints.json"]
    doc = json.loads((out / "astro_keypoints.json").read_text())
    assert doc["version"] == 1.3 and len(doc["people"]) == 1
    assert len(doc["people"][0]["pose_keypoints_2d"]) == 54
    assert sorted(p.name for p in (tmp_path / "drawn").iterdir()) == ["astro.png", "small.png"]


def test_pose_coco_format_without_gt_writes_id_map(photos, tmp_path, openpose_model_path):
    res = tmp_path / "res.json"
    assert main(["pose", str(photos / "small.png"), str(photos / "astro.jpg"), "--out", str(res),
                 "--format", "coco", "-q"]) == 0
    results = json.loads(res.read_text())
    ids = json.loads((tmp_path / "res.image_ids.json").read_text())["images"]
    assert ids == [{"id": 1, "file_name": "small.png"}, {"id": 2, "file_name": "astro.jpg"}]
    assert {r["image_id"] for r in results} == {1, 2}
    assert all(len(r["keypoints"]) == 51 for r in results)


def test_pose_coco_format_with_gt_ids(coco_person, tmp_path, openpose_model_path):
    gt_path = coco_person / "person_keypoints.json"
    gt = json.loads(gt_path.read_text())
    im = gt["images"][0]
    res = tmp_path / "res.json"
    assert main(["pose", str(coco_person / "images" / im["file_name"]), "--out", str(res),
                 "--format", "coco", "--gt", str(gt_path), "-q"]) == 0
    assert {r["image_id"] for r in json.loads(res.read_text())} == {im["id"]}
    assert not (tmp_path / "res.image_ids.json").exists()


def test_pose_mediapipe_backend(photos, tmp_path):
    out = tmp_path / "kp"
    assert main(["pose", str(photos / "astro.jpg"), "--out", str(out), "--backend", "mediapipe", "-q"]) == 0
    assert len(json.loads((out / "astro_keypoints.json").read_text())["people"]) == 1


@pytest.mark.parametrize("case", ["missing", "corrupt", "empty_dir", "unsupported"])
def test_bad_inputs(tmp_path, case):
    if case == "missing":
        target, message = tmp_path / "nope.jpg", "no such file"
    elif case == "corrupt":
        target, message = tmp_path / "broken.png", "cannot decode image"
        target.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    elif case == "empty_dir":
        target, message = tmp_path / "empty", "folder contains no image files"
        target.mkdir()
    else:
        target, message = tmp_path / "clip.gif2", "unsupported image format '.gif2'"
        target.write_bytes(b"GIF89a")
    out = tmp_path / "out"
    proc = run_cli("pose", target, "--out", out, "-q")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shadowpose: error:"), proc.stderr
    assert message in lines[0] and str(target) in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists() or not any(out.iterdir())


def test_corrupt_image_in_folder_stops_or_is_skipped(photos, tmp_path, openpose_model_path):
    (photos / "zzz_broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 junk")
    out = tmp_path / "kp"
    assert main(["pose", str(photos), "--out", str(out), "-q"]) == 2
    out2 = tmp_path / "kp2"
    assert main(["pose", str(photos), "--out", str(out2), "-q", "--keep-going"]) == 1
    assert sorted(p.name for p in out2.iterdir()) == ["astro_keypoints.json", "small_keypoints.json"]


def test_bad_gt_and_bad_resolution(photos, tmp_path):
    bad = tmp_path / "gt.json"
    bad.write_text("{not json")
    proc = run_cli("pose", photos, "--out", tmp_path / "o", "--gt", bad)
    assert proc.returncode == 2 and "not valid JSON" in proc.stderr and "Traceback" not in proc.stderr
    proc = run_cli("pose", photos, "--out", tmp_path / "o", "--net-resolution", "big")
    assert proc.returncode == 2 and "resolution must look like" in proc.stderr


def test_pose_with_test_time_augmentation(photos, tmp_path, openpose_model_path, capsys):
    out = tmp_path / "kp"
    assert main(["pose", str(photos / "astro.jpg"), "--out", str(out), "--scales", "1", "1.5", "--flip", "-q"]) == 0
    assert len(json.loads((out / "astro_keypoints.json").read_text())["people"]) == 1
    assert main(["pose", str(photos / "astro.jpg"), "--out", str(out), "--backend", "mediapipe", "--flip"]) == 2
    assert "apply to the openpose networks" in capsys.readouterr().err
    assert main(["pose", str(photos / "astro.jpg"), "--out", str(out), "--net-resolution", "1024x1024", "--scales", "3"]) == 2
    assert "a side above 2048" in capsys.readouterr().err
    proc = run_cli("pose", photos, "--out", tmp_path / "o", "--scales", "1", "9")
    assert proc.returncode == 2 and "--scales: 9 must be at most 4" in proc.stderr and "Traceback" not in proc.stderr


def test_models_list():
    proc = run_cli("models", "list")
    assert proc.returncode == 0 and "openpose-mobilenet-thin" in proc.stdout
    # a backend that runs another's weights cut short is named beside them, not as an alias
    assert "openpose-film (also openpose-film-4: its first 4 stages)" in proc.stdout
    assert "(= openpose-film-4" not in proc.stdout


def test_console_script_is_installed():
    import shutil
    from pathlib import Path

    exe = Path(sys.executable).parent / "shadowpose"
    assert exe.exists() or shutil.which("shadowpose")


def test_a_signal_swallowed_on_its_way_is_raised_again_at_the_next_check(ctrl_c):
    """Issue 41: 2 of 24 `run --serve` stopped by SIGTERM 0.02 s after their first line never
    stopped: the handler's exception, raised while the network loaded, was lost. The signal is
    recorded as well, and `run` and `ros` check for it after their set-up and at each frame."""
    import os
    import signal

    from shadowpose.cli import signals
    from shadowpose.errors import Terminated

    for signum, raised in ((signal.SIGTERM, Terminated), (signal.SIGINT, KeyboardInterrupt)):
        previous = signals.install()
        try:
            signals.check()   # nothing came yet
            try:
                os.kill(os.getpid(), signum)
                time.sleep(0.5)   # the handler runs here
            except BaseException:   # as library code that swallows everything would
                pass
            with pytest.raises(raised):
                signals.check()
        finally:
            signals.restore(previous)
    assert signal.getsignal(signal.SIGTERM) is previous[signal.SIGTERM]


def test_every_commands_help_is_shown():
    """argparse formats each help text with ``%``: a registry description's "17 % fewer" once
    broke `run --help` with a traceback. Every command's --help, formatted as it is shown."""
    import argparse

    from shadowpose.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert {"run", "pose", "evaluate", "demo", "ros"} <= set(commands)
    for name, sub in commands.items():
        text = sub.format_help()
        assert text.startswith("usage:"), name
    assert "17 % fewer" in " ".join(commands["run"].format_help().split())   # shown as written
