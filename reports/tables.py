"""Markdown tables of the figures' records (see :mod:`reports.views`), ours beside the paper's.
Rates are printed with their 95% interval, ``0.600 [0.39, 0.78]`` (Wilson for a single run, the
cluster bootstrap over specifications for pooled repeats), where the counts are known; n as
specifications x repeats where repeats are pooled."""

from __future__ import annotations

from pathlib import PurePath

from reports.paper import ENVS, HEADLINE, METHODS

FAST = "Fast (TeLoGraF, 10 steps)"  # the paper's column name, and what it is
from reports.views import TEMPLATES


def fmt(x, spec: str = ".3f") -> str:
    return "–" if x is None else format(x, spec)


def rate_text(r: dict, name: str, n: bool = False) -> str:
    """A record's rate ``name`` with its interval (``name_ci``), and ``, n=N`` with ``n``."""
    value, ci, trials = r.get(name), r.get(f"{name}_ci"), r.get(f"{name}_n")
    if value is None:
        return "–"
    text = f"{value:.3f}" + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")
    return text + (f", n={n_text(r, name)}" if n and trials else "")


def n_text(r: dict, name: str) -> str:
    """A rate's n: ``256`` for a single run, ``256 x 2`` (specifications x repeats) pooled."""
    shape, trials = r.get(f"{name}_shape"), r.get(f"{name}_n")
    if shape and shape[1] > 1:
        return f"{shape[0]} x {shape[1]}"
    return "–" if not trials else str(trials)


def paper_text(cell: tuple[float, float] | None) -> str:
    """``(0.95, 4.9)`` -> ``"0.95 / 4.9 s"``."""
    return "–" if cell is None else f"{cell[0]:.2f} / {cell[1]:g} s"


def markdown(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def main_table(records: list[dict]) -> str:
    """env x label: val / train satisfaction, median seconds per spec, the paper's cell; the
    reference code's scoring (``satisfaction_paper``) and the encoder's parameter count where
    some results file records them."""
    scored = any(r.get("val_paper") is not None for r in records)
    counted = any(r.get("encoder_parameters") is not None for r in records)
    return markdown(
        ["env", "method", "paper name", "val satisfaction [95% CI]", "val n", "train satisfaction [95% CI]",
         "val sat. (predicted states)", *(["val sat. (paper's scoring)"] if scored else []),
         *(["encoder parameters"] if counted else []), "median s/spec (val)", "val results",
         "paper: val sat. / s (GPU)"],
        [[r["env"], r["label"], r["paper_method"] or "–", rate_text(r, "val"), n_text(r, "val"),
          rate_text(r, "train"), rate_text(r, "val_predicted"), *([rate_text(r, "val_paper")] if scored else []),
          *([fmt(r.get("encoder_parameters"), ",d")] if counted else []), fmt(r["seconds_median"]), r["n_val"],
          paper_text(r["paper"])] for r in records])


def best_per_cell(records: list[dict], column: str = "paper_method") -> dict[tuple, dict]:
    """(paper env, paper method) -> our record for it with the most val results (then first);
    ``column="paper_variant"``: the runs on another network that stand for the method."""
    out: dict[tuple, dict] = {}
    for r in records:
        key = (ENVS.get(str(r["env"]).lower()), r.get(column))
        if r.get(column) and r["val"] is not None and (key not in out or r["n_val"] > out[key]["n_val"]):
            out[key] = r
    return out


def comparable(r: dict) -> bool:
    """Whether a record stands beside the paper's number as its equal: a run at ``scale=paper``,
    or a classical method (it trains nothing, so it has no scale)."""
    return r.get("scale") in ("paper", "", None)


def _ours(r: dict, bold: bool = False) -> str:
    """``0.61 / 0.79 s [0.56, 0.65] n=512``, the rate and time in bold with ``bold``."""
    ci, n, value = r.get("val_ci"), r.get("val_n"), f"{r['val']:.2f} / {fmt(r['seconds_median'], '.2g')} s"
    return "".join([f"**{value}**" if bold else value, f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "",
                    f" n={n_text(r, 'val')}" if n else ""])


def _deviations(r: dict) -> str:
    """`` (64 knots, states only, feasible plan)`` for a record with declared deviations, else ``""``."""
    return f" ({r['deviations']})" if r.get("deviations") else ""


def paper_matrix(records: list[dict]) -> str:
    """The paper's layout (env rows, method columns): ours, then the paper's, per cell. Ours is
    bold only where :func:`comparable`; other runs are named by their scale, runs on another
    network (only where no run on the paper's fills the cell) also by their method and label;
    all carry their interval and n."""
    ours, variants = best_per_cell(records), best_per_cell(records, "paper_variant")
    unlike = best_per_cell(records, "paper_column")  # runs not sampled as the paper samples
    rows = []
    for env in ENVS.values():
        row = [env]
        for m in METHODS:
            mine, variant, paper = ours.get((env, m)), variants.get((env, m)), HEADLINE.get((env, m))
            other = unlike.get((env, m))
            if mine and comparable(mine):
                row.append(f"{_ours(mine, bold=True)} (paper {paper_text(paper)})")
            elif mine:
                row.append(f"{_ours(mine)} at scale={mine['scale']} (paper {paper_text(paper)})")
            elif variant:
                row.append(f"{_ours(variant)}: {variant['label']}, `{variant['method']}`{_deviations(variant)} "
                           f"at scale={variant['scale']} (paper {paper_text(paper)})")
            elif other and paper:
                row.append(f"not evaluated as the paper does ({other['paper_mismatch']}; ours {_ours(other)}: "
                           f"{other['label']}) (paper {paper_text(paper)})")
            else:
                row.append(f"not run (paper {paper_text(paper)})" if paper else "–")
        rows.append(row)
    return markdown(["env", *(FAST if m == "Fast" else m for m in METHODS)], rows)


def missing_cells(records: list[dict]) -> list[str]:
    """The paper's (env, method) cells we have no val result for, as ``"Panda: CTG (paper ...)"``;
    ``; only on another network`` where runs on another network stand for it (``; only with
    declared deviations`` where runs on the paper's network with knots, states only or the
    feasible plan do)."""
    ours, variants = best_per_cell(records), best_per_cell(records, "paper_variant")
    unlike = best_per_cell(records, "paper_column")

    def why(env: str, m: str) -> str:
        if (env, m) in variants:
            r = variants[env, m]
            how = "only on another network" if "-" in r["method"] else "only with declared deviations"
            return f"; {how}: {r['method']}{_deviations(r)})"
        if (env, m) in unlike:
            return f"; not evaluated as the paper does: {unlike[env, m]['paper_mismatch']})"
        return ")"

    return [f"{env}: {m} (paper {paper_text(HEADLINE[env, m])}" + why(env, m)
            for env in ENVS.values() for m in METHODS if (env, m) in HEADLINE and (env, m) not in ours]


def encoders_table(records: list[dict]) -> str:
    """Per encoder: train and val satisfaction, n, and its parameter count where recorded."""
    counted = any(r.get("encoder_parameters") is not None for r in records)
    return markdown(["env", "backbone", "ODE steps", "encoder", *(["parameters"] if counted else []),
                     "train satisfaction [95% CI]", "val satisfaction [95% CI]", "val n"],
                    [[r["env"], r["backbone"], r["ode_steps"], r["series"],
                      *([fmt(r.get("encoder_parameters"), ",d")] if counted else []), rate_text(r, "train"),
                      rate_text(r, "val"), n_text(r, "val")] for r in records])


def _p(x) -> str:
    return "–" if x is None else (f"{x:.3f}" if x >= 0.001 else f"{x:.1e}")


def _diff(r: dict) -> str:
    text = f"{r['diff']:+.3f}"
    return text + (f" [{r['diff_low']:+.2f}, {r['diff_high']:+.2f}]" if r["diff_low"] is not None else "")


def _paired_rate(r: dict) -> str:
    if r.get("rate_low") is None:
        return f"{r['rate']:.3f}"
    return f"{r['rate']:.3f} [{r['rate_low']:.2f}, {r['rate_high']:.2f}]"


INFERENCE_HEADERS = ["p (test)", "family", "p Holm", "TOST p Holm", "verdict"]


def _n(r: dict) -> str:
    """``n pairs`` as specifications x seeds: ``256 x 2``."""
    seeds = r.get("seeds") or 1
    specs = r.get("specs")
    return f"{specs} x {seeds}" if specs and specs * seeds == r["n_pairs"] else str(r["n_pairs"])


def _inference(r: dict) -> list[str]:
    """The test's p (and which: McNemar for one seed, a t test over specifications for several),
    the family, the Holm-adjusted p, the TOST's, the verdict (**bold**: the primary endpoint)."""
    test = {"mcnemar": "McNemar", "cluster-t": "cluster t"}.get(r.get("test"), r.get("test") or "")
    verdict = r.get("verdict") or "–"
    return [f"{_p(r.get('p'))} ({test})" if test else _p(r.get("p")), r.get("family") or "–", _p(r.get("p_holm")),
            _p(r.get("p_tost_holm")), f"**{verdict} (primary)**" if r.get("primary") else verdict]


def paired_table(records: list[dict]) -> str:
    """The paired encoder comparison (:mod:`reports.paired`), one row per encoder and setting."""
    return markdown(["scale", "env", "method", "split", "ODE steps", "OOD k", "encoder", "vs",
                     "n (specs x seeds)", "rate [95% CI]", "reference rate", "diff vs reference [95% CI]",
                     "discordant (reference only / encoder only)", *INFERENCE_HEADERS],
                    [[r["scale"] or "–", r["env"], r["method"], r["split"], fmt(r["ode_steps"], "d"), r["ood"],
                      r["label"], r["reference_label"], _n(r), _paired_rate(r),
                      fmt(r["reference_rate"]), _diff(r), f"{r['only_reference']} / {r['only_encoder']}",
                      *_inference(r)] for r in records])


def methods_paired_table(records: list[dict]) -> str:
    """Every method of an env against gcn + flow (:mod:`reports.paired_methods`)."""
    return markdown(["scale", "env", "split", "method", "ODE steps", "vs", "n (specs x seeds)", "rate [95% CI]",
                     "gcn + flow rate", "diff [95% CI]", "discordant (gcn + flow only / method only)",
                     *INFERENCE_HEADERS],
                    [[r["scale"] or "–", r["env"], r["split"], r["label"], fmt(r["ode_steps"], "d"),
                      r["reference_label"], _n(r), _paired_rate(r), fmt(r["reference_rate"]),
                      _diff(r), f"{r['only_reference']} / {r['only_method']}", *_inference(r)]
                     for r in records])


def ode_paired_table(records: list[dict]) -> str:
    """Each ODE step count against its series' most (:func:`reports.paired.ode_steps`)."""
    return markdown(["scale", "env", "method", "split", "ODE steps", "vs", "n (specs x seeds)", "rate [95% CI]",
                     "rate at the most steps", "diff [95% CI]", "discordant (most steps only / these only)",
                     *INFERENCE_HEADERS],
                    [[r["scale"] or "–", r["env"], r["label"], r["split"], r["ode_steps"], r["reference_steps"],
                      _n(r), _paired_rate(r), fmt(r["reference_rate"]), _diff(r),
                      f"{r['only_reference']} / {r['only_steps']}", *_inference(r)] for r in records])


def ood_paired_table(records: list[dict]) -> str:
    """Each OOD k against its series' k = 0 (:func:`reports.paired.ood`)."""
    return markdown(["scale", "env", "method", "split", "ODE steps", "OOD k", "vs k", "n (specs x seeds)",
                     "rate [95% CI]", "rate at k = 0", "diff [95% CI]", "discordant (k = 0 only / k only)",
                     *INFERENCE_HEADERS],
                    [[r["scale"] or "–", r["env"], r["label"], r["split"], fmt(r["ode_steps"], "d"), r["ood"],
                      r["reference_ood"], _n(r), _paired_rate(r), fmt(r["reference_rate"]),
                      _diff(r), f"{r['only_reference']} / {r['only_ood']}", *_inference(r)] for r in records])


def ood_interaction_table(records: list[dict]) -> str:
    """Each encoder's OOD change against the reference encoder's (:mod:`reports.paired_ood`)."""
    return markdown(["scale", "env", "split", "ODE steps", "OOD k", "encoder", "vs", "contrast", "n (specs x seeds)",
                     "seeds' formulas alike", "encoder's change", "reference's change", "diff [95% CI]",
                     *INFERENCE_HEADERS],
                    [[r["scale"] or "–", r["env"], r["split"], fmt(r["ode_steps"], "d"), r["ood"], r["label"],
                      r["reference_label"], r["contrast"], _n(r), r.get("seeds_same_formulas") or "–",
                      f"{r['change']:+.3f}", f"{r['reference_change']:+.3f}", _diff(r), *_inference(r)]
                     for r in records])


def templates_table(records: list[dict]) -> str:
    return markdown(["env", "method", *("I single", "II multi", "III sequential", "IV partial")],
                    [[r["env"], r["label"], *(rate_text(r, t, n=True) for t in TEMPLATES)] for r in records])


def ode_table(records: list[dict]) -> str:
    return markdown(["env", "method", "ODE steps", "train satisfaction [95% CI]", "val satisfaction [95% CI]",
                     "paper: train / val"],
                    [[r["env"], r["series"], r["ode_steps"], rate_text(r, "train"), rate_text(r, "val"),
                      "–" if r["paper"] is None else f"{r['paper'][0]:.2f} / {r['paper'][1]:.2f}"] for r in records])


def ood_table(records: list[dict]) -> str:
    return markdown(["env", "method", "OOD k", "mean nodes per spec", "val satisfaction [95% CI]", "val n"],
                    [[r["env"], r["label"], r["ood"], fmt(r["nodes_mean"], ".1f"), rate_text(r, "val"),
                      n_text(r, "val")] for r in records])


def all_specs_table(records: list[dict]) -> str:
    return markdown(["env", "method", "split", "all specifications [95% CI]", "n", "with a demonstration [95% CI]", "n"],
                    [[r["env"], r["label"], r["split"], rate_text(r, "all"), n_text(r, "all"),
                      rate_text(r, "solved"), n_text(r, "solved")] for r in records])


def scenes_table(records: list[dict]) -> str:
    """The scenes' specifications, under the run's folder name (as the figure's title names it:
    the full path is the machine's that planned them)."""
    run = f"Run: `{PurePath(records[0]['run']).name}`\n\n" if records else ""
    return run + markdown(["spec", "template", "best robustness", "satisfied", "formula"],
                    [[r["spec"], r["template"], fmt(r["best_rho"]), "yes" if r["satisfied"] else "no",
                      f"`{r['formula']}`"] for r in records])


def see_above(records: list[dict]) -> str:
    """A figure that draws the numbers of the table before it (templates_bars: the templates')."""
    return ""


def curves_table(records: list[dict]) -> str:
    """One row per run of the learning curves: its last losses and its best val loss."""
    def last(losses: dict) -> str:
        return f"{losses[max(losses)]:.4g} (epoch {max(losses)})" if losses else "–"

    def best(losses: dict) -> str:
        if not losses:
            return "–"
        epoch = min(losses, key=losses.get)
        return f"{losses[epoch]:.4g} (epoch {epoch})"

    return markdown(["sweep / folder", "env", "method", "seed", "run", "epochs", "last train loss", "last val loss",
                     "best val loss"],
                    [[r["group"], r["env"], r["label"], fmt(r["seed"], "d"), f"`{r['run']}`",
                      len(set(r["train"]) | set(r["val"])), last(r["train"]), last(r["val"]), best(r["val"])]
                     for r in records])


def satisfaction_curves_table(records: list[dict]) -> str:
    """One row per (run, split, epoch) of the satisfaction curves, with the 95% interval."""
    rows = []
    for r in records:
        for split in ("train", "val"):
            for epoch, (value, ci, n) in r.get(split, {}).items():
                rows.append([r["group"], r["env"], r["label"], f"`{r['run']}`", split, epoch,
                             f"{value:.3f} [{ci[0]:.2f}, {ci[1]:.2f}]", n])
    return markdown(["sweep / folder", "env", "method", "run", "split", "epochs", "satisfaction", "n"], rows)
