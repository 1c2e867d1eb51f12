"""Pair folders (shadowpose simulate), the COCO split, RESIDE and rig-pair loaders, registration."""

import csv
import json

import cv2
import numpy as np
import pytest

from conftest import SHARED
from shadowpose.cli import main
from shadowpose.data import PairFolder, ResidePairs, RigPairs, in_split, register, split_of
from shadowpose.errors import InputError
from shadowpose.film import simulate
from shadowpose.io import load_image


def _write(path, rgb):
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), rgb[:, :, ::-1])
    return path


@pytest.fixture
def inputs(tmp_path, astronaut):
    d = tmp_path / "in"
    _write(d / "000000000010.jpg", cv2.resize(astronaut, (160, 120)))
    _write(d / "000000000011.png", cv2.resize(astronaut, (97, 131)))
    _write(d / "000000000015.png", astronaut[100:300, 50:350])
    return d


def _gt(tmp_path):
    doc = {"images": [{"id": i, "file_name": f"{i:012d}.{'jpg' if i == 10 else 'png'}", "width": 1, "height": 1}
                      for i in (10, 11, 15)],
           "annotations": [{"id": 100 + i, "image_id": i, "category_id": 1, "keypoints": [0] * 51,
                            "bbox": [0, 0, 1, 1], "num_keypoints": 0, "iscrowd": 0} for i in (10, 11, 15)],
           "categories": [{"id": 1, "name": "person"}]}
    p = tmp_path / "gt.json"
    p.write_text(json.dumps(doc))
    return p


def test_split_by_coco_id():
    assert split_of(10) == "test" and split_of(11) == "train"
    assert in_split(15, "test") and not in_split(15, "train") and in_split(11, "all")


def test_simulate_writes_the_pair_layout(inputs, tmp_path):
    out = tmp_path / "pairs"
    assert main(["simulate", str(inputs), "--layers", "1", "3", "--seed", "4", "--out", str(out),
                 "--gt", str(_gt(tmp_path)), "-q"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["annotations.json", "clear", "meta.csv", "shadow_L1", "shadow_L3",
                                                     "simulate.json"]
    for sub in ("clear", "shadow_L1", "shadow_L3"):
        names = sorted(p.name for p in (out / sub).iterdir())
        assert names == ["000000000010.png", "000000000011.png", "000000000015.png"]
    for src in inputs.iterdir():
        clear = load_image(out / "clear" / f"{src.stem}.png")
        assert np.array_equal(clear, load_image(src))           # lossless, same pixels
        assert load_image(out / "shadow_L3" / f"{src.stem}.png").shape == clear.shape
    rows = list(csv.DictReader(open(out / "meta.csv")))
    assert len(rows) == 6 and {r["layers"] for r in rows} == {"1", "3"}
    three = next(r for r in rows if r["layers"] == "3")
    assert three["film_version"] == "1.0" and three["haze_3"] and three["seed"] == "4"
    one = next(r for r in rows if r["layers"] == "1" and r["name"] == three["name"])
    assert one["haze_1"] == three["haze_1"] and one["haze_2"] == ""  # the same film, layers added
    ann = json.loads((out / "annotations.json").read_text())
    assert sorted(im["file_name"] for im in ann["images"]) == ["000000000010.png", "000000000011.png", "000000000015.png"]
    folder = PairFolder(out)
    assert folder.layers == [1, 3] and len(folder) == 6 and folder.annotations is not None
    pair = next(iter(folder))
    assert pair.layers == 1 and pair.meta["haze_1"]


def test_simulate_is_reproducible_and_resumes(inputs, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["simulate", str(inputs), "--layers", "2", "--seed", "1", "--out", str(a), "-q"]) == 0
    assert main(["simulate", str(inputs), "--layers", "2", "--seed", "1", "--out", str(b), "-q"]) == 0
    for p in (a / "shadow_L2").iterdir():
        assert p.read_bytes() == (b / "shadow_L2" / p.name).read_bytes()
    # an interrupted run: one output missing, a stray temporary file from the crash
    victim = b / "shadow_L2" / "000000000011.png"
    victim.unlink()
    assert main(["simulate", str(inputs), "--layers", "2", "--seed", "1", "--out", str(b), "-q"]) == 0
    assert victim.read_bytes() == (a / "shadow_L2" / victim.name).read_bytes()
    assert (a / "meta.csv").read_text() == (b / "meta.csv").read_text()
    # a film depends on the image's stem and the seed, not on the other images
    c = tmp_path / "c"
    assert main(["simulate", str(inputs / "000000000015.png"), "--layers", "2", "--seed", "1", "--out", str(c), "-q"]) == 0
    assert (c / "shadow_L2" / "000000000015.png").read_bytes() == (a / "shadow_L2" / "000000000015.png").read_bytes()


def test_simulate_refuses_to_mix_seeds_and_keeps_earlier_layers(inputs, tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["simulate", str(inputs), "--layers", "2", "--seed", "1", "--out", str(out), "-q"]) == 0
    assert main(["simulate", str(inputs), "--layers", "2", "--seed", "2", "--out", str(out), "-q"]) == 2
    assert "seed 1" in capsys.readouterr().err
    assert main(["simulate", str(inputs), "--layers", "1", "--seed", "1", "--out", str(out), "-q"]) == 0
    rows = list(csv.DictReader(open(out / "meta.csv")))
    assert {r["layers"] for r in rows} == {"1", "2"}     # the earlier shadow_L2 keeps its rows


def test_simulate_split(inputs, tmp_path):
    out = tmp_path / "test_only"
    assert main(["simulate", str(inputs), "--split", "test", "--layers", "1", "--out", str(out), "-q"]) == 0
    assert sorted(p.stem for p in (out / "clear").iterdir()) == ["000000000010", "000000000015"]


@pytest.mark.parametrize("args, message", [
    (["--layers", "4"], "argument --layers: 4 must be at most 3"),   # refused by the parser, before any work
    (["--split", "test"], "cannot tell its COCO image id"),
])
def test_simulate_bad_arguments(tmp_path, astronaut, args, message, capsys):
    _write(tmp_path / "in" / "holiday.png", cv2.resize(astronaut, (64, 48)))
    try:
        status = main(["simulate", str(tmp_path / "in"), "--out", str(tmp_path / "o"), "-q", *args])
    except SystemExit as exc:   # argparse's exit
        status = exc.code
    assert status == 2
    assert message in capsys.readouterr().err


def test_pair_folder_errors(tmp_path, astronaut):
    img = cv2.resize(astronaut, (64, 48))
    root = tmp_path / "p"
    with pytest.raises(InputError, match="no such folder"):
        PairFolder(root)
    root.mkdir()
    with pytest.raises(InputError, match="no clear/ subfolder"):
        PairFolder(root)
    (root / "clear").mkdir()
    with pytest.raises(InputError, match="contains no image files"):
        PairFolder(root)
    _write(root / "clear" / "a.png", img)
    with pytest.raises(InputError, match="no shadow_L<n>/"):
        PairFolder(root)
    _write(root / "shadow_L2" / "a.png", img)
    _write(root / "shadow_L2" / "b.png", img)
    with pytest.raises(InputError, match="b.png: has no clear twin"):
        PairFolder(root)
    _write(root / "clear" / "b.png", img)
    _write(root / "clear" / "c.png", img)
    with pytest.raises(InputError, match="c.png: has no twin in"):
        PairFolder(root)
    (root / "clear" / "c.png").unlink()
    _write(root / "shadow_L2" / "b.png", cv2.resize(img, (32, 24)))
    folder = PairFolder(root)
    with pytest.raises(InputError, match="differs from its twin"):
        [p.load() for p in folder]
    with pytest.raises(InputError, match="no shadow_L3/"):
        PairFolder(root, layers=[3])


def test_reside_pairs_layout(tmp_path, astronaut):
    img = cv2.resize(astronaut, (40, 30))
    _write(tmp_path / "r" / "clear" / "1400.png", img)
    _write(tmp_path / "r" / "hazy" / "1400_1.png", img)
    _write(tmp_path / "r" / "hazy" / "1400_0.8_0.2.png", img)   # OTS naming
    pairs = list(ResidePairs(tmp_path / "r"))
    assert [(p.meta["scene"], p.meta["k"]) for p in pairs] == [("1400", "0.8_0.2"), ("1400", "1")]
    _write(tmp_path / "r" / "hazy" / "1401_1.png", img)
    with pytest.raises(InputError, match="1401_1.png: has no clear twin"):
        ResidePairs(tmp_path / "r")


def test_reside_sots_from_shared():
    root = SHARED / "data" / "sots_indoor"
    if not root.is_dir():
        pytest.skip(f"{root} is absent")
    pairs = ResidePairs(root)
    assert len(pairs) == 500 and len({p.clear_path for p in pairs}) == 50
    clear, hazy = pairs.pairs[0].load()
    assert clear.shape == hazy.shape


def _homography_view(img, dx, dy, angle_deg):
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), angle_deg, 1.0)
    m[:, 2] += (dx, dy)
    return np.vstack([m, [0, 0, 1]]), cv2.warpAffine(img, m, (w, h), borderMode=cv2.BORDER_REFLECT_101)


@pytest.mark.parametrize("method, tol", [("ecc", 1.0), ("features", 2.5)])
def test_register_recovers_a_rig_disparity(astronaut, method, tol):
    clear = cv2.resize(astronaut, (384, 384))
    true, moved = _homography_view(clear, 9.0, -5.0, 1.5)
    shadow = simulate(moved, 1, 3)
    reg = register(shadow, clear, method=method)
    corners = np.float32([[40, 40], [340, 40], [340, 340], [40, 340]])[None]
    got = cv2.perspectiveTransform(corners, reg.homography)[0]
    want = cv2.perspectiveTransform(corners, true)[0]
    assert np.abs(got - want).max() < tol
    assert reg.valid.mean() > 0.9 and reg.image.shape == clear.shape
    if method == "ecc":
        assert 0 <= reg.residual < 0.2
    else:
        assert reg.residual < 1.5 and reg.inliers > 50


def test_rig_pairs(tmp_path, astronaut):
    img = cv2.resize(astronaut, (64, 48))
    _write(tmp_path / "rig" / "clear" / "f1.png", img)
    _write(tmp_path / "rig" / "shadow" / "f1.jpg", img)
    assert [p.name for p in RigPairs(tmp_path / "rig")] == ["f1"]
    _write(tmp_path / "rig" / "shadow" / "f2.jpg", img)
    with pytest.raises(InputError, match="f2.jpg: has no twin"):
        RigPairs(tmp_path / "rig")
