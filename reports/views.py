"""The figures' data: views of the tidy table (rows of :data:`reports.gather.COLUMNS`).

Each view returns records (dicts) in plotting order; repeats of a cell (seeds, repeated
evaluations) are pooled, except that a run evaluated with several sample counts at the same
settings contributes only its evaluation with the most samples (``fit``'s closing eval beside
a fuller ``ablate eval``, say). The headline views (main comparison, templates) use OOD-free
results at 10 and 100 ODE steps (all steps of a run evaluated at neither).

A rate ``x`` (``val``, ``train``, a template's name, ...) comes with ``x_ci``, its 95%
interval, ``x_n``, the evaluations it is over, and ``x_shape``, (specifications, repeats).
Repeats are pooled (satisfied specifications over specifications evaluated, summed over the
repeats: their mean when they evaluate equally many), but not as independent trials: a single
run's interval is Wilson's, a pooled rate's the cluster bootstrap over specifications, each
with all its repeats (:mod:`reports.clustered`; ``None`` where an eval csv is missing). Where a
repeat's counts are not known the rate is the mean of the repeats and ``x_ci`` / ``x_n`` are
``None``.

Scales (``scale=cpu``, ``scale=paper``, ...) are never pooled: every view groups by scale too,
and :func:`at_scale` keeps the rows of one scale plus those without one (classical methods
train nothing) for a figure.
"""

from __future__ import annotations

import re
import statistics
from pathlib import Path

from reports.paper import ODE_STEPS, paper_cell, paper_column, paper_method, paper_mismatch, paper_variant
from reports.clustered import pooled_interval, seconds_quartiles
from reports.gather import _read_yaml, _signature
from reports.stats import wilson

ENV_ORDER = ["linear", "dubins", "pointmaze", "antmaze", "panda"]
METHOD_ORDER = ["grad_lite", "grad", "cem", "ctg", "ltldog", "ddpm", "flow"]
ENCODER_ORDER = ["goal", "gcn", "gru", "transformer", "treelstm"]
TEMPLATES = ["single", "multi", "sequential", "partial"]
HEADLINE_STEPS = (10, 100)
SCALE_ORDER = ["paper", "study", "cpu", "smoke"]  # largest first; other names after these


def scales(rows: list[dict]) -> list[str]:
    """The scales of the rows, largest first (rows without a scale left out)."""
    present = {r.get("scale") for r in rows if r.get("scale")}
    return sorted(present, key=lambda s: (_index(SCALE_ORDER, s), s))


def _scale(row: dict) -> str:
    return row.get("scale") or ""


def at_scale(rows: list[dict], scale: str | None) -> list[dict]:
    """The rows of one scale and those without a scale (classical methods); all for ``None``."""
    return rows if scale is None else [r for r in rows if not r.get("scale") or r["scale"] == scale]


def _index(order: list[str], name) -> int:
    return order.index(name) if name in order else len(order)


def env_key(env: str) -> tuple:
    return _index(ENV_ORDER, env), str(env)


def row_key(row: dict) -> tuple:
    """Sort order of labels: classical methods, then backbones, encoders, steps, refinement."""
    return (_index(METHOD_ORDER, row.get("method")), _index(ENCODER_ORDER, row.get("encoder")),
            row.get("ode_steps") or 0, row.get("refine_steps") or 0, row.get("label", ""))


def strip_steps(label: str) -> str:
    """``"gcn+flow (10 steps) + refine (8)"`` -> ``"gcn+flow + refine (8)"``."""
    return re.sub(r" \(\d+ steps\)", "", label)


def learned(row: dict) -> bool:
    return bool(row.get("encoder"))


SPEC_SETS = {  # eval.specs -> how a figure or table names the specifications it scores
    "all": "every specification",
    "solved": "solved-only: the specifications the data generator solved",
}


def spec_set(row: dict) -> str:
    """A row's ``eval.specs`` (results written before it are ``solved``)."""
    return row.get("specs") or "solved"


def operands(row: dict) -> str:
    """``shuffled`` or ``canonical``: a row's operand order (rows without the column: canonical)."""
    return row.get("operands") or "canonical"


def figure_specs(rows: list[dict], declared: str | None = None) -> str:
    """The specifications the figures and paired tables score: ``declared`` (the analysis
    file's ``specs``) where given, else ``all`` where at least as many (run, split) were
    evaluated over every specification as over the solved ones (a study's sweep scores them
    all), else ``solved`` (a few extra ``eval.specs=all`` evaluations do not replace the rest)."""
    if declared is not None:
        return declared
    cover = {which: {(r.get("run_dir"), r.get("split")) for r in rows if spec_set(r) == which}
             for which in ("all", "solved")}
    return "all" if cover["all"] and len(cover["all"]) >= len(cover["solved"]) else "solved"


def with_specs(rows: list[dict], which: str) -> list[dict]:
    """Rows of evaluations over ``which`` specifications (``all`` or ``solved``): the two are
    different populations, never mixed in one figure."""
    return [r for r in rows if spec_set(r) == which]


def solved_only(rows: list[dict]) -> list[dict]:
    """Rows of evaluations over the specifications with a demonstration (``eval.specs=solved``)."""
    return with_specs(rows, "solved")


def most_samples(rows: list[dict]) -> list[dict]:
    """Rows of the runs' final weights (an evaluation of a learning-curve snapshot, ``eval
    checkpoint=epoch-NNNN`` or ``best``, is in table.csv only), less those of evaluations that
    the same run also has with more samples at the same ODE steps, OOD k, refinement, specifications
    and operand order."""
    rows = [r for r in rows if (r.get("checkpoint") or "last") == "last"]
    def key(r: dict) -> tuple:
        return (r["run_dir"], r.get("ode_steps"), r.get("ood") or 0, r.get("refine_steps") or 0,
                spec_set(r), operands(r))

    most: dict[tuple, int] = {}
    for r in rows:
        most[key(r)] = max(most.get(key(r), 0), r.get("samples") or 0)
    return [r for r in rows if (r.get("samples") or 0) == most[key(r)]]


_IDENTITY: dict[str, tuple] = {}


def _identity(run_dir: str) -> tuple:
    """What a trained run is: its training settings (config.yaml less paths, loggers and the
    evaluation: :func:`reports.gather._signature`), its seed and its data seed. Two folders of
    one identity trained the same model (a sweep cell repeated in another sweep)."""
    if run_dir not in _IDENTITY:
        config = _read_yaml(Path(run_dir) / "config.yaml")
        env = (config.get("env") or {}).get("name", "")
        _IDENTITY[run_dir] = (_signature(config, None, env), config.get("seed"), (config.get("data") or {}).get("seed"))
    return _IDENTITY[run_dir]


def duplicate_labels(rows: list[dict]) -> dict[tuple, str]:
    """(env, scale, label) -> the label shown instead, for the trained labels whose every
    evaluation (run identity, ODE steps, samples, operand order) is one of another label's in the same env and
    scale: the same model shown twice under two names. Labels with more evaluations are kept
    first (ties: by name)."""
    evals: dict[tuple, set] = {}
    for r in rows:
        if learned(r) and r.get("run_dir"):
            key = (r["env"], _scale(r), r["label"])
            evals.setdefault(key, set()).add((_identity(r["run_dir"]), r.get("ode_steps"), r.get("samples"), operands(r)))
    kept: dict[tuple, list[tuple[str, set]]] = {}
    out = {}
    for key in sorted(evals, key=lambda k: (-len(evals[k]), k)):
        group = kept.setdefault(key[:2], [])
        shown = set().union(*(e for _, e in group)) if group else set()
        if evals[key] <= shown:
            out[key] = next(label for label, e in group if evals[key] & e)
        else:
            group.append((key[2], evals[key]))
    return out


def headline(rows: list[dict]) -> list[dict]:
    """OOD-free rows; trained runs only at 10 or 100 ODE steps unless they have neither; a label
    that repeats another's runs (:func:`duplicate_labels`) left out."""
    rows = [r for r in most_samples(rows) if not r.get("ood")]
    repeats = duplicate_labels(rows)
    rows = [r for r in rows if (r["env"], _scale(r), r["label"]) not in repeats]
    standard = {r["run_dir"] for r in rows if r.get("ode_steps") in HEADLINE_STEPS}
    return [r for r in rows if not learned(r) or r.get("ode_steps") in HEADLINE_STEPS
            or r["run_dir"] not in standard]


def _groups(rows: list[dict], key) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault(key(r), []).append(r)
    return out


def _mean(rows: list[dict], metric: str, split: str | None = None) -> float | None:
    values = [r["value"] for r in rows if r["metric"] == metric and (split is None or r["split"] == split)]
    return statistics.fmean(values) if values else None


def rate(rows: list[dict], metric: str, split: str | None = None) -> tuple[float | None, tuple | None, int | None]:
    """(rate, 95% interval, trials) of a rate metric over repeats (see the module docstring)."""
    value, ci, n, _ = rate_and_shape(rows, metric, split)
    return value, ci, n


def rate_and_shape(rows: list[dict], metric: str, split: str | None = None) -> tuple:
    """(rate, 95% interval, trials, (specifications, repeats) or None): one repeat's interval
    is Wilson's, several repeats' the cluster bootstrap over specifications
    (:func:`reports.clustered.pooled_interval`; None where an eval csv is missing)."""
    part = [r for r in rows if r["metric"] == metric and (split is None or r["split"] == split)]
    if not part:
        return None, None, None, None
    if all(r.get("successes") is not None and r.get("trials") for r in part):
        k, n = sum(r["successes"] for r in part), sum(r["trials"] for r in part)
        if len(part) == 1:
            return k / n, wilson(k, n), n, (n, 1)
        ci, specs, repeats = pooled_interval(part)
        return k / n, ci, n, ((specs, repeats) if specs else None)
    return statistics.fmean(r["value"] for r in part), None, None, None


def _rates(rows: list[dict], **names: tuple) -> dict:
    """``name=(metric, split)`` -> ``{name: rate, name_ci: interval, name_n: trials, name_shape:
    (specifications, repeats)}``."""
    out = {}
    for name, (metric, split) in names.items():
        out[name], out[f"{name}_ci"], out[f"{name}_n"], out[f"{name}_shape"] = rate_and_shape(rows, metric, split)
    return out


def _parameters(rows: list[dict]) -> int | None:
    """The encoder's parameter count of a group's runs (results files that record it), None
    where none does."""
    counts = {r.get("encoder_parameters") for r in rows if r.get("encoder_parameters") is not None}
    return max(counts) if counts else None


def main(rows: list[dict]) -> list[dict]:
    """One record per (env, label): val/train satisfaction, val median seconds per spec, the
    number of val results files averaged, and the paper's (satisfaction, seconds) if it has the cell."""
    out = []
    for (env, _, label), group in _groups(headline(rows), lambda r: (r["env"], _scale(r), r["label"])).items():
        first = min(group, key=row_key)
        paper = paper_method(first)
        out.append({
            "env": env, "label": label, "method": first["method"], "encoder": first["encoder"],
            "ode_steps": first["ode_steps"], "refine_steps": first["refine_steps"], "paper_method": paper,
            "paper_variant": paper_variant(first), "paper_mismatch": paper_mismatch(first),
            "paper_column": paper_column(first) if paper_mismatch(first) else None,
            "paper": paper_cell(env, paper), "scale": first.get("scale") or "", "deviations": first.get("deviations") or "",
            **_rates(group, val=("satisfaction", "val"), train=("satisfaction", "train"),
                     val_predicted=("satisfaction_predicted_states", "val"), val_paper=("satisfaction_paper", "val")),
            "encoder_parameters": _parameters(group),
            "seconds_median": _mean(group, "seconds_median", "val"),
            "seconds_iqr": seconds_quartiles([r for r in group if r["metric"] == "seconds_median" and r["split"] == "val"]),
            "n_val": len({(r["run_dir"], r["results_file"]) for r in group if r["split"] == "val"}),
            "_key": (env_key(env), row_key(first)),
        })
    return sorted(out, key=lambda r: r.pop("_key"))


def encoders(rows: list[dict]) -> list[dict]:
    """Train and val satisfaction per encoder (series: label less its steps), trained runs
    without OOD or refinement (a label repeating another's runs left out, :func:`duplicate_labels`),
    grouped by (env, backbone); each group at the ODE steps most
    of its encoders were evaluated with."""
    rows = [r for r in most_samples(rows) if learned(r) and not r.get("ood") and not r.get("refine_steps")
            and r["metric"] == "satisfaction"]
    repeats = duplicate_labels(rows)
    rows = [r for r in rows if (r["env"], _scale(r), r["label"]) not in repeats]
    out = []
    for (env, backbone, _), group in _groups(rows, lambda r: (r["env"], r["backbone"], _scale(r))).items():
        by_steps = _groups(group, lambda r: (r["ode_steps"],))
        (steps,), chosen = max(by_steps.items(), key=lambda kv: (
            len({r["encoder"] for r in kv[1]}), kv[0][0] == 10, kv[0][0] or 0))
        for (series,), part in _groups(chosen, lambda r: (strip_steps(r["label"]),)).items():
            first = min(part, key=row_key)
            out.append({"env": env, "backbone": backbone, "ode_steps": steps, "series": series,
                        "encoder": first["encoder"], "scale": first.get("scale") or "",
                        "encoder_parameters": _parameters(part),
                        **_rates(part, train=("satisfaction", "train"), val=("satisfaction", "val")),
                        "_key": (env_key(env), _index(METHOD_ORDER, backbone), row_key(first))})
    return sorted(out, key=lambda r: r.pop("_key"))


def templates(rows: list[dict]) -> list[dict]:
    """Val satisfaction per template (``single`` .. ``partial``, None if absent) per (env, label)."""
    rows = [r for r in headline(rows) if r["split"] == "val" and r["metric"].startswith("template_")]
    out = []
    for (env, _, label), group in _groups(rows, lambda r: (r["env"], _scale(r), r["label"])).items():
        first = min(group, key=row_key)
        out.append({"env": env, "label": label, "method": first["method"], "encoder": first.get("encoder") or "",
                    "ode_steps": first.get("ode_steps"), "refine_steps": first.get("refine_steps"),
                    **_rates(group, **{t: (f"template_{t}", None) for t in TEMPLATES}),
                    "_key": (env_key(env), row_key(first))})
    return sorted(out, key=lambda r: r.pop("_key"))


def ode_steps(rows: list[dict]) -> list[dict]:
    """Train/val satisfaction per ODE step count, one series (label less its steps) per env,
    trained runs without OOD, series with at least two step counts; ``paper`` holds the paper's
    (train, val) where it reports that point (Dubins, TeLoGraF)."""
    rows = [r for r in most_samples(rows) if learned(r) and not r.get("ood") and r["metric"] == "satisfaction"]
    out = []
    for (env, _, series), group in _groups(rows, lambda r: (r["env"], _scale(r), strip_steps(r["label"]))).items():
        by_steps = _groups(group, lambda r: (r["ode_steps"],))
        if len(by_steps) < 2:
            continue
        for (steps,), part in by_steps.items():
            first = min(part, key=row_key)
            paper = None
            if env == ODE_STEPS["env"] and paper_method({**first, "ode_steps": 100}) == ODE_STEPS["method"]:
                paper = ODE_STEPS["points"].get(steps)
            out.append({"env": env, "series": series, "ode_steps": steps, "paper": paper, "method": first["method"],
                        "encoder": first.get("encoder") or "",
                        **_rates(part, train=("satisfaction", "train"), val=("satisfaction", "val")),
                        "_key": (env_key(env), row_key(first)[:2], series, steps)})
    return sorted(out, key=lambda r: r.pop("_key"))


def ood(rows: list[dict]) -> list[dict]:
    """Val satisfaction against mean nodes per spec, one series per (env, label) with at least
    two OOD k values that have both numbers."""
    rows = [r for r in most_samples(rows) if r["split"] == "val" and r["metric"] in ("satisfaction", "nodes_mean")]
    out = []
    for (env, _, label), group in _groups(rows, lambda r: (r["env"], _scale(r), r["label"])).items():
        points = []
        for (k,), part in _groups(group, lambda r: (r.get("ood") or 0,)).items():
            val, nodes = _rates(part, val=("satisfaction", None)), _mean(part, "nodes_mean")
            if val["val"] is not None and nodes is not None:
                points.append({"env": env, "label": label, "encoder": part[0]["encoder"], "ood": k,
                               "nodes_mean": nodes, **val, "_key": (env_key(env), row_key(part[0]), k)})
        if len(points) >= 2:
            out += points
    return sorted(out, key=lambda r: r.pop("_key"))


def all_specs(rows: list[dict]) -> list[dict]:
    """One record per (env, label, split) evaluated over every specification (``eval.specs=all``,
    OOD-free): ``all``, its rate there, beside ``solved``, the rate over the specifications
    with a demonstration (the figures' protocol) of the same runs where they have one, else of
    the same label (a classical sweep of its own), each pooled over repeats."""
    rows = [r for r in most_samples(rows) if not r.get("ood") and r["metric"] == "satisfaction"]
    every = [r for r in rows if r.get("specs") == "all"]
    solved = _groups(solved_only(rows), lambda r: (r["env"], _scale(r), r["label"], r["split"]))
    out = []
    for key, group in _groups(every, lambda r: (r["env"], _scale(r), r["label"], r["split"])).items():
        first = min(group, key=row_key)
        runs = {r["run_dir"] for r in group}
        beside = [r for r in solved.get(key, []) if r["run_dir"] in runs] or solved.get(key, [])
        out.append({"env": key[0], "label": key[2], "split": key[3], "scale": key[1], "method": first["method"],
                    "encoder": first.get("encoder") or "", "ode_steps": first.get("ode_steps"),
                    **_rates(group, all=("satisfaction", None)), **_rates(beside, solved=("satisfaction", None)),
                    "_key": (env_key(key[0]), row_key(first), key[3] != "val")})
    return sorted(out, key=lambda r: r.pop("_key"))
