"""The OOD comparison between encoders: does an encoder lose more than the reference encoder
when the formulas grow (OOD k), on the same specifications?

:func:`reports.paired.ood` gives each series' own paired change from k = 0. Here each encoder
is set against the reference encoder (GCN where present) of its group (the groups of
:func:`reports.paired.paired`: scale, env, method, split, steps, samples, training settings
less the encoder, data seed), per OOD k > 0, on the (seed, specification) cells that all four
evaluations have (the encoder and the reference, each at k = 0 and at k; a specification's
template agreeing, and at k its node count too: the same grown formula). Two contrasts:

- ``interaction``: (encoder at k - encoder at 0) - (reference at k - reference at 0), per
  cell; its mean is the encoder's change minus the reference's (``change``,
  ``reference_change``). A specification the reference already fails at k = 0 cannot be lost
  by it, so a drop in the encoder's rate alone says little: this contrast is what "loses more
  than the reference" means.
- ``both solved at k = 0``: on the cells both encoders satisfy at k = 0, the encoder's rate at
  k against the reference's (their changes, both from 1).

Intervals: the cluster bootstrap over specifications (with all their seeds); ``p``: a t test
over the specifications' mean differences (interaction: its values are -2..2) or McNemar's
exact test (both solved, one seed); the TOST, family, Holm and verdict as every paired table
(:mod:`reports.analysis`). ``seeds_same_formulas``: whether the seeds' OOD formulas at k are
the same (the node counts of every specification agree across seeds; ``""`` for one seed):
where they are not, seeds pool different formulas.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reports.gather import eval_csv
from reports.paired import INFERENCE, _reference, _setup, _stats, matrix, outcomes
from reports.stats import MARGIN, cluster_bootstrap, cluster_t, tost
from reports.views import ENCODER_ORDER, ENV_ORDER, SCALE_ORDER, _index, learned, most_samples, operands, strip_steps

CONTRASTS = ("interaction", "both solved at k = 0")
COLUMNS = ["scale", "env", "method", "split", "ode_steps", "samples", "ood", "encoder", "label", "reference",
           "reference_label", "contrast", "seeds", "seeds_same_formulas", "specs", "n_pairs", "change",
           "reference_change", "rate", "rate_low", "rate_high", "reference_rate", "diff", "diff_low", "diff_high",
           *INFERENCE]


def _outcomes(row: dict) -> dict:
    return outcomes(eval_csv(Path(row["run_dir"]) / row["results_file"]), row["split"])


def _cells(ref: dict, enc: dict, k: int) -> tuple[list[tuple], int, str]:
    """((seed, spec, ref at 0, ref at k, enc at 0, enc at k), ...), the seeds used, and
    whether the seeds' formulas at k agree (``ref``/``enc``: k -> seed -> row)."""
    cells, seeds, nodes = [], 0, {}
    for seed in sorted(set(ref[0]) & set(ref[k]) & set(enc[0]) & set(enc[k]), key=str):
        r0, rk, e0, ek = (_outcomes(by[kk][seed]) for by, kk in ((ref, 0), (ref, k), (enc, 0), (enc, k)))
        common = [s for s in sorted(r0.keys() & rk.keys() & e0.keys() & ek.keys())
                  if r0[s][1] == rk[s][1] == e0[s][1] == ek[s][1] and rk[s][2] == ek[s][2]]
        seeds += bool(common)
        cells += [(seed, s, r0[s][0], rk[s][0], e0[s][0], ek[s][0]) for s in common]
        for s in common:
            nodes.setdefault(s, set()).add(rk[s][2])
    same = "" if seeds < 2 else ("yes" if all(len(v) == 1 for v in nodes.values()) else "no")
    return cells, seeds, same


def _interaction(cells: list[tuple]) -> dict:
    r0, rk, e0, ek = (matrix(cells, i) for i in (2, 3, 4, 5))
    d = (ek - e0) - (rk - r0)
    diff, low, high = cluster_bootstrap(d)
    n = int(np.sum(~np.isnan(d)))
    return {"specs": d.shape[0], "n_pairs": n, "change": float(np.nanmean(ek - e0)),
            "reference_change": float(np.nanmean(rk - r0)), "rate": float(np.nanmean(ek)), "rate_low": None,
            "rate_high": None, "reference_rate": float(np.nanmean(rk)), "diff": diff, "diff_low": low,
            "diff_high": high, "p_mcnemar": None, "test": "cluster-t", "p": cluster_t(d), "margin": MARGIN,
            "p_tost": tost(d, MARGIN), "_diffs": d}


def _both_solved(cells: list[tuple]) -> dict | None:
    kept = [(seed, s, rk, ek) for seed, s, r0, rk, e0, ek in cells if r0 and e0]
    if not kept:
        return None
    record = _stats(kept, "only_encoder")
    record.pop("only_encoder")
    record.pop("only_reference")
    return {**record, "change": record["rate"] - 1.0, "reference_change": record["reference_rate"] - 1.0}


def interactions(rows: list[dict]) -> list[dict]:
    """Per group, encoder other than the reference and OOD k > 0: one record (:data:`COLUMNS`)
    per contrast (:data:`CONTRASTS`); refined plans are left out."""
    rows = [r for r in most_samples(rows) if learned(r) and not r.get("refine_steps") and r["metric"] == "satisfaction"]
    cache: dict = {}
    groups: dict[tuple, dict[str, dict[int, dict]]] = {}
    for r in sorted(rows, key=lambda r: (r["run_dir"], r["results_file"])):
        key = (r.get("scale") or "", r["env"], r["method"], r["split"], r.get("ode_steps"), r.get("samples"),
               operands(r), *_setup(r["run_dir"], cache))
        by_k = groups.setdefault(key, {}).setdefault(r["encoder"], {})
        by_k.setdefault(r.get("ood") or 0, {}).setdefault(r["seed"], r)
    out = []
    for key, by_encoder in groups.items():
        if len(by_encoder) < 2:
            continue
        ref = _reference(by_encoder)
        if 0 not in by_encoder[ref]:
            continue
        for encoder in sorted(by_encoder, key=lambda e: (_index(ENCODER_ORDER, e), e)):
            enc = by_encoder[encoder]
            if encoder == ref or 0 not in enc:
                continue
            for k in sorted((set(enc) & set(by_encoder[ref])) - {0}):
                cells, seeds, same = _cells(by_encoder[ref], enc, k)
                if not cells:
                    continue
                head = {"scale": key[0], "env": key[1], "method": key[2], "split": key[3], "ode_steps": key[4],
                        "samples": key[5], "ood": k, "encoder": encoder,
                        "label": strip_steps(next(iter(enc[k].values()))["label"]), "reference": ref,
                        "reference_label": strip_steps(next(iter(by_encoder[ref][k].values()))["label"]),
                        "seeds": seeds, "seeds_same_formulas": same}
                out.append({**head, "contrast": CONTRASTS[0], **_interaction(cells)})
                both = _both_solved(cells)
                if both:
                    out.append({**head, "contrast": CONTRASTS[1], **both})
    return sorted(out, key=lambda r: (_index(SCALE_ORDER, r["scale"]), r["scale"], _index(ENV_ORDER, r["env"]),
                                      r["env"], r["method"], r["split"] != "val", r["ode_steps"] or 0,
                                      _index(ENCODER_ORDER, r["encoder"]), r["label"], r["ood"],
                                      CONTRASTS.index(r["contrast"])))
