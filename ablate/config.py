"""``key=value`` overrides onto a dataclass schema (OmegaConf struct mode).

Unknown keys and ill-typed values are errors that name the key and suggest the nearest
valid name; nothing is ``eval``-ed.
"""

from __future__ import annotations

import dataclasses
import difflib
from pathlib import Path
from typing import Sequence, TypeVar

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ablate import config_rules
from ablate.config_rules import first_line, shown
from ablate.naming import model_name  # noqa: F401  (re-exported: it lives where reports can import it)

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
    dotted = [tuple(item.split("=", 1)) for item in overrides]
    try:
        return OmegaConf.to_object(OmegaConf.merge(base, *(parse_value(k, v) for k, v in dotted)))
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None)
        reason = str(exc).splitlines()[0]
        raise ConfigError(f"{key}: {reason}" if key else reason) from None


def to_dict(config) -> dict:
    """A plain, JSON-able dict of a (nested) dataclass config."""
    return dataclasses.asdict(config)


# ----------------------------------------------------------------------------- run configs

CONFIG_DIR = Path(__file__).parent / "configs"
GROUPS = ("encoder", "backbone", "env")
PRESETS = ("scale", "protocol")  # preset files: scale first, protocol after the groups


def _choices(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


def _load(path: Path) -> DictConfig:
    return OmegaConf.load(path)  # YAML safe loading; no tags, no code


def _all_keys(cfg, prefix: str = "") -> list[str]:
    out = []
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        out += _all_keys(value, name + ".") if isinstance(value, DictConfig) else [name]
    return out


def compose(overrides: Sequence[str] = ()) -> DictConfig:
    """The run config: ``base.yaml``, then the ``scale`` preset, then the selected group files,
    then dotted overrides. Unknown keys are errors that suggest the nearest name."""
    pairs = []
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"expected key=value, got {item!r}")
        pairs.append(item.split("=", 1))
    cfg = _load(CONFIG_DIR / "base.yaml")
    chosen = {k: v for k, v in pairs if k in GROUPS or k in PRESETS}
    scale = chosen.get("scale", cfg.scale)
    if scale not in _choices("scale"):
        raise ConfigError(f"unknown scale {scale!r}; choose one of {_choices('scale')}")
    cfg = OmegaConf.merge(cfg, _load(CONFIG_DIR / "scale" / f"{scale}.yaml"), {"scale": scale})
    for group in GROUPS:
        name = chosen.get(group, cfg[group])
        if name not in _choices(group):
            raise ConfigError(f"unknown {group} {name!r}; choose one of {_choices(group)}")
        cfg[group] = _load(CONFIG_DIR / group / f"{name}.yaml")
    OmegaConf.set_struct(cfg, True)
    cfg = apply_protocol(cfg, chosen.get("protocol", cfg.protocol))
    dotted = [(k, v) for k, v in pairs if k not in chosen]
    valid = _all_keys(cfg)
    for key, _ in dotted:
        if key not in valid or key.endswith(".name"):
            near = difflib.get_close_matches(key, [k for k in valid if not k.endswith(".name")], n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ConfigError(f"unknown key {key!r}{hint}")
    merged = merge_typed(cfg, dotted)
    from backbones.networks import NETWORKS

    if merged.model.net not in NETWORKS:
        raise ConfigError(f"model.net={merged.model.net}: unknown network; choose one of {sorted(NETWORKS)}")
    config_rules.check(merged)
    return merged


def apply_protocol(cfg: DictConfig, name: str) -> DictConfig:
    """``cfg`` (struct) with ``configs/protocol/<name>.yaml`` merged: its ``all`` section, then
    ``encoder.<encoder.name>`` and ``env.<env.name>``. A key the config does not have is an
    error naming the protocol file."""
    if name not in _choices("protocol"):
        raise ConfigError(f"unknown protocol {name!r}; choose one of {_choices('protocol')}")
    path = CONFIG_DIR / "protocol" / f"{name}.yaml"
    parts = protocol_parts(name, cfg.encoder.name, cfg.env.name)
    try:
        cfg = OmegaConf.merge(cfg, *parts, {"protocol": name})
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{path}: {first_line(exc)}") from None
    OmegaConf.set_struct(cfg, True)
    return cfg


def protocol_parts(name: str, encoder: str, env: str) -> list:
    """What ``configs/protocol/<name>.yaml`` sets for ``encoder`` and ``env``, as the configs
    merged in order: its ``all`` section, ``{encoder: <its encoder.<encoder> section>}``, and
    its ``env.<env>`` section."""
    preset = _load(CONFIG_DIR / "protocol" / f"{name}.yaml")
    parts = [preset.get("all") or {}, (preset.get("encoder") or {}).get(encoder) or {},
             (preset.get("env") or {}).get(env) or {}]
    parts[1] = {"encoder": parts[1]} if parts[1] else {}
    parts[2] = OmegaConf.to_container(parts[2]) if parts[2] else {}
    return parts


def protocol_keys(cfg: DictConfig) -> list[str]:
    """The dotted keys the config's protocol set (sorted, each once)."""
    parts = protocol_parts(cfg.protocol, cfg.encoder.name, cfg.env.name)
    return sorted({key for part in parts for key in _all_keys(OmegaConf.create(part))})


def parse_value(key: str, text: str) -> DictConfig:
    """One ``key=text`` override as a config; the value is plain YAML: interpolations
    (``${...}``) and text YAML cannot read are refused, naming the key."""
    if "${" in text:
        raise ConfigError(f"{key}={shown(text)}: interpolations (${{...}}) are not taken from the command line")
    try:
        return OmegaConf.from_dotlist([f"{key}={text}"])
    except (OmegaConfBaseException, yaml.YAMLError) as exc:
        reason = first_line(exc)
        raise ConfigError(f"{key}={shown(text)}: not a readable value ({reason})") from None


def merge_typed(cfg: DictConfig, dotted: Sequence[tuple[str, str]]) -> DictConfig:
    """``cfg`` with the ``(key, text)`` overrides merged, each value type-checked against the
    value it replaces (YAML configs carry no types). Where a key is given twice the last one
    is used, and that is the one an error quotes. Values are plain YAML: interpolations
    (``${...}``) are refused, as is text YAML cannot read."""
    merged = cfg
    for key, text in dotted:
        try:
            merged = OmegaConf.merge(merged, parse_value(key, text))
        except (OmegaConfBaseException, TypeError, ValueError) as exc:  # e.g. a mapping where a list is
            if isinstance(exc, ConfigError):
                raise
            reason = first_line(exc)
            raise ConfigError(f"{key}={shown(text)}: {reason}") from None
    for key, text in dict(dotted).items():  # the last value of each key: the one in use
        old, new = OmegaConf.select(cfg, key), OmegaConf.select(merged, key)
        numeric = isinstance(old, float) and isinstance(new, int) and not isinstance(new, bool)
        if old is not None and type(old) is not type(new) and not numeric:  # None: any type
            raise ConfigError(f"{key}={shown(text)}: expected {type(old).__name__}, like the default {old!r}")
    return merged


def group_kwargs(section: DictConfig) -> dict:
    """A group's settings as constructor arguments (everything but ``name``)."""
    out = OmegaConf.to_container(section, resolve=True)
    out.pop("name")
    return out


def compose_eval(cfg: DictConfig, overrides: list[str]) -> DictConfig:
    """A run's config with ``eval`` overrides (``split=val`` is short for ``splits=[val]``)."""
    dotted = []
    for item in overrides:
        key, equals, value = item.partition("=")
        if not equals:
            raise ConfigError(f"expected key=value, got {item!r}")
        if key == "split":
            key, value = "splits", f"[{value}]"
        if key not in cfg.eval:
            near = difflib.get_close_matches(key, [*cfg.eval, "split"], n=1)
            raise ConfigError(f"unknown eval key {key!r}" + (f"; did you mean {near[0]!r}?" if near else
                              f"; keys: {', '.join(cfg.eval)}"))
        dotted.append((f"eval.{key}", value))
    merged = merge_typed(cfg, dotted)  # typed like fit's overrides, ranges checked
    config_rules.check(merged, prefix="eval.")
    return merged
