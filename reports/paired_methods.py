"""The main comparison as a paired one: per env, every method against GCN + flow matching on the
same specifications, from the runs' eval csv files.

Every method of an env is evaluated on the first specifications of the same dataset's splits
(``eval.specs=solved``), so each can be compared with one reference spec by spec, as
:mod:`reports.paired` compares encoders. The reference is the paper's TeLoGraF at 10 ODE steps,
GCN + flow matching: of the main comparison's labels with encoder ``gcn``, a ``flow`` method and
10 steps, the one with the most seeds (ties: the shortest label, then the first by name). Every
other label of the main comparison (:func:`reports.views.headline` rows: classical methods,
other backbones and encoders, other settings of gcn + flow, 100 steps) is paired with it.

Groups: the reference's scale (classical methods, which have none, are paired with the
reference of each scale), env, split and dataset (its folder's name, from ``config.yaml``'s
``data.path``; runs on another dataset of the env are not paired). Observations are (seed,
specification) pairs as in :mod:`reports.paired`: a seed that only one side has is left out
(``seeds``), and a specification's template and node count must agree.
"""

from __future__ import annotations

from pathlib import Path

from reports.gather import _read_yaml
from reports.paired import INFERENCE, _pairs, _stats
from reports.views import ENV_ORDER, _index, headline, learned, row_key, strip_steps

COLUMNS = ["scale", "env", "split", "dataset", "label", "method", "encoder", "ode_steps", "reference_label",
           "seeds", "specs", "n_pairs", "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low",
           "diff_high", "only_reference", "only_method", *INFERENCE]


def is_reference(row: dict) -> bool:
    """GCN + flow matching at 10 ODE steps (any network: ``flow``, ``flow-mlp``)."""
    return row.get("encoder") == "gcn" and str(row.get("method")).split("-")[0] == "flow" \
        and row.get("ode_steps") == 10


def dataset(run_dir: str, cache: dict) -> str:
    """The name of a run's dataset folder ('' where its config.yaml does not say)."""
    if run_dir not in cache:
        path = (_read_yaml(Path(run_dir) / "config.yaml").get("data") or {}).get("path")
        cache[run_dir] = Path(str(path)).name if path else ""
    return cache[run_dir]


def _by_label(rows: list[dict], cache: dict) -> dict[tuple, dict[str, dict]]:
    """(scale, env, split, dataset) -> label -> {seed: the first row of that seed's run}."""
    groups: dict[tuple, dict[str, dict]] = {}
    for r in sorted(rows, key=lambda r: (r["run_dir"], r["results_file"])):
        key = (r.get("scale") or "", r["env"], r["split"], dataset(r["run_dir"], cache))
        groups.setdefault(key, {}).setdefault(r["label"], {}).setdefault(r["seed"], r)
    return groups


def _reference(labels: dict[str, dict]) -> str | None:
    refs = [label for label, seeds in labels.items() if is_reference(next(iter(seeds.values())))]
    return min(refs, key=lambda label: (-len(labels[label]), len(label), label)) if refs else None


def methods(rows: list[dict]) -> list[dict]:
    """One record (:data:`COLUMNS`) per label paired with its env's reference, in the main comparison's order."""
    rows = [r for r in headline(rows) if r["metric"] == "satisfaction" and r["split"] in ("train", "val")]
    cache: dict = {}
    groups = _by_label(rows, cache)
    out = []
    for (scale, env, split, data), labels in groups.items():
        if not scale:
            continue  # classical rows join each scale's groups below
        ref = _reference(labels)
        if ref is None:
            continue
        others = {**groups.get(("", env, split, data), {}), **labels}
        for label, runs in others.items():
            if label == ref:
                continue
            cells, seeds = _pairs(labels[ref], runs, split)
            if not cells:
                continue
            first = min(runs.values(), key=lambda r: str(r["seed"]))
            out.append({"scale": scale, "env": env, "split": split, "dataset": data, "label": strip_steps(label),
                        "method": first["method"], "encoder": first.get("encoder") or "",
                        "ode_steps": first.get("ode_steps") if learned(first) else None,
                        "reference_label": strip_steps(ref), "seeds": seeds, "_key": row_key(first),
                        **_stats(cells, "only_method")})
    return sorted(out, key=lambda r: (_index(ENV_ORDER, r["env"]), r["env"], r["scale"], r["dataset"],
                                      r["split"] != "val", r.pop("_key")))
