"""Errors that reach the user as one clear line (the CLI prints them without a traceback)."""

from __future__ import annotations


class ShadowposeError(Exception):
    """Base class of errors caused by the user's input or environment, not by a bug."""


class InputError(ShadowposeError):
    """A file or folder given by the user is missing, unreadable or of the wrong kind."""


class ModelError(ShadowposeError):
    """A model file is missing, cannot be fetched, or fails its checksum."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that a command stops cleanly (checkpoint, summary);
    the CLI exits 143 after it and 130 after Ctrl-C."""
