"""``key=value`` overrides onto a dataclass schema (OmegaConf struct mode).

Unknown keys and ill-typed values are errors that name the key and suggest the nearest
valid name; nothing is ``eval``-ed.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Sequence, TypeVar

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

T = TypeVar("T")


class ConfigError(ValueError):
    """A bad override: unknown key, wrong type, or malformed ``key=value``."""


def _keys(schema, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(schema):
        value = getattr(schema, f.name)
        name = prefix + f.name
        out += _keys(value, name + ".") if dataclasses.is_dataclass(value) else [name]
    return out


def apply_overrides(schema: T, overrides: Sequence[str]) -> T:
    """``schema`` (a dataclass instance) with ``key=value`` overrides applied."""
    valid = _keys(schema)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"expected key=value, got {item!r}; keys: {', '.join(valid)}")
        key = item.split("=", 1)[0]
        if key not in valid:
            near = difflib.get_close_matches(key, valid, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; keys: {', '.join(valid)}"
            raise ConfigError(f"unknown key {key!r}{hint}")
    base = OmegaConf.structured(schema)
    OmegaConf.set_struct(base, True)
    try:
        merged = OmegaConf.merge(base, OmegaConf.from_dotlist(list(overrides)))
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None)
        reason = str(exc).splitlines()[0]
        raise ConfigError(f"{key}: {reason}" if key else reason) from None


def to_dict(config) -> dict:
    """A plain, JSON-able dict of a (nested) dataclass config."""
    return dataclasses.asdict(config)
