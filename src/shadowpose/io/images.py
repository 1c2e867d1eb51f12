"""Reading and writing images.

Every reader turns a bad input into an :class:`~shadowpose.errors.InputError` whose
message names the file and the problem in one line; images are written atomically
(:func:`shadowpose.io.files.atomic_path`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from .files import atomic_path, not_there, resolved

# What OpenCV's imgcodecs decodes in the opencv-contrib-python wheels.
IMAGE_SUFFIXES = frozenset(
    {".jpg", ".jpeg", ".jpe", ".png", ".bmp", ".dib", ".tif", ".tiff", ".webp",
     ".ppm", ".pgm", ".pbm", ".pnm", ".jp2", ".sr", ".ras", ".exr", ".hdr", ".pic"}
)


def is_image_path(path: Path) -> bool:
    """True if ``path`` has a suffix of an image format that :func:`load_image` reads."""
    return path.suffix.lower() in IMAGE_SUFFIXES


def _unsupported_format(p: Path) -> str:
    return (f"{p}: unsupported image format '{p.suffix or '(no suffix)'}' "
            f"(supported: {', '.join(sorted(IMAGE_SUFFIXES))})")


def to_rgb_uint8(image: np.ndarray) -> np.ndarray:
    """Convert any decoded image to HxWx3 uint8 RGB.

    Args:
        image: HxW (grey), HxWx1, HxWx3 (RGB) or HxWx4 (RGBA) array of dtype uint8,
            uint16 (full 16-bit range), or float (range [0, 1]).

    Returns:
        HxWx3 uint8 RGB array (a new array, C-contiguous). Alpha is dropped: the colour
        under it is kept as stored.
    """
    img = np.asarray(image)
    if img.dtype == np.uint8:
        pass
    elif img.dtype == np.uint16:
        # Rounded division by 257 maps 0..65535 exactly onto 0..255.
        img = ((img.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif np.issubdtype(img.dtype, np.floating):
        img = np.clip(np.nan_to_num(img) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    elif np.issubdtype(img.dtype, np.integer) or img.dtype == np.bool_:
        img = np.clip(img, 0, 255).astype(np.uint8)
    else:
        raise ValueError(f"unsupported image dtype {img.dtype}")
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.ndim == 3 and img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = img[:, :, :3]
    elif not (img.ndim == 3 and img.shape[2] == 3):
        raise ValueError(f"unsupported image shape {img.shape}")
    return np.ascontiguousarray(img)


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as HxWx3 uint8 RGB.

    Grayscale, RGBA and 16-bit images are converted, not refused. EXIF orientation is
    ignored: pixels are returned as stored, which is the frame COCO annotations use.

    Raises:
        InputError: the file is missing, is a folder, cannot be read, has a suffix that is
            not an image format, or does not decode (corrupt or not an image).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(not_there(p, "file"))
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not an image file")
    if not is_image_path(p):
        raise InputError(_unsupported_format(p))
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read file ({exc.strerror or exc})") from None
    if not data:
        raise InputError(f"{p}: file is empty")
    _check_pixels(p, data)
    decoded = _quiet_imdecode(data)
    if decoded is None or decoded.size == 0:
        raise InputError(f"{p}: cannot decode image (corrupt file or not a {p.suffix} image)")
    if decoded.shape[0] * decoded.shape[1] > max_pixels():
        raise InputError(f"{p}: {decoded.shape[1]}x{decoded.shape[0]} is above the limit of {max_pixels() / 1e6:.0f} "
                         "million pixels (set SHADOWPOSE_MAX_PIXELS to allow more)")
    if decoded.ndim == 3 and decoded.shape[2] == 3:
        decoded = cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
    elif decoded.ndim == 3 and decoded.shape[2] == 4:
        decoded = cv2.cvtColor(decoded, cv2.COLOR_BGRA2RGBA)
    try:
        return to_rgb_uint8(decoded)
    except ValueError as exc:
        raise InputError(f"{p}: {exc}") from None


def max_pixels() -> int:
    """The most pixels an image may have (``SHADOWPOSE_MAX_PIXELS``, default 50 million:
    8000x6000). A small file can declare a huge image (a decompression bomb) that would take
    gigabytes to decode; such a file is refused before decoding."""
    try:
        return int(os.environ.get("SHADOWPOSE_MAX_PIXELS", DEFAULT_MAX_PIXELS))
    except ValueError:
        raise InputError(f"SHADOWPOSE_MAX_PIXELS={os.environ['SHADOWPOSE_MAX_PIXELS']!r} is not a whole number") from None


DEFAULT_MAX_PIXELS = 50_000_000


def _check_pixels(path: Path, data: bytes) -> None:
    """Refuse an image whose header declares more than :func:`max_pixels` pixels (read with
    Pillow, which parses the header only; formats it does not know are checked after decoding)."""
    import io

    from PIL import Image

    limit = max_pixels()
    pillows_own_limit, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None   # ours is the one that counts
    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size
    except Exception:   # not a format Pillow reads (or not an image): OpenCV decides below
        return
    finally:
        Image.MAX_IMAGE_PIXELS = pillows_own_limit
    if w * h > limit:
        raise InputError(f"{path}: {w}x{h} is {w * h / 1e6:.0f} million pixels, above the limit of "
                         f"{limit / 1e6:.0f} million (set SHADOWPOSE_MAX_PIXELS to allow more)")


def _quiet_imdecode(data: bytes) -> np.ndarray | None:
    # OpenCV logs decoder warnings for corrupt files on stderr; we report them as one error.
    level = cv2.getLogLevel()
    cv2.setLogLevel(2)  # 2 = LOG_LEVEL_ERROR: hide warnings
    try:
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    finally:
        cv2.setLogLevel(level)


def iter_image_paths(inputs: Iterable[str | os.PathLike]) -> list[Path]:
    """Expand image files and folders into a sorted, de-duplicated list of image paths.

    A folder contributes the image files directly inside it (by suffix, sorted by name);
    a file is taken as given (and validated when it is loaded).

    Raises:
        InputError: an input does not exist, or a folder holds no image files.
    """
    paths: list[Path] = []
    seen: set[Path] = set()
    for raw in inputs:
        p = Path(raw)
        if not p.exists():
            raise InputError(not_there(p))
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and is_image_path(q))
            if not found:
                raise InputError(
                    f"{p}: folder contains no image files ({', '.join(sorted(IMAGE_SUFFIXES))})"
                )
        else:
            if not is_image_path(p):
                raise InputError(_unsupported_format(p))
            found = [p]
        for q in found:
            key = resolved(q)
            if key not in seen:
                seen.add(key)
                paths.append(q)
    if not paths:
        raise InputError("no input images given")
    return paths


def write_image(dest: str | os.PathLike, rgb: np.ndarray) -> Path:
    """Write an HxWx3 uint8 RGB array to ``dest`` atomically (format from the suffix)."""
    dest = Path(dest)
    with atomic_path(dest) as tmp:
        ok = cv2.imwrite(str(tmp), cv2.cvtColor(to_rgb_uint8(rgb), cv2.COLOR_RGB2BGR))
        if not ok:
            raise InputError(f"{dest}: cannot write image (unsupported suffix or unwritable folder)")
    return dest
