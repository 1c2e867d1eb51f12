"""What an existing file at an output path holds, read from its first bytes: the one rule for
every output that names a file.

A command replaces an existing file at an output path only when it already holds the kind of
file the command writes there (an earlier output: a run's JSON lines, an MCAP recording, a
figure, weights …) or is empty. A file of another kind — a video where the records would go,
notes where an MCAP recording would go — is refused before any work, in one line naming the
option, the file and what it holds; nothing is replaced (remove it or name another path).
Folders of outputs are written into, never emptied.

>>> looks_like("mcap", b"\\x89MCAP0\\r\\n...")
True
>>> looks_like("jsonl", b"not json\\n")
False
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

#: bytes read from the start of a file to tell its kind (a JSON-lines record of many people fits)
HEAD_BYTES = 1 << 16


def _first_line_is_object(head: bytes) -> bool:
    line = head.split(b"\n", 1)[0].strip()
    try:
        return isinstance(json.loads(line), dict)
    except ValueError:
        return False


def _is_json(head: bytes) -> bool:
    return head.lstrip()[:1] in (b"{", b"[")


def _is_safetensors(head: bytes) -> bool:
    # an 8-byte little-endian header length, then the JSON header
    return len(head) > 8 and 0 < int.from_bytes(head[:8], "little") < 100 << 20 and head[8:9] == b"{"


def _is_figure(head: bytes) -> bool:
    text = head[:256].lstrip()
    return head.startswith((b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff", b"%PDF")) or text.startswith((b"<?xml", b"<svg"))


def _is_video(head: bytes) -> bool:
    return (head[4:8] == b"ftyp"                                    # MP4, MOV, M4V
            or (head[:4] == b"RIFF" and head[8:12] == b"AVI ")      # AVI
            or head.startswith((b"\x1a\x45\xdf\xa3",                # Matroska, WebM
                                b"\x00\x00\x01\xba", b"\x00\x00\x01\xb3",   # MPEG
                                b"\x30\x26\xb2\x75")))              # ASF (WMV)


@dataclass(frozen=True)
class FileKind:
    """A kind of output file: what it is called in messages, the suffixes it must have (none:
    any), and the test of its first :data:`HEAD_BYTES` bytes."""

    description: str
    suffixes: tuple[str, ...]
    test: Callable[[bytes], bool]


FIGURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")
#: every kind of output file a command declares (``outputs`` of its parser); suffixes where
#: readers recognise the file by them (MCAP readers such as rosbags and Foxglove, ONNX Runtime's
#: ``NAME:FILE.onnx``, matplotlib)
FILE_KINDS: dict[str, FileKind] = {
    "jsonl": FileKind("JSON lines", (), _first_line_is_object),
    "json": FileKind("a JSON file", (), _is_json),
    "mcap": FileKind("an MCAP recording", (".mcap",), lambda head: head.startswith(b"\x89MCAP0\r\n")),
    "figure": FileKind("a figure (PNG, JPEG, PDF or SVG)", FIGURE_SUFFIXES, _is_figure),
    "onnx": FileKind("an ONNX model", (".onnx",), lambda head: head[:1] == b"\x08"),   # ModelProto's ir_version
    "safetensors": FileKind("safetensors weights", (), _is_safetensors),
    "video": FileKind("a video", (), _is_video),
}


def looks_like(kind: str, head: bytes) -> bool:
    """Whether ``head`` (a file's first bytes) is the start of a file of ``kind``."""
    return FILE_KINDS[kind].test(head)


def check_replaceable(path: str | os.PathLike, kind: str, option: str) -> None:
    """Refuse (one line) to replace an existing, non-empty file at ``path`` that is not of ``kind``
    (the module docstring); an absent or empty file, or one of ``kind``, passes."""
    p = Path(path)
    if not p.is_file():
        return
    try:
        with open(p, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError as exc:
        raise InputError(f"{option} {p}: cannot read the existing file ({exc.strerror or exc})") from None
    if head and not looks_like(kind, head):
        raise InputError(f"{option} {p}: the file exists and is not {FILE_KINDS[kind].description}; "
                         "it would be replaced — remove it or name another path")
