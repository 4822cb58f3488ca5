"""Registries: name -> class for the families of parts a scenario names (controllers, trajectory
kinds, constraint kinds).

A registry is the one list of valid names: the scenario parser, the command line's choices, the
documentation test and every "must be one of ..." message read it. Adding a part is its class
plus one registration::

    from dlcc_pin.controllers import CONTROLLERS, Controller

    @CONTROLLERS.register("my_controller")
    class MyController(Controller):
        @classmethod
        def from_spec(cls, spec, design): ...

Built-in parts that live in heavier modules are registered *lazily* by ``"module:Class"`` so
that listing the names imports nothing.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from .errors import ParameterError, ScenarioError

T = TypeVar("T")


class Registry(Generic[T]):
    """An ordered mapping name -> class (registration order is the order names are listed in).

    Args:
        family: what the names are, for messages (``"controller"``).
    """

    def __init__(self, family: str):
        self.family = family
        self._entries: dict[str, T | str] = {}

    def register(self, name: str, cls: T | None = None, *, lazy: str | None = None):
        """Register ``cls`` under ``name``; without ``cls`` a class decorator. ``lazy`` is a
        ``"module:Class"`` path imported on first use instead of a class."""
        if not isinstance(name, str) or not name:
            raise ParameterError(
                f"{self.family} names must be non-empty strings, found {name!r}", "name", name
            )
        if lazy is not None:
            self._entries[name] = lazy
            return None

        def decorate(c: T) -> T:
            self._entries[name] = c
            return c

        return decorate if cls is None else decorate(cls)

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests register temporary parts)."""
        self._entries.pop(name, None)

    def names(self, where: Callable[[T], bool] | None = None) -> tuple[str, ...]:
        """The registered names in registration order; ``where`` filters on the class (and
        imports lazy entries to do so)."""
        if where is None:
            return tuple(self._entries)
        return tuple(n for n in self._entries if where(self._resolve(n)))

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self._entries)

    def _resolve(self, name: str) -> T:
        entry = self._entries[name]
        if isinstance(entry, str):
            module, _, attr = entry.partition(":")
            entry = getattr(importlib.import_module(module), attr)
            self._entries[name] = entry
        return entry

    def choice_message(self, found: object, names: tuple[str, ...] | None = None) -> str:
        """``must be one of a, b, c; found 'x'`` (the parser's wording)."""
        names = self.names() if names is None else names
        return f"must be one of {', '.join(names)}; found {found!r}"

    def get(self, name: object, field: str | None = None, source: str | None = None) -> T:
        """The class registered as ``name``; a :class:`ScenarioError` naming ``field`` and
        listing the valid names otherwise."""
        if not isinstance(name, str) or name not in self._entries:
            raise ScenarioError(self.choice_message(name), field, source)
        return self._resolve(name)


__all__ = ["Registry"]
