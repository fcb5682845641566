"""A tiny name -> factory registry (generators, rankers): unknown names list the known ones."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Generic, TypeVar

from graspapp.errors import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, kind: str, builtins: str | None = None):
        """``builtins``: a module that registers more entries, imported on the first lookup
        (so a fresh process, e.g. a spawned worker, finds them without importing it first)."""
        self.kind, self._builtins = kind, builtins
        self._factories: dict[str, Callable[..., T]] = {}

    def _load_builtins(self) -> None:
        if self._builtins:
            importlib.import_module(self._builtins)
            self._builtins = None

    def register(self, name: str):
        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            self._factories[name] = factory
            return factory
        return deco

    def names(self) -> list[str]:
        self._load_builtins()
        return sorted(self._factories)

    def make(self, name: str, **kwargs) -> T:
        self._load_builtins()
        if name not in self._factories:
            raise UnknownNameError(self.kind, name, self.names())
        return self._factories[name](**kwargs)
