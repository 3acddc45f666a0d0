"""``ablate config [key=value ...]``: the run config those overrides compose (every key, its
value, type, allowed values and the comment of its defaults file); ``ablate config --groups``:
every group's choices; ``ablate config GROUP ...`` (``encoder``, ``backbone``, ``env``,
``scale``, ``model.net``): each choice of those groups with its settings."""

from __future__ import annotations

import argparse
import difflib
import re
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from ablate.config import CONFIG_DIR, GROUPS, ConfigError

CHOOSABLE = (*GROUPS, "scale", "protocol", "model.net")  # what ablate config GROUP lists
WIDTH = 100  # the default table's width
KEY_LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][\w.-]*):(?P<rest>.*)$")


def register(subs) -> None:
    p = subs.add_parser("config", help="show the run config that key=value overrides compose, every key "
                        "with its value, type, allowed values and comment (ablate config encoder=gru env=dubins); "
                        "--groups lists every group's choices; ablate config encoder shows each encoder's settings")
    p.add_argument("items", nargs="*", metavar="KEY=VALUE | GROUP",
                   help="overrides as for ablate fit; or group names (" + ", ".join(CHOOSABLE) + ") to list "
                   "their choices with their settings")
    p.add_argument("--groups", action="store_true", help="list the choices of every group and their defaults")
    p.add_argument("--wide", action="store_true", help="one line per key with separate type and allowed columns "
                   "(wider than a terminal); by default the table fits %d columns" % WIDTH)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    overrides = [i for i in args.items if "=" in i]
    groups = [i for i in args.items if "=" not in i]
    if (args.groups or groups) and overrides:
        raise ConfigError("give key=value overrides (the composed config) or group names / --groups "
                          "(their choices), not both")
    if args.groups:
        print(groups_table())
    elif groups:
        print("\n\n".join(describe_group(g) for g in groups))
    else:
        print(config_table(overrides, wide=args.wide))
    return 0


# ----------------------------------------------------------------------------- the composed config


def config_table(overrides: list[str], wide: bool = False) -> str:
    """Every key of the config ``overrides`` compose: key, value (as an override writes it),
    type, what its rule allows, and the comment beside it in base.yaml or its group file;
    ``wide``: one line each, else within :data:`WIDTH` columns (:func:`narrow_table`)."""
    from ablate.config import compose

    cfg = compose(overrides)
    notes = comments(CONFIG_DIR / "base.yaml")
    for group in GROUPS:  # the group line's comment describes the choice: its name key
        notes.setdefault(f"{group}.name", notes.pop(group, ""))
        for key, note in comments(CONFIG_DIR / group / f"{cfg[group].name}.yaml").items():
            notes[f"{group}.{key}"] = note
    rows = [(key, show(value), type_name(value), allowed(key), notes.get(key, ""))
            for key, value in leaves(cfg)]
    title = "ablate fit " + " ".join(overrides) if overrides else "the defaults (ablate fit)"
    from ablate.config import protocol_keys

    set_by = protocol_keys(cfg)
    rows = [(f"{key} *" if key in set_by else key, *rest) for key, *rest in rows]
    head = (f"{title}: the composed config; set any key as key=value, choose a group's file with "
            f"GROUP=NAME (ablate config --groups)")
    if set_by:
        head += (f". protocol={cfg.protocol} sets {len(set_by)} keys (marked *): {', '.join(set_by)}; "
                 "a key=value override still wins")
    if wide:
        return head + "\n" + table(rows, ("key", "value", "type", "allowed", "comment"))
    import textwrap

    return "\n".join([*textwrap.wrap(head, WIDTH), narrow_table(rows)])


def narrow_table(rows: list[tuple[str, str, str, str, str]], width: int = WIDTH, value_width: int = 16) -> str:
    """key, value and the comment with what is allowed, the comment wrapped to fit ``width``
    columns (a value longer than ``value_width`` starts its comment on the next line)."""
    import textwrap

    key_width = max(len(r[0]) for r in [("key",), *rows])
    values = min(value_width, max(len(r[1]) for r in [("", "value"), *rows]))
    room = width - key_width - values - 4
    lines = ["key".ljust(key_width) + "  " + "value".ljust(values) + "  comment (allowed values)",
             "-" * key_width + "  " + "-" * values + "  " + "-" * room]
    for key, value, _, allow, note in rows:
        allow = "" if note.startswith("group:") else allow  # a group's comment lists its choices
        text = "; ".join(t for t in (note, allow and f"allowed: {allow}") if t)
        wrapped = textwrap.wrap(text, room) or [""]
        indent = " " * (key_width + values + 4)
        if len(value) > values:
            lines.append(f"{key.ljust(key_width)}  {value}".rstrip())
            lines += [indent + w for w in wrapped if w]
        else:
            lines.append(f"{key.ljust(key_width)}  {value.ljust(values)}  {wrapped[0]}".rstrip())
            lines += [indent + w for w in wrapped[1:]]
    return "\n".join(lines)


def leaves(cfg: DictConfig, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for key in cfg:
        value = cfg[key]
        name = f"{prefix}{key}"
        out += leaves(value, name + ".") if isinstance(value, DictConfig) else [(name, value)]
    return out


def show(value) -> str:
    """``value`` as a ``key=value`` override writes it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, ListConfig)):
        return "[" + ",".join(show(v) for v in value) + "]"
    if isinstance(value, str):
        return value if value else "''"
    return str(value)


def type_name(value) -> str:
    if value is None:
        return "any"  # a null default takes a value of any type
    if isinstance(value, (list, ListConfig)):
        return "list"
    return type(value).__name__


def allowed(key: str) -> str:
    from ablate.config_rules import RULES

    group = key.split(".", 1)[0]
    if key == f"{group}.name" and group in GROUPS:
        return "one of " + ", ".join(choices(group))
    if key in ("scale", "protocol", "model.net"):
        return "one of " + ", ".join(choices(key))
    return RULES[key][1] if key in RULES else ""


def comments(path: Path) -> dict[str, str]:
    """The comment beside each key of a YAML file, by dotted key (block mappings; a flow
    mapping's line gives its comment to nothing)."""
    out, stack = {}, []  # stack: (indent, key) of the enclosing sections
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return out
    for line in lines:
        m = KEY_LINE.match(line)
        if not m:
            continue
        indent = len(m["indent"])
        while stack and stack[-1][0] >= indent:
            stack.pop()
        name = ".".join([*(k for _, k in stack), m["key"]])
        value, _, note = m["rest"].partition("#")
        if not value.strip():
            stack.append((indent, m["key"]))
        if note.strip() and value[-1:] in ("", " ", "\t"):
            out[name] = note.strip()
    return out


def header(path: Path) -> list[str]:
    """A YAML file's leading comment lines, ``#`` stripped."""
    out = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        out.append(line.lstrip("#").strip())
    return out


# ----------------------------------------------------------------------------- groups and choices


def choices(group: str) -> list[str]:
    if group == "model.net":
        from backbones.networks import NETWORKS

        return sorted(NETWORKS)
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


def _check_group(group: str) -> None:
    if group not in CHOOSABLE:
        near = difflib.get_close_matches(group, CHOOSABLE, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ConfigError(f"{group!r} is neither key=value nor a group{hint}; groups: {', '.join(CHOOSABLE)}")


def _default(group: str) -> str:
    base = OmegaConf.load(CONFIG_DIR / "base.yaml")
    return str(OmegaConf.select(base, group))


def groups_table() -> str:
    rows = [(g, _default(g), ", ".join(choices(g))) for g in CHOOSABLE]
    return (table(rows, ("group", "default", "choices")) +
            "\nchoose one with GROUP=NAME (ablate fit encoder=gru model.net=mlp); "
            "ablate config GROUP shows each choice's settings")


def describe_group(group: str) -> str:
    """Each choice of ``group`` with its settings and its file's leading comment."""
    _check_group(group)
    base = comments(CONFIG_DIR / "base.yaml")
    note = base.get(group, "").removeprefix("group: ")
    lines = [f"{group}: {len(choices(group))} choices, default {_default(group)}; choose one with "
             f"{group}=NAME" + (f" ({note})" if note else "")]
    names = choices(group)
    width = max(map(len, names))
    for name in names:
        if group == "model.net":
            lines.append(f"  {name}")
            continue
        path = CONFIG_DIR / group / f"{name}.yaml"
        settings = [(k, v) for k, v in leaves(OmegaConf.load(path)) if k != "name"]
        text = " ".join(f"{k}={show(v)}" for k, v in settings) or "(no settings of its own)"
        lines.append(f"  {name.ljust(width)}  {text}")
        lines += [f"  {' ' * width}  {h}" for h in header(path) if h]
    return "\n".join(lines)


def table(rows: list[tuple[str, ...]], head: tuple[str, ...]) -> str:
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    line = lambda r: "  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(tuple("-" * w for w in widths)), *map(line, rows)])
