"""Writing files safely and reading JSON.

Every writer writes to a temporary name in the destination folder and renames it, so a
crash never leaves a half-written file; a reader turns a missing or malformed file into a
one-line :class:`~shadowpose.errors.InputError`.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import InputError


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


@contextmanager
def atomic_path(dest: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``dest``; on success rename it onto ``dest``.

    The temporary file keeps ``dest``'s suffix, so writers that pick a format by suffix
    (OpenCV, matplotlib) work. On an exception the temporary file is removed and ``dest``
    is left as it was.
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}.", suffix=f".tmp{dest.suffix}", dir=dest.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp_path, 0o666 & ~_UMASK)
        os.replace(tmp_path, dest)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def json_safe(obj: Any) -> Any:
    """``obj`` with every NaN or infinite float replaced by None: JSON has neither, and
    Python's ``json`` would write the invalid tokens ``NaN`` / ``Infinity``.

    >>> json_safe({"psnr": float("inf"), "sr": [1.0, float("nan")]})
    {'psnr': None, 'sr': [1.0, None]}
    """
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def dumps_json(obj: Any, indent: int | None = None) -> str:
    """Valid JSON text of ``obj`` (:func:`json_safe`; numpy scalars as numbers)."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False, default=_numpy_scalar)


def _numpy_scalar(v: Any) -> Any:
    if hasattr(v, "item"):
        return json_safe(v.item())
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def write_json(dest: str | os.PathLike, obj: Any, indent: int | None = None) -> Path:
    """Write ``obj`` as JSON to ``dest`` atomically (NaN and infinity as null); returns ``dest``."""
    with atomic_path(dest) as tmp:
        tmp.write_text(dumps_json(obj, indent) + "\n", encoding="utf-8")
    return Path(dest)


def not_there(path: str | os.PathLike, what: str = "file or folder") -> str:
    """Why ``path`` cannot be read although it was named: no such ``what``, or a symbolic link
    that leads nowhere (a loop, or its target is gone)."""
    p = Path(path)
    if p.is_symlink():
        return f"{p}: a symbolic link that leads nowhere (it loops, or its target is gone)"
    return f"{p}: no such {what}"


def resolved(path: str | os.PathLike) -> Path:
    """``Path(path).resolve()``; a symbolic link loop (Python raises RuntimeError or an OSError
    for it) is a one-line InputError naming the path."""
    p = Path(path)
    try:
        return p.resolve()
    except (RuntimeError, OSError):
        raise InputError(f"{p}: a symbolic link loop (it leads back to itself)") from None


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, turning a missing or malformed file into a one-line InputError."""
    p = Path(path)
    if not p.is_file():
        raise InputError(not_there(p, "file"))
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from None


def _writable_parent(path: Path) -> None:
    """The nearest existing folder above ``path`` is a folder this process can write into."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():
            raise InputError(f"{path}: {not_there(parent).split(': ', 1)[1]} ({parent})")
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{path}: cannot write into {parent} (permission denied)")


def check_output_file(path: str | os.PathLike, suffixes: tuple[str, ...] = ()) -> Path:
    """Check, before any work, that a file can be written at ``path`` (with one of
    ``suffixes`` if given): not an existing folder, in a folder that is writable."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not a file to write")
    if suffixes and p.suffix.lower() not in suffixes:
        raise InputError(f"{p}: unsupported output format {p.suffix or '(no suffix)'!r} (use {', '.join(suffixes)})")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{p}: cannot overwrite the file (permission denied)")
    _writable_parent(p)
    return p


def check_output_dir(path: str | os.PathLike, inputs: tuple[str | os.PathLike, ...] = ()) -> Path:
    """Check, before any work, that ``path`` can be a folder of outputs: not an existing file,
    writable, and not a folder that holds any of ``inputs`` (outputs would replace them)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: is a file, not a folder for the outputs")
    if p.is_dir() and not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{p}: cannot write into the folder (permission denied)")
    if not p.exists():
        _writable_parent(p)
    target = resolved(p)
    for given in inputs:
        q = resolved(given)
        if target == (q if q.is_dir() else q.parent):
            raise InputError(f"{p}: is where the inputs are ({given}); the outputs would replace them — "
                             "choose another --out")
    return p


def sha256_of(path: str | os.PathLike) -> str:
    """The SHA-256 of a file, hex (read in 1 MiB chunks)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@contextmanager
def stderr_silenced():
    """Silence file descriptor 2 (C++ libraries such as MediaPipe print start-up banners
    past Python's sys.stderr). Set SHADOWPOSE_DEBUG=1 to see them."""
    if os.environ.get("SHADOWPOSE_DEBUG"):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
