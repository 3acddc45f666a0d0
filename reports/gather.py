"""Every result under a runs root, as one tidy table.

A run is a folder holding ``results*.json`` (``ablate fit`` writes ``results.json``, each
``ablate eval`` a ``results-<tag>.json``, with ``eval.csv`` / ``eval-<tag>.csv`` beside it),
its ``config.yaml`` and, for sweep cells, ``cell.json``. The table has one row per
(results file, split, metric), columns :data:`COLUMNS`; metrics: ``satisfaction``,
``satisfaction_predicted_states``, ``satisfaction_paper`` (the reference's score:
``ablate.paper_score``; absent from results written before it), ``seconds_median``, ``seconds_mean``,
``solver_iterations_median`` (Grad's and refinement's gradient steps, where taken), ``template_<name>``
(per-template satisfaction), ``satisfaction_paper`` (the reference code's scoring: best of K by
its smooth robustness of the predicted states, where the results file has it) and
``nodes_mean`` (mean formula size of the split's specs, from the eval csv). Rate rows
(``satisfaction``, ``satisfaction_predicted_states``, ``satisfaction_paper``, ``template_*``)
also carry ``successes`` of ``trials`` and their 95% Wilson score interval ``ci_low`` ..
``ci_high`` (:func:`reports.stats.wilson`): trials are the split's ``n_specs`` (a template's:
its specifications in the eval csv), successes the rate times the trials where that is a whole
number; those columns are empty on other rows and where the counts are not known. ``specs``: which
specifications were evaluated (``eval.specs``: ``solved``, those with a demonstration, or
``all``); the figures use one of the two (:func:`reports.views.figure_specs`). ``deviations``:
a learned run's declared deviations from the paper's planner (``64 knots, states only,
feasible plan``; empty for none: :func:`deviations`), which its display name carries.
``operands``: ``shuffled`` for an evaluation with ``eval.shuffle_operands=true`` (the paper's
validation: each ``&`` / ``|`` node's operands in a random order), else ``canonical``.

Methods: classical runs are named by ``method.name`` (grad, grad_lite, cem); trained runs by
their backbone (flow, ddpm, ctg, ltldog), with ``encoder`` set, and ``-<net>`` appended when
the backbone's network is not the paper's U-Net (``flow-mlp`` for ``model.net=mlp``, which
the paper's columns hold only as a variant: :func:`reports.paper.paper_variant`). Labels: ``cell.json``'s
``label`` (less a trailing ``-s<seed>``, its env's value, and the grid values that tell no
cells of its sweep apart: :func:`shorten_cell_labels`), else ``<encoder>+<method>`` or the classical
method's name; trained runs add `` (N steps)``, `` + refine (K)`` when refined K steps, and `` + feasible plan``
when ``eval.rank=feasible`` chose the plan; every run adds `` + shuffled operands`` when evaluated on
shuffled operands, so the two protocols are never pooled.
Runs whose training or method settings differ (beyond seed and paths) but would share a label
in an env and scale get `` [<sweep or folder>]`` appended, so only repeats of the same setup (seeds,
repeated evaluations) share a label; runs of other scales may share it (they are never drawn
together: :func:`reports.views.at_scale`).
"""

from __future__ import annotations

import csv
import json
import os
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ablate.naming import model_name
from ablate.results_check import check_results
from reports.io import write_csv, write_parquet
from reports.stats import successes, wilson

COLUMNS = ["sweep", "cell", "label", "run_dir", "results_file", "method", "encoder", "backbone", "env",
           "seed", "scale", "split", "n_specs", "samples", "ode_steps", "ood", "refine_steps", "metric", "value",
           "successes", "trials", "ci_low", "ci_high", "checkpoint", "specs", "encoder_parameters",
           "planner_parameters", "deviations", "operands"]
INTS = ("seed", "n_specs", "samples", "ode_steps", "ood", "refine_steps", "successes", "trials", "encoder_parameters",
        "planner_parameters")
FLOATS = ("value", "ci_low", "ci_high")
RATES = ("satisfaction", "satisfaction_predicted_states", "satisfaction_paper")  # and template_<name>: satisfaction-type metrics
BASE_METRICS = ("satisfaction", "satisfaction_predicted_states", "satisfaction_paper", "seconds_median",
                "seconds_mean", "solver_iterations_median")  # the last: Grad's and refinement's gradient steps
SKIP_DIRS = {"wandb", "checkpoints", "logs"}
SHUFFLED = " + shuffled operands"  # a label's suffix for eval.shuffle_operands=true
RESULTS = re.compile(r"results(-.+)?\.json")
# config keys that do not change what a run is (left out of its setup signature)
_NOT_SETUP = {"seed": None, "run": None, "logger": None, "eval": None,
              "data": ("path", "seed", "workers"),
              "trainer": ("accelerator", "devices", "num_workers", "log_every_n_steps")}


@dataclass
class Gathered:
    rows: list[dict]  # the tidy table, COLUMNS each
    files: list[Path]  # results files read
    problems: list[str] = field(default_factory=list)  # files that could not be read, one line each


def find_results(root: Path) -> list[Path]:
    """``results*.json`` under ``root`` (sorted; wandb, checkpoint, log and hidden folders skipped)."""
    found = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
        found += [Path(folder) / f for f in sorted(files) if RESULTS.fullmatch(f)]
    return found


def eval_csv(results: Path) -> Path:
    """The per-spec table beside a results file: ``results-x.json`` -> ``eval-x.csv``."""
    return results.with_name("eval" + results.name[len("results"):-len(".json")] + ".csv")


def _read_yaml(path: Path) -> dict:
    if not path.exists():
        return {}
    with open(path) as f:
        data = yaml.safe_load(f)
    return data if isinstance(data, dict) else {}


def _signature(config: dict, method: dict | None, env: str) -> str:
    """What makes a run's setup (training or method settings), as a comparable string."""
    if method is not None:
        return json.dumps({"method": method, "env": env}, sort_keys=True, default=str)
    kept = {}
    for key, value in config.items():
        if key in _NOT_SETUP and (_NOT_SETUP[key] is None or not isinstance(value, dict)):
            continue
        if key in _NOT_SETUP:
            value = {k: v for k, v in value.items() if k not in _NOT_SETUP[key]}
        kept[key] = value
    return json.dumps(kept, sort_keys=True, default=str)


def _eval_summary(path: Path) -> tuple[dict[str, float], dict[str, dict[str, int]]]:
    """From the eval csv: split -> mean of its ``nodes`` column, and split -> template -> number
    of its specifications (both {} without a csv)."""
    if not path.exists():
        return {}, {}
    nodes: dict[str, list[float]] = {}
    templates: dict[str, dict[str, int]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            nodes.setdefault(row["split"], []).append(float(row["nodes"]))
            counts = templates.setdefault(row["split"], {})
            template = row.get("template") or ""
            counts[template] = counts.get(template, 0) + 1
    return {split: statistics.fmean(v) for split, v in nodes.items()}, templates


def read_record(results: Path) -> dict:
    """One results file with its run's description, metrics and base label (not yet told apart)."""
    folder = results.parent
    data = json.loads(results.read_text())
    problem = results_problem(data)
    if problem:
        raise ValueError(problem)
    check_results(results, require_rows=False)  # rates in [0, 1], and what its eval csv gives, where it has one
    settings, metrics = data.get("eval") or {}, data["metrics"]
    config = _read_yaml(folder / "config.yaml")
    cell = json.loads((folder / "cell.json").read_text()) if (folder / "cell.json").exists() else {}
    method = settings.get("method") or config.get("method")
    env = (config.get("env") or {}).get("name", "")
    classical = isinstance(method, dict)
    backbone = (config.get("backbone") or {}).get("name", "")
    net = (config.get("model") or {}).get("net", "unet")  # runs made before model.net: the U-Net
    nodes, templates = _eval_summary(eval_csv(results))
    record = {
        "sweep": cell.get("sweep", ""), "cell": cell.get("cell", cell.get("id", "")),
        "run_dir": str(folder.resolve()), "results_file": results.name,
        "method": method.get("name", "") if classical else model_name(backbone, net),
        "encoder": "" if classical else (config.get("encoder") or {}).get("name", ""),
        "backbone": "" if classical else backbone,
        "env": env, "seed": config.get("seed"), "scale": config.get("scale", ""),
        "samples": None if classical else settings.get("samples"),
        "ode_steps": None if classical else settings.get("ode_steps"),
        "ood": settings.get("ood", 0),
        "refine_steps": None if classical else settings.get("refine_steps", 0),
        "checkpoint": "" if classical else settings.get("checkpoint", "last"),
        "specs": settings.get("specs", "solved"),  # eval.specs: results written before it are "solved"
        "deviations": "" if classical else deviations(config.get("model") or {}, settings),
        "rank": settings.get("rank", "robustness"),
        "operands": "shuffled" if settings.get("shuffle_operands") else "canonical",  # eval.shuffle_operands
        "signature": _signature(config, method if classical else None, env),
        "cell_label": cell.get("label", ""), "cell_values": cell.get("values") or {},
        "metrics": metrics, "nodes": nodes, "templates": templates,
        **_parameters(data.get("model")),
    }
    record["label"] = base_label(record)
    return record


def deviations(model: dict, settings: dict) -> str:
    """The declared deviations from the paper's planner a learned run's results carry, for its
    name in figures: ``"64 knots, states only, feasible plan"``; ``""`` for none."""
    out = [f"{model['knots']} knots"] if model.get("knots") else []
    out += ["states only"] if model.get("states_only") else []
    out += ["feasible plan"] if settings.get("rank") == "feasible" else []
    return ", ".join(out)


def _parameters(model) -> dict:
    """``encoder_parameters`` and ``planner_parameters`` of a results file's ``model`` block
    (written by evaluations that count them), None where absent or not a whole number."""
    model = model if isinstance(model, dict) else {}
    return {k: model[k] if isinstance(model.get(k), int) and not isinstance(model.get(k), bool) else None
            for k in ("encoder_parameters", "planner_parameters")}


def results_problem(data) -> str | None:
    """What makes a parsed results file unusable (None where it is fine): its ``eval`` block
    must be a mapping (or empty), ``metrics`` a mapping of split -> mapping of numbers."""
    if not isinstance(data, dict):
        return "not a JSON object"
    if not isinstance(data.get("eval") or {}, dict):
        return "'eval' is not a mapping"
    metrics = data.get("metrics")
    if not isinstance(metrics, dict):
        return "no 'metrics' mapping"
    for split, m in metrics.items():
        if not isinstance(m, dict):
            return f"metrics.{split} is not a mapping"
        for key in (*BASE_METRICS, "n_specs"):
            value = m.get(key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                return f"metrics.{split}.{key} is {value!r}, not a number"
        if not isinstance(m.get("per_template", {}), dict):
            return f"metrics.{split}.per_template is not a mapping"
    return None


def base_label(record: dict) -> str:
    """The label before telling apart different setups (see the module docstring)."""
    label = record["cell_label"]
    seed = record["seed"]
    if label and seed is not None:  # "<axes>-s<seed>", or "s<seed>" in a sweep without grid axes
        label = "" if label == f"s{seed}" else label.removesuffix(f"-s{seed}")
    if not label:
        if not record["encoder"]:
            label = record["method"] or Path(record["run_dir"]).name
        else:
            label = f"{record['encoder']}+{record['method']}"
    if record["encoder"] or record["backbone"]:
        if record["ode_steps"] is not None:
            label += f" ({record['ode_steps']} steps)"
        if record["refine_steps"]:
            label += f" + refine ({record['refine_steps']})"
        if record.get("rank") == "feasible":
            label += " + feasible plan"  # another plan of the same samples: never pooled with the most robust
        if record.get("checkpoint") not in (None, "", "last"):
            label += f" @{record['checkpoint']}"  # a snapshot's evaluation: never pooled with the final
    if record.get("operands") == "shuffled":
        label += SHUFFLED  # the paper's validation protocol: never pooled with canonical order
    return label


def _label_order(label: str, values: dict) -> list | None:
    """The grid keys of ``values`` in the order their values make up ``label`` (``<v1>-<v2>-...``,
    the seed already stripped; ``cell.json`` stores them sorted by key), or None where the label
    is not made of them."""
    order, rest, left = [], label, dict(values)
    while left:
        fits = [k for k, v in left.items() if rest == str(v) or rest.startswith(f"{v}-")]
        if not fits:
            return None
        key = max(fits, key=lambda k: len(str(left[k])))  # the longest value that fits
        order.append(key)
        rest = rest[len(str(left.pop(key))) + 1:]
    return order if not rest else None


def shorten_cell_labels(records: list[dict]) -> None:
    """A sweep cell's label made of the grid values that tell apart the cells of some env of its
    sweep (every view is per env), else of its last value (``linear-10000-grad-s0`` -> ``grad``
    where every env's cells differ by method only). Labels not made of their cell's values are
    left as they are."""
    groups: dict[tuple, list[tuple[dict, list]]] = {}
    for r in records:
        values, seed = r["cell_values"], f"-s{r['seed']}"
        if r["sweep"] and isinstance(values, dict) and values and r["cell_label"].endswith(seed):
            order = _label_order(r["cell_label"].removesuffix(seed), values)
            if order:
                groups.setdefault((r["sweep"], r["env"]), []).append((r, order))
    varying: dict[str, set] = {}  # sweep -> the keys whose values differ among some env's cells
    for (sweep, _), group in groups.items():
        keys = {k for r, _ in group for k in r["cell_values"]}
        varying.setdefault(sweep, set()).update(
            k for k in keys if len({str(r["cell_values"].get(k)) for r, _ in group}) > 1)
    for (sweep, _), group in groups.items():
        for r, order in group:
            named = [k for k in order if k != "env"]
            keep = [k for k in named if k in varying[sweep]] or named[-1:]
            r["cell_label"] = "-".join([*(str(r["cell_values"][k]) for k in keep), f"s{r['seed']}"])
            r["label"] = base_label(r)


def disambiguate(records: list[dict]) -> None:
    """Append `` [<sweep or folder>]`` to labels that different setups share within an env and scale
    (operand order aside: a run's shuffled and canonical series are told apart alike)."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["env"], r["scale"] or "", r["label"].replace(SHUFFLED, "")), []).append(r)
    for group in groups.values():
        if len({r["signature"] for r in group}) < 2:
            continue
        sweeps: dict[str, set] = {}
        for r in group:
            sweeps.setdefault(r["signature"], set()).add(r["sweep"])
        by_sweep = all(len(s) == 1 and "" not in s for s in sweeps.values()) and \
            len({next(iter(s)) for s in sweeps.values()}) == len(sweeps)
        for r in group:
            r["label"] += f" [{r['sweep'] if by_sweep else Path(r['run_dir']).name}]"


def trials(record: dict, split: str, metric: str, n_specs) -> int | None:
    """How many specifications a rate metric of a split is over (None: not a rate, or not known)."""
    if metric in RATES:
        return n_specs if isinstance(n_specs, int) and not isinstance(n_specs, bool) else None
    if metric.startswith("template_"):
        return record.get("templates", {}).get(split, {}).get(metric[len("template_"):])
    return None


def metric_rows(record: dict) -> list[dict]:
    """The tidy rows of one results file: one per split and metric."""
    rows = []
    for split, m in sorted(record["metrics"].items()):
        values = {k: m[k] for k in BASE_METRICS if m.get(k) is not None}  # None: a method without steps
        values.update({f"template_{t}": v for t, v in m.get("per_template", {}).items()})
        if split in record["nodes"]:
            values["nodes_mean"] = record["nodes"][split]
        for metric, value in values.items():
            n = trials(record, split, metric, m.get("n_specs"))
            count = successes(float(value), n)
            ci = wilson(count, n)
            rows.append({**{k: record.get(k) for k in COLUMNS}, "split": split, "n_specs": m.get("n_specs"),
                         "metric": metric, "value": float(value), "successes": count,
                         "trials": n if count is not None else None,
                         "ci_low": ci[0] if ci else None, "ci_high": ci[1] if ci else None})
    return rows


def gather(root: Path) -> Gathered:
    """The tidy table of every results file under ``root``; unreadable files are listed in
    ``problems``, not raised. Raises FileNotFoundError for a missing root or one without results."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such runs folder")
    files = find_results(root)
    if not files:
        raise FileNotFoundError(f"{root}: no results*.json under it; run `ablate fit`, `ablate eval` "
                                "or `ablate sweep` first")
    records, problems = [], []
    for path in files:
        try:
            records.append(read_record(path))
        except ValueError as exc:  # json's decode errors too
            problems.append(f"{path}: cannot read ({exc})")
        except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError) as exc:
            problems.append(f"{path}: cannot read ({type(exc).__name__}: {exc})")
    shorten_cell_labels(records)
    disambiguate(records)
    rows = []
    for r in records:
        try:
            rows += metric_rows(r)
        except (ValueError, TypeError, AttributeError) as exc:
            problems.append(f"{Path(r['run_dir']) / r['results_file']}: cannot read ({type(exc).__name__}: {exc})")
    return Gathered(rows, files, problems)


def write_table(rows: list[dict], folder: Path) -> list[Path]:
    """``table.csv`` (always) and ``table.parquet`` (when pyarrow is installed) in ``folder``;
    ``run_dir`` relative to ``folder``, so that a committed table is the same on every clone."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rows = [{**r, "run_dir": os.path.relpath(Path(r["run_dir"]).resolve(), folder.resolve())} for r in rows]
    paths = [write_csv(folder / "table.csv", COLUMNS, rows)]
    parquet = write_parquet(folder / "table.parquet", COLUMNS, rows)
    return paths + ([parquet] if parquet else [])


def read_table(path: Path) -> list[dict]:
    """A ``table.csv`` back as rows: integers and values typed, empty fields ``None``,
    ``run_dir`` absolute again."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        row["run_dir"] = os.path.normpath(Path(path).resolve().parent / row["run_dir"])
        for key in INTS:
            row[key] = int(row[key]) if row[key] != "" else None
        for key in FLOATS:
            row[key] = float(row[key]) if row[key] != "" else None
    return rows
