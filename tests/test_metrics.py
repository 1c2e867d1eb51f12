"""Pose twin metrics (DR, SmAP, KR), SSEQ, BRISQUE and friends."""

import cv2
import numpy as np
import pytest

from conftest import SHARED
from shadowpose.errors import ModelError
from shadowpose.metrics import TwinCounts, keypoint_threshold, match_people, shadow_ratio, twin_counts
from shadowpose.metrics.sseq import imresize_half_uint8, sseq, sseq_features
from shadowpose.pose.keypoints import Person

SSEQ_MODEL = SHARED / "models" / "sseq" / "model.mat"


def person(x0, y0, missing=(), conf=0.9):
    kp = np.zeros((18, 3), np.float32)
    kp[:, 0] = x0 + np.arange(18) * 3
    kp[:, 1] = y0 + np.arange(18) * 5
    kp[:, 2] = conf
    kp[list(missing)] = 0
    return Person(kp)


def shifted(p, dx, dy=0.0, parts=None):
    kp = p.keypoints.copy()
    idx = np.arange(18) if parts is None else np.asarray(parts)
    kp[idx, 0] += dx
    kp[idx, 1] += dy
    kp[kp[:, 2] == 0, :2] = 0
    return Person(kp)


def test_clear_against_clear_is_exactly_one():
    people = [person(10, 10), person(200, 30, missing=(3, 4)), person(400, 50, missing=(0,))]
    total = TwinCounts()
    for _ in range(3):
        total = total + twin_counts(people, people, 25.0)
    assert total.dr == 1.0 and total.smap == 1.0 and total.kr == 1.0
    assert total.n_images == 3 and total.n_c == 3 * (18 + 16 + 17)


def test_people_are_matched_whatever_their_order():
    a, b = person(10, 10), person(300, 10)
    twin = [shifted(b, 4), shifted(a, -3, 2)]               # order swapped, small offsets
    matches = sorted(match_people([a, b], twin, 10.0))
    assert matches == [(0, 1, 18), (1, 0, 18)]
    c = twin_counts([a, b], twin, 10.0)
    assert (c.n_c, c.n_e, c.n_te) == (36, 36, 36)


def test_parts_beyond_the_threshold_and_missing_parts():
    a = person(10, 10)
    twin = shifted(a, 12.0, parts=[0, 1, 2])                 # three parts 12 px off
    twin.keypoints[[5, 6], 2] = 0                            # two parts not found
    c = twin_counts([a], [twin], 10.0)
    assert (c.n_c, c.n_e, c.n_te) == (18, 16, 13)
    assert c.kr == pytest.approx(13 / 18) and c.smap == pytest.approx(13 / 16) and c.dr == pytest.approx(16 / 18)


def test_unmatched_twin_person_counts_in_n_e_only():
    a = person(10, 10)
    ghost = person(500, 300)                                  # hallucinated, far from anyone
    c = twin_counts([a], [a, ghost], 10.0)
    assert (c.n_c, c.n_e, c.n_te) == (18, 36, 18)
    assert c.dr == 2.0 and c.smap == 0.5 and c.kr == 1.0     # DR rewards the ghost; KR does not


def test_one_twin_person_cannot_serve_two_clear_people():
    a, b = person(10, 10), person(14, 10)                     # two overlapping clear people
    c = twin_counts([a, b], [a], 10.0)
    assert c.n_te == 18 and c.kr == 0.5


def test_a_stray_detection_does_not_spoil_the_matching():
    """The solver must pair min(n_c, n_t) people; pairs sharing no part must not cost it hits."""
    a = person(10, 10)
    legs_only = person(400, 300, missing=range(0, 8))
    stray_nose = person(600, 20, missing=range(1, 18))
    c = twin_counts([a, legs_only], [a, stray_nose], 10.0)
    assert c.n_te == 18


def test_many_ties_never_outweigh_a_hit():
    clear = [person(40 * i, 0) for i in range(40)]
    twin = [shifted(p, 9.9) for p in clear]              # every part just inside the threshold
    assert twin_counts(clear, twin, 10.0).n_te == 40 * 18
    with pytest.raises(ValueError, match="positive"):
        keypoint_threshold((10, 10), pixels=0)


def test_empty_detections():
    a = person(10, 10)
    none_found = twin_counts([a], [], 10.0)
    assert none_found.n_e == 0 and none_found.smap is None and none_found.kr == 0.0 and none_found.dr == 0.0
    nothing_clear = twin_counts([], [a], 10.0)
    assert nothing_clear.dr is None and nothing_clear.kr is None and nothing_clear.smap == 0.0
    assert twin_counts([], [], 10.0).summary()["kr"] is None


def test_threshold_scales_with_the_image():
    assert keypoint_threshold((256, 256)) == pytest.approx(10.0)
    assert keypoint_threshold((480, 640, 3)) == pytest.approx(25.0)
    assert keypoint_threshold((480, 640), pixels=8) == 8.0
    a = person(10, 10)
    off = shifted(a, 20.0)
    assert twin_counts([a], [off], keypoint_threshold((480, 640))).n_te == 18
    assert twin_counts([a], [off], keypoint_threshold((256, 256))).n_te == 0


def test_shadow_ratio_formula():
    assert shadow_ratio(52.61, 42.77) == pytest.approx(0.230, abs=1e-3)


def test_matlab_imresize_half():
    flat = np.full((37, 50), 77, np.uint8)
    out = imresize_half_uint8(flat)
    assert out.shape == (19, 25) and (out == 77).all()
    ramp = np.tile(np.arange(0, 256, 4, dtype=np.uint8), (8, 1))   # a linear ramp stays linear inside
    r = imresize_half_uint8(ramp).astype(int)
    assert np.abs(np.diff(r[:, 3:-3], axis=1) - 8).max() <= 1


@pytest.fixture(scope="module")
def sseq_model():
    if not SSEQ_MODEL.is_file():
        pytest.skip(f"{SSEQ_MODEL} is absent (the LIVE SSEQ model)")
    return SSEQ_MODEL


def test_sseq_reference_image(sseq_model):
    from shadowpose.io import load_image

    img = load_image(sseq_model.parent / "img.bmp")
    score = sseq(img, sseq_model)
    assert score == pytest.approx(52.39, abs=0.01)     # recorded value of this port
    assert abs(score - 52.29) < 0.5                    # an independent port of the release


def test_sseq_rises_with_blur(sseq_model, astronaut):
    scores = [sseq(astronaut if s == 0 else cv2.GaussianBlur(astronaut, (0, 0), s), sseq_model) for s in (0, 1, 2, 4)]
    assert all(a < b for a, b in zip(scores, scores[1:])), scores


def test_sseq_features_are_twelve(astronaut):
    f = sseq_features(astronaut)
    assert f.shape == (12,) and np.isfinite(f).all()


def test_sseq_without_model_names_where_to_get_it(monkeypatch):
    monkeypatch.delenv("SHADOWPOSE_SSEQ_MODEL", raising=False)
    with pytest.raises(ModelError, match="utlive/SSEQ"):
        sseq(np.zeros((16, 16, 3), np.uint8))
    with pytest.raises(ModelError, match="no such file"):
        sseq(np.zeros((16, 16, 3), np.uint8), "/nonexistent/model.mat")


def test_brisque_rises_with_blur(astronaut):
    from shadowpose.metrics import brisque

    a, b = brisque(astronaut), brisque(cv2.GaussianBlur(astronaut, (0, 0), 3))
    assert a < b


def test_quality_cli_json(sseq_model, capsys):
    import json

    from shadowpose.cli import main

    img = sseq_model.parent / "img.bmp"
    assert main(["quality", str(img), "--sseq-model", str(sseq_model), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert list(doc) == [str(img)] and doc[str(img)] == pytest.approx(52.39, abs=0.01)
