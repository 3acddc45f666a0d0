"""``ablate compare sweeps/compare/baselines_linear.yaml``: several methods on the same specifications,
one table.

The file (YAML, safe-loaded) names shared settings and the entries::

    name: baselines-linear
    fit: [env=linear]                      # overrides of every trained entry (and its dataset)
    eval: [split=val, n_specs=64]          # eval settings shared by every entry
    methods:
      grad: {method: grad}                 # a classical method (+ optional settings: [k=v])
      flow (10 steps): {fit: [], eval: [ode_steps=10]}   # a trained run (fitted if missing)
    baseline: grad                         # optional: the entry whose median time the others are
                                           # divided by ("x baseline"; default: grad, if an entry)

Trained entries with the same ``fit`` overrides share one run (fitted once, then reused);
classical entries are evaluated in ``<name>/<entry name, slugged>/`` (so ``grad`` and
``grad + stop`` stay apart in reports). Each entry's evaluation is written beside its run
under a tag of its settings, and skipped when it exists, so an interrupted comparison resumes
where it stopped. The table goes to ``$ABLATE_HOME/compare/<name>/compare.{csv,md}``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import yaml

from ablate.config import ConfigError, compose
from ablate.data import generate
from ablate.data.shards import read_json, write_csv, write_text
from ablate.evaluate import result_tag
from ablate.sweep.spec import slug

log = logging.getLogger(__name__)
TOP_KEYS = {"name", "fit", "eval", "methods", "baseline"}
ENTRY_KEYS = {"method", "settings", "fit", "eval"}
COLUMNS = ["entry", "satisfaction", "satisfaction_predicted_states", "seconds_median", "seconds_mean",
           "seconds_median_ratio", "solver_iterations_median", "n_specs", "split", "results"]


def load(path: Path) -> dict:
    """The comparison file, checked: errors name the file and the key."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such comparison file")
    with open(path) as f:
        spec = yaml.safe_load(f) or {}
    if not isinstance(spec, dict) or not isinstance(spec.get("methods"), dict) or not spec["methods"]:
        raise ConfigError(f"{path}: needs a 'methods' mapping of entry name -> settings")
    for key in spec:
        if key not in TOP_KEYS:
            raise ConfigError(f"{path}: unknown key {key!r}; keys: {sorted(TOP_KEYS)}")
    for key in ("fit", "eval"):
        if not isinstance(spec.setdefault(key, []), list):
            raise ConfigError(f"{path}: {key} must be a list of key=value strings")
    spec.setdefault("name", path.stem)
    spec.setdefault("baseline", "grad" if "grad" in spec["methods"] else None)
    if spec["baseline"] is not None and spec["baseline"] not in spec["methods"]:
        raise ConfigError(f"{path}: baseline {spec['baseline']!r} is not an entry; entries: {list(spec['methods'])}")
    for entry, body in spec["methods"].items():
        body = spec["methods"][entry] = dict(body or {})
        unknown = set(body) - ENTRY_KEYS
        if unknown:
            raise ConfigError(f"{path}: methods.{entry}: unknown key(s) {sorted(unknown)}; keys: {sorted(ENTRY_KEYS)}")
        if ("method" in body) == ("fit" in body):
            raise ConfigError(f"{path}: methods.{entry}: give exactly one of 'method' (classical) or 'fit' (trained)")
        for key in ("settings", "fit", "eval"):
            if not isinstance(body.setdefault(key, []), list):
                raise ConfigError(f"{path}: methods.{entry}.{key} must be a list of key=value strings")
    return spec


def _shared_data(fit: list[str]) -> list[str]:
    """The overrides of ``fit`` that choose the env and dataset (what classical methods need)."""
    return [o for o in fit if o.split("=", 1)[0] in ("env", "seed") or o.startswith("data.")]


def run_entry(name: str, body: dict, spec: dict, out: Path) -> Path:
    """Evaluate one entry (fitting its run first if needed); returns its results file."""
    from ablate.fit import evaluate_run, fit, run_dir
    from ablate.method_eval import evaluate_method

    evals = [*spec["eval"], *body["eval"]]
    if "method" in body:
        # one folder per entry: two entries of one method (grad, grad + stop) stay two setups
        folder = out / slug(name)
        settings = [*_shared_data(spec["fit"]), *evals, *body["settings"]]
        tag = result_tag([o for o in settings if not o.startswith(("data.", "env=", "seed="))])
        results = folder / f"results{tag}.json"
        if not results.exists():
            evaluate_method(body["method"], [*settings, f"run.dir={folder}"], tag=tag)
        return results
    overrides = [*spec["fit"], *body["fit"]]
    cfg = compose(overrides)
    folder = run_dir(cfg)
    if not (folder / "results.json").exists():  # a finished fit ends with results.json
        if cfg.trainer.devices != 1:  # DDP would start this whole comparison once per device
            raise ConfigError(f"methods.{name}: ablate compare trains in its own process, on one device; "
                              f"train multi-device runs first with `ablate fit ... trainer.devices=N` "
                              f"(compare then reuses them)")
        log.info("%s: training %s", name, folder)
        fit([*overrides, "run.resume=true"])
    tag = result_tag(evals)
    results = folder / f"results{tag}.json"
    if not results.exists():
        evaluate_run(folder, overrides=evals, tag=tag)
    return results


def compare(path: Path) -> Path:
    """Run every entry of the comparison file; write and return ``compare.md``."""
    spec = load(path)
    out = generate.ablate_home() / "compare" / spec["name"]
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (name, body) in enumerate(spec["methods"].items(), 1):
        log.info("[%d/%d] %s", i, len(spec["methods"]), name)
        results = run_entry(name, body, spec, out)
        for split, m in read_json(results)["metrics"].items():
            rows.append({"entry": name, "split": split, "results": str(results),
                         **{k: m[k] for k in COLUMNS if k in m}})
    base = {r["split"]: r["seconds_median"] for r in rows if r["entry"] == spec["baseline"]}
    for r in rows:  # runtime as a multiple of the baseline's, on the same split
        r["seconds_median_ratio"] = r["seconds_median"] / base[r["split"]] if r["split"] in base else None
    return write_table(out, rows, spec["baseline"])


def write_table(out: Path, rows: list[dict], baseline: str | None = None) -> Path:
    """``compare.csv`` (every column) and ``compare.md`` (the table), written atomically."""
    write_csv(out / "compare.csv", COLUMNS, rows)
    return write_text(out / "compare.md", markdown(rows, baseline))


def markdown(rows: list[dict], baseline: str | None = None) -> str:
    """The comparison as a markdown table: one row per entry and split (with the runtime as a
    multiple of ``baseline``'s where that entry is in the table)."""
    ratio = baseline is not None and any(r.get("seconds_median_ratio") is not None for r in rows)
    header = ("| method | split | specs | satisfaction | predicted-states sat. | median s/spec | mean s/spec "
              + (f"| x {baseline}'s median " if ratio else "") + "| median gradient steps |")
    lines = [header, "|---" * (8 + ratio) + "|"]
    for r in rows:
        steps = r.get("solver_iterations_median")  # None: the method takes none (or older results)
        times = r.get("seconds_median_ratio")
        lines.append(f"| {r['entry']} | {r['split']} | {r['n_specs']} | {r['satisfaction']:.3f} | "
                     f"{r['satisfaction_predicted_states']:.3f} | {r['seconds_median']:.3f} | {r['seconds_mean']:.3f} "
                     + (f"| {'-' if times is None else f'{times:.2f}'} " if ratio else "")
                     + f"| {'-' if steps is None else f'{steps:g}'} |")
    return "\n".join(lines) + "\n"
