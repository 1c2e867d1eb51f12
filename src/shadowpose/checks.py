"""The one input check of every public entry point that takes images.

The numpy-in/numpy-out contract of shadowpose is an HxWx3 uint8 RGB array; functions that
compare two images need them of one shape. A mismatch raises ``ValueError`` naming the
argument (``InputError`` from the CLI's loaders is for files; this is for arrays a program
passes), so no function broadcasts silently or fails deep inside a library.

>>> import numpy as np
>>> check_image(np.zeros((4, 6, 3), np.uint8)).shape
(4, 6, 3)
>>> check_image(np.zeros((4, 6), np.uint8), "frame")
Traceback (most recent call last):
...
ValueError: frame: expected an HxWx3 uint8 RGB image, got shape (4, 6) uint8
>>> check_same_shape(np.zeros((4, 6, 3), np.uint8), np.zeros((4, 5, 3), np.uint8))
Traceback (most recent call last):
...
ValueError: reference and test differ in shape: (4, 6, 3) and (4, 5, 3)
"""

from __future__ import annotations

import numpy as np


def check_image(image: np.ndarray, name: str = "image", min_size: int = 1) -> np.ndarray:
    """``image`` if it is an HxWx3 uint8 array with both sides ≥ ``min_size``, else ValueError."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", type(image).__name__)
        raise ValueError(f"{name}: expected an HxWx3 uint8 RGB image, got shape {shape} {dtype}")
    if min(image.shape[:2]) < min_size:
        raise ValueError(f"{name}: {image.shape[1]}x{image.shape[0]} is too small (at least {min_size}x{min_size})")
    return image


def check_same_shape(reference: np.ndarray, test: np.ndarray, names: tuple[str, str] = ("reference", "test"),
                     min_size: int = 1) -> None:
    """Both are images (:func:`check_image`) of one shape, else ValueError."""
    check_image(reference, names[0], min_size)
    check_image(test, names[1], min_size)
    if reference.shape != test.shape:
        raise ValueError(f"{names[0]} and {names[1]} differ in shape: {reference.shape} and {test.shape}")
