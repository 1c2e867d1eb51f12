"""Camera names: what a camera is called in records, MQTT topics, Home Assistant ids and file
names (kept apart from :mod:`.cameras` so that the MQTT sink needs no video library)."""

from __future__ import annotations

import re

from ..errors import InputError

#: a camera's name: an MQTT topic level, a Home Assistant id and a file stem alike
CAMERA_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def camera_name(name: str, option: str = "--camera") -> str:
    """A camera name usable as a topic level, a Home Assistant id and a file stem: 1-64
    letters, digits, ``_``, ``-``; else :class:`InputError` naming ``option``."""
    if not CAMERA_RE.match(name):
        raise InputError(f"{option} {name!r}: use 1-64 letters, digits, '_' or '-' (it becomes an MQTT topic level "
                         "and a file name)")
    return name


def safe_camera_name(stem: str) -> str:
    """A source's name made into a camera name (``front door.mp4`` → ``front_door``)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", stem)[:64] or "camera"


__all__ = ["CAMERA_RE", "camera_name", "safe_camera_name"]
