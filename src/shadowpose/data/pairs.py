"""Datasets of clear / film ("shadow") image pairs, and the project's fixed COCO split.

Three sources, one item type (:class:`Pair`):

- **Pair folders**, written by ``shadowpose simulate`` and read by ``evaluate`` and
  ``train``::

      PAIR_DIR/
        clear/<stem>.png            the clear images (lossless, the inputs' pixels)
        shadow_L1/<stem>.png        the same images through 1, 2, 3 layers of film
        shadow_L2/<stem>.png
        shadow_L3/<stem>.png
        meta.csv                    name, layers, seed, film_version and the sampled parameters
        annotations.json            (optional) COCO ground truth re-keyed to <stem>.png

- **RESIDE haze pairs** (OTS, ITS, SOTS): ``hazy/<ID>_<k>.<ext>`` ↔ ``clear/<ID>.<ext>``.
- **Rig pairs** from a user's two side-by-side cameras, one covered by film:
  ``clear/<stem>.*`` ↔ ``shadow/<stem>.*``; the views differ by a small disparity, which
  :func:`register` removes (ECC or a feature homography) and reports the residual of.
"""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import is_image_path, load_image
from ..io.files import not_there


@dataclass
class Pair:
    """A clear image and its film (or haze) twin.

    Attributes:
        name: identifier (the file stem for pair folders and rig pairs).
        clear_path, shadow_path: the two image files.
        layers: number of film layers (None for haze or rig pairs).
        meta: the meta.csv row (pair folders) or parsed fields (RESIDE: ``scene``, ``k``).
    """

    name: str
    clear_path: Path
    shadow_path: Path
    layers: int | None = None
    meta: dict = field(default_factory=dict)

    def load(self) -> tuple[np.ndarray, np.ndarray]:
        """(clear, shadow) as HxWx3 uint8 RGB; raises InputError if their sizes differ."""
        clear, shadow = load_image(self.clear_path), load_image(self.shadow_path)
        if clear.shape != shadow.shape:
            raise InputError(
                f"{self.shadow_path}: size {shadow.shape[1]}x{shadow.shape[0]} differs from its twin "
                f"{self.clear_path} ({clear.shape[1]}x{clear.shape[0]})"
            )
        return clear, shadow


def _images_by_stem(folder: Path) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.is_file() and is_image_path(p):
            if p.stem in out:
                raise InputError(f"{p}: two images with the stem {p.stem!r} in {folder}")
            out[p.stem] = p
    return out


SHADOW_DIR = re.compile(r"^shadow_L(\d+)$")


class PairFolder:
    """A pair folder (the layout in this module's docstring).

    Raises:
        InputError: the folder is missing or empty, has no clear/ or no shadow_L{n}/, or
            a shadow image has no clear twin (or a clear image no shadow twin).
    """

    def __init__(self, root: str | os.PathLike, layers: Sequence[int] | None = None) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(not_there(self.root, "folder"))
        clear_dir = self.root / "clear"
        if not clear_dir.is_dir():
            raise InputError(f"{self.root}: not a pair folder (no clear/ subfolder; see `shadowpose simulate`)")
        self.clear = _images_by_stem(clear_dir)
        if not self.clear:
            raise InputError(f"{clear_dir}: folder contains no image files")
        found = {int(m.group(1)): p for p in self.root.iterdir() if p.is_dir() and (m := SHADOW_DIR.match(p.name))}
        if not found:
            raise InputError(f"{self.root}: no shadow_L<n>/ subfolders (e.g. shadow_L2/)")
        if layers is not None:
            missing = sorted(set(layers) - set(found))
            if missing:
                raise InputError(f"{self.root}: no shadow_L{missing[0]}/ subfolder (has {', '.join(f'L{n}' for n in sorted(found))})")
            found = {n: found[n] for n in layers}
        self.layers = sorted(found)
        self.shadow: dict[int, dict[str, Path]] = {}
        for n in self.layers:
            imgs = _images_by_stem(found[n])
            extra = sorted(set(imgs) - set(self.clear))
            if extra:
                raise InputError(f"{imgs[extra[0]]}: has no clear twin in {clear_dir}")
            lacking = sorted(set(self.clear) - set(imgs))
            if lacking:
                raise InputError(f"{self.clear[lacking[0]]}: has no twin in {found[n]}")
            self.shadow[n] = imgs
        self.meta = self._read_meta()

    def _read_meta(self) -> dict[tuple[str, int], dict]:
        path = self.root / "meta.csv"
        if not path.is_file():
            return {}
        try:
            with open(path, newline="", encoding="utf-8") as f:
                # strict: an unterminated quote is an error, not a row that swallows the rest
                reader = csv.DictReader(f, strict=True)
                rows = list(reader)
                columns = reader.fieldnames or []
        except (OSError, csv.Error, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: cannot read ({exc})") from None
        out = {}
        for n, r in enumerate(rows):
            if None in r or any(r.get(c) is None for c in columns):   # too many or too few fields
                raise InputError(f"{path}: row {n + 2} does not have the header's {len(columns)} fields "
                                 "(a cut or damaged row)")
            try:
                out[(Path(r["name"]).stem, int(r["layers"]))] = r
            except (KeyError, ValueError):
                raise InputError(f"{path}: row {n + 2} lacks a name or an integer layers column") from None
        return out

    @property
    def annotations(self) -> Path | None:
        """The re-keyed COCO ground truth, if the folder has one."""
        p = self.root / "annotations.json"
        return p if p.is_file() else None

    @property
    def names(self) -> list[str]:
        return sorted(self.clear)

    def __len__(self) -> int:
        return len(self.clear) * len(self.layers)

    def __iter__(self) -> Iterator[Pair]:
        for n in self.layers:
            for name in self.names:
                yield Pair(name, self.clear[name], self.shadow[n][name], n, self.meta.get((name, n), {}))


RESIDE_HAZY = re.compile(r"^(?P<scene>[^_]+)_(?P<k>.+)$")


class ResidePairs:
    """RESIDE haze pairs: ``hazy/<ID>_<k>.<ext>`` ↔ ``clear/<ID>.<ext>``.

    ``<k>`` is whatever follows the first underscore (SOTS/ITS: an index 1..10; OTS:
    ``<A>_<beta>``); it is kept in ``Pair.meta["k"]``.
    """

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        hazy_dir, clear_dir = self.root / "hazy", self.root / "clear"
        for d in (hazy_dir, clear_dir):
            if not d.is_dir():
                raise InputError(f"{self.root}: not a RESIDE folder (no {d.name}/ subfolder)")
        clear = _images_by_stem(clear_dir)
        pairs = []
        for p in sorted(hazy_dir.iterdir()):
            if not (p.is_file() and is_image_path(p)):
                continue
            m = RESIDE_HAZY.match(p.stem)
            if not m:
                raise InputError(f"{p}: hazy image name is not <ID>_<k>")
            scene = m.group("scene")
            if scene not in clear:
                raise InputError(f"{p}: has no clear twin {scene}.* in {clear_dir}")
            pairs.append(Pair(p.stem, clear[scene], p, None, {"scene": scene, "k": m.group("k")}))
        if not pairs:
            raise InputError(f"{hazy_dir}: folder contains no image files")
        self.pairs = pairs

    def __len__(self) -> int:
        return len(self.pairs)

    def __iter__(self) -> Iterator[Pair]:
        return iter(self.pairs)


class RigPairs:
    """Pairs captured with two side-by-side cameras: ``clear/<stem>.*`` ↔ ``shadow/<stem>.*``."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        for d in ("clear", "shadow"):
            if not (self.root / d).is_dir():
                raise InputError(f"{self.root}: not a rig-pair folder (no {d}/ subfolder)")
        clear, shadow = _images_by_stem(self.root / "clear"), _images_by_stem(self.root / "shadow")
        if not shadow:
            raise InputError(f"{self.root / 'shadow'}: folder contains no image files")
        for stem in sorted(set(shadow) ^ set(clear)):
            p = shadow.get(stem) or clear[stem]
            raise InputError(f"{p}: has no twin (same stem) in {self.root / ('clear' if stem in shadow else 'shadow')}")
        self.pairs = [Pair(s, clear[s], shadow[s]) for s in sorted(shadow)]

    def __len__(self) -> int:
        return len(self.pairs)

    def __iter__(self) -> Iterator[Pair]:
        return iter(self.pairs)


def open_pairs(root: str | os.PathLike) -> PairFolder | ResidePairs | RigPairs:
    """The pairs of a folder in any of the three layouts, told apart by its subfolders
    (``shadow_L<n>/``: pair folder; ``hazy/``: RESIDE; ``shadow/``: rig pairs)."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(not_there(root, "folder"))
    if (root / "hazy").is_dir():
        return ResidePairs(root)
    if (root / "shadow").is_dir():
        return RigPairs(root)
    return PairFolder(root)
