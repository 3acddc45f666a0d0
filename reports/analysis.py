"""Declared comparisons: which paired tests form a family, the primary endpoint, the
equivalence margin; Holm within each family and every comparison's verdict.

A study declares its comparisons in ``analysis.yaml`` in its runs root (``ablate report``
reads it there, or ``--analysis FILE``; a report reads only result files and this one)::

    margin: 0.05                       # default equivalence margin (rates: +-0.05)
    hardware: 2-core AMD EPYC, CPU     # optional: where the runs were timed (the runtime panel names it)
    specs: all                         # optional: the figures' specifications, all | solved (default:
                                       # all where any evaluation scored every one, else solved)
    comparisons:                       # in order: a paired row takes the first that matches it
      - family: encoders               # the Holm family of the rows it matches
        table: encoders                # encoders | methods | ode_steps | ood | ood_interaction
        reference: gcn                 # the reference arm (an encoder, a label, steps or k)
        compared: [gru, transformer]   # the arms compared with it (any, where left out)
        where: {env: linear, split: val, ood: 0}   # optional: other columns' values
        margin: 0.05                   # optional: this comparison's margin
        primary: true                  # optional: the primary endpoint

A row's arm is its ``encoder`` or ``label`` (encoders, ood_interaction), ``label`` or
``method`` (methods), ``ode_steps`` (ode_steps) or ``ood`` (ood); its reference the matching
``reference`` / ``reference_label`` / ``reference_steps`` / ``reference_ood``. Rows no
declaration matches form one exploratory family per table, ``<table> (undeclared)``.

:func:`apply` sets, on every row: ``family``, ``primary``, ``margin``, ``p_tost`` (the TOST at
that margin, :func:`reports.stats.tost`), ``p_holm`` and ``p_tost_holm`` (Holm within the
family, :func:`reports.stats.holm`) and ``verdict`` (:func:`reports.stats.verdict` of the
adjusted p-values): ``higher``, ``lower``, ``equivalent within +-m`` or ``inconclusive``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from reports.stats import MARGIN, holm, tost, verdict

FILE = "analysis.yaml"
ARMS = {  # table -> (columns naming a row's arm, columns naming its reference)
    "encoders": (("encoder", "label"), ("reference", "reference_label")),
    "methods": (("label", "method"), ("reference_label",)),
    "ode_steps": (("ode_steps",), ("reference_steps",)),
    "ood": (("ood",), ("reference_ood",)),
    "ood_interaction": (("encoder", "label"), ("reference", "reference_label")),
}
KEYS = {"family", "table", "reference", "compared", "where", "margin", "primary", "name"}


@dataclass
class Comparison:
    family: str
    table: str
    reference: str | None = None
    compared: list[str] | None = None
    where: dict = field(default_factory=dict)
    margin: float = MARGIN
    primary: bool = False

    def matches(self, table: str, row: dict) -> bool:
        arms, refs = ARMS[table]
        if table != self.table:
            return False
        if self.reference is not None and self.reference not in {_text(row.get(c)) for c in refs}:
            return False
        if self.compared is not None and not set(self.compared) & {_text(row.get(c)) for c in arms}:
            return False
        return all(_text(row.get(k)) == v for k, v in self.where.items())


@dataclass
class Analysis:
    margin: float = MARGIN
    hardware: str | None = None  # where the runs were timed, as declared
    comparisons: list[Comparison] = field(default_factory=list)
    path: Path | None = None  # where it was read from (None: nothing declared)
    specs: str | None = None  # the figures' eval.specs, all | solved (None: reports.views.figure_specs decides)


def _text(value) -> str:
    """A cell as the declaration compares it: ``10`` and ``"10"`` alike, ``None`` as ``""``."""
    if value is None:
        return ""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _margin(path: Path, where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise ValueError(f"{path}: {where}: margin must be a number in (0, 1), got {value!r}")
    return float(value)


def load(path: Path | None) -> Analysis:
    """The declarations of ``path`` (an empty :class:`Analysis` for ``None``); a bad file is a
    one-line ValueError naming the file, the key and the value."""
    if path is None:
        return Analysis()
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the analysis file ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not YAML ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping with 'comparisons', got {type(data).__name__}")
    unknown = set(data) - {"margin", "comparisons", "hardware", "specs"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; known: comparisons, hardware, margin, specs")
    specs = data.get("specs")
    if specs is not None and specs not in ("all", "solved"):
        raise ValueError(f"{path}: specs: expected all or solved, got {specs!r}")
    hardware = data.get("hardware")
    if hardware is not None and not isinstance(hardware, str):
        raise ValueError(f"{path}: hardware: expected a sentence, got {hardware!r}")
    margin = _margin(path, "margin", data.get("margin", MARGIN))
    items = data.get("comparisons") or []
    if not isinstance(items, list):
        raise ValueError(f"{path}: comparisons must be a list, got {items!r}")
    return Analysis(margin, hardware, [_comparison(path, i, c, margin) for i, c in enumerate(items)], path, specs)


def _comparison(path: Path, i: int, item, margin: float) -> Comparison:
    where = f"comparisons[{i}]"
    if not isinstance(item, dict):
        raise ValueError(f"{path}: {where}: expected a mapping, got {item!r}")
    unknown = set(item) - KEYS
    if unknown:
        raise ValueError(f"{path}: {where}: unknown key(s) {sorted(unknown)}; known: {sorted(KEYS)}")
    for key in ("family", "table"):
        if not isinstance(item.get(key), str) or not item[key]:
            raise ValueError(f"{path}: {where}.{key}: required, a name (got {item.get(key)!r})")
    if item["table"] not in ARMS:
        raise ValueError(f"{path}: {where}.table: {item['table']!r} is not one of {sorted(ARMS)}")
    compared = item.get("compared")
    if compared is not None and (not isinstance(compared, list) or not compared
                                 or any(isinstance(c, (dict, list)) for c in compared)):
        raise ValueError(f"{path}: {where}.compared: expected a non-empty list of arms, got {compared!r}")
    filters = item.get("where") or {}
    if not isinstance(filters, dict) or any(isinstance(v, (dict, list)) for v in filters.values()):
        raise ValueError(f"{path}: {where}.where: expected a mapping column -> value, got {filters!r}")
    primary = item.get("primary", False)
    if not isinstance(primary, bool):
        raise ValueError(f"{path}: {where}.primary: expected true or false, got {primary!r}")
    return Comparison(item["family"], item["table"], None if item.get("reference") is None else _text(item["reference"]),
                      None if compared is None else [_text(c) for c in compared],
                      {str(k): _text(v) for k, v in filters.items()},
                      _margin(path, f"{where}.margin", item.get("margin", margin)), primary)


def find(root: Path, choice: Path | None = None) -> Path | None:
    """The analysis file: ``choice`` (which must exist), else ``<root>/analysis.yaml`` where present."""
    if choice is not None:
        if not Path(choice).is_file():
            raise FileNotFoundError(f"{choice}: no such analysis file (--analysis)")
        return Path(choice)
    default = Path(root) / FILE
    return default if default.is_file() else None


def apply(tables: dict[str, list[dict]], analysis: Analysis) -> None:
    """Family, margin, TOST, Holm and verdict on every row of the paired ``tables`` (name ->
    rows, names of :data:`ARMS`), in place; each row's ``_diffs`` (its specifications x seeds
    differences, from :func:`reports.paired._stats`) is used for the TOST and then dropped."""
    families: dict[str, list[dict]] = {}
    for table, rows in tables.items():
        for row in rows:
            match = next((c for c in analysis.comparisons if c.matches(table, row)), None)
            row["family"] = match.family if match else f"{table} (undeclared)"
            row["primary"] = "yes" if match and match.primary else ""
            row["margin"] = match.margin if match else analysis.margin
            diffs = row.pop("_diffs", None)
            if diffs is not None:
                row["p_tost"] = tost(diffs, row["margin"])
            families.setdefault(row["family"], []).append(row)
    for rows in families.values():
        for name in ("p", "p_tost"):
            for row, adjusted in zip(rows, holm([r.get(name) for r in rows])):
                row[f"{name}_holm"] = adjusted
        for row in rows:
            row["verdict"] = verdict(row["diff"], row["p_holm"], row["p_tost_holm"], row["margin"])
