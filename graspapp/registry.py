"""A tiny name -> factory registry (generators, rankers): unknown names list the known ones."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from graspapp.errors import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, kind: str):
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}

    def register(self, name: str):
        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            self._factories[name] = factory
            return factory
        return deco

    def names(self) -> list[str]:
        return sorted(self._factories)

    def make(self, name: str, **kwargs) -> T:
        if name not in self._factories:
            raise UnknownNameError(self.kind, name, self.names())
        return self._factories[name](**kwargs)
