"""shadowpose evaluate end to end on small pair folders, and the enhancers."""

import json
import shutil

import cv2
import numpy as np
import pytest

from shadowpose.cli import main
from shadowpose.enhance import create_enhancer, parse_spec
from shadowpose.errors import InputError
from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.film import simulate


@pytest.fixture(scope="module")
def pairs(tmp_path_factory, astronaut):
    """A pair folder of three small photos of the astronaut (one person each)."""
    root = tmp_path_factory.mktemp("data")
    src = root / "in"
    src.mkdir()
    for i, (w, h) in enumerate([(256, 256), (320, 240), (240, 320)]):
        crop = astronaut[: 512 * h // max(w, h), : 512 * w // max(w, h)]
        cv2.imwrite(str(src / f"photo{i}.png"), cv2.resize(crop, (w, h))[:, :, ::-1])
    out = root / "pairs"
    assert main(["simulate", str(src), "--layers", "1", "3", "--seed", "2", "--out", str(out), "-q"]) == 0
    return out


def test_clear_against_itself_scores_one(tmp_path, pairs):
    twin = tmp_path / "same"
    shutil.copytree(pairs / "clear", twin / "clear")
    shutil.copytree(pairs / "clear", twin / "shadow_L1")
    m = evaluate_pairs(twin, tmp_path / "out", EvalConfig(), progress=False)
    o = m["overall"]
    assert o["n_c"] > 0 and o["dr"] == 1.0 and o["smap"] == 1.0 and o["kr"] == 1.0


def test_evaluate_writes_its_outputs(tmp_path, pairs, openpose_model_path):
    out = tmp_path / "eval"
    assert main(["evaluate", str(pairs), "--out", str(out), "--group-by", "jpeg_quality", "-q"]) == 0
    assert {p.name for p in out.iterdir()} >= {"metrics.json", "report.md", "per_image.csv", "metrics_by_layers.png", "cache"}
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["by_layers"]) == {"1", "3"} and m["film_version"] == ["1.0"]
    for g in [m["overall"], *m["by_layers"].values()]:
        assert {"dr", "smap", "kr", "n_c", "n_e", "n_te", "n_images"} <= set(g)
        assert g["n_te"] <= min(g["n_c"], g["n_e"])
    assert m["overall"]["n_images"] == 6 and m["by_layers"]["1"]["n_images"] == 3
    assert all("jpeg_quality" in g for g in m["groups"])
    report = (out / "report.md").read_text()
    assert "| 3 |" in report and "KR" in report
    assert len((out / "per_image.csv").read_text().splitlines()) == 7


def test_evaluate_resumes_after_a_kill(tmp_path, pairs, openpose_model_path):
    out = tmp_path / "eval"
    first = evaluate_pairs(pairs, out, EvalConfig(enhancer="clahe"), progress=False)
    cache = out / "cache" / "results.jsonl"
    lines = cache.read_text().splitlines()
    # a kill after three results, in the middle of writing the fourth
    cache.write_text("\n".join(lines[:3]) + "\n" + lines[3][: len(lines[3]) // 2])
    (out / "metrics.json").unlink()
    again = evaluate_pairs(pairs, out, EvalConfig(enhancer="clahe"), progress=False)
    assert again["overall"] == first["overall"] and again["by_layers"] == first["by_layers"]
    with pytest.raises(InputError, match="other settings"):
        evaluate_pairs(pairs, out, EvalConfig(enhancer="dcp"), progress=False)
    with pytest.raises(InputError, match="other settings"):   # augmentation changes the results
        evaluate_pairs(pairs, out, EvalConfig(enhancer="clahe", flip=True), progress=False)


def test_augmented_evaluation_counts_against_one_pass_on_the_clear_image(tmp_path, pairs, openpose_model_path):
    one = evaluate_pairs(pairs, tmp_path / "one", EvalConfig(), progress=False)
    cfg = EvalConfig(flip=True, scales=[1.0, 1.25])
    aug = evaluate_pairs(pairs, tmp_path / "aug", cfg, progress=False)
    assert aug["config"]["flip"] is True and aug["config"]["scales"] == [1.0, 1.25]
    for n in one["by_layers"]:   # the reference (the clear images' keypoints) is the same one pass
        assert aug["by_layers"][n]["n_c"] == one["by_layers"][n]["n_c"]
    clear = [line for line in (tmp_path / "one" / "cache" / "results.jsonl").read_text().splitlines() if '"clear/' in line]
    assert clear and all(line in (tmp_path / "aug" / "cache" / "results.jsonl").read_text() for line in clear)
    again = evaluate_pairs(pairs, tmp_path / "aug", cfg, progress=False)   # an augmented run resumes from its cache
    assert again["by_layers"] == aug["by_layers"]


def test_evaluate_bad_folder(tmp_path, capsys):
    (tmp_path / "notpairs").mkdir()
    assert main(["evaluate", str(tmp_path / "notpairs"), "--out", str(tmp_path / "o")]) == 2
    assert "not a pair folder" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2


def test_evaluate_unknown_group_column(tmp_path, pairs, capsys):
    assert main(["evaluate", str(pairs), "--out", str(tmp_path / "o"), "--group-by", "colour", "-q"]) == 2
    assert "no column 'colour'" in capsys.readouterr().err


def test_enhancer_registry():
    assert parse_spec("minires-ref:200_.h5") == ("minires-ref", "200_.h5")
    assert parse_spec("dcp") == ("dcp", None)
    with pytest.raises(InputError, match="unknown enhancer 'sharpen'"):
        create_enhancer("sharpen")
    with pytest.raises(InputError, match="takes no weights"):
        create_enhancer("clahe:x.pt")


@pytest.mark.parametrize("name", ["none", "clahe", "dcp"])
def test_enhancers_keep_size_and_raise_contrast(name, astronaut):
    shadow = simulate(cv2.resize(astronaut, (321, 241)), 3, 0)
    out = create_enhancer(name).enhance(shadow)
    assert out.shape == shadow.shape and out.dtype == np.uint8
    if name != "none":
        grey = lambda im: cv2.cvtColor(im, cv2.COLOR_RGB2GRAY).astype(float)  # noqa: E731
        assert grey(out).std() > 1.1 * grey(shadow).std()


def test_dcp_removes_synthetic_haze(astronaut):
    """On the haze model DCP assumes (I = J·t + A·(1 − t)), it brings the image back."""
    clear = cv2.resize(astronaut, (320, 320)).astype(np.float32) / 255
    hazy = clear * 0.5 + 0.9 * 0.5
    out = create_enhancer("dcp").enhance((hazy * 255).astype(np.uint8)).astype(np.float32) / 255
    assert np.abs(out - clear).mean() < 0.5 * np.abs(hazy - clear).mean()


def test_cache_knows_the_weights(tmp_path, pairs):
    """Re-evaluating with other weights under the same spec text must not reuse old results."""
    import torch

    from shadowpose.enhance.nets import FastEnhancer
    from shadowpose.enhance.weights import save_weights

    w = tmp_path / "w.safetensors"
    save_weights(w, FastEnhancer(), "fast", {})
    evaluate_pairs(pairs, tmp_path / "e", EvalConfig(enhancer=f"fast:{w}", layers=[1]), progress=False)
    net = FastEnhancer()
    with torch.no_grad():
        net.coef.bias.add_(0.1)
    save_weights(w, net, "fast", {})
    with pytest.raises(InputError, match="other settings"):
        evaluate_pairs(pairs, tmp_path / "e", EvalConfig(enhancer=f"fast:{w}", layers=[1]), progress=False)


def test_group_by_a_reserved_column_keeps_the_layer_tables(tmp_path, pairs):
    m = evaluate_pairs(pairs, tmp_path / "g", EvalConfig(group_by=["layers"]), progress=False)
    assert m["by_layers"]["1"]["n_images"] == 3 and m["by_layers"]["3"]["n_images"] == 3
    assert len(m["groups"]) == 2


def test_a_cut_cache_line_is_dropped_before_appending(tmp_path, pairs):
    from shadowpose.io.cache import ResultCache

    folder = tmp_path / "c"
    cache = ResultCache(folder, {"k": 1})
    cache.put("a", {"v": 1})
    cache.close()
    with open(folder / "results.jsonl", "a") as f:
        f.write('{"key": "b", "v"')                       # killed mid-write
    cache = ResultCache(folder, {"k": 1})
    cache.put("c", {"v": 3})
    cache.close()
    again = ResultCache(folder, {"k": 1})
    assert set(again.items) == {"a", "c"}
    again.close()


def test_oks_ap_with_the_original_coco_file_names(tmp_path, coco_person, openpose_model_path):
    """--gt with COCO's own names (000000000036.jpg) matches the pair folder's <stem>.png."""
    from shadowpose.pose.formats import CocoGroundTruth

    gt_path = coco_person / "person_keypoints.json"
    gt = CocoGroundTruth(gt_path)
    name = gt.images[sorted(gt.images)[0]]["file_name"]
    out = tmp_path / "p"
    assert main(["simulate", str(coco_person / "images" / name), "--layers", "1", "--out", str(out), "-q"]) == 0
    m = evaluate_pairs(out, tmp_path / "e", EvalConfig(), gt=gt_path, progress=False)
    assert "oks_ap_clear" in m["by_layers"]["1"] and "oks_ap_test" in m["by_layers"]["1"]
