"""A fast CDR encoder for ``visualization_msgs/msg/MarkerArray``, the one message of ``--mcap``
whose generic encoding costs: mcap-ros2-support's encoder walks a Marker's twenty-odd fields
(the empty texture and mesh ones included) in Python per message, three quarters of the
recording's CPU (docs/benchmarks/outputs.md, "What the outputs cost the pipeline").

``encode_marker_array(message) -> bytes`` takes the same dict as that encoder (missing fields
take the definition's defaults: zeros, empty strings and sequences, a quaternion's ``w`` = 1)
and returns the same bytes: a 4-byte CDR little-endian encapsulation header, then the fields in
the order of ``ros2_msgs/visualization_msgs/Marker.msg`` (ROS 2 Humble and later), each
primitive aligned to its size from the end of the header (OMG CDR, as Fast-DDS writes it).
tests/test_mcap.py checks byte equality with mcap-ros2-support's encoder.
"""

from __future__ import annotations

import struct

#: CDR, little-endian (RTPS encapsulation kind CDR_LE), no options.
ENCAPSULATION = b"\x00\x01\x00\x00"
_ZERO_TIME = {"sec": 0, "nanosec": 0}
_I32_U32 = struct.Struct("<iI")
_I32X3 = struct.Struct("<iii")
_F64X7 = struct.Struct("<7d")
_F64X3 = struct.Struct("<3d")
_F32X4 = struct.Struct("<4f")
_U32 = struct.Struct("<I")


class _Writer:
    """A CDR byte buffer: primitives aligned to their size, counted from after the header."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - len(ENCAPSULATION)) % n
        if pad:
            self.buf += b"\x00" * pad

    def pack(self, fmt: struct.Struct, size: int, *values) -> None:
        self.align(size)
        self.buf += fmt.pack(*values)

    def u32(self, value: int) -> None:
        self.pack(_U32, 4, value)

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def octets(self, data: bytes) -> None:
        self.u32(len(data))
        self.buf += data

    def header(self, header: dict) -> None:
        stamp = header.get("stamp", _ZERO_TIME)
        self.pack(_I32_U32, 4, stamp.get("sec", 0), stamp.get("nanosec", 0))
        self.string(header.get("frame_id", ""))


def _xyz(v: dict | None, default: float = 0.0) -> tuple[float, float, float]:
    v = v or {}
    return v.get("x", default), v.get("y", default), v.get("z", default)


def _rgba(c: dict) -> tuple[float, float, float, float]:
    return c.get("r", 0.0), c.get("g", 0.0), c.get("b", 0.0), c.get("a", 0.0)


def _marker(w: _Writer, m: dict) -> None:
    w.header(m.get("header", {}))
    w.string(m.get("ns", ""))
    w.pack(_I32X3, 4, m.get("id", 0), m.get("type", 0), m.get("action", 0))
    pose = m.get("pose", {})
    q = pose.get("orientation", {})
    w.pack(_F64X7, 8, *_xyz(pose.get("position")), q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0), q.get("w", 1.0))
    w.pack(_F64X3, 8, *_xyz(m.get("scale")))
    w.pack(_F32X4, 4, *_rgba(m.get("color", {})))
    life = m.get("lifetime", _ZERO_TIME)
    w.pack(_I32_U32, 4, life.get("sec", 0), life.get("nanosec", 0))
    w.buf += b"\x01" if m.get("frame_locked", False) else b"\x00"
    points = m.get("points", [])
    w.u32(len(points))
    if points:
        w.align(8)
        w.buf += struct.pack(f"<{3 * len(points)}d", *(x for p in points for x in _xyz(p)))
    colors = m.get("colors", [])
    w.u32(len(colors))
    for c in colors:   # 16-byte elements after a 4-byte count: aligned throughout
        w.buf += _F32X4.pack(*_rgba(c))
    w.string(m.get("texture_resource", ""))
    texture = m.get("texture", {})
    w.header(texture.get("header", {}))
    w.string(texture.get("format", ""))
    w.octets(bytes(texture.get("data", b"")))
    uv = m.get("uv_coordinates", [])
    w.u32(len(uv))
    if uv:
        w.buf += struct.pack(f"<{2 * len(uv)}f", *(x for p in uv for x in (p.get("u", 0.0), p.get("v", 0.0))))
    w.string(m.get("text", ""))
    w.string(m.get("mesh_resource", ""))
    mesh = m.get("mesh_file", {})
    w.string(mesh.get("filename", ""))
    w.octets(bytes(mesh.get("data", b"")))
    w.buf += b"\x01" if m.get("mesh_use_embedded_materials", False) else b"\x00"


def encode_marker_array(message: dict) -> bytes:
    """``{"markers": [Marker dict, ...]}`` → its CDR bytes (see the module docstring)."""
    w = _Writer()
    markers = message.get("markers", [])
    w.u32(len(markers))
    for m in markers:
        _marker(w, m)
    return bytes(w.buf)


__all__ = ["ENCAPSULATION", "encode_marker_array"]
