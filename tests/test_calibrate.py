"""`shadowpose calibrate`: film strength of a covered camera from its frames alone."""

import json

import numpy as np
import pytest

from conftest import SHARED
from shadowpose.privacy.calibrate import (calibrate, dark_channel_mean, equivalent_layers, interpolate_by_layers,
                                  load_calibration, recommend, rms_contrast, sample_frames)
from shadowpose.cli import main
from shadowpose.film import simulate
from shadowpose.io import write_image

SSEQ_MODEL = SHARED / "models" / "sseq" / "model.mat"


@pytest.fixture(scope="module")
def sseq_model():
    if not SSEQ_MODEL.is_file():
        pytest.skip(f"{SSEQ_MODEL} is absent (the LIVE SSEQ model)")
    return SSEQ_MODEL


def test_inverting_calibration_curves():
    rising = {"0": 0.0, "1": 0.3, "2": 0.4, "3": 0.45}
    assert equivalent_layers(0.35, rising) == pytest.approx(1.5)
    assert equivalent_layers(-0.1, rising) == 0.0
    assert equivalent_layers(0.5, rising) == pytest.approx(4.0)        # extrapolated along the last segment
    falling = {"0": 0.23, "1": 0.16, "2": 0.12, "3": 0.10}
    assert equivalent_layers(0.14, falling) == pytest.approx(1.5)
    assert equivalent_layers(0.30, falling) == 0.0
    assert interpolate_by_layers({"0": 1.0, "1": 0.8, "2": 0.6}, 1.25) == pytest.approx(0.75)
    assert interpolate_by_layers({"0": 1.0, "1": 0.8}, 5) == pytest.approx(0.8)   # clamped


def test_frame_statistics_on_plain_images():
    grey = np.full((60, 80, 3), 128, np.uint8)
    assert rms_contrast(grey) == pytest.approx(0.0, abs=1e-12) and dark_channel_mean(grey) == pytest.approx(128 / 255)
    stripes = np.zeros((60, 80, 3), np.uint8)
    stripes[:, ::2] = 255
    assert rms_contrast(stripes) == pytest.approx(0.5) and dark_channel_mean(stripes) == 0.0


def test_packaged_calibration_is_ordered_by_layers():
    cal = load_calibration()
    for name, rising in (("sr", True), ("veil", True), ("contrast", False)):
        v = [cal["curves"][name][str(n)] for n in range(4)]
        assert v == sorted(v, reverse=not rising), (name, v)
    kr = [cal["expected"][str(n)]["kr"] for n in range(4)]
    assert kr == sorted(kr, reverse=True) and kr[0] == 1.0
    assert cal["sseq_clear"] > 0 and set(cal["faces"]["2"]) >= {"shadow", "enhanced"}


def test_recommendation_follows_the_papers_range():
    assert "add a layer" in recommend(0.30, 0.31)
    assert "keep this film" in recommend(0.40, 0.5)
    assert "remove a layer" in recommend(0.47, 0.4)


def test_more_film_reads_as_more_layers(astronaut, sseq_model):
    rng = np.random.default_rng(0)
    small = astronaut[::2, ::2]
    est = {n: calibrate([simulate(small, n, rng=rng) for _ in range(3)], sseq_model).layers for n in (1, 3)}
    clear = calibrate([small], sseq_model)
    assert clear.layers < est[1] < est[3], (clear.layers, est)
    assert clear.expected["kr"] > calibrate([simulate(small, 3, rng=rng)], sseq_model).expected["kr"]


def test_cli_calibrate_on_a_frame_folder(astronaut, sseq_model, tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(1)
    for i in range(4):
        write_image(frames / f"f{i}.png", simulate(astronaut[::2, ::2], 2, rng=rng))
    assert len(sample_frames(str(frames), 2)) == 2
    out = tmp_path / "cal"
    assert main(["calibrate", str(frames), "--sseq-model", str(sseq_model), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Equivalent film:" in text and "Recommendation:" in text
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["n_frames"] == 4 and 0.5 < doc["layers"] < 4.5
    assert (out / "calibration.md").read_text() == text


def test_cli_calibrate_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("SHADOWPOSE_SSEQ_MODEL", raising=False)
    assert main(["calibrate", str(tmp_path)]) == 2
    assert "SSEQ needs its model file" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "nope.mp4"), "--sseq-model", __file__]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.mp4: no such file or folder" in err[0]
