"""One registry type for everything chosen by name: enhancers, pose backends, network
architectures, privacy attacks and perceptual feature networks.

An entry is a name, a factory, a one-line description, and — for trained networks shipped
in the package — its :class:`ShippedWeights` (file, SHA-256, the training run that made it).
The CLI's choices and help texts are generated from the registries, so they cannot go stale.

>>> colours = Registry("colour")
>>> entry = colours.add("red", lambda: (255, 0, 0), "the colour of a stop sign")
>>> colours.create("red")
(255, 0, 0)
>>> colours.names()
['red']
>>> colours.create("blue")
Traceback (most recent call last):
...
shadowpose.errors.InputError: unknown colour 'blue' (available: red)
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import InputError, ModelError
from .io.files import sha256_of


@dataclass(frozen=True)
class ShippedWeights:
    """Weights that ship inside the package: ``file`` (a path), its ``sha256``, the training
    run folder (relative to the repository) whose summary says how it was made, and the
    weights' ``licence`` (``models list`` shows it)."""

    file: Path
    sha256: str
    run: str
    licence: str = "MIT (shadowpose's own training)"

    def verified(self) -> Path:
        """The file, after checking its checksum (a damaged install is a one-line ModelError)."""
        if not self.file.is_file():
            raise ModelError(f"{self.file}: shipped weights are missing (reinstall shadowpose)")
        digest = sha256_of(self.file)
        if digest != self.sha256:
            raise ModelError(f"{self.file}: checksum {digest[:12]}… is not the shipped {self.sha256[:12]}… "
                             "(damaged install; reinstall shadowpose)")
        return self.file

    def state(self) -> str:
        """A word on the installed file: checksum verified, damaged or missing (never raises)."""
        try:
            self.verified()
        except ModelError as exc:
            return "missing (reinstall shadowpose)" if not self.file.is_file() else f"checksum FAILS: {str(exc).split(': ', 1)[1]}"
        return "checksum verified"


@dataclass(frozen=True)
class Entry:
    name: str
    factory: Callable[..., Any]
    description: str
    weights: ShippedWeights | None = None
    takes_weights: bool = False


class Registry:
    """Named factories of one kind (see the module docstring)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def add(self, name: str, factory: Callable[..., Any], description: str, *,
            weights: ShippedWeights | None = None, takes_weights: bool = False) -> Entry:
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        entry = Entry(name, factory, description, weights, takes_weights or weights is not None)
        self._entries[name] = entry
        return entry

    def get(self, name: str) -> Entry:
        try:
            return self._entries[name]
        except KeyError:
            raise InputError(f"unknown {self.kind} {name!r} (available: {', '.join(self.names())})") from None

    def create(self, name: str, *args: Any, **kwargs: Any) -> Any:
        return self.get(name).factory(*args, **kwargs)

    def names(self) -> list[str]:
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[Entry]:
        return iter(self._entries.values())

    def help(self) -> str:
        """``name: description; …`` for a command-line option's help."""
        return "; ".join(f"{e.name}: {e.description}" for e in self)
