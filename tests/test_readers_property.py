"""Property-based tests (hypothesis) of every reader that takes a user's file: ground truth,
meta.csv, resume caches, run folders, training configs, calibrations. Arbitrary bytes and
arbitrary JSON in; out comes a valid result or a one-line ShadowposeError that names the file,
never another exception (README "Exit status"). Bounded: a few dozen examples per reader."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from shadowpose.errors import ShadowposeError

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scalars = st.none() | st.booleans() | st.integers(-10, 10**6) | st.floats(allow_nan=True) | st.text(max_size=8)
json_values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
                           max_leaves=12)
raw_bytes = st.binary(max_size=300)


def _one_line_or_result(read, path: Path):
    """``read(path)``'s result, or None after a ShadowposeError of one line naming the file."""
    try:
        return read(path)
    except ShadowposeError as exc:
        text = str(exc)
        assert "\n" not in text and text.strip(), repr(text)
        assert path.name in text or str(path.parent) in text, text
        return None


def _as_bytes(content) -> bytes:
    if isinstance(content, bytes):
        return content
    return json.dumps(content, allow_nan=True).encode()


# ---------------------------------------------------------------------------- ground truth

number = st.integers(-5, 500) | st.floats(-5, 500, allow_nan=False) | scalars
image = st.fixed_dictionaries({"id": st.integers(0, 3) | scalars, "file_name": st.sampled_from(["a.png", "b.png", ""]) | scalars},
                              optional={"width": number})
person = st.fixed_dictionaries(
    {"image_id": st.integers(0, 3) | scalars},
    optional={"keypoints": st.lists(number, min_size=51, max_size=51) | json_values,
              "bbox": st.lists(number, min_size=4, max_size=4) | json_values,
              "category_id": st.sampled_from([1, 2]) | scalars, "iscrowd": st.sampled_from([0, 1]) | scalars,
              "id": st.integers(0, 5) | scalars, "area": number, "num_keypoints": number})
coco_docs = st.fixed_dictionaries({"images": st.lists(image | json_values, max_size=3),
                                   "annotations": st.lists(person | json_values, max_size=4)},
                                  optional={"categories": st.lists(json_values, max_size=2) | json_values})


def _read_and_score_gt(path: Path):
    from shadowpose.metrics.groundtruth import coco_oks_ap, pck
    from shadowpose.pose.formats import CocoGroundTruth

    gt = CocoGroundTruth(path)
    people = {i: gt.people(i) for i in gt.images}   # the labels as predictions: scoring must run
    coco_oks_ap(gt, people)
    pck(gt, people)
    return gt


@FAST
@given(content=raw_bytes | json_values | coco_docs)
def test_ground_truth_in_any_shape(content):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "gt.json"
        path.write_bytes(_as_bytes(content))
        _one_line_or_result(_read_and_score_gt, path)


# ---------------------------------------------------------------------------- meta.csv

@pytest.fixture(scope="module")
def pair_folder(tmp_path_factory):
    from shadowpose.io import write_image

    root = tmp_path_factory.mktemp("pairs")
    for sub in ("clear", "shadow_L1"):
        write_image(root / sub / "a.png", np.full((8, 8, 3), 90, np.uint8))
    return root


csv_text = st.lists(st.lists(st.text(max_size=6) | st.sampled_from(["a", "a.png", "1", "name", "layers", '"']),
                             max_size=4), max_size=4).map(lambda rows: "\n".join(",".join(r) for r in rows))


@FAST
@given(content=raw_bytes | csv_text.map(str.encode) | st.just(b"name,layers\na,1\n"))
def test_meta_csv_in_any_shape(pair_folder, content):
    from shadowpose.data import PairFolder

    meta = pair_folder / "meta.csv"
    meta.write_bytes(content)

    def read(path):
        folder = PairFolder(path.parent)
        return [p.meta for p in folder]

    _one_line_or_result(read, meta)


# ---------------------------------------------------------------------------- resume caches

def _records():
    person = st.fixed_dictionaries({"k": st.lists(st.lists(number, min_size=3, max_size=3), min_size=18, max_size=18)
                                    | json_values, "s": number})
    clear = st.fixed_dictionaries({"key": st.just("clear/a"), "people": st.lists(person, max_size=2) | json_values,
                                   "shape": st.lists(st.integers(-1, 99), min_size=2, max_size=2) | json_values})
    twin = st.fixed_dictionaries({"key": st.just("twin/1/a"), "people": st.lists(person, max_size=2) | json_values,
                                  "psnr": number, "ssim": number})
    return st.lists(clear | twin | json_values, max_size=4).map(
        lambda recs: b"".join(json.dumps(r, allow_nan=True).encode() + b"\n" for r in recs))


@FAST
@given(results=raw_bytes | _records(), config=st.none() | raw_bytes | json_values)
def test_result_caches_in_any_shape(results, config):
    from shadowpose.experiments.evaluate import EvalConfig, _people_from_json, _record_check
    from shadowpose.io.cache import ResultCache

    cfg = EvalConfig()
    key = {"enhancer": "none"}
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d) / "cache"
        folder.mkdir()
        (folder / "results.jsonl").write_bytes(results)
        if config is not None:
            (folder / "config.json").write_bytes(_as_bytes(config))

        def read(path):
            cache = ResultCache(folder, key, check=_record_check(cfg))
            cache.close()
            for rec in cache.items.values():   # what evaluate reads of a trusted record
                _people_from_json(rec["people"])
            return cache

        _one_line_or_result(read, folder / "results.jsonl")


# ---------------------------------------------------------------------------- run folders

@FAST
@given(latest=raw_bytes | json_values | st.fixed_dictionaries(
           {"step": number, "epoch": number, "batch": number, "elapsed_s": number}),
       config=raw_bytes | json_values, log=raw_bytes | csv_text.map(str.encode))
def test_run_folders_in_any_shape(latest, config, log):
    from shadowpose.runs import Checkpoints, CsvLog, read_run_config

    with tempfile.TemporaryDirectory() as d:
        run = Path(d)
        (run / "ckpt").mkdir()
        (run / "ckpt" / "latest.json").write_bytes(_as_bytes(latest))
        (run / "config.json").write_bytes(_as_bytes(config))
        (run / "metrics.csv").write_bytes(log)
        state = _one_line_or_result(lambda p: Checkpoints(run, None).latest(), run / "ckpt" / "latest.json")
        if state is not None:   # a trusted record: the position a resumed run starts from
            assert all(isinstance(state[k], int) and state[k] >= 0 for k in ("step", "epoch", "batch"))
        _one_line_or_result(read_run_config, run / "config.json")
        _one_line_or_result(lambda p: CsvLog(p, ["step", "loss"]).truncate(3), run / "metrics.csv")


@FAST
@given(manifest=raw_bytes | json_values | st.fixed_dictionaries(
    {"film_version": st.just("1.0") | scalars, "seed": st.just(0) | scalars},
    optional={"ranges": json_values, "layers": st.lists(st.integers(0, 3) | scalars, max_size=3) | json_values}))
@example(manifest={"film_version": "\n", "seed": 0})   # found on 2026-12-25: a newline in the message
def test_pair_folder_manifests_in_any_shape(manifest):
    from shadowpose.film import DEFAULT_RANGES
    from shadowpose.film.dataset import MANIFEST, _check_manifest

    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        (out / MANIFEST).write_bytes(_as_bytes(manifest))
        layers = _one_line_or_result(lambda p: _check_manifest(out, 0, DEFAULT_RANGES, [1]), out / MANIFEST)
        if layers is not None:
            assert 1 in layers and all(type(n) is int for n in layers)


# ---------------------------------------------------------------------------- configs

toml_value = st.recursive(st.booleans() | st.integers(-3, 10**6) | st.floats(allow_nan=False) | st.text(max_size=6),
                          lambda inner: st.lists(inner, max_size=3), max_leaves=6)
SETTINGS = ["arch", "kwargs", "init", "clear_dirs", "crop", "long_side", "layers", "severity", "batch_size", "lr",
            "max_steps", "device", "num_workers", "feature_net", "structural", "perceptual", "edge", "pose", "bogus"]
toml_docs = st.dictionaries(st.sampled_from(["model", "data", "train", "loss", "other"]),
                            st.dictionaries(st.sampled_from(SETTINGS), toml_value | st.dictionaries(
                                st.sampled_from(["width", "stride", "k", "ch"]), st.integers(-3, 10**5), max_size=2),
                                max_size=4), max_size=4)


def _toml(doc: dict) -> bytes:
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v) if v == v and abs(v) != float("inf") else "0"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        return "[" + ", ".join(value(x) for x in v) + "]"

    return "".join(f"[{s}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in kv.items()) for s, kv in doc.items()).encode()


@FAST
@given(content=raw_bytes | toml_docs.map(_toml))
def test_training_configs_in_any_shape(content):
    from shadowpose.enhance.train import TrainConfig

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cfg.toml"
        path.write_bytes(content)

        def read(p):
            cfg = TrainConfig.from_toml(p)
            cfg.check()   # what train() runs before any work (ValueError: reported as one line there)
            return cfg

        try:
            _one_line_or_result(read, path)
        except ValueError as exc:   # train() turns these into "training config: …" InputErrors
            assert "\n" not in str(exc) and ": " in str(exc)


# ---------------------------------------------------------------------------- calibrations

@FAST
@given(content=raw_bytes | json_values | st.fixed_dictionaries(
    {"sseq_clear": number, "curves": st.dictionaries(st.sampled_from(["sr", "contrast", "veil"]),
                                                     st.dictionaries(st.sampled_from(["0", "1", "3", "x"]), number)),
     "expected": json_values, "faces": json_values}))
def test_calibration_files_in_any_shape(content):
    from shadowpose.privacy.calibrate import calibrate, load_calibration

    frames = [np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)]

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cal.json"
        path.write_bytes(_as_bytes(content))
        cal = _one_line_or_result(load_calibration, path)
        if cal is not None:   # a file that loads must calibrate (with a stand-in for SSEQ's model)
            import shadowpose.privacy.calibrate as calibrate_module

            stats = {"sseq": 30.0, "contrast": 0.1, "veil": 0.3}
            original = calibrate_module.frame_statistics
            calibrate_module.frame_statistics = lambda rgb, model: stats
            try:
                _one_line_or_result(lambda p: calibrate(frames, "model.mat", source=str(p), calibration=cal), path)
            finally:
                calibrate_module.frame_statistics = original
