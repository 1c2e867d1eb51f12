"""`shadowpose reproduce`: distance and clutter conditions, and the report on a tiny run."""

import csv
import json
import shutil

import numpy as np
import pytest

from conftest import SHARED
from shadowpose.experiments.conditions import edge_density_outside_people, shrink_on_canvas, transform_annotation
from shadowpose.experiments.reproduce import ReproduceConfig, reproduce, write_report

SSEQ_MODEL = SHARED / "models" / "sseq" / "model.mat"


def test_shrinking_moves_points_with_the_scene():
    img = np.zeros((100, 200, 3), np.uint8)
    img[40:60, 120:140] = 255                         # a white square centred on (130, 50)
    canvas, (sx, sy, ox, oy) = shrink_on_canvas(img, 0.5)
    assert canvas.shape == img.shape and (sx, sy, ox, oy) == (0.5, 0.5, 50, 25)
    ys, xs = np.nonzero(canvas[..., 0] > 200)
    assert abs(xs.mean() - (130 * sx + ox)) < 1 and abs(ys.mean() - (50 * sy + oy)) < 1
    assert (canvas[0, 0] == np.round(img.reshape(-1, 3).mean(0))).all()   # padded with the mean colour
    ann = {"keypoints": [130, 50, 2, 0, 0, 0], "bbox": [120, 40, 20, 20], "area": 400.0, "segmentation": [[1, 2]]}
    moved = transform_annotation(ann, sx, sy, ox, oy)
    assert moved["keypoints"] == [115.0, 50.0, 2, 0, 0, 0]   # an unlabelled point stays (0, 0, 0)
    assert moved["bbox"] == [110.0, 45.0, 10.0, 10.0] and moved["area"] == 100.0 and "segmentation" not in moved


def test_clutter_proxy_ignores_the_people():
    rng = np.random.default_rng(0)
    plain = np.full((120, 160, 3), 128, np.uint8)
    plain[30:90, 40:100] = rng.integers(0, 255, (60, 60, 3))          # a busy person, a plain room
    busy = rng.integers(0, 255, (120, 160, 3)).astype(np.uint8)
    box = [[40, 30, 60, 60]]
    assert edge_density_outside_people(plain, box) < 0.01     # only the box outline, blurred outwards
    assert edge_density_outside_people(busy, box) > 0.05


@pytest.fixture(scope="module")
def tiny_run(coco_person, openpose_model_path, tmp_path_factory):
    if not SSEQ_MODEL.is_file():
        pytest.skip(f"{SSEQ_MODEL} is absent (the LIVE SSEQ model)")
    from shadowpose.enhance import shipped_weights

    root = tmp_path_factory.mktemp("tiny")
    doc = json.loads((coco_person / "person_keypoints.json").read_text())
    test_ids = [im["id"] for im in doc["images"] if im["id"] % 5 == 0][:2]
    data = root / "data"
    (data / "images").mkdir(parents=True)
    for im in doc["images"]:
        if im["id"] in test_ids:
            shutil.copy(coco_person / "images" / im["file_name"], data / "images")
    doc["images"] = [im for im in doc["images"] if im["id"] in test_ids]
    doc["annotations"] = [a for a in doc["annotations"] if a["image_id"] in test_ids]
    (data / "person_keypoints.json").write_text(json.dumps(doc))
    runs = root / "runs"
    (runs / "fast-20min").mkdir(parents=True)
    shutil.copy(shipped_weights("fast"), runs / "fast-20min" / "model.safetensors")
    cfg = ReproduceConfig(data=str(data), out=str(root / "out"), runs=str(runs), comparison=["film", "default", "minires-ref",
                                                                                  "openpose-film-fast"],
                          sseq_model=str(SSEQ_MODEL))
    return cfg, reproduce(cfg, progress=False), doc


def test_tiny_reproduction_fills_every_table(tiny_run):
    cfg, results, _ = tiny_run
    out = cfg.out
    report = open(f"{out}/report.md", encoding="utf-8").read()
    for section in ("## Shadow Ratio", "## Pose accuracy by distance and background", "## Enhancers beside the paper's",
                    "## Loss ablation", "## Privacy audit", "## Calibration check", "## Not run"):
        assert section in report, section
    assert "SMOKE RUN" not in report
    assert "| 2 | 2m | 2 |" in report                                   # SR table: 2 layers, 2 photos at 2 m
    assert "| 0.368 |" in report                                       # the paper's SR beside ours
    assert "| all three losses |" in report and "without perceptual: " in report   # present and missing runs
    assert "minires-ref: no --reference-weights" in report
    assert set(results["comparison"]) == {"film", "default", "openpose-film-fast"}
    from shadowpose.pose import FILM_FAST_SHA256   # a film network's rows name its weights and how they were made

    film_rows = [line for line in report.splitlines() if line.startswith("| openpose-film-fast |")]
    assert len(film_rows) == 3 and all(f"`{FILM_FAST_SHA256[:12]}`" in r and "× the original" in r for r in film_rows)
    groups = results["comparison"]["default"]["groups"]
    assert {(g["distance"], g["clutter"]) for g in groups} == {("2m", "plain"), ("2m", "cluttered"),
                                                               ("4m", "plain"), ("4m", "cluttered")}
    assert len(groups) == 3 * 4 and all(g["n_images"] == 1 for g in groups)
    for png in ("conditions_film.png", "conditions_default.png", "comparison.png", "face_detection.png"):
        assert open(f"{out}/{png}", "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert json.loads(open(f"{out}/results.json").read())["privacy"]["by_layers"].keys() == {"1", "2", "3"}
    # a smoke run says so
    write_report(__import__("pathlib").Path(out), {**results, "smoke_run": True})
    assert "SMOKE RUN" in open(f"{out}/report.md", encoding="utf-8").read()


def test_tiny_reproduction_pairs_carry_the_conditions(tiny_run):
    cfg, _, doc = tiny_run
    pairs = f"{cfg.out}/pairs"
    with open(f"{pairs}/meta.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 3
    assert {r["distance"] for r in rows} == {"2m", "4m"} and {r["clutter"] for r in rows} == {"plain", "cluttered"}
    by_name = {}
    for r in rows:
        by_name.setdefault(r["name"].rsplit("_", 1)[0], set()).add(r["clutter"])
    assert all(len(v) == 1 for v in by_name.values())                  # one label per photo, both distances
    # both distances of a photo share one film
    films = {(r["name"].rsplit("_", 1)[0], r["layers"]): set() for r in rows}
    for r in rows:
        films[(r["name"].rsplit("_", 1)[0], r["layers"])].add(r["ballistic_fraction"])
    assert all(len(v) == 1 for v in films.values())
    gt = json.loads(open(f"{pairs}/annotations.json").read())
    near = {im["file_name"]: im["id"] for im in gt["images"]}
    a2 = next(a for a in gt["annotations"] if a["image_id"] == near[next(n for n in near if n.endswith("_2m.png"))])
    orig = next(a for a in doc["annotations"] if a["id"] == a2["id"] // 10)
    a4 = next(a for a in gt["annotations"] if a["id"] == orig["id"] * 10 + 2)
    assert a2["keypoints"] == pytest.approx(orig["keypoints"], abs=0.01)
    assert a4["area"] == pytest.approx(orig["area"] / 4, rel=0.02)


def test_retrain_trains_missing_runs_and_keeps_finished_ones(tmp_path, monkeypatch):
    from shadowpose.errors import InputError
    from shadowpose.experiments.reproduce import retrain_runs

    configs = tmp_path / "configs"
    configs.mkdir()
    for name in ("a", "b", "c"):
        (configs / f"{name}.toml").write_text("")
    out = tmp_path / "out"
    (out / "training" / "a").mkdir(parents=True)
    (out / "training" / "a" / "model.safetensors").write_bytes(b"")          # finished
    (out / "training" / "b" / "ckpt").mkdir(parents=True)
    (out / "training" / "b" / "ckpt" / "latest.json").write_text("{}")       # interrupted
    calls = []
    monkeypatch.setattr("shadowpose.enhance.train.train", lambda cfg, run, resume: calls.append((cfg.name, run.name, resume)))
    cfg = ReproduceConfig(data="-", out=str(out), configs=str(configs))
    assert retrain_runs(cfg, ["a", "b", "c"]) == out / "training"
    assert calls == [("b.toml", "b", True), ("c.toml", "c", False)]
    with pytest.raises(InputError, match="no such experiment configuration"):
        retrain_runs(cfg, ["zzz"])


def test_reproduce_without_the_sseq_model_fills_the_rest_and_says_how(tiny_run, tmp_path, monkeypatch):
    cfg, _, _ = tiny_run
    monkeypatch.delenv("SHADOWPOSE_SSEQ_MODEL", raising=False)
    from dataclasses import replace

    bare = replace(cfg, out=str(tmp_path / "out"), comparison=["film"], sseq_model=str(tmp_path / "absent.mat"),
                   runs=str(tmp_path / "no-runs"))
    results = reproduce(bare, progress=False)
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "## Pose accuracy by distance and background" in report and "## Privacy audit" in report
    assert "--sseq-model PATH" in report and "Shadow Ratio" in report
    assert "sseq" not in results and results["calibration"] == {}
