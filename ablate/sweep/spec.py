"""Sweep files (YAML, safe-loaded) and their expansion into cells.

::

    name: ood                          # the sweep's folder under the runs root
    fixed: [env=linear, scale=cpu]     # overrides of every cell
    grid:                              # key -> values: the cells are the product
      encoder: [gcn, gru, transformer, treelstm]
      method:                          # or label -> overrides: a named axis
        telograf: [backbone=flow]
        grad: [method=grad]            # a classical method: nothing to train
    zip: [[env, data.n_specs]]         # optional: these keys' lists go together, not crossed
    exclude: [{encoder: gru, env: dubins}]   # optional: drop cells matching every pair of one
    seeds: [0, 1]                      # optional, default [0]
    eval:                              # evaluations of each cell, reusing its trained model
      fixed: [split=val, n_specs=64]
      grid: {ood: [0, 1, 3, 5, 8]}

A cell's id is its readable label plus a hash of its resolved overrides (the last one of each
key, as the config takes them; sorted), so it is stable across runs, machines and reorderings
of the file; its folder is ``<runs root>/<name>/<id>``. ``name`` must be one folder name (no
path separator or ``..``, not hidden), and no two cells may share an id.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ablate.config import ConfigError
from ablate.methods.base import TRAINED, classical

LEARNED_ONLY_EVAL_KEYS = ("samples", "ode_steps", "refine_steps", "refine_keep", "refine_lr", "refine_stop_rho",
                          "refine_check_every", "precision")
TOP_KEYS = {"name", "fixed", "grid", "zip", "exclude", "seeds", "eval", "executor"}
EVAL_KEYS = {"fixed", "grid"}
EVAL_ALIASES = {"split": "splits"}  # ablate eval's short form: split=val is splits=[val]


@dataclass
class Cell:
    """One training run (or one classical method) and its evaluations."""

    id: str
    label: str
    overrides: list[str]  # fit overrides, seed included (classical: env/data/method settings)
    evals: list[list[str]]  # one list of eval overrides per evaluation
    method: str = TRAINED  # or a classical method's name

    @property
    def trained(self) -> bool:
        """A cell that trains a planner (``ablate fit``), not a classical method."""
        return self.method == TRAINED
    values: dict = field(default_factory=dict)  # the grid's choices: key -> value or label

    def to_json(self) -> dict:
        return {"id": self.id, "label": self.label, "overrides": self.overrides, "evals": self.evals,
                "method": self.method, "values": self.values}


@dataclass
class Sweep:
    name: str
    cells: list[Cell]
    executor: dict
    path: Path


def _err(path: Path, where: str, message: str) -> ConfigError:
    return ConfigError(f"{path}: {where}: {message}" if where else f"{path}: {message}")


def _overrides(path: Path, where: str, value) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and "=" in v for v in value):
        raise _err(path, where, f"expected a list of key=value strings, got {value!r}")
    return list(value)


def _axis(path: Path, key: str, values) -> list[tuple[str, list[str]]]:
    """A grid axis as (label, overrides) choices."""
    if isinstance(values, dict):
        return [(str(label), _overrides(path, f"grid.{key}.{label}", body)) for label, body in values.items()]
    if not isinstance(values, list) or not values:
        raise _err(path, f"grid.{key}", f"expected a non-empty list of values or a mapping label -> overrides, got {values!r}")
    for v in values:
        if isinstance(v, (dict, list)):
            raise _err(path, f"grid.{key}", f"values must be scalars, got {v!r}")
    return [(_text(v), [f"{key}={_text(v)}"]) for v in values]


def _text(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def _combinations(path: Path, grid: dict, groups: list[list[str]]) -> list[dict[str, tuple[str, list[str]]]]:
    """Every choice of one value per axis; zipped keys move together."""
    axes = {key: _axis(path, key, values) for key, values in grid.items()}
    zipped = set()
    blocks = []  # each block: list of {key: choice}
    for group in groups:
        if not isinstance(group, list) or len(group) < 2:
            raise _err(path, "zip", f"each entry must list two or more grid keys, got {group!r}")
        for key in group:
            if key not in axes:
                raise _err(path, "zip", f"{key!r} is not a grid key; grid keys: {sorted(axes)}")
            if key in zipped:
                raise _err(path, "zip", f"{key!r} appears in two zip groups")
            zipped.add(key)
        lengths = {key: len(axes[key]) for key in group}
        if len(set(lengths.values())) != 1:
            raise _err(path, "zip", f"zipped keys need lists of equal length, got {lengths}")
        blocks.append([dict(zip(group, choice)) for choice in zip(*(axes[k] for k in group))])
    for key, choices in axes.items():
        if key not in zipped:
            blocks.append([{key: c} for c in choices])
    out = []
    for parts in itertools.product(*blocks):
        merged = {}
        for part in parts:
            merged.update(part)
        out.append({key: merged[key] for key in grid})  # file order
    return out


def _excluded(choice: dict, rules: list[dict]) -> bool:
    return any(all(key in choice and choice[key][0] == _text(v) for key, v in rule.items()) for rule in rules)


def _eval_grid(path: Path, section) -> list[list[str]]:
    if section is None:
        return [[]]
    if not isinstance(section, dict) or set(section) - EVAL_KEYS:
        raise _err(path, "eval", f"expected a mapping with keys {sorted(EVAL_KEYS)}, got {section!r}")
    fixed = _overrides(path, "eval.fixed", section.get("fixed", []))
    grid = section.get("grid") or {}
    if not isinstance(grid, dict):
        raise _err(path, "eval.grid", f"expected a mapping key -> values, got {grid!r}")
    combos = _combinations(path, grid, []) if grid else [{}]
    return [fixed + [o for _, (_, over) in c.items() for o in over] for c in combos]


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._]+", "-", text).strip("-") or "cell"


def resolved(overrides: list[str], aliases: dict[str, str] | None = None) -> list[str]:
    """The overrides that take effect, sorted: the last one of each key (as ``compose``,
    ``ablate eval`` and ``method=`` take them), so ``[k=1, k=2]`` and ``[k=2, k=1]`` differ."""
    last = {}
    for item in overrides:
        key = item.split("=", 1)[0]
        last[(aliases or {}).get(key, key)] = item
    return sorted(last.values())


def settings_key(overrides: list[str], evals: list[list[str]]) -> str:
    """What a cell's id hashes: its resolved overrides and evaluations (the same as the sorted
    lists for lists that set each key once, so those ids never change)."""
    return json.dumps({"overrides": resolved(overrides),
                       "evals": sorted(resolved(e, EVAL_ALIASES) for e in evals)})


def cell_id(label: str, overrides: list[str], evals: list[list[str]]) -> str:
    """``<label>-<8 hex>``: the hash of the resolved overrides and evaluations."""
    return f"{slug(label)}-{hashlib.sha1(settings_key(overrides, evals).encode()).hexdigest()[:8]}"


def _check_name(path: Path, name) -> str:
    """The sweep's folder name: one plain folder under the runs root."""
    plain = isinstance(name, str) and name and not name.startswith(".") and ".." not in name
    if not plain or set(name) & {"/", "\\", "\0"}:
        raise _err(path, "name", f"expected one folder name (no '/', '\\' or '..', not starting with '.'), "
                                 f"got {name!r}")
    return name


def _check_unique(path: Path, cells: list[Cell]) -> None:
    """Two cells with one id would share a folder: refuse (a repeated value, seed or label)."""
    seen: dict[str, Cell] = {}
    for cell in cells:
        if cell.id in seen:
            raise _err(path, "grid", f"cells {seen[cell.id].label!r} and {cell.label!r} have the same settings "
                                     f"(cell id {cell.id}); remove the repeated value")
        seen[cell.id] = cell


def _method_of(path: Path, where: str, overrides: list[str]) -> str:
    names = [o.split("=", 1)[1] for o in overrides if o.startswith("method=")]
    if not names:
        return TRAINED
    name = names[-1]
    if name not in classical():
        raise _err(path, where, f"unknown method {name!r}; choose one of {classical()}")
    return name


def classical_evals(evals: list[list[str]]) -> list[list[str]]:
    """Evaluations of a classical method: sampling and refinement keys mean nothing to it, so
    they are dropped and the evaluations that become equal are run once."""
    out = []
    for e in evals:
        kept = [o for o in e if o.split("=", 1)[0] not in LEARNED_ONLY_EVAL_KEYS]
        if kept not in out:
            out.append(kept)
    return out


def shipped_dir() -> Path:
    """The folder of the sweep files shipped with the package (the ``sweeps`` package)."""
    import sweeps

    return Path(sweeps.__file__).parent


def shipped() -> list[str]:
    """The names of the shipped sweep files (``smoke``, ``main``, ...)."""
    return sorted(p.stem for p in shipped_dir().glob("*.yaml"))


def find_file(name: str | Path) -> Path:
    """The sweep file ``name`` names, from any folder: ``name`` itself (or ``name.yaml``) where
    that exists here, which wins; else the shipped file of that name (``smoke``,
    ``smoke.yaml`` or ``sweeps/smoke.yaml``: ``sweeps/smoke.yaml`` of the installed package).
    FileNotFoundError naming the shipped ones otherwise."""
    path = Path(name)
    local = [path] if path.suffix in (".yaml", ".yml") else [path, path.with_name(path.name + ".yaml")]
    for candidate in local:
        if candidate.is_file():
            return candidate
    parts = path.parts[1:] if path.parts[:1] == ("sweeps",) else path.parts
    if parts and not path.is_absolute() and ".." not in parts:
        inside = shipped_dir().joinpath(*parts)
        for candidate in (inside, inside.with_name(inside.name + ".yaml")):
            if candidate.is_file():
                return candidate
    raise FileNotFoundError(f"{name}: no such sweep file here, nor shipped with ablate "
                            f"(shipped: {', '.join(shipped())}; ablate sweep smoke runs sweeps/smoke.yaml)")


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: its problem and where (``expected ',' or ']', but got '['
    at line 12, column 57``)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return problem + (f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "")


def load(path: str | Path, extra: list[str] = ()) -> Sweep:
    """Read and check a sweep file (found by :func:`find_file`); ``extra`` overrides go after
    its ``fixed`` ones (e.g. ``scale=paper``). Errors name the file and the key."""
    if Path(path).is_dir():
        raise IsADirectoryError(f"{path}: is a folder, not a sweep file")
    path = find_file(path)
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from None
    if not isinstance(spec, dict):
        raise _err(path, "", "expected a mapping with at least 'name' and 'grid'")
    unknown = set(spec) - TOP_KEYS
    if unknown:
        raise _err(path, "", f"unknown key(s) {sorted(unknown)}; keys: {sorted(TOP_KEYS)}")
    name = _check_name(path, spec.get("name") or path.stem)
    fixed = _overrides(path, "fixed", spec.get("fixed", [])) + list(extra)
    grid = spec.get("grid") or {}
    if not isinstance(grid, dict):
        raise _err(path, "grid", f"expected a mapping key -> values, got {grid!r}")
    seeds = spec.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) for s in seeds):
        raise _err(path, "seeds", f"expected a non-empty list of integers, got {seeds!r}")
    rules = spec.get("exclude") or []
    if not isinstance(rules, list) or not all(isinstance(r, dict) and r for r in rules):
        raise _err(path, "exclude", f"expected a list of non-empty mappings key -> value, got {rules!r}")
    for rule in rules:
        for key in rule:
            if key not in grid:
                raise _err(path, "exclude", f"{key!r} is not a grid key; grid keys: {sorted(grid)}")
    evals = _eval_grid(path, spec.get("eval"))
    executor = spec.get("executor") or {}
    if not isinstance(executor, dict):
        raise _err(path, "executor", f"expected a mapping, got {executor!r}")
    cells = []
    for choice in _combinations(path, grid, spec.get("zip") or []):
        if _excluded(choice, rules):
            continue
        grid_overrides = [o for _, (_, over) in choice.items() for o in over]
        labels = [label for label, _ in choice.values()]
        for seed in seeds:
            overrides = [*fixed, *grid_overrides, f"seed={seed}"]
            where = "grid " + ", ".join(f"{k}={v[0]}" for k, v in choice.items())
            method = _method_of(path, where, overrides)
            label = "-".join([*labels, f"s{seed}"])
            mine = evals if method == TRAINED else classical_evals(evals)
            cells.append(Cell(cell_id(label, overrides, mine), label, overrides, mine, method,
                              {k: v[0] for k, v in choice.items()}))
    if not cells:
        raise _err(path, "", "the grid has no cells (everything excluded?)")
    _check_unique(path, cells)
    return Sweep(name, cells, executor, path)
