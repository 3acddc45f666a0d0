"""The encoder comparison as a paired one: every encoder is evaluated on the same
specifications, so each is compared with the reference encoder (GCN, where present) spec by
spec, from the runs' eval csv files.

Runs are grouped by what they share: scale, env, method (backbone), the training settings
other than the encoder (:func:`reports.gather` 's setup signature less ``encoder``), the data
seed, and the evaluation's split, ODE steps, samples (each run's largest, as in
:mod:`reports.views`), OOD k, refinement and operand order (``eval.shuffle_operands``). Within a group, an encoder's observations are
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
import numpy as np

from reports.stats import MARGIN, cluster_bootstrap, cluster_t, mcnemar_exact, pooled_rate_interval, tost, wilson
from reports.views import (ENCODER_ORDER, ENV_ORDER, METHOD_ORDER, SCALE_ORDER, _index, learned, most_samples,
                           operands, strip_steps)

REFERENCE = "gcn"
# every paired table's last columns: the pooled McNemar, the test at the specification level,
# the TOST, the family and its Holm-adjusted p, the verdict (reports.analysis)
INFERENCE = ["p_mcnemar", "test", "p", "family", "primary", "p_holm", "margin", "p_tost", "p_tost_holm", "verdict"]
COLUMNS = ["scale", "env", "method", "split", "ode_steps", "samples", "ood", "refine_steps", "encoder", "label",
           "reference", "reference_label", "seeds", "specs", "n_pairs", "rate", "rate_low", "rate_high", "reference_rate",
           "diff", "diff_low", "diff_high", "only_reference", "only_encoder", *INFERENCE]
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
               r.get("ood") or 0, r.get("refine_steps") or 0, operands(r), *_setup(r["run_dir"], cache))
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


def _pairs(ref_runs: dict, runs: dict, split: str, same_nodes: bool = True) -> tuple[list[tuple], int]:
    """((seed, spec, reference outcome, outcome), ...) over the (seed, specification) pairs both
    ``{seed: row}`` have evaluated, a specification's template and (``same_nodes``) node count
    agreeing; and the number of seeds paired."""
    agree = slice(1, 3 if same_nodes else 2)  # outcomes(): (satisfied, template, nodes)
    cells, seeds = [], 0
    for seed in sorted(set(ref_runs) & set(runs), key=str):
        a = outcomes(eval_csv(Path(ref_runs[seed]["run_dir"]) / ref_runs[seed]["results_file"]), split)
        b = outcomes(eval_csv(Path(runs[seed]["run_dir"]) / runs[seed]["results_file"]), split)
        common = [s for s in sorted(a.keys() & b.keys()) if a[s][agree] == b[s][agree]]
        seeds += bool(common)
        cells += [(seed, s, a[s][0], b[s][0]) for s in common]
    return cells, seeds


def matrix(cells: list[tuple], column: int) -> np.ndarray:
    """The values ``cell[column]`` of (seed, spec, ...) cells as a specifications x seeds matrix
    (rows: specifications in order, columns: seeds in order; ``NaN`` where a seed lacks one)."""
    specs = sorted({c[1] for c in cells})
    seeds = sorted({c[0] for c in cells}, key=str)
    row, col = {s: i for i, s in enumerate(specs)}, {s: j for j, s in enumerate(seeds)}
    m = np.full((len(specs), len(seeds)), np.nan)
    for c in cells:
        m[row[c[1]], col[c[0]]] = float(c[column])
    return m


def rate_interval(m: np.ndarray) -> tuple[float, float]:
    """A rate's 95% interval from its specifications x seeds outcomes: Wilson for one seed (a
    single run: independent specifications), the cluster bootstrap over specifications (and
    seeds, from three) for several (:func:`reports.stats.pooled_rate_interval`)."""
    if m.shape[1] == 1:
        return wilson(int(np.nansum(m)), int(np.sum(~np.isnan(m))))
    return pooled_rate_interval(m) or (None, None)


def _stats(cells: list[tuple], only: str) -> dict:
    """y's rate against x's on the same (seed, spec, x, y) cells: y's rate with its interval
    (:func:`rate_interval`), the difference y - x with its cluster bootstrap interval
    (specifications resampled with all their seeds), the discordant counts (``only_reference``,
    ``only``), the test of no difference (``p``: McNemar's exact for one seed, else a t test
    over the specifications' mean differences, ``test`` naming it; ``p_mcnemar``: McNemar on the
    pooled pairs, as if independent, for the record) and the TOST at the default margin
    (``p_tost``; :func:`reports.analysis.apply` sets the declared margin, Holm and the verdict)."""
    x, y = matrix(cells, 2), matrix(cells, 3)
    d = y - x
    diff, low, high = cluster_bootstrap(d)
    n, seeds = int(np.sum(~np.isnan(y))), y.shape[1]
    ci = rate_interval(y)
    pairs = [(a, b) for *_, a, b in cells]
    only_ref, only_y = sum(a and not b for a, b in pairs), sum(b and not a for a, b in pairs)
    mcnemar = mcnemar_exact(only_ref, only_y)
    return {"specs": y.shape[0], "n_pairs": n, "rate": float(np.nansum(y)) / n, "rate_low": ci[0], "rate_high": ci[1],
            "reference_rate": float(np.nansum(x)) / n, "diff": diff, "diff_low": low, "diff_high": high,
            "only_reference": only_ref, only: only_y, "p_mcnemar": mcnemar,
            "test": "mcnemar" if seeds == 1 else "cluster-t", "p": mcnemar if seeds == 1 else cluster_t(d),
            "margin": MARGIN, "p_tost": tost(d, MARGIN), "_diffs": d}


def compare(key: tuple, ref: str, ref_runs: dict, encoder: str, runs: dict) -> dict | None:
    """The paired record of one encoder against the reference (None without common pairs)."""
    scale, env, method, split, steps, samples, ood, refine = key[:8]
    cells, seeds = _pairs(ref_runs, runs, split)
    if not cells:
        return None
    first, first_ref = (min(r.values(), key=lambda r: str(r["seed"])) for r in (runs, ref_runs))
    return {"scale": scale, "env": env, "method": method, "split": split, "ode_steps": steps, "samples": samples,
            "ood": ood, "refine_steps": refine, "encoder": encoder, "label": strip_steps(first["label"]),
            "reference": ref, "reference_label": strip_steps(first_ref["label"]), "seeds": seeds,
            **_stats(cells, "only_encoder")}


ODE_COLUMNS = ["scale", "env", "label", "split", "samples", "ode_steps", "reference_steps", "seeds", "specs", "n_pairs",
               "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low", "diff_high",
               "only_reference", "only_steps", *INFERENCE]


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
            cells, seeds = _pairs(by_steps[most], by_steps[steps], split)
            if steps != most and cells:
                out.append({"scale": scale, "env": env, "label": label, "split": split, "samples": samples,
                            "ode_steps": steps, "reference_steps": most, "seeds": seeds,
                            **_stats(cells, "only_steps")})
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], r["label"], r["split"] != "val", r["ode_steps"]))


OOD_COLUMNS = ["scale", "env", "label", "method", "encoder", "split", "samples", "ode_steps", "ood", "reference_ood", "seeds", "specs", "n_pairs",
               "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low", "diff_high",
               "only_reference", "only_ood", *INFERENCE]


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
            cells, seeds = _pairs(by_k[0], by_k[k], split, same_nodes=False)
            if cells:
                first = next(iter(by_k[k].values()))
                out.append({"scale": scale, "env": env, "label": label, "method": first["method"],
                            "encoder": first["encoder"], "split": split, "samples": samples,
                            "ode_steps": steps, "ood": k, "reference_ood": 0, "seeds": seeds,
                            **_stats(cells, "only_ood")})
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], r["label"], r["split"] != "val", r["ode_steps"] or 0, r["ood"]))
