"""The encoder comparison as a paired one: every encoder is evaluated on the same
specifications, so each is compared with the reference encoder (GCN, where present) spec by
spec, from the runs' eval csv files.

Runs are grouped by what they share: scale, env, method (backbone), the training settings
other than the encoder (:func:`reports.gather` 's setup signature less ``encoder``), the data
seed, and the evaluation's split, ODE steps, samples (each run's largest, as in
:mod:`reports.views`), OOD k and refinement. Within a group, an encoder's observations are
(seed, specification) pairs: seeds are pooled, a specification evaluated under seed ``s`` is
paired with the reference's evaluation of the same specification (its index in the eval csv,
whose template and node count must agree) under the same seed ``s``; seeds that only one of
the two has are left out, and ``seeds`` says how many were paired. A run evaluated twice at the
same settings counts once (its first results file by name).

Per encoder and group: its rate and the reference's on the paired observations, the rate's
Wilson interval, the difference (encoder - reference) with a 95% paired bootstrap interval over
the pairs (:func:`reports.stats.paired_bootstrap`, seeded) and McNemar's exact p-value on the
discordant pairs (:func:`reports.stats.mcnemar_exact`).

:func:`ode_steps` pairs the same way along the other axis a run is evaluated on: each ODE step
count of a series against its most steps (the same weights, so the same seeds and specifications);
:func:`ood` each OOD k of a series against its k = 0 (the same specifications, their formulas
grown by the duplication, so only their templates must agree).
"""

from __future__ import annotations

import csv
from pathlib import Path

from reports.gather import _read_yaml, _signature, eval_csv
from reports.stats import mcnemar_exact, paired_bootstrap, wilson
from reports.views import (ENCODER_ORDER, ENV_ORDER, METHOD_ORDER, SCALE_ORDER, _index, learned, most_samples,
                           strip_steps)

REFERENCE = "gcn"
COLUMNS = ["scale", "env", "method", "split", "ode_steps", "samples", "ood", "refine_steps", "encoder", "label",
           "reference", "reference_label", "seeds", "n_pairs", "rate", "rate_low", "rate_high", "reference_rate",
           "diff", "diff_low", "diff_high", "only_reference", "only_encoder", "p_mcnemar"]
TRUE = {"true", "1", "1.0", "yes"}


def outcomes(path: Path, split: str) -> dict[int, tuple[bool, str, str]]:
    """spec index -> (satisfied, template, nodes) of one split of an eval csv ({} without one,
    or for one that cannot be read: its run is then left out of the pairs)."""
    try:
        with open(path, newline="") as f:
            return {int(r["spec"]): (str(r["satisfied"]).strip().lower() in TRUE, r.get("template", ""),
                                     r.get("nodes", "")) for r in csv.DictReader(f) if r.get("split") == split}
    except (OSError, KeyError, ValueError, TypeError, csv.Error):
        return {}


def _setup(run_dir: str, cache: dict) -> tuple[str, object]:
    """A run's training settings less its encoder (a comparable string) and its data seed."""
    if run_dir not in cache:
        config = _read_yaml(Path(run_dir) / "config.yaml")
        env = (config.get("env") or {}).get("name", "")
        cache[run_dir] = (_signature({k: v for k, v in config.items() if k != "encoder"}, None, env),
                          (config.get("data") or {}).get("seed"))
    return cache[run_dir]


def _reference(encoders) -> str:
    return REFERENCE if REFERENCE in encoders else min(encoders, key=lambda e: (_index(ENCODER_ORDER, e), e))


def paired(rows: list[dict]) -> list[dict]:
    """One record (:data:`COLUMNS`) per encoder other than its group's reference, in order."""
    rows = [r for r in most_samples(rows) if learned(r) and r["metric"] == "satisfaction"]
    cache: dict = {}
    groups: dict[tuple, dict[str, dict]] = {}
    for r in sorted(rows, key=lambda r: (r["run_dir"], r["results_file"])):
        key = (r.get("scale") or "", r["env"], r["method"], r["split"], r.get("ode_steps"), r.get("samples"),
               r.get("ood") or 0, r.get("refine_steps") or 0, *_setup(r["run_dir"], cache))
        seeds = groups.setdefault(key, {}).setdefault(r["encoder"], {})
        seeds.setdefault(r["seed"], r)  # the first results file of a seed's run counts
    out = []
    for key, by_encoder in groups.items():
        if len(by_encoder) < 2:
            continue
        ref = _reference(by_encoder)
        for encoder in sorted(by_encoder, key=lambda e: (_index(ENCODER_ORDER, e), e)):
            if encoder != ref:
                record = compare(key, ref, by_encoder[ref], encoder, by_encoder[encoder])
                if record:
                    out.append(record)
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], _index(METHOD_ORDER, r["method"]), r["method"], r["split"] != "val",
                                      r["ode_steps"] or 0, r["ood"], r["refine_steps"], r["samples"] or 0,
                                      _index(ENCODER_ORDER, r["encoder"]), r["label"]))


def _pairs(ref_runs: dict, runs: dict, split: str, same_nodes: bool = True) -> tuple[list[bool], list[bool], int]:
    """(reference outcomes, outcomes, seeds paired) over the (seed, specification) pairs both
    ``{seed: row}`` have evaluated, a specification's template and (``same_nodes``) node count
    agreeing."""
    agree = slice(1, 3 if same_nodes else 2)  # outcomes(): (satisfied, template, nodes)
    x, y, seeds = [], [], 0
    for seed in sorted(set(ref_runs) & set(runs), key=str):
        a = outcomes(eval_csv(Path(ref_runs[seed]["run_dir"]) / ref_runs[seed]["results_file"]), split)
        b = outcomes(eval_csv(Path(runs[seed]["run_dir"]) / runs[seed]["results_file"]), split)
        common = [s for s in sorted(a.keys() & b.keys()) if a[s][agree] == b[s][agree]]
        seeds += bool(common)
        x += [a[s][0] for s in common]
        y += [b[s][0] for s in common]
    return x, y, seeds


def _stats(x: list[bool], y: list[bool], only: str) -> dict:
    """y's rate (Wilson interval) against x's on the same pairs: the difference y - x with its
    paired bootstrap interval, the discordant counts (``only_reference``, ``only``) and McNemar's p."""
    diff, low, high = paired_bootstrap(x, y)
    k, n = sum(y), len(y)
    ci = wilson(k, n)
    only_ref, only_y = sum(a and not b for a, b in zip(x, y)), sum(b and not a for a, b in zip(x, y))
    return {"n_pairs": n, "rate": k / n, "rate_low": ci[0], "rate_high": ci[1], "reference_rate": sum(x) / n,
            "diff": diff, "diff_low": low, "diff_high": high, "only_reference": only_ref, only: only_y,
            "p_mcnemar": mcnemar_exact(only_ref, only_y)}


def compare(key: tuple, ref: str, ref_runs: dict, encoder: str, runs: dict) -> dict | None:
    """The paired record of one encoder against the reference (None without common pairs)."""
    scale, env, method, split, steps, samples, ood, refine = key[:8]
    x, y, seeds = _pairs(ref_runs, runs, split)
    if not x:
        return None
    first, first_ref = (min(r.values(), key=lambda r: str(r["seed"])) for r in (runs, ref_runs))
    return {"scale": scale, "env": env, "method": method, "split": split, "ode_steps": steps, "samples": samples,
            "ood": ood, "refine_steps": refine, "encoder": encoder, "label": strip_steps(first["label"]),
            "reference": ref, "reference_label": strip_steps(first_ref["label"]), "seeds": seeds,
            **_stats(x, y, "only_encoder")}


ODE_COLUMNS = ["scale", "env", "label", "split", "samples", "ode_steps", "reference_steps", "seeds", "n_pairs",
               "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low", "diff_high",
               "only_reference", "only_steps", "p_mcnemar"]


def ode_steps(rows: list[dict]) -> list[dict]:
    """Each ODE step count of a trained series (a label less its steps, as the ODE-step figure
    draws it; OOD-free) against the same series' most steps, on the same (seed, specification)
    pairs: one record (:data:`ODE_COLUMNS`) per fewer step count, scale, env and split;
    ``only_steps`` counts the pairs satisfied at these steps only."""
    rows = [r for r in most_samples(rows) if learned(r) and not r.get("ood") and r["metric"] == "satisfaction"
            and r.get("ode_steps") is not None]
    groups: dict[tuple, dict[int, dict]] = {}
    for r in sorted(rows, key=lambda r: (r["run_dir"], r["results_file"])):
        key = (r.get("scale") or "", r["env"], strip_steps(r["label"]), r["split"], r.get("samples"),
               r.get("refine_steps") or 0)
        groups.setdefault(key, {}).setdefault(r["ode_steps"], {}).setdefault(r["seed"], r)
    out = []
    for (scale, env, label, split, samples, _), by_steps in groups.items():
        most = max(by_steps)
        for steps in sorted(by_steps):
            x, y, seeds = _pairs(by_steps[most], by_steps[steps], split)
            if steps != most and x:
                out.append({"scale": scale, "env": env, "label": label, "split": split, "samples": samples,
                            "ode_steps": steps, "reference_steps": most, "seeds": seeds,
                            **_stats(x, y, "only_steps")})
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], r["label"], r["split"] != "val", r["ode_steps"]))


OOD_COLUMNS = ["scale", "env", "label", "split", "samples", "ode_steps", "ood", "reference_ood", "seeds", "n_pairs",
               "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low", "diff_high",
               "only_reference", "only_ood", "p_mcnemar"]


def ood(rows: list[dict]) -> list[dict]:
    """Each OOD k of a trained series (a label: its seeds pooled) against the same runs at k = 0,
    on the same (seed, specification) pairs, a specification's template agreeing (its node count
    grows with k by design): one record (:data:`OOD_COLUMNS`) per k > 0, scale, env, split, ODE
    steps and samples; ``only_ood`` counts the pairs satisfied at k only. Refined plans are left out."""
    rows = [r for r in most_samples(rows) if learned(r) and not r.get("refine_steps") and r["metric"] == "satisfaction"]
    groups: dict[tuple, dict[int, dict]] = {}
    for r in sorted(rows, key=lambda r: (r["run_dir"], r["results_file"])):
        key = (r.get("scale") or "", r["env"], r["label"], r["split"], r.get("samples"), r.get("ode_steps"))
        groups.setdefault(key, {}).setdefault(r.get("ood") or 0, {}).setdefault(r["seed"], r)
    out = []
    for (scale, env, label, split, samples, steps), by_k in groups.items():
        for k in sorted(set(by_k) - {0}) if 0 in by_k else []:
            x, y, seeds = _pairs(by_k[0], by_k[k], split, same_nodes=False)
            if x:
                out.append({"scale": scale, "env": env, "label": label, "split": split, "samples": samples,
                            "ode_steps": steps, "ood": k, "reference_ood": 0, "seeds": seeds,
                            **_stats(x, y, "only_ood")})
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], r["label"], r["split"] != "val", r["ode_steps"] or 0, r["ood"]))
