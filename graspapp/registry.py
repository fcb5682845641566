"""A tiny name -> factory registry (generators, rankers): unknown names list the known ones,
and unknown options list the valid ones.

A factory is called as ``factory(gripper=..., **options)``; its keyword parameters after
``gripper`` are the backend's options, with their defaults (``options(name)``), so a
factory takes no ``**kwargs``: that would hide a misspelt option.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from graspapp.errors import ConfigError, UnknownNameError

T = TypeVar("T")
_EMPTY = inspect.Parameter.empty


class Registry(Generic[T]):
    def __init__(self, kind: str, builtins: tuple[str, ...] = ()):
        """``builtins``: modules that register more entries, imported on the first lookup
        (so a fresh process, e.g. a spawned worker, finds them without importing them first)."""
        self.kind, self._builtins = kind, builtins
        self._factories: dict[str, Callable[..., T]] = {}

    def _load_builtins(self) -> None:
        mods, self._builtins = self._builtins, ()
        for m in mods:
            importlib.import_module(m)

    def register(self, name: str):
        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            params = inspect.signature(factory).parameters.values()
            if any(p.kind is p.VAR_KEYWORD for p in params):
                raise TypeError(f"{self.kind} factory '{name}' takes **kwargs; list its options as keywords")
            self._factories[name] = factory
            return factory
        return deco

    def names(self) -> list[str]:
        self._load_builtins()
        return sorted(self._factories)

    def _factory(self, name: str) -> Callable[..., T]:
        self._load_builtins()
        if name not in self._factories:
            raise UnknownNameError(self.kind, name, self.names())
        return self._factories[name]

    def options(self, name: str) -> dict[str, Any]:
        """The options of backend ``name`` and their defaults (``None``: no default)."""
        params = list(inspect.signature(self._factory(name)).parameters.values())[1:]  # after gripper
        return {p.name: (None if p.default is _EMPTY else p.default) for p in params}

    def check_options(self, name: str, options: dict) -> None:
        unknown = sorted(set(options) - set(self.options(name)))
        if unknown:
            valid = ", ".join(self.options(name)) or "(none)"
            raise ConfigError(f"{self.kind} '{name}' has no option {', '.join(unknown)}; valid: {valid}")

    def make(self, name: str, **kwargs) -> T:
        factory = self._factory(name)
        self.check_options(name, {k: v for k, v in kwargs.items() if k != "gripper"})
        return factory(**kwargs)
