"""Name -> class registries (encoders, backbones, envs, methods, networks), one way for all.

A :class:`Registry` is a ``dict`` from names to classes (or builders). ``register`` adds one,
keyed by its ``name`` attribute or an explicit ``name=``, and refuses a name that another entry
already has; an unknown name, looked up (``registry[name]``) or built (``registry.make(name)``),
raises :class:`UnknownNameError`, which lists the choices and suggests the nearest one:
``unknown encoder 'gcm'; choose one of gat, gcn, gin, ... (did you mean 'gcn'?)``.
``get`` and ``in`` stay plain dict look-ups (``get`` of an unknown name is None).

This module imports nothing of the project: it sits in the lowest layers, under every part
that keeps a registry.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError, ValueError):
    """A name no entry of a registry has. A ``ValueError`` (a bad setting) and a ``KeyError``
    (a failed look-up); ``choices`` are the registered names, ``suggestion`` the nearest one
    (None when none is near)."""

    def __init__(self, kind: str, name: object, choices: list[str]) -> None:
        self.kind, self.name, self.choices = kind, name, choices
        near = difflib.get_close_matches(str(name), choices, n=1)
        self.suggestion = near[0] if near else None
        hint = f" (did you mean {self.suggestion!r}?)" if self.suggestion else ""
        super().__init__(f"unknown {kind} {name!r}; choose one of {', '.join(choices) or '(none)'}{hint}")

    def __str__(self) -> str:  # the message itself, not KeyError's repr of it
        return str(self.args[0])


class DuplicateNameError(ValueError):
    """A name that another entry of the registry already has."""


class Registry(dict[str, T], Generic[T]):
    """Names -> classes (or builders) of one ``kind`` ("encoder", "env", ...).

    ``base``: every entry must be a subclass of it; ``check(name, obj)``: a further rule of the
    registry (it raises where ``obj`` breaks it), run at registration."""

    def __init__(self, kind: str, base: type | None = None,
                 check: Callable[[str, Any], None] | None = None) -> None:
        super().__init__()
        self.kind, self.base, self.check = kind, base, check

    def register(self, obj: T | None = None, /, *, name: str | None = None):
        """Add ``obj`` under ``name`` (default: ``obj.name``) and return it, so it serves as a
        class decorator, bare (``@ENCODERS.register``) or with a name
        (``@NETWORKS.register(name="unet")``). Registering the same object again is a no-op; a
        name that another entry has is refused (:class:`DuplicateNameError`)."""
        if obj is None:
            return lambda o: self.register(o, name=name)
        key = getattr(obj, "name", None) if name is None else name
        if not isinstance(key, str) or not key:
            raise TypeError(f"a registered {self.kind} needs a name (a `name` attribute or name=), got {key!r}")
        if key in self and self[key] is not obj:
            raise DuplicateNameError(f"{self.kind} name {key!r} is already taken by {_describe(self[key])}")
        if self.base is not None and not (isinstance(obj, type) and issubclass(obj, self.base)):
            raise TypeError(f"{self.kind} {key!r}: {_describe(obj)} is not a subclass of {_describe(self.base)}")
        if self.check is not None:
            self.check(key, obj)
        self[key] = obj
        return obj

    def __missing__(self, name: str) -> T:
        raise UnknownNameError(self.kind, name, sorted(self))

    def make(self, name: str, /, *args: Any, **kwargs: Any) -> Any:
        """The entry registered as ``name``, called with ``args`` and ``kwargs``."""
        return self[name](*args, **kwargs)


def _describe(obj: Any) -> str:
    return f"{obj.__module__}.{obj.__qualname__}" if hasattr(obj, "__qualname__") else repr(obj)
