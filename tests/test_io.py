import cv2
import numpy as np
import pytest

from shadowpose.errors import InputError
from shadowpose.io import atomic_path, iter_image_paths, load_image, to_rgb_uint8, write_image


def test_grey_rgba_and_16bit_are_converted(tmp_path):
    grey = (np.arange(20 * 30) % 256).astype(np.uint8).reshape(20, 30)
    cv2.imwrite(str(tmp_path / "grey.png"), grey)
    rgba = np.zeros((20, 30, 4), np.uint8)
    rgba[..., 0] = 10  # B
    rgba[..., 2] = 200  # R
    rgba[..., 3] = 128
    cv2.imwrite(str(tmp_path / "rgba.png"), rgba)
    deep = np.full((20, 30, 3), 65535, np.uint16)
    deep[..., 0] = 257 * 7
    cv2.imwrite(str(tmp_path / "deep.png"), deep)

    g = load_image(tmp_path / "grey.png")
    assert g.shape == (20, 30, 3) and g.dtype == np.uint8
    assert (g[..., 0] == grey).all() and (g[..., 2] == grey).all()
    c = load_image(tmp_path / "rgba.png")
    assert c.shape == (20, 30, 3) and c[0, 0].tolist() == [200, 0, 10]
    d = load_image(tmp_path / "deep.png")
    assert d.dtype == np.uint8 and d[0, 0].tolist() == [255, 255, 7]


def test_float_images_scale_from_unit_range():
    f = np.array([[0.0, 0.5, 1.0, 2.0]], np.float32)
    assert to_rgb_uint8(f)[0, :, 0].tolist() == [0, 128, 255, 255]


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("missing.jpg", None, "no such file"),
        ("corrupt.jpg", b"\xff\xd8\xff\xe0 this is not really a jpeg", "cannot decode image"),
        ("empty.png", b"", "file is empty"),
        ("notes.txt", b"hello", "unsupported image format '.txt'"),
    ],
)
def test_bad_images_raise_one_line_errors(tmp_path, name, content, message):
    p = tmp_path / name
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_image(p)
    text = str(info.value)
    assert message in text and str(p) in text and "\n" not in text


def test_folder_listing(tmp_path):
    (tmp_path / "b.png").write_bytes(cv2.imencode(".png", np.zeros((4, 4, 3), np.uint8))[1].tobytes())
    (tmp_path / "a.JPG").write_bytes(cv2.imencode(".jpg", np.zeros((4, 4, 3), np.uint8))[1].tobytes())
    (tmp_path / "readme.txt").write_text("x")
    (tmp_path / "sub").mkdir()
    paths = iter_image_paths([tmp_path, tmp_path / "b.png"])
    assert [p.name for p in paths] == ["a.JPG", "b.png"]


def test_empty_folder_and_missing_input(tmp_path):
    (tmp_path / "notes.txt").write_text("no images here")
    with pytest.raises(InputError, match="folder contains no image files"):
        iter_image_paths([tmp_path])
    with pytest.raises(InputError, match="no such file or folder"):
        iter_image_paths([tmp_path / "nope"])
    with pytest.raises(InputError, match="unsupported image format"):
        iter_image_paths([tmp_path / "notes.txt"])


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    dest = tmp_path / "out.json"
    dest.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(dest) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert dest.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_write_image_round_trip(tmp_path):
    rgb = np.random.default_rng(1).integers(0, 255, (9, 7, 3), dtype=np.uint8)
    write_image(tmp_path / "x.png", rgb)
    assert (load_image(tmp_path / "x.png") == rgb).all()


def test_written_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    os.umask(mask)
    p = write_image(tmp_path / "x.png", np.zeros((4, 4, 3), np.uint8))
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask
