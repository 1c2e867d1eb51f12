"""`shadowpose adapt`: the third film family, film identification, film spec files, adapt's
bad input, a tiny run end to end and its resumption."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from shadowpose.assets import bundled_photos
from shadowpose.cli import main
from shadowpose.film import render, sample_fields
from shadowpose.film.fit import default_values, film_params, fit_size, identify, spec_from_fit
from shadowpose.film.spec import read_film_spec
from shadowpose.film.third import sample_third, simulate_third
from shadowpose.io import write_image

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def small_photos(side: int = 128) -> list[np.ndarray]:
    return [fit_size(p, side) for p in bundled_photos()]


def test_third_family_is_deterministic_and_hides_more_with_layers():
    rgb = small_photos(160)[0]
    a, film = simulate_third(rgb, 2, seed=5)
    b, _ = simulate_third(rgb, 2, seed=5)
    assert a.shape == rgb.shape and a.dtype == np.uint8 and np.array_equal(a, b)
    assert not np.array_equal(a, simulate_third(rgb, 2, seed=6)[0])
    assert sample_third(np.random.default_rng(5), 3).scatter[:2] == film.scatter   # layers added, not redrawn
    detail = [float(np.abs(np.diff(simulate_third(rgb, n, seed=5)[0].astype(float), axis=1)).mean()) for n in (1, 3)]
    assert detail[1] < detail[0]


def footage_of(values: dict, layers: int, photos: list[np.ndarray], copies: int) -> list[np.ndarray]:
    out = []
    for k in range(copies):
        for i, p in enumerate(photos):
            params = film_params(values, layers, veil_direction=float(k), jpeg_quality=0)
            out.append(render(p, params, sample_fields(np.random.default_rng([k, i]), params, *p.shape[:2])))
    return out


def test_fit_recovers_a_known_film_from_footage_the_simulator_made():
    """Footage of a film much heavier than the default (haze 0.45 per layer, 2 layers, darker
    exposure): the fitted film's unscattered share and exposure come back, and the fit is nearer
    the footage than the default film on held-out frames."""
    photos = small_photos(128)
    truth = {**default_values(), "haze": 0.45, "exposure": 0.8, "stray_light": 0.3}
    frames = footage_of(truth, 2, photos, copies=4)
    ident = identify(frames, photos, seconds=600, methods=("gradient",), max_steps=40)   # steps, not seconds
    fit = ident.spec.fitted
    unscattered = (1 - fit["haze"]) ** ident.spec.layers
    assert abs(unscattered - (1 - 0.45) ** 2) < 0.12, (fit, ident.spec.layers)
    assert abs(fit["exposure"] - 0.8) < 0.12
    assert ident.after < ident.before
    assert set(ident.statistics["dark_mean"]) == {"footage", "before", "after"}


def test_the_search_method_fits_too():
    photos = small_photos(96)
    truth = {**default_values(), "haze": 0.5}
    ident = identify(footage_of(truth, 2, photos, copies=2), photos, seconds=600, methods=("gradient", "search"),
                     max_steps=10, max_rounds=4)
    assert set(ident.methods) == {"gradient", "search"}
    assert ident.spec.fit["method"] in ident.methods
    assert ident.after == min(m["held_out"] for m in ident.methods.values())


def test_the_adversarial_fit_moves_the_film_toward_the_footage():
    """A patch discriminator's gradient alone (no statistics chosen by us) brings the film
    nearer footage of a much heavier film than the default, judged on held-out frames."""
    photos = small_photos(128)
    truth = {**default_values(), "haze": 0.45, "exposure": 0.8, "stray_light": 0.3}
    ident = identify(footage_of(truth, 2, photos, copies=4), photos, seconds=600, methods=("adversarial",),
                     max_steps=30)
    assert set(ident.methods) == {"adversarial"} and ident.methods["adversarial"]["evaluations"] == 90
    assert ident.after < 0.75 * ident.before, (ident.after, ident.before)


def test_an_unknown_fit_method_is_refused_before_any_work():
    photos = small_photos(64)
    with pytest.raises(ValueError, match="unknown fit method 'annealing'.*adversarial"):
        identify(photos, photos, methods=("gradient", "annealing"))


def test_a_film_spec_renders_through_simulate(tmp_path, capsys):
    values = {**default_values(), "haze": 0.5}
    spec = spec_from_fit(values, 2, 80)
    spec.write(tmp_path / "film.json")
    back = read_film_spec(tmp_path / "film.json")
    assert back.layers == 2 and back.ranges == spec.ranges
    photos = tmp_path / "photos"
    for i, p in enumerate(small_photos(64)[:2]):
        write_image(photos / f"p{i}.png", p)
    assert main(["simulate", str(photos), "--film", str(tmp_path / "film.json"), "--out", str(tmp_path / "pairs"),
                 "-q"]) == 0
    assert sorted(d.name for d in (tmp_path / "pairs").iterdir() if d.is_dir()) == ["clear", "shadow_L2"]
    with open(tmp_path / "pairs" / "meta.csv") as f:
        rows = list(csv.DictReader(f))
    lo, hi = spec.ranges.haze
    assert all(lo <= float(r["haze_1"]) <= hi and lo <= float(r["haze_2"]) <= hi for r in rows)
    assert all(int(r["jpeg_quality"]) > 0 for r in rows)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**spec.to_json(), "layers": 7}))
    assert main(["simulate", str(photos), "--film", str(bad), "--out", str(tmp_path / "p2"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.json" in err[0] and "layers" in err[0]


@pytest.fixture()
def data_root(tmp_path) -> Path:
    """A data folder with the files adapt checks for (contents unused by the bad-input tests)."""
    root = tmp_path / "data"
    (root / "lspet").mkdir(parents=True)
    (root / "lspet" / "joints.json").write_text('{"images": []}')
    (root / "sots_indoor" / "clear").mkdir(parents=True)
    return root


def covered_folder(path: Path, n: int) -> Path:
    photos = small_photos(96)
    for i in range(n):
        write_image(path / f"f{i:02d}.png", simulate_third(photos[i % len(photos)], 2, seed=i)[0])
    return path


def adapt_error(capsys, *argv) -> str:
    assert main(["adapt", *argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


def test_adapt_refuses_bad_input_before_any_work(tmp_path, data_root, capsys):
    footage = covered_folder(tmp_path / "footage", 22)
    out = tmp_path / "w.safetensors"
    common = ["--out", str(out), "--data", str(data_root)]
    assert "--minutes must be above 0 and at most 1440" in adapt_error(capsys, str(footage), *common, "--minutes", "0")
    assert "--minutes must be above 0" in adapt_error(capsys, str(footage), *common, "--minutes", "-3")
    assert "got 1e+09" in adapt_error(capsys, str(footage), *common, "--minutes", "1e9")
    few = covered_folder(tmp_path / "few", 5)
    assert "at least 20 frames" in adapt_error(capsys, str(few), *common)
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"not a video at all")
    msg = adapt_error(capsys, str(broken), *common)
    assert "broken.mp4" in msg and ("cannot open" in msg or "no decodable frame" in msg)
    clear = tmp_path / "clear"
    photos = bundled_photos()
    for i in range(24):
        p = photos[i % len(photos)]
        write_image(clear / f"c{i:02d}.png", fit_size(p[(i % 3) * 20:, (i % 4) * 20:], 256))
    assert "looks unfiltered" in adapt_error(capsys, str(clear), *common)
    from safetensors.numpy import save_file

    save_file({"kept": np.zeros(1, np.float32)}, str(out))   # weights: the output check lets them be, adapt does not
    kept = out.read_bytes()
    assert "already exists" in adapt_error(capsys, str(footage), *common)
    assert out.read_bytes() == kept
    (tmp_path / "a_file").write_text("")
    assert "is a file" in adapt_error(capsys, str(footage), "--out", str(tmp_path / "a_file" / "w.safetensors"),
                                      "--data", str(data_root))
    no_data = tmp_path / "nodata"
    assert "lspet" in adapt_error(capsys, str(footage), "--out", str(tmp_path / "x.safetensors"), "--data", str(no_data))
    assert not (tmp_path / "x.safetensors.adapt").exists() and not (tmp_path / "w.safetensors.adapt").exists()


@pytest.mark.skipif(not (SHARED / "lspet" / "joints.json").is_file() or not (SHARED / "sots_indoor").is_dir(),
                    reason="needs ../shared/data (lspet, sots_indoor)")
def tiny_adapt_inputs(tmp_path: Path):
    """The data folder, footage and sizes of a tiny adapt run: 50 LSPET photos, 4 rooms, 20
    covered frames; steps, not seconds, end the fit and the training (the budget does not bind):
    the same run on any machine."""
    from shadowpose.pose.adapt import AdaptSizes

    root = tmp_path / "data"
    (root / "lspet").mkdir(parents=True)
    doc = json.loads((SHARED / "lspet" / "joints.json").read_text())
    (root / "lspet" / "joints.json").write_text(json.dumps({**doc, "images": doc["images"][:50]}))
    os.symlink((SHARED / "lspet" / "images").resolve(), root / "lspet" / "images")
    (root / "sots_indoor" / "clear").mkdir(parents=True)
    for n in (1400, 1401, 1402, 1405):
        os.symlink((SHARED / "sots_indoor" / "clear" / f"{n}.jpg").resolve(), root / "sots_indoor" / "clear" / f"{n}.jpg")
    footage = covered_folder(tmp_path / "footage", 20)
    sizes = AdaptSizes(max_frames=20, fit_photos=4, val_photos=2, rooms=1, crop=64, long_side=(96, 128),
                       batch_size=2, val_every=4, fit_seconds=(60, 60), fit_methods=("gradient",), fit_steps=(2, 1),
                       train_steps=8)
    return root, footage, sizes


def test_a_tiny_adapt_run_writes_loadable_weights_or_refuses_and_resumes(tmp_path, monkeypatch):
    from shadowpose.pose import create_estimator
    from shadowpose.pose import train as pose_train
    from shadowpose.pose.adapt import Adapt
    from shadowpose.pose.torch_openpose import load_weights

    root, footage, sizes = tiny_adapt_inputs(tmp_path)
    out = tmp_path / "mine.safetensors"
    job = Adapt([str(footage)], out, minutes=10, data=root, base="openpose-film-fast", progress=False, sizes=sizes)
    job.check()

    calls = {"n": 0}
    real = pose_train.Validation.__call__

    def interrupt_once(self, net, **kw):   # Ctrl-C at the trainer's validation of step 4
        calls["n"] += 1   # 1: the trainer's step 0, 2: its step 4 (the judgements count with Validation.counts)
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(self, net, **kw)

    monkeypatch.setattr(pose_train.Validation, "__call__", interrupt_once)
    with pytest.raises(KeyboardInterrupt):
        job.run()
    state = tmp_path / "mine.safetensors.adapt"
    assert not out.exists()
    assert json.loads((state / "run" / "ckpt" / "latest.json").read_text())["step"] >= 4
    fit_written = (state / "fit.json").stat().st_mtime
    with pytest.raises(Exception, match="--resume"):
        Adapt([str(footage)], out, minutes=10, data=root, base="openpose-film-fast", sizes=sizes).check()

    monkeypatch.setattr(pose_train.Validation, "__call__", real)
    again = Adapt([str(footage)], out, minutes=10, data=root, base="openpose-film-fast", progress=False,
                  sizes=sizes, resume=True)
    again.check()
    result = again.run()
    assert (state / "fit.json").stat().st_mtime == fit_written   # the film was not fitted again
    assert (state / "run" / "model.safetensors").is_file()
    ship = json.loads((state / "ship.json").read_text())
    assert "shipped" in ship["judged"]
    if result.written is not None:
        net, meta = load_weights(out)
        assert net.num_stages == 2 and meta["adapted_from"] == "openpose-film-fast"
        assert create_estimator(f"openpose-film-fast:{out}").predict(small_photos(128)[0]) is not None
    else:
        assert result.reasons and not out.exists()
    # no footage frame in the state: only JSON numbers and network weights
    kinds = {p.suffix for p in state.rglob("*") if p.is_file()}
    assert kinds <= {".json", ".safetensors", ".pt", ".csv"}, kinds


@pytest.mark.parametrize("stage", ["fit", "pseudo-labels", "judge shipped"])
def test_interrupted_after_a_stage_resume_gives_the_uninterrupted_result(tmp_path, monkeypatch, stage):
    """Issue 41: an interrupted run kept only budget.json, and --resume fitted the film again
    (340 s of a 120 s budget). Stopped right after each stage (as Ctrl-C there would), the resume
    starts at the next stage — the kept ones are not redone — and ends with the judgements and
    the decision of a run that was never stopped (same seed). The fine-tuning's own resume, from
    a checkpoint, is the test above."""
    from shadowpose.pose.adapt import Adapt
    from shadowpose.pose.adapt_state import STAGES, STOP_AFTER_VAR

    root, footage, sizes = tiny_adapt_inputs(tmp_path)

    def adapt(name: str, **kw):
        job = Adapt([str(footage)], tmp_path / f"{name}.safetensors", minutes=10, data=root,
                    base="openpose-film-fast", progress=False, sizes=sizes, **kw)
        job.check()
        return job

    whole = adapt("whole").run()
    monkeypatch.setenv(STOP_AFTER_VAR, stage)
    with pytest.raises(KeyboardInterrupt):
        adapt("stopped").run()
    state = tmp_path / "stopped.safetensors.adapt"
    kept = json.loads((state / "budget.json").read_text())["stages"]
    assert list(kept) == list(STAGES[1:STAGES.index(stage) + 1]), kept   # every stage up to it kept ("checks": no file)
    before = {p.name: p.stat().st_mtime_ns for p in state.glob("*.json") if p.name != "budget.json"}
    monkeypatch.delenv(STOP_AFTER_VAR)
    resumed = adapt("stopped", resume=True).run()
    assert {p: (state / p).stat().st_mtime_ns for p in before} == before   # nothing kept was redone
    assert (resumed.written is None) == (whole.written is None)
    assert resumed.reasons == whole.reasons
    for name, judgement in whole.judged.items():
        for key, value in judgement.items():
            if key == "seconds":
                continue
            if isinstance(value, float):
                assert resumed.judged[name][key] == pytest.approx(value, abs=1e-6), (name, key)
            else:
                assert resumed.judged[name][key] == value, (name, key)
    assert without_seconds(json.loads((state / "film.json").read_text())) == \
        without_seconds(json.loads((tmp_path / "whole.safetensors.adapt" / "film.json").read_text()))


def without_seconds(doc):
    """``doc`` (parsed JSON) without its "seconds" entries: the time a stage took differs between runs."""
    if isinstance(doc, dict):
        return {k: without_seconds(v) for k, v in doc.items() if k != "seconds"}
    if isinstance(doc, list):
        return [without_seconds(v) for v in doc]
    return doc


def astronaut_views(folder: Path, n: int) -> Path:
    """``n`` different clear photos with a person in view: crops, mirrors and sizes of the astronaut."""
    photo = bundled_photos()[0]
    for i in range(n):
        view = photo[(i % 4) * 16:, (i // 4 % 4) * 16:]
        view = view[:, ::-1] if i % 2 else view
        write_image(folder / f"view{i:02d}.png", fit_size(np.ascontiguousarray(view), 224 + 16 * (i % 3)))
    return folder


def test_without_labelled_photos_adapt_judges_on_held_out_clear_photos(tmp_path, capsys):
    """A user's machine has no LSPET or SOTS: every other --clear photo is held out, labelled by
    the original network, and the empty rooms are photos in which it finds no one; too few
    --clear photos, or photos without people, are one line before any work."""
    from shadowpose.pose.adapt import MIN_JUDGED_PHOTOS, Adapt, AdaptSizes

    footage = covered_folder(tmp_path / "footage", 20)
    empty_data = tmp_path / "no_data"
    views = astronaut_views(tmp_path / "clear", 2 * MIN_JUDGED_PHOTOS)
    few = astronaut_views(tmp_path / "few", 2 * MIN_JUDGED_PHOTOS - 1)
    msg = adapt_error(capsys, str(footage), "--out", str(tmp_path / "a.safetensors"), "--data", str(empty_data),
                      "--clear", str(few))
    assert "lspet" in msg and f"at least {2 * MIN_JUDGED_PHOTOS} clear photos" in msg and "15 --clear photos" in msg
    nobody = tmp_path / "nobody"
    coffee = bundled_photos()[1]
    for i in range(2 * MIN_JUDGED_PHOTOS):
        write_image(nobody / f"c{i:02d}.png", fit_size(coffee[i * 4:, i * 3:], 200))
    msg = adapt_error(capsys, str(footage), "--out", str(tmp_path / "b.safetensors"), "--data", str(empty_data),
                      "--clear", str(nobody))
    assert "finds people in at most 7 of the 8 held-out clear photos" in msg, msg   # refused at the first without
    assert not list(tmp_path.glob("*.adapt"))

    sizes = AdaptSizes(max_frames=20, fit_photos=4, val_photos=8, rooms=3, crop=64, long_side=(96, 224),
                       batch_size=2, val_every=0, fit_seconds=(60, 60), fit_methods=("gradient",), fit_steps=(2, 1),
                       train_steps=2)
    # the user's labelled frames: covered astronaut views, labelled with the original network's
    # confident parts on the clear view (as a user's labelling tool would hold them)
    from shadowpose.pose.adapt import MIN_LABELLED_FRAMES, photos_labelled_by_the_original

    from shadowpose.io import iter_image_paths, load_image

    from shadowpose.metrics.groundtruth import PckGroundTruth
    from shadowpose.pose.train import prediction_counts

    clear_views = [load_image(p) for p in iter_image_paths([astronaut_views(tmp_path / "to_label", 32)])]
    labelled = photos_labelled_by_the_original(clear_views, 224)[0]
    counted = prediction_counts(PckGroundTruth({i: s.people for i, s in enumerate(labelled)}), [[]] * len(labelled))
    labelled = [s for s, (_, n) in zip(labelled, counted) if n][:MIN_LABELLED_FRAMES]   # people PCK counts
    assert len(labelled) == MIN_LABELLED_FRAMES
    # … and frames with no one in view (listed, no annotation): the empty-room rule's rooms then
    from shadowpose.pose.adapt import MIN_EMPTY_FRAMES

    nobody_frames = [simulate_third(fit_size(coffee[i * 5:, i * 7:], 200), 2, seed=70 + i)[0] for i in range(MIN_EMPTY_FRAMES)]
    labels = labels_file(tmp_path / "labelled",
                         [simulate_third(s.image, 2, seed=50 + i)[0] for i, s in enumerate(labelled)] + nobody_frames,
                         [s.people for s in labelled] + [np.zeros((0, 18, 3), np.float32)] * MIN_EMPTY_FRAMES)
    job = Adapt([str(footage)], tmp_path / "mine.safetensors", minutes=10, clear=[str(views)], data=empty_data,
                base="openpose-film-fast", progress=False, sizes=sizes, labels=labels)
    job.check()
    assert len(job.labelled) == MIN_LABELLED_FRAMES and len(job.empty_frames) == MIN_EMPTY_FRAMES
    assert len(job.judged_photos) == MIN_JUDGED_PHOTOS and job.empty_scenes   # bundled photos without people
    assert len(job.clear_train) == MIN_JUDGED_PHOTOS and all("view" in p for p in job.clear_train)
    assert not set(job.clear_train) & {str(views / f"view{i:02d}.png") for i in range(1, 16, 2)}   # held out
    job.run()
    ship = json.loads((tmp_path / "mine.safetensors.adapt" / "ship.json").read_text())
    shipped = ship["judged"]["shipped"]
    assert shipped["photos"] == MIN_JUDGED_PHOTOS
    assert shipped["rooms"] == MIN_EMPTY_FRAMES and shipped["rooms_seen"] == "labels"   # not the fitted-film rooms
    assert shipped["clear_pck"] > 0.5   # the fast network agrees with the original on clear photos
    assert shipped["labelled_frames"] == MIN_LABELLED_FRAMES and len(shipped["labelled_counts"]) == MIN_LABELLED_FRAMES
    assert 0 < shipped["labelled_pck"] <= 1 and sum(c[1] for c in shipped["labelled_counts"]) >= 6 * MIN_LABELLED_FRAMES
    assert all("labelled_counts" in j for j in ship["judged"].values())


def labels_file(folder: Path, frames: list[np.ndarray], people: list[np.ndarray]) -> Path:
    """frames (written as PNG) and their people (P, 18, 3) COCO-18 → a COCO keypoints file beside them."""
    from shadowpose.pose.keypoints import coco18_to_coco17

    images, annotations = [], []
    for i, (frame, kp18) in enumerate(zip(frames, people)):
        write_image(folder / "images" / f"frame{i:02d}.png", frame)
        images.append({"id": i + 1, "file_name": f"frame{i:02d}.png", "width": frame.shape[1], "height": frame.shape[0]})
        for person in kp18:
            kp = coco18_to_coco17(person)
            kp[:, 2] = np.where(kp[:, 2] > 0, 2, 0)
            xy = kp[kp[:, 2] > 0, :2]
            box = [float(xy[:, 0].min()), float(xy[:, 1].min()), float(np.ptp(xy[:, 0])), float(np.ptp(xy[:, 1]))]
            annotations.append({"id": len(annotations) + 1, "image_id": i + 1, "category_id": 1, "bbox": box,
                                "keypoints": kp.reshape(-1).tolist(), "num_keypoints": int((kp[:, 2] > 0).sum())})
    path = folder / "labels.json"
    path.write_text(json.dumps({"images": images, "annotations": annotations}))
    return path


def a_person(height: float = 100.0) -> np.ndarray:
    """One standing person, every COCO-18 part labelled, ``height`` px tall, at (20, 10)."""
    kp = np.zeros((1, 18, 3), np.float32)
    kp[0, :, 0] = 20 + np.linspace(0, 40, 18)
    kp[0, :, 1] = 10 + np.linspace(0, height, 18)
    kp[0, :, 2] = 1
    return kp


def test_bad_labels_are_one_line_before_any_work(tmp_path, data_root, capsys):
    """--labels: a missing file, a file that is not COCO keypoints, a listed image that is
    not there, too few frames with a person PCK counts, clear frames, frames that are also footage."""
    from shadowpose.pose.adapt import MIN_LABELLED_FRAMES

    footage = covered_folder(tmp_path / "footage", 22)
    common = [str(footage), "--out", str(tmp_path / "w.safetensors"), "--data", str(data_root)]
    covered = [simulate_third(fit_size(bundled_photos()[0], 160), 2, seed=i)[0] for i in range(MIN_LABELLED_FRAMES)]
    msg = adapt_error(capsys, *common, "--labels", str(tmp_path / "none.json"))
    assert "none.json" in msg and "no such labels file" in msg
    (tmp_path / "notcoco.json").write_text('{"frames": []}')
    assert "not a COCO annotation file" in adapt_error(capsys, *common, "--labels", str(tmp_path / "notcoco.json"))
    good = labels_file(tmp_path / "good", covered, [a_person()] * len(covered))
    (good.parent / "images" / "frame03.png").unlink()
    msg = adapt_error(capsys, *common, "--labels", str(good))
    assert "labels.json" in msg and "frame03.png" in msg and "not found" in msg
    few = labels_file(tmp_path / "few", covered, [a_person()] * 3 + [a_person(30.0)] * (len(covered) - 3))
    msg = adapt_error(capsys, *common, "--labels", str(few))
    assert f"3 of {MIN_LABELLED_FRAMES} labelled frames hold a person PCK scores" in msg and f"at least {MIN_LABELLED_FRAMES}" in msg
    clear = [fit_size(bundled_photos()[0][i * 8:, i * 8:], 160) for i in range(MIN_LABELLED_FRAMES)]
    unfiltered = labels_file(tmp_path / "clear", clear, [a_person()] * len(clear))
    assert "look unfiltered" in adapt_error(capsys, *common, "--labels", str(unfiltered))
    inside = labels_file(tmp_path / "inside", covered, [a_person()] * len(covered))
    msg = adapt_error(capsys, str(footage), str(inside.parent / "images"), *common[1:], "--labels", str(inside))
    assert "is also footage" in msg and "frame00.png" in msg
    assert not list(tmp_path.glob("*.adapt"))


def test_with_labelled_frames_the_film_rule_is_judged_on_them():
    """Given the user's labelled frames, a candidate is judged by its gain on *those* (the
    real film) and ranked by their PCK; a gain on the fitted film alone does not ship."""
    from shadowpose.pose.adapt import judged_pck_key, ship_rules

    rng = np.random.default_rng(1)
    labelled = rng.integers(8, 15, size=(40, 1))
    base = np.c_[(labelled * 0.3).astype(int), labelled]
    better = base + [1, 0]

    def judged(film, real=None):
        out = {"film_pck": film[:, 0].sum() / film[:, 1].sum(), "clear_pck": 0.5, "false_people": 0.0,
               "film_counts": film.tolist()}
        if real is not None:
            out.update(labelled_pck=real[:, 0].sum() / real[:, 1].sum(), labelled_counts=real.tolist())
        return out

    shipped = judged(base, base)
    assert ship_rules(judged(base, better), shipped) == []            # no film gain: the labelled frames decide
    failed = ship_rules(judged(better, base), shipped)
    assert len(failed) == 1 and "labelled frames" in failed[0] and "over 40 frames" in failed[0], failed
    assert judged_pck_key(shipped) == "labelled_pck" and judged_pck_key(judged(base)) == "film_pck"
    assert ship_rules(judged(better), judged(base)) == []             # without labels: the fitted film's rule
    noisy = {**judged(base, better), "false_people": 0.4, "rooms_seen": "labels"}
    assert ship_rules(noisy, shipped) == ["more false people in your empty frames (0.40 per room against 0.00)"]


def test_the_film_rule_asks_for_a_gain_beyond_the_photos_noise():
    """Paired bootstrap over the validation photos: a gain on most photos passes; the same
    mean gain from one photo, or a tie, fails and says its lower bound; older judgements
    without per-photo counts keep the plain comparison."""
    from shadowpose.pose.adapt import film_gain_lower_bound, ship_rules

    rng = np.random.default_rng(0)
    labelled = rng.integers(8, 15, size=40)
    shipped = np.c_[(labelled * 0.3).astype(int), labelled]
    steady = shipped.copy()
    steady[:, 0] += 1                                        # one more keypoint on every photo
    lucky = shipped.copy()
    lucky[0, 0] = lucky[0, 1]                                # all on one photo, nothing elsewhere
    assert film_gain_lower_bound(steady, shipped) > 0.05
    assert film_gain_lower_bound(lucky, shipped) <= 0 < film_gain_lower_bound(steady, shipped)
    assert film_gain_lower_bound(shipped, shipped) == 0

    def judged(counts):
        return {"film_pck": counts[:, 0].sum() / counts[:, 1].sum(), "clear_pck": 0.5, "false_people": 0.0,
                "film_counts": counts.tolist()}

    assert ship_rules(judged(steady), judged(shipped)) == []
    failed = ship_rules(judged(lucky), judged(shipped))
    assert len(failed) == 1 and "95% confidence" in failed[0] and "over 40 photos" in failed[0], failed
    old = {k: v for k, v in judged(lucky).items() if k != "film_counts"}
    assert ship_rules(old, judged(shipped)) == []            # higher PCK, no counts: the plain rule
    with pytest.raises(ValueError, match="same photos"):
        film_gain_lower_bound(steady[:10], shipped)


def test_validation_counts_per_photo_add_up_to_its_pck():
    """Validation's PCK is its per-photo counts' ratio (the paired rule compares those)."""
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import Validation, pck_of_counts
    from shadowpose.pose.trainset import Sample

    photo = fit_size(bundled_photos()[0], 224)
    est_people = __import__("shadowpose.pose.openpose", fromlist=["OpenPoseEstimator"]).OpenPoseEstimator().predict(photo)
    assert est_people
    kp = np.array(est_people[0].keypoints, np.float32)
    label = np.where((kp[:, 2] > 0)[:, None], np.c_[kp[:, :2], np.full(18, 2.0)], 0.0)[None].astype(np.float32)
    val = Validation([Sample(photo, label, "a"), Sample(photo[:, ::-1].copy(), label * 0, "b")], seed=0)
    net = MobilenetThin.from_graph(num_stages=2)
    clear, film = val.counts(net)
    assert clear.shape == film.shape == (2, 2) and clear[0, 1] >= 6 and clear[1, 1] == 0
    assert val(net) == (pck_of_counts(clear), pck_of_counts(film))


def test_the_trainer_sees_the_fitted_layer_count_and_its_neighbours():
    from shadowpose.pose.adapt import training_layers

    assert training_layers(2, 0) == [0, 2, 2, 2]   # the recipe before: the fitted count alone
    assert sorted(training_layers(2, 1)) == [0, 1, 2, 2, 3]
    assert sorted(training_layers(3, 1)) == [0, 2, 3, 3] and sorted(training_layers(1, 1)) == [0, 1, 1, 2]
    assert set(training_layers(1, 2)) == {0, 1, 2, 3}


def test_the_numpy_unfiltered_test_reads_the_fits_statistics():
    """adapt's quick test of unfiltered footage (numpy, no torch: film/unfiltered.py) computes the
    dark channel and gradient statistics of the film fit's torch ``statistics``, on clear and
    covered photos alike, and classifies them as a test on those statistics would."""
    from shadowpose.film.fit import STAT_NAMES, image_statistics
    from shadowpose.film.unfiltered import UNFILTERED_DARK, UNFILTERED_GRADIENT, dark_and_gradient, unfiltered_share

    dark, grad = STAT_NAMES.index("dark_mean"), STAT_NAMES.index("grad_p90")
    photos = [fit_size(p) for p in bundled_photos()]
    images = photos + [simulate_third(p, n, seed=n)[0] for p in photos[:4] for n in (1, 2, 3)]
    looks = []
    for im in images:
        mine, theirs = dark_and_gradient(im), image_statistics(im)
        assert mine == pytest.approx((theirs[dark], theirs[grad]), abs=1e-4)
        looks.append(theirs[dark] < UNFILTERED_DARK and theirs[grad] > UNFILTERED_GRADIENT)
    assert unfiltered_share(images) == pytest.approx(np.mean(looks))
    assert unfiltered_share(photos) > 0.5 and 0 < np.mean(looks) < 1   # the test tells them apart


def empty_room_frames(path: Path, n: int) -> Path:
    """Covered frames of a room with nobody in view: smooth walls and blurred furniture blocks
    through 2 layers of the third family."""
    import cv2

    rng = np.random.default_rng(3)
    for i in range(n):
        room = np.zeros((96, 128, 3), np.float32) + rng.uniform(60, 200, 3)
        for _ in range(4):
            x, y = rng.integers(0, 100), rng.integers(0, 70)
            room[y:y + rng.integers(10, 30), x:x + rng.integers(10, 40)] = rng.uniform(20, 230, 3)
        room = cv2.GaussianBlur(room, (0, 0), 2.0).clip(0, 255).astype(np.uint8)
        write_image(path / f"e{i:02d}.png", simulate_third(room, 2, seed=100 + i)[0])
    return path


def test_empty_footage_names_the_frames_with_people_and_refuses_footage_full_of_them(tmp_path, astronaut, data_root,
                                                                                     capsys):
    import cv2

    from shadowpose.errors import InputError
    from shadowpose.film import simulate
    from shadowpose.pose.adapt_checks import check_empty_footage

    empty = empty_room_frames(tmp_path / "empty", 6)
    person = cv2.resize(astronaut, (96, 128), interpolation=cv2.INTER_AREA)
    for k in range(2):
        write_image(empty / f"p{k}.png", simulate(person, 1, rng=k))
    footage = covered_folder(tmp_path / "footage", 4)
    out = check_empty_footage([str(empty)], [str(footage)], "openpose-film-fast", 128)
    named = {name for name, n in zip(out.names, out.found) if n}
    assert {Path(n).name for n in named} == {"p0.png", "p1.png"} and out.clean == 6
    assert "p0.png" in out.warnings[0] and "p1.png" in out.warnings[0] and "used as empty all the same" in out.warnings[0]
    assert len(out.warnings) == 2 and "fewer than 5 judged" in out.warnings[1]   # 8 frames: 4 judged
    people = tmp_path / "people"
    for k in range(3):
        write_image(people / f"p{k}.png", simulate(person, 1, rng=k))
    with pytest.raises(InputError, match="finds people in 3 of its 3 frames"):
        check_empty_footage([str(people)], [str(footage)], "openpose-film-fast", 128)
    with pytest.raises(InputError, match="given as FOOTAGE and as --empty"):
        check_empty_footage([str(footage)], [str(footage)], "openpose-film-fast", 128)
    footage = covered_folder(tmp_path / "footage20", 20)   # the command: one line, exit 2, nothing written
    out_file = tmp_path / "w.safetensors"
    msg = adapt_error(capsys, str(footage), "--out", str(out_file), "--data", str(data_root), "--base",
                      "openpose-film-fast", "--empty", str(people))
    assert msg.startswith(f"shadowpose: error: {people}: the shipped openpose-film-fast finds people in 3 of its 3")
    assert not out_file.exists() and not (tmp_path / "w.safetensors.adapt").exists()


def test_a_tiny_adapt_run_with_empty_footage_trains_on_half_and_judges_on_the_other(tmp_path):
    from dataclasses import replace

    from shadowpose.pose.adapt import Adapt
    from shadowpose.pose.pseudo import empty_samples

    root, footage, sizes = tiny_adapt_inputs(tmp_path)
    empty = empty_room_frames(tmp_path / "empty", 10)
    out = tmp_path / "mine.safetensors"
    job = Adapt([str(footage)], out, minutes=10, data=root, base="openpose-film-fast", progress=False,
                sizes=replace(sizes, train_steps=4), empty=[str(empty)])
    job.check()
    job.run()
    state = tmp_path / "mine.safetensors.adapt"
    doc = json.loads((state / "empty_frames.json").read_text())
    assert len(doc["frames"]) == 10 and all(f["people"] == [] and f["found"] == 0 for f in doc["frames"])
    train, held_out = (empty_samples(state / "empty_frames.json", part) for part in ("train", "held_out"))
    assert len(train) == len(held_out) == 5 and all(s.covered and s.empty for s in train + held_out)
    assert not {s.name for s in train} & {s.name for s in held_out}
    config = json.loads((state / "run" / "config.json").read_text())
    assert config["empty_labels"] == str(state / "empty_frames.json") and config["trainable"] == "all"
    assert config["empty_repeat"] >= 1
    judged = json.loads((state / "ship.json").read_text())["judged"]
    assert judged["shipped"]["rooms_seen"] == "empty footage" and judged["shipped"]["rooms"] == 5
    kinds = {p.suffix for p in state.rglob("*") if p.is_file()}   # still no frame written
    assert kinds <= {".json", ".safetensors", ".pt", ".csv"}, kinds


def test_empty_frames_are_targets_of_no_person():
    from shadowpose.pose.torch_openpose import MobilenetThin
    from shadowpose.pose.train import batch_targets

    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    teacher = MobilenetThin(2).eval()
    film = clear = torch.rand(2, 3, 32, 32)
    gt, has_gt = torch.zeros(2, 18, 4, 4), torch.ones(2, dtype=torch.bool)
    covered = empty = torch.tensor([False, True])
    out = batch_targets(teacher, None, film, clear, gt, has_gt, covered, True, empty)
    assert float(out[1, :18].abs().max()) == 0.0 and float(out[1, 19:].abs().max()) == 0.0
    assert torch.equal(out[1, 18], batch_targets(teacher, None, film, clear, gt, has_gt, covered, True)[1, 18])
    assert float(out[0].abs().max()) > 0   # a photo keeps the teacher's maps
