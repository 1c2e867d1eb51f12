"""Bad input through the real CLI, one or more cases of each class of fault: every one exits
non-zero with one line naming the problem, no traceback, earlier outputs intact and inputs
untouched (docs: README "Exit status")."""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

from shadowpose.cli import main
from shadowpose.io import write_image


def png_header_only(width: int, height: int) -> bytes:
    """A tiny PNG file that declares a huge image (a decompression bomb's header)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


@pytest.fixture
def photos(tmp_path, astronaut):
    folder = tmp_path / "photos"
    write_image(folder / "a.png", astronaut[::4, ::4])
    return folder


def config(tmp_path, photos, text: str):
    path = tmp_path / "cfg.toml"
    path.write_text(f'[data]\nclear_dirs = ["{photos}"]\n' + text)
    return path


CASES = {
    # 1. data loss
    "enhance into its input folder": (lambda t, p: ["enhance", str(p), "--out", str(p), "--enhancer", "clahe"],
                                      "the outputs would replace them"),
    # 2. output paths
    "pose --out is an existing file": (lambda t, p: ["pose", str(p), "--out", str(t / "existing.txt")],
                                       "is a file, not a folder"),
    "export --onnx is a folder": (lambda t, p: ["export", "--onnx", str(p)], "is a folder, not a file"),
    "simulate --figure of an unknown kind": (lambda t, p: ["simulate", str(p), "--out", str(t / "s"), "--figure",
                                                           str(t / "f.xyz")], "unsupported output format"),
    # 3. training configs
    "batch size two": (lambda t, p: ["train", "--config", str(config(t, p, '[train]\nbatch_size = "two"\n')),
                                     "--out", str(t / "run")], "[train] batch_size = 'two'"),
    "misspelt section": (lambda t, p: ["train", "--config", str(config(t, p, "[trian]\nlr = 1e-3\n")),
                                       "--out", str(t / "run")], "unknown section [trian]"),
    "no steps": (lambda t, p: ["train", "--config", str(config(t, p, "[train]\nmax_steps = 0\n")),
                               "--out", str(t / "run")], "max_steps = 0"),
    "clear_dirs as a string": (lambda t, p: ["train", "--config", str(_write(t / "c.toml", f'[data]\nclear_dirs = "{p}"\n')),
                                             "--out", str(t / "run")], "clear_dirs"),
    "not UTF-8": (lambda t, p: ["train", "--config", str(_write(t / "c.toml", b"[data]\nx = '\xff'\n")),
                                "--out", str(t / "run")], "not valid TOML"),
    # 4. dataset files
    "annotations without image_id": (lambda t, p: ["pose", str(p), "--out", str(t / "r.json"), "--format", "coco",
                                                   "--gt", str(_write(t / "gt.json", '{"images": [{"id": 1, '
                                                                  '"file_name": "a.png"}], "annotations": '
                                                                  '[{"keypoints": [' + ",".join(["0"] * 51)
                                                                  + '], "bbox": [0, 0, 1, 1]}]}'))],
                                     "annotations[0] image_id"),
    # 5. numbers out of range
    "threshold 0": (lambda t, p: ["evaluate", str(p), "--out", str(t / "e"), "--threshold-rel", "0"],
                    "--threshold-rel"),
    "fps 0": (lambda t, p: ["run", "--source", str(p), "--fps", "0"], "--fps"),
    "--min-hits without tracking": (lambda t, p: ["run", "--source", str(p), "--no-track", "--min-hits", "3"],
                                    "--min-hits needs the tracker"),
    "huge network input": (lambda t, p: ["pose", str(p), "--out", str(t / "k"), "--net-resolution", "20000x20000"],
                           "--net-resolution"),
    # 6. hostile images
    "decompression bomb": (lambda t, p: ["pose", str(_write(t / "bomb.png", png_header_only(30000, 30000))),
                                         "--out", str(t / "k")], "30000x30000 is 900 million pixels"),
    "a 3x3 image to enhance": (lambda t, p: ["enhance", str(_tiny(t)), "--out", str(t / "o"), "--enhancer", "mbllen"],
                               "too small to enhance"),
    "a 3x3 image to score": (lambda t, p: ["quality", str(_tiny(t)), "--metric", "brisque"], "too small"),
    # 7. weights and models
    "weights with damaged metadata": (lambda t, p: ["enhance", str(p), "--out", str(t / "o"), "--enhancer",
                                                    f"fast:{_damaged_weights(t)}"], "damaged metadata"),
    "pose weights that are an image": (lambda t, p: ["pose", str(p), "--out", str(t / "k"), "--backend",
                                                     f"openpose-film:{p / 'a.png'}"], "not a safetensors"),
    # 8. display and signals
    "--show without a display": (lambda t, p: ["run", "--source", str(p), "--show"], "needs a display"),
}


def _write(path, content):
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _tiny(t):
    return write_image(t / "tiny" / "t.png", np.full((3, 3, 3), 128, np.uint8))


def _damaged_weights(t):
    from safetensors.torch import load_file, save_file

    from shadowpose.enhance import shipped_weights

    path = t / "damaged.safetensors"
    save_file(load_file(str(shipped_weights("fast"))), str(path), metadata={"arch": "fast", "kwargs": "[1, 2]"})
    return path


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_and_harms_nothing(case, tmp_path, photos, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "existing.txt").write_text("keep me")
    argv_of, expected = CASES[case]
    argv = argv_of(tmp_path, photos)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:   # argparse refuses an option
        status = exc.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("usage:")
             and not line.startswith("  ")]
    assert status != 0, case
    assert "Traceback" not in err and len(lines) == 1, err
    assert expected in lines[0], lines[0]
    for p, content in before.items():
        assert p.read_bytes() == content, f"{p} changed"


def test_a_run_on_a_video_without_frames_keeps_the_earlier_keypoints(tmp_path, capsys):
    out = tmp_path / "k.jsonl"
    out.write_text('{"frame": 0}\n')
    empty = _write(tmp_path / "empty.mp4", b"\0" * 64)
    assert main(["run", "--source", str(empty), "--enhancer", "none", "--jsonl", str(out)]) == 2
    assert out.read_text() == '{"frame": 0}\n'


def test_no_traceback_from_the_process_and_debug_shows_one(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text("[train]\nbatch_size = 0\n")
    cmd = [sys.executable, "-m", "shadowpose.cli", "train", "--config", str(bad), "--out", str(tmp_path / "r")]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "batch_size = 0" in proc.stderr
    debug = subprocess.run(cmd[:3] + ["--debug"] + cmd[3:], capture_output=True, text=True)
    assert debug.returncode != 0 and "Traceback" in debug.stderr


@pytest.mark.parametrize("damage", ["cut row", "unterminated quote"])
def test_a_damaged_meta_csv_is_refused_before_any_work(tmp_path, photos, damage, capsys):
    assert main(["simulate", str(photos), "--out", str(tmp_path / "pairs"), "--layers", "1", "-q"]) == 0
    meta = tmp_path / "pairs" / "meta.csv"
    lines = meta.read_text().splitlines()
    lines[1] = lines[1][: len(lines[1]) // 2] if damage == "cut row" else lines[1] + ',"open'
    meta.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "pairs"), "--out", str(tmp_path / "eval")]) == 2
    err = capsys.readouterr().err
    assert "meta.csv" in err and err.count("\n") == 1 and not (tmp_path / "eval").exists()


def test_more_bad_model_files(tmp_path, capsys):
    from shadowpose.enhance.inference import OnnxEnhancer
    from shadowpose.errors import ModelError, InputError
    from shadowpose.pose.torch_openpose import MobilenetThin, export_onnx
    from shadowpose.privacy.calibrate import load_calibration

    garbage = _write(tmp_path / "garbage.bin", b"not a model at all")
    assert main(["models", "fetch", "--from", str(garbage)]) == 2
    assert str(garbage) in capsys.readouterr().err            # the user's file is named, not a copy
    pose_onnx = export_onnx(MobilenetThin(num_stages=1), tmp_path / "pose.onnx")
    with pytest.raises(ModelError, match="not an exported enhancer"):
        OnnxEnhancer(pose_onnx)                                # an ONNX file of another architecture
    with pytest.raises(InputError, match="not a calibration file"):
        load_calibration(_write(tmp_path / "cal.json", '{"curves": []}'))


def test_a_silent_server_costs_seconds_not_half_a_minute():
    import socket
    import threading
    import time

    from shadowpose.stream.sources import URL_TIMEOUT_MS, CaptureSource, SourceError

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(2)
    threading.Thread(target=lambda: server.accept(), daemon=True).start()   # accepts, then says nothing
    start = time.monotonic()
    with pytest.raises(SourceError, match="cannot connect"):
        CaptureSource(f"http://127.0.0.1:{server.getsockname()[1]}/stream.mjpg", live=True, retries=0)
    assert time.monotonic() - start < URL_TIMEOUT_MS / 1000 + 10
    server.close()
