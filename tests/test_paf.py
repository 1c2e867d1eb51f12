"""PAF grouping on synthetic heatmaps and part-affinity fields (no network needed)."""

import numpy as np
import pytest

from shadowpose.pose.keypoints import LIMB_PAF_CHANNELS, LIMBS
from shadowpose.pose.paf import PafConfig, find_peaks, group_people, match_limbs, score_limb_candidates

# A standing person in COCO-18 order, in map pixels relative to the neck.
TEMPLATE = np.array([
    (0, -8), (0, 0), (-6, 0), (-8, 9), (-9, 17), (6, 0), (8, 9), (9, 17), (-4, 18), (-4, 30),
    (-4, 42), (4, 18), (4, 30), (4, 42), (-2, -10), (2, -10), (-4, -9), (4, -9),
], np.float32)


def render(people: list[np.ndarray], shape=(64, 96), sigma=1.2, width=1.5):
    """Heatmaps (18, H, W) and PAFs (38, H, W) of people given as (18, 2) arrays (NaN = absent)."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    heat = np.zeros((18, h, w), np.float32)
    paf = np.zeros((38, h, w), np.float32)
    count = np.zeros((19, h, w), np.float32)
    for kp in people:
        for p in range(18):
            if np.isnan(kp[p, 0]):
                continue
            g = np.exp(-((xx - kp[p, 0]) ** 2 + (yy - kp[p, 1]) ** 2) / (2 * sigma**2))
            heat[p] = np.maximum(heat[p], g)
        for k, (a, b) in enumerate(LIMBS):
            if np.isnan(kp[a, 0]) or np.isnan(kp[b, 0]):
                continue
            d = kp[b] - kp[a]
            length = np.linalg.norm(d)
            u = d / length
            rx, ry = xx - kp[a, 0], yy - kp[a, 1]
            along = rx * u[0] + ry * u[1]
            across = np.abs(-rx * u[1] + ry * u[0])
            mask = (along >= -1) & (along <= length + 1) & (across <= width)
            cx, cy = LIMB_PAF_CHANNELS[k]
            paf[cx][mask] += u[0]
            paf[cy][mask] += u[1]
            count[k][mask] += 1
    for k, (cx, cy) in enumerate(LIMB_PAF_CHANNELS):
        nz = count[k] > 0
        paf[cx][nz] /= count[k][nz]
        paf[cy][nz] /= count[k][nz]
    return heat, paf


def _match(found, truth, tol=0.35):
    """Index of the true person each found person equals (all present parts within tol)."""
    out = []
    for kp, _ in found:
        for t, tk in enumerate(truth):
            present = ~np.isnan(tk[:, 0])
            if np.array_equal(kp[:, 2] > 0, present) and np.abs(kp[present, :2] - tk[present]).max() < tol:
                out.append(t)
                break
        else:
            out.append(None)
    return out


def test_two_people_are_grouped_separately():
    a = TEMPLATE + (25.3, 12.6)
    b = TEMPLATE * 0.9 + (66.7, 14.2)
    heat, paf = render([a, b])
    found = group_people(heat, paf)
    assert len(found) == 2
    assert sorted(_match(found, [a, b])) == [0, 1]
    for kp, score in found:
        assert kp[:, 2].min() > 0.8 and score > 0.8


def test_people_close_together_with_interleaved_arms():
    # B's right arm reaches between A's arms: candidates mix spatially, PAFs keep them apart.
    a = TEMPLATE + (30, 12)
    b = TEMPLATE + (48, 13)
    heat, paf = render([a, b])
    found = group_people(heat, paf)
    assert sorted(_match(found, [a, b])) == [0, 1]


def test_partial_person_keeps_only_visible_parts():
    a = TEMPLATE + (30, 12)
    upper = a.copy()
    upper[[8, 9, 10, 11, 12, 13]] = np.nan      # legs and hips out of view
    heat, paf = render([upper])
    found = group_people(heat, paf)
    assert len(found) == 1 and _match(found, [upper]) == [0]
    assert (found[0][0][:, 2] > 0).sum() == 12


def test_no_pafs_means_no_people():
    heat, paf = render([TEMPLATE + (30, 12)])
    assert group_people(heat, np.zeros_like(paf)) == []


def test_reversed_paf_does_not_connect():
    a = np.array([[10.0, 10.0]])
    b = np.array([[30.0, 10.0]])
    pafx = np.zeros((40, 40), np.float32)
    pafy = np.zeros((40, 40), np.float32)
    pafx[8:13, 10:31] = -1.0  # points from b to a
    assert not np.isfinite(score_limb_candidates(a, b, pafx, pafy)).any()
    pafx = -pafx
    s = score_limb_candidates(a, b, pafx, pafy)
    assert s[0, 0] == pytest.approx(1.0)


def test_long_limbs_are_penalised():
    a = np.array([[2.0, 2.0]])
    b = np.array([[2.0, 37.0]])  # 35 px on a 40 px map: longer than half its height
    pafx = np.zeros((40, 40), np.float32)
    pafy = np.ones((40, 40), np.float32)
    s = score_limb_candidates(a, b, pafx, pafy)[0, 0]
    assert s == pytest.approx(1.0 + 0.5 * 40 / 35 - 1.0)


def test_find_peaks_subpixel_and_threshold():
    h, w = 32, 32
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    hm = np.exp(-((xx - 10.3) ** 2 + (yy - 20.7) ** 2) / (2 * 1.5**2))
    hm += 0.05 * np.exp(-((xx - 25) ** 2 + (yy - 5) ** 2) / 2)   # below threshold
    peaks = find_peaks(hm[None], threshold=0.1, sigma=1.0)[0]
    assert peaks.shape == (1, 3)
    assert peaks[0, 0] == pytest.approx(10.3, abs=0.1) and peaks[0, 1] == pytest.approx(20.7, abs=0.1)


def test_match_limbs_is_greedy_one_to_one():
    s = np.array([[0.9, 0.8], [0.85, -np.inf]], np.float32)
    assert match_limbs(s) == [(0, 0, pytest.approx(0.9))]
    s = np.array([[0.5, 0.9], [0.8, 0.1]], np.float32)
    assert sorted(m[:2] for m in match_limbs(s)) == [(0, 1), (1, 0)]


def test_min_parts_filter():
    a = TEMPLATE + (30, 12)
    only = np.full_like(a, np.nan)
    only[[1, 2, 3]] = a[[1, 2, 3]]                 # neck, shoulder, elbow: 3 parts
    heat, paf = render([only])
    assert group_people(heat, paf) == []
    assert len(group_people(heat, paf, PafConfig(min_parts=3))) == 1


def test_a_weights_files_grouping_overrides_the_defaults_and_bad_fields_are_refused():
    assert PafConfig.from_metadata(None) == PafConfig() == PafConfig.from_metadata({})
    cfg = PafConfig.from_metadata({"min_mean_score": 0.55, "min_parts": 5.0})
    assert cfg.min_mean_score == 0.55 and cfg.min_parts == 5 and isinstance(cfg.min_parts, int)
    assert cfg.peak_threshold == PafConfig().peak_threshold
    for bad, message in [({"min_score": 0.5}, "unknown grouping field"), ({"min_parts": 4.5}, "whole number"),
                         ({"min_mean_score": "high"}, "must be a finite number"), ([0.5], "must be an object"),
                         (0, "must be an object"), ({"min_parts": float("inf")}, "finite"),
                         ({"min_mean_score": float("nan")}, "finite"), ({"num_samples": 0}, "whole number"),
                         ({"peak_threshold": -0.1}, "≥ 0")]:
        with pytest.raises(ValueError, match=message):
            PafConfig.from_metadata(bad)
