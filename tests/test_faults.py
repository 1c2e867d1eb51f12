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

import procs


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
    # 9. two outputs, or an output and an input, at one path (issue 41): refused, nothing replaced
    "run --jsonl and --mcap at one path": (lambda t, p: ["run", "--source", str(p), "--mcap", str(t / "o.mcap"),
                                                         "--jsonl", str(t / "o.mcap")], "name the same path"),
    "run --jsonl and --openpose-json at one path": (lambda t, p: ["run", "--source", str(p), "--jsonl", str(t / "o"),
                                                                  "--openpose-json", str(t / "o")], "name the same path"),
    "adapt --out and --figure at one path": (lambda t, p: ["adapt", str(p), "--out", str(t / "w.png"), "--figure",
                                                           str(t / "w.png")], "name the same path"),
    "run --jsonl is its own source": (lambda t, p: ["run", "--source", str(p / "a.png"), "--jsonl", str(p / "a.png")],
                                      "is the input of --source"),
    "pose --format coco --out is an input photo": (lambda t, p: ["pose", str(p / "a.png"), "--format", "coco",
                                                                 "--out", str(p / "a.png")], "is the input of INPUT"),
    # 10. an existing file of another kind at an output path: refused (our own kind is replaced)
    "run --mcap over a text file": (lambda t, p: ["run", "--source", str(p), "--mcap", str(_write(t / "n.mcap", "notes"))],
                                    "is not an MCAP recording"),
    "run --jsonl over a photo": (lambda t, p: ["run", "--source", str(p), "--jsonl",
                                               str(_write(t / "k.jsonl", (p / "a.png").read_bytes()))], "is not JSON lines"),
    "pose --format coco over a text file": (lambda t, p: ["pose", str(p), "--format", "coco", "--out",
                                                          str(t / "existing.txt")], "is not a JSON file"),
    "export --onnx over a JSON file": (lambda t, p: ["export", "--enhancer", "fast", "--onnx",
                                                     str(_write(t / "m.onnx", "{}"))], "is not an ONNX model"),
    "simulate a video over a text file": (lambda t, p: ["simulate", str(_write(t / "v.mp4", b"\x00\x00\x00\x18ftypmp42")),
                                                        "--layers", "2", "--out", str(_write(t / "o.mp4", "notes"))],
                                          "is not a video"),
    "adapt --out over a text file": (lambda t, p: ["adapt", str(p), "--out", str(_write(t / "w.safetensors", "notes"))],
                                     "is not safetensors weights"),
    "adapt --figure over weights": (lambda t, p: ["adapt", str(p), "--out", str(t / "w.safetensors"), "--figure",
                                                  str(_write(t / "f.png", "not a picture"))], "is not a figure"),
    # 11. what would be dropped without a word
    "run --source twice": (lambda t, p: ["run", "--source", str(p), "--source", str(p)], "two cameras are named"),
    "run one source for two cameras": (lambda t, p: ["run", "--source", f"a={p}", "--source", f"b={p}"],
                                       "camera 'b': the same source as camera 'a'"),
    "ros one source for two cameras": (lambda t, p: ["ros", "--source", f"a={p}", "--source", f"b={p}"],
                                       "camera 'b': the same source as camera 'a'"),
    "run --mqtt port 0": (lambda t, p: ["run", "--source", str(p), "--mqtt", "mqtt://127.0.0.1:0/x"],
                          "the port must be a number 1..65535"),
    "run --mqtt-ca that is no certificate": (lambda t, p: ["run", "--source", str(p), "--mqtt", "mqtts://127.0.0.1/x",
                                                           "--mqtt-ca", str(t / "existing.txt")],
                                             "not a CA certificate OpenSSL can read"),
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


def test_an_earlier_output_of_the_same_kind_is_replaced(tmp_path, photos, capsys):
    """The other half of the rule (docs: README "Exit status"): a file of the kind the command
    writes — an earlier run's records, results, figure — is replaced, without a word."""
    from shadowpose.io.kinds import looks_like

    records, results = tmp_path / "k.jsonl", tmp_path / "r.json"
    records.write_text('{"frame": 0, "people": []}\n')
    results.write_text("[]")
    assert main(["run", "--source", str(photos), "--jsonl", str(records), "--max-frames", "1"]) == 0
    assert main(["pose", str(photos), "--format", "coco", "--out", str(results), "-q"]) == 0
    assert looks_like("jsonl", records.read_bytes()) and '"v": 3' in records.read_text()
    assert results.read_text() != "[]" and looks_like("json", results.read_bytes())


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
    proc = procs.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "batch_size = 0" in proc.stderr
    debug = procs.run(cmd[:3] + ["--debug"] + cmd[3:], capture_output=True, text=True)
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


# ---------------------------------------------------------------------------------------------
# Issue 30: each class of fault at least twice, in different commands (README "Exit status").

def _gt(t, annotations, images=None):
    doc = {"images": images or [{"id": 1, "file_name": "a.png"}], "annotations": annotations}
    return _write(t / "gt.json", __import__("json").dumps(doc))


PERSON = {"image_id": 1, "keypoints": [10.0, 20.0, 2] * 17, "bbox": [0, 0, 50, 120]}


def _pairs(t, p, annotations=None, photos=None):
    """A one-layer pair folder of the photos (with annotations.json when given)."""
    out = t / "pairs"
    assert main(["simulate", str(photos or p), "--out", str(out), "--layers", "1", "-q"]) == 0
    if annotations is not None:
        _write(out / "annotations.json", __import__("json").dumps(
            {"images": [{"id": 1, "file_name": "a.png"}], "annotations": annotations}))
    return out


def _damaged_cache(t, name, files):
    for rel, content in files.items():
        _write(_mkdirs(t / name / "cache" / rel), content)
    return t / name


def _mkdirs(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _loop(t):
    link = t / "loop"
    link.symlink_to(link)
    return link


def _uniform(t, size=(64, 64)):
    folder = t / "uniform"
    for i in range(2):
        write_image(folder / f"u{i}.png", np.full((*size, 3), 128, np.uint8))
    return folder


def _sseq_model():
    import os
    from pathlib import Path

    shared = Path(os.environ.get("SHADOWPOSE_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    path = shared / "models" / "sseq" / "model.mat"
    if not path.is_file():
        pytest.skip(f"{path} is absent (the SSEQ model of ../shared)")
    return str(path)


def _fast_onnx(t):
    from shadowpose.enhance import create_enhancer
    from shadowpose.enhance.inference import export_onnx

    enh = create_enhancer("fast")
    return export_onnx(enh.model, t / "fast.onnx", arch=enh.meta["arch"], kwargs=enh.meta.get("kwargs"))


def _shipped_fast():
    from shadowpose.enhance import shipped_weights

    return shipped_weights("fast")


CLASS_CASES = {
    # ground truth of the wrong types or missing fields, wherever a command reads it
    "gt: keypoints as strings (pose --gt)": (
        lambda t, p: ["pose", str(p), "--out", str(t / "r.json"), "--format", "coco", "--gt",
                      str(_gt(t, [{**PERSON, "keypoints": ["12.0"] * 51}]))], "annotations[0] keypoints.0"),
    "gt: a person without keypoints (evaluate)": (
        lambda t, p: ["evaluate", str(_pairs(t, p, [{"image_id": 1, "bbox": [0, 0, 1, 1]}])), "--out", str(t / "e")],
        "annotations[0] keypoints: Field required"),
    "gt: an annotation that is not an object (simulate --gt)": (
        lambda t, p: ["simulate", str(p), "--out", str(t / "s"), "--gt", str(_gt(t, [[1, 2]]))],
        "annotations[0] is list, not an object"),
    "gt: a box of NaN (pose --gt)": (
        lambda t, p: ["pose", str(p), "--out", str(t / "r.json"), "--format", "coco", "--gt",
                      str(_write(t / "gt.json", '{"images": [{"id": 1, "file_name": "a.png"}], "annotations": '
                                 '[{"image_id": 1, "keypoints": [' + ",".join(["1"] * 51) + '], "bbox": [0, 0, NaN, 1]}]}'))],
        "annotations[0] bbox.2"),
    # damaged resume state: reported, never trusted
    "cache: binary results (evaluate)": (
        lambda t, p: ["evaluate", str(_pairs(t, p)), "--out",
                      str(_damaged_cache(t, "e", {"results.jsonl": b"\xff\xfe\x00\x01garbage\n"}))],
        "damaged cache (line 1 is not JSON text)"),
    "cache: config.json not an object (evaluate)": (
        lambda t, p: ["evaluate", str(_pairs(t, p)), "--out", str(_damaged_cache(t, "e", {"config.json": "[1, 2]\n"}))],
        "damaged cache (not the settings of a cache)"),
    "cache: lines that are not records (privacy-audit)": (
        lambda t, p: ["privacy-audit", str(_pairs(t, p)), "--attack", "wiener", "--out",
                      str(_damaged_cache(t, "a", {"results.jsonl": "[1, 2]\n"}))], "line 1 is not a result record"),
    "pair folder: simulate.json of binary bytes (simulate)": (
        lambda t, p: ["simulate", str(p), "--out", str(_write(_mkdirs(t / "pairs" / "simulate.json"), b"\xff\x00").parent),
                      "--layers", "1"], "simulate.json: damaged"),
    "run folder: latest.json of binary bytes (train --resume)": (
        lambda t, p: ["train", "--config", str(config(t, p, "")), "--out",
                      str(_write(_mkdirs(t / "run" / "ckpt" / "latest.json"), b"\xff\xfe").parent.parent), "--resume"],
        "damaged (not a checkpoint record)"),
    "run folder: latest.json that is not a record (train --resume)": (
        lambda t, p: ["train", "--config", str(config(t, p, "")), "--out",
                      str(_write(_mkdirs(t / "run" / "ckpt" / "latest.json"), '{"step": "3"}').parent.parent),
                      "--resume"], "damaged (not a checkpoint record)"),
    # training settings that cannot run: one line before any work
    "train: device cuda without CUDA": (
        lambda t, p: ["train", "--config", str(config(t, p, '[train]\ndevice = "cuda"\n')), "--out", str(t / "run")],
        "CUDA is not available"),
    "train: a negative width": (
        lambda t, p: ["train", "--config", str(config(t, p, "[model]\nkwargs = {width = -3}\n")), "--out", str(t / "run")],
        "width = -3"),
    "train: a network of absurd size": (
        lambda t, p: ["train", "--config", str(config(t, p, '[model]\narch = "mbllen"\nkwargs = {k = 200}\n')),
                      "--out", str(t / "run")], "million parameters"),
    "train: feature_net weights that are garbage": (
        lambda t, p: ["train", "--config", str(config(t, p, f'[loss]\nfeature_net = "resnet50:{_write(t / "g.pt", b"garbage")}"\n')),
                      "--out", str(t / "run")], "not a torchvision ResNet-50 state dict"),
    "train: init weights that do not fit the kwargs": (
        lambda t, p: ["train", "--config", str(config(t, p, f'[model]\ninit = "{_shipped_fast()}"\nkwargs = {{width = 16}}\n')),
                      "--out", str(t / "run")], "does not fit kwargs"),
    "train: only photos below the enhancers' minimum": (
        lambda t, p: ["train", "--config", str(_write(t / "c.toml", f'[data]\nclear_dirs = ["{_tiny(t).parent}"]\n'
                                                      "long_side = 64\ncrop = 32\n")), "--out", str(t / "run")],
        "no training photos left"),
    # a symbolic link loop as an input, an output or a config
    "symlink loop as the input (pose)": (lambda t, p: ["pose", str(_loop(t)), "--out", str(t / "k")], "symbolic link"),
    "symlink loop as the output (enhance)": (
        lambda t, p: ["enhance", str(p), "--out", str(_loop(t)), "--enhancer", "clahe"], "symbolic link loop"),
    "symlink loop as the config (train)": (
        lambda t, p: ["train", "--config", str(_loop(t)), "--out", str(t / "run")], "symbolic link that leads nowhere"),
    # exports that would not run as named
    "export an enhancer without .onnx": (lambda t, p: ["export", "--enhancer", "fast", "--onnx", str(t / "fast")],
                                         "must end in .onnx"),
    "export a pose network without .onnx": (
        lambda t, p: ["export", "--backend", "openpose-film", "--onnx", str(t / "pose")], "must end in .onnx"),
    "an ONNX enhancer under another architecture's name (enhance)": (
        lambda t, p: ["enhance", str(p), "--out", str(t / "o"), "--enhancer", f"minires:{_fast_onnx(t)}"],
        "holds a 'fast' network, not 'minires'"),
    "an ONNX enhancer under another architecture's name (run)": (
        lambda t, p: ["run", "--source", str(p), "--enhancer", f"aodnet:{_fast_onnx(t)}", "--backend", "openpose"],
        "holds a 'fast' network, not 'aodnet'"),
    # numbers from too little: never a result, never advice
    "a uniform image scored (quality)": (lambda t, p: ["quality", str(_uniform(t)), "--metric", "brisque"],
                                         "BRISQUE is undefined"),
    "uniform photos scored (evaluate --brisque)": (
        lambda t, p: ["evaluate", str(_pairs(t, p, photos=_uniform(t))), "--out", str(t / "e"), "--brisque"],
        "BRISQUE is undefined"),
    "uniform frames calibrated (calibrate)": (
        lambda t, p: ["calibrate", str(_uniform(t)), "--sseq-model", _sseq_model()], "none of its 2 frames can be scored"),
    "tiny frames calibrated (calibrate)": (
        lambda t, p: ["calibrate", str(_tiny(t).parent), "--sseq-model", _sseq_model()], "too small to calibrate"),
    "a clear reference of another size (calibrate --clear)": (
        lambda t, p: ["calibrate", str(p), "--clear", str(_uniform(t, (40, 90))), "--sseq-model", _sseq_model()],
        "the clear reference must be frames of the same camera"),
}


@pytest.mark.parametrize("case", list(CLASS_CASES))
def test_each_class_of_fault_is_one_line_everywhere(case, tmp_path, photos, capsys, monkeypatch):
    monkeypatch.setitem(CASES, case, CLASS_CASES[case])
    test_bad_input_is_one_line_and_harms_nothing(case, tmp_path, photos, capsys, monkeypatch)


def _train_config(t, photos, text=""):
    return _write(t / "cfg.toml", f'[data]\nclear_dirs = ["{photos}"]\nlong_side = 64\ncrop = 32\n[train]\nbatch_size = 1\n'
                                  f"max_steps = 2\ncheckpoint_every = 1\nthreads = 1\nnum_workers = 0\n[loss]\n"
                                  f'perceptual = 0.0\nfeature_net = "none"\n{text}')


def test_a_garbage_optimiser_state_on_resume_is_one_line(tmp_path, photos, capsys):
    cfg = _train_config(tmp_path, photos)
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "run"), "-q"]) == 0
    optim = next((tmp_path / "run" / "ckpt").glob("*.optim.pt"))
    optim.write_bytes(b"\x80\x04garbage that is no pickle")
    capsys.readouterr()
    cfg.write_text(cfg.read_text().replace("max_steps = 2", "max_steps = 4"))
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "run"), "--resume", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot be loaded" in err and "not a PyTorch optimiser state" in err, err


def test_training_photos_below_the_minimum_are_skipped_with_a_word(tmp_path, photos, capsys):
    write_image(photos / "tiny.png", np.full((3, 3, 3), 128, np.uint8))
    assert main(["train", "--config", str(_train_config(tmp_path, photos)), "--out", str(tmp_path / "run"), "-q"]) == 0
    err = capsys.readouterr().err
    assert "warning: skipped 1 training photos smaller than 16x16" in err and "tiny.png (3x3)" in err


def test_a_worker_whose_batch_hand_over_is_cut_off_prints_no_traceback(tmp_path):
    """The CI failure behind the test below, made certain: a DataLoader worker shares a tensor
    through multiprocessing's resource sharer, the main process stops mid-hand-over and hangs up;
    the worker's sharer thread reported that as a traceback. Other exceptions still report."""
    script = tmp_path / "worker.py"
    script.write_text(
        "import os, socket, sys, time\n"
        "from multiprocessing import resource_sharer\n"
        "from shadowpose.runs import quiet_worker\n"
        "quiet_worker(0)\n"
        "shared = resource_sharer.DupFd(os.open(os.devnull, os.O_RDONLY))\n"
        "address, _ = shared._id\n"
        "for _ in range(3):\n"
        "    s = socket.socket(socket.AF_UNIX); s.connect(address); s.close()\n"
        "time.sleep(0.5)\n"
        "sys.excepthook(ValueError, ValueError('still reported'), None)\n")
    done = procs.run([sys.executable, script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr, done.stderr
    assert "ValueError: still reported" in done.stderr


def test_sigterm_while_training_with_workers_checkpoints_quietly(tmp_path, photos):
    """A real process group gets SIGTERM (a service manager's stop): the DataLoader worker
    ignores it, the main process checkpoints and exits 143 without worker tracebacks."""
    import os
    import signal
    import time

    cfg = _train_config(tmp_path, photos).read_text().replace("max_steps = 2", "max_steps = 100000") \
        .replace("num_workers = 0", "num_workers = 1")
    (tmp_path / "cfg.toml").write_text(cfg)
    with procs.started([sys.executable, "-m", "shadowpose.cli", "train", "--config", tmp_path / "cfg.toml",
                        "--out", tmp_path / "run", "-q"], stderr=subprocess.PIPE, text=True) as proc:
        latest = tmp_path / "run" / "ckpt" / "latest.json"
        deadline = time.monotonic() + 120
        while not latest.is_file() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        time.sleep(1.0)   # a few steps with the worker running
        os.killpg(proc.pid, signal.SIGTERM)   # the whole group, as a service manager does
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "DataLoader worker" not in err, err
    assert err.strip().splitlines()[-1] == "shadowpose: terminated"
    assert __import__("json").loads(latest.read_text())["step"] > 0


def test_malformed_http_is_answered_400_with_one_line_at_most(capfd):
    import socket

    from shadowpose.stream.server import LiveServer

    server = LiveServer("127.0.0.1", 0).start()
    requests = [b"GET / HTTP/1.1\r\nHost: x\r\nX-Long: " + b"a" * 100_000 + b"\r\n\r\n",
                b"GET / HTTP/1.1\r\n" + b"".join(b"X-%d: v\r\n" % i for i in range(300)) + b"\r\n",
                b"\x16\x03\x01 not HTTP at all\r\n\r\n"]
    try:
        for raw in requests * 2:
            with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
                s.sendall(raw)
                assert b" 400 Bad Request" in s.recv(64)
        with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:   # still serving
            s.sendall(b"GET /skeleton.json HTTP/1.1\r\nHost: x\r\n\r\n")
            assert s.recv(64).startswith(b"HTTP/1.1 200")
    finally:
        server.stop()
    err = capfd.readouterr().err
    assert "Traceback" not in err and err.count("\n") <= 1, err
    assert server.log.lines == 1 and server.log.skipped >= 1   # the rest within 10 s: counted, not printed


def test_the_enhancer_help_names_none_once(capsys):
    from shadowpose.cli import build_parser

    for command in ("run", "ros", "evaluate", "enhance"):
        sub = build_parser()._subparsers._group_actions[0].choices[command]
        text = next(a.help for a in sub._actions if "--enhancer" in a.option_strings)
        assert text.count("none:") == 1, (command, text)


def test_models_list_shows_every_selectable_model_and_a_damaged_one(capsys, monkeypatch, tmp_path):
    from dataclasses import replace

    from shadowpose.enhance import ENHANCERS, SHIPPED
    from shadowpose.pose import SHIPPED as POSE_SHIPPED

    assert main(["models", "list"]) == 0
    out = capsys.readouterr().out
    for name in [*POSE_SHIPPED, *(n for n in SHIPPED), "openpose-mobilenet-thin"]:
        assert f"  {name}" in out, name
    assert out.count("checksum verified") >= len(POSE_SHIPPED) + len(SHIPPED)
    assert "Apache-2.0" in out and "MIT" in out and "training/fast" in out and "MB" in out
    damaged = _write(tmp_path / "aodnet.safetensors", b"not the shipped file")
    entry = ENHANCERS.get("aodnet")
    monkeypatch.setitem(ENHANCERS._entries, "aodnet", replace(entry, weights=replace(entry.weights, file=damaged)))
    assert main(["models", "list"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("  aodnet"))
    assert "checksum FAILS" in line


def test_an_onnx_enhancer_records_its_architecture(tmp_path):
    import onnx

    path = _fast_onnx(tmp_path)
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert props["arch"] == "fast" and isinstance(__import__("json").loads(props["kwargs"]), dict)
    from shadowpose.enhance import create_enhancer

    assert create_enhancer(f"default:{path}").arch == "fast"   # default is fast: accepted
    assert create_enhancer(f"attacker:{path}").arch == "fast"


def test_calibrate_gives_no_advice_from_statistics_that_disagree(tmp_path, capsys):
    model = _sseq_model()
    rng = np.random.default_rng(0)
    for i in range(2):   # noise: nothing like the calibration photos, the statistics disagree by layers
        write_image(tmp_path / "noise" / f"n{i}.png", rng.integers(0, 256, (120, 160, 3), dtype=np.uint8))
    assert main(["calibrate", str(tmp_path / "noise"), "--sseq-model", model]) == 0
    out = capsys.readouterr().out
    advice = next(line for line in out.splitlines() if line.startswith("**Recommendation:**"))
    assert "none: the statistics disagree by" in advice and "layer —" not in advice and "keep" not in advice


def test_the_server_stops_in_seconds_with_clients_that_stopped_reading():
    import socket
    import time

    from shadowpose.stream.server import STOP_TIMEOUT_S, LiveServer

    server = LiveServer("127.0.0.1", 0).start()
    clients = []
    for _ in range(3):   # connected, a 4 KB window, never read: their handlers block in a write
        c = socket.socket()
        c.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        c.connect(("127.0.0.1", server.port))
        c.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        clients.append(c)
    time.sleep(0.3)
    for i in range(300):
        server.publish({"frame": i, "people": [{"k": [[1.5] * 3] * 18}]})
        time.sleep(0.002)
    time.sleep(0.3)
    start = time.monotonic()
    server.stop()
    assert time.monotonic() - start < STOP_TIMEOUT_S + 4 and not server._thread.is_alive()
    assert server.dropped > 0   # their queues lost the oldest records (the send buffers are small)
    for c in clients:
        c.close()
