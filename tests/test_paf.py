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


# -- the vectorised grouping finds what the plain per-map, per-pair definitions find ------------

def reference_peaks(heatmaps, threshold, sigma):
    """find_peaks' definition one map at a time (what it computed before it was vectorised)."""
    import cv2

    out = []
    for hm in heatmaps:
        sm = cv2.GaussianBlur(np.ascontiguousarray(hm), (0, 0), sigma)
        dil = cv2.dilate(sm, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=-1.0)
        ys, xs = np.nonzero((sm >= dil) & (hm > threshold))
        h, w = sm.shape
        c = sm[ys, xs]

        def offset(lo, hi):
            denom = lo - 2 * c + hi
            return np.clip(np.where(denom < 0, 0.5 * (lo - hi) / np.where(denom < 0, denom, -1), 0.0), -0.5, 0.5)

        dx = offset(sm[ys, np.clip(xs - 1, 0, w - 1)], sm[ys, np.clip(xs + 1, 0, w - 1)])
        dy = offset(sm[np.clip(ys - 1, 0, h - 1), xs], sm[np.clip(ys + 1, 0, h - 1), xs])
        out.append(np.stack([xs + dx, ys + dy, hm[ys, xs]], axis=1).astype(np.float32).reshape(-1, 3))
    return out


def reference_limb_score(a, b, paf_x, paf_y, cfg):
    """The PAF line integral of one candidate pair (Cao et al. 2019, eq. 10), written out."""
    h, w = paf_x.shape
    d = (b[:2] - a[:2]).astype(np.float32)
    norm = np.linalg.norm(d)
    if norm <= 1e-6:
        return -np.inf
    u = d / norm
    samples = []
    for t in np.linspace(0.0, 1.0, cfg.num_samples, dtype=np.float32):
        x = int(np.clip(np.rint(a[0] + t * d[0]), 0, w - 1))
        y = int(np.clip(np.rint(a[1] + t * d[1]), 0, h - 1))
        samples.append(paf_x[y, x] * u[0] + paf_y[y, x] * u[1])
    samples = np.array(samples, np.float32)
    score = samples.mean() + min(0.5 * h / norm - 1.0, 0.0)
    ok = (samples > cfg.paf_sample_threshold).mean() >= cfg.paf_min_support and score > 0
    return np.float32(score) if ok else -np.inf


@pytest.fixture(scope="module")
def real_maps(astronaut):
    """Upsampled maps of the shipped film network on real photos: the astronaut through 2 layers of
    film, and (when ../shared is there) test-split COCO photos with several people."""
    from conftest import SHARED
    from shadowpose.film import simulate
    from shadowpose.io import load_image
    from shadowpose.pose import create_estimator

    est = create_estimator("openpose-film-fast", net_resolution="432x368", threads=2)
    photos = [astronaut, simulate(astronaut, 2, rng=0)]
    photos += [load_image(p) for p in sorted((SHARED / "data" / "coco_person" / "images").glob("*.jpg"))
               if int(p.stem) % 5 == 0][:6]
    maps = []
    for rgb in photos:
        heat, pafs, _ = est.infer_maps(rgb)
        h, w = heat.shape[1] * 4, heat.shape[2] * 4
        from shadowpose.pose.openpose import _resize_stack

        both = _resize_stack(np.concatenate([heat, pafs]), w, h)
        maps.append((both[:18], both[18:]))
    return maps


def test_vectorised_peaks_equal_the_per_map_definition(real_maps):
    found = 0
    for heat, _ in real_maps:
        for sigma, threshold in ((1.0, 0.1), (2.0, 0.3), (0.5, 0.05)):
            got, want = find_peaks(heat, threshold, sigma), reference_peaks(heat, threshold, sigma)
            assert len(got) == len(want) == 18
            for g, r in zip(got, want):
                np.testing.assert_array_equal(g, r)
                found += len(g)
    assert found > 100   # real maps: many candidates, several people


def test_vectorised_limb_scores_equal_the_line_integral(real_maps):
    from shadowpose.pose.paf import score_limbs

    cfg = PafConfig()
    heat, pafs = real_maps[-1]
    peaks = find_peaks(heat, cfg.peak_threshold, cfg.peak_sigma)
    limbs = [(peaks[a], peaks[b], cx, cy) for (a, b), (cx, cy) in zip(LIMBS, LIMB_PAF_CHANNELS)]
    scored = 0
    for (ca, cb, cx, cy), got in zip(limbs, score_limbs(limbs, pafs, cfg)):
        assert got.shape == (len(ca), len(cb))
        for i in range(len(ca)):
            for j in range(len(cb)):
                want = reference_limb_score(ca[i], cb[j], pafs[cx], pafs[cy], cfg)
                assert got[i, j] == pytest.approx(want, rel=1e-6, abs=1e-6) if np.isfinite(want) else got[i, j] == -np.inf
                scored += np.isfinite(want)
    assert scored >= 10


def test_one_resize_of_both_stacks_equals_two():
    from shadowpose.pose.openpose import _resize_stack

    rng = np.random.default_rng(0)
    heat, pafs = rng.random((18, 24, 32), np.float32), rng.standard_normal((38, 24, 32)).astype(np.float32)
    both = _resize_stack(np.concatenate([heat, pafs]), 128, 96)
    np.testing.assert_array_equal(both[:18], _resize_stack(heat, 128, 96))
    np.testing.assert_array_equal(both[18:], _resize_stack(pafs, 128, 96))
