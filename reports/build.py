"""``ablate report``: gather a runs root, write the tidy table, the figures and ``report.md``.

Output folder (default ``<runs root>/../report``)::

    table.csv            the tidy table (reports.gather.COLUMNS), every scale; table.parquet too
                         with pyarrow
    paired.csv           the paired encoder comparison (reports.paired.COLUMNS)
    paired_methods.csv   every method of an env against gcn + flow, paired (reports.paired_methods.COLUMNS)
    paired_ode_steps.csv each ODE step count against its series' most, paired (reports.paired.ODE_COLUMNS)
    paired_ood.csv       each OOD k against its series' k = 0, paired (reports.paired.OOD_COLUMNS)
    paired_ood_interaction.csv  each encoder's OOD change against the reference encoder's, and on
                         the specifications both solved at k = 0 (reports.paired_ood.COLUMNS)
                         (every paired csv ends with reports.paired.INFERENCE: the test, its
                         family's Holm-adjusted p, the TOST and the verdict, reports.analysis)
    figures/<name>.pdf   and .png, one per figure (reports.figures, a module each), learning_curves from the
                         runs' logs/metrics.csv
    report.md            figures, their data as tables, the paired encoder comparison, the
                         paper's numbers beside ours, evaluations over every specification
                         (eval.specs=all, figure all_specs) beside the solved ones, and what
                         is not run yet

The figures and paired tables score one set of specifications (reports.views.figure_specs):
the analysis file's ``specs`` where declared, else the set more (run, split) evaluations scored
(``eval.specs=all``, the studies' default, on a tie), else the solved-only view; report.md and
every figure's title say which.

Scales are never mixed: each figure is drawn from the runs of one scale (and the classical
methods, which have none): ``scale`` where given (``ablate report --scale cpu``), else the
largest scale present that gives the figure data (paper, then study, then cpu, then smoke).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from ablate.naming import ablate_home
from reports import analysis, figures, paired, paired_methods, paired_ood, tables, views
from reports.figures import Drawn
from reports.gather import gather, write_table
from reports.io import write_csv, write_text

SECTIONS = {  # figure -> (title, what it shows, table of its records)
    "main_comparison": ("Main comparison", ("Val satisfaction and runtime per specification, per environment "
                        "and method (paper Fig. 2): satisfaction with its 95% interval (Wilson for a single run, a "
                        "bootstrap over specifications where seeds are pooled) and n (specifications, x seeds where "
                        "pooled) on each bar; runtime as the median with its interquartile range over the "
                        "specifications, on the hardware the analysis file declares; red ticks: the paper's numbers "
                        "(its GPU); hollow red circles: the paper's number for the method a run on another network "
                        "stands in for. Method names and colours are the same in every figure."),
                        tables.main_table),
    "encoders": ("Encoders", ("Each encoder's paired difference in satisfaction from the reference encoder (GCN), "
                 "a point with its 95% interval clustered by specification (each resampled with all its seeds), "
                 "one panel per env and protocol (split, method, steps); grey: the +-0.05 equivalence margin. "
                 "The per-encoder rates follow; the tests are in the paired table below."), tables.encoders_table),
    "templates_bars": ("Templates", ("Val satisfaction per template (I single, II multi, III sequential, IV "
                       "partial order) as grouped bars, one per method with its 95% interval and n (a zero rate is "
                       "a bar of no height under its interval); a hatched bar is a variant of the method of its "
                       "colour (sampled at other steps than the method's own, or another sweep's setting)."), tables.templates_table),
    "ode_steps": ("ODE steps", ("Satisfaction against sampling steps (val solid, train dashed); crosses: "
                  "the paper's Dubins TeLoGraF (train 0.97 / val 0.45 at 100 steps, 0.94 / 0.34 at 2)."),
                  tables.ode_table),
    "ood": ("Out-of-distribution specifications", ("Left: each series' paired change in val satisfaction from "
            "k = 0 against OOD k (k deep copies of random and/or children: the meaning unchanged), with its 95% "
            "interval clustered by specification; right: each encoder's change minus the reference encoder's (the "
            "interaction), same intervals. Every series sits at the same k, offset a little for legibility. The "
            "rates and formula sizes per k follow."), tables.ood_table),
    "learning_curves": ("Learning curves", ("Train (dashed) and val (solid) loss per epoch of every trained run, "
                        "from its `logs/metrics.csv` (the Lightning CSV log `ablate fit` writes), one panel per sweep, "
                        "env and loss (DDPM's noise-prediction loss and flow matching's are different numbers), runs overlaid, one colour per method (seeds share it); rows without an epoch and "
                        "non-finite losses are left out."), tables.curves_table),
    "satisfaction_curves": ("Satisfaction against epochs", (
        "Satisfaction of the runs whose learning-curve snapshots were evaluated (`trainer.snapshot_every_n_epochs`, "
        "`ablate eval run=DIR checkpoint=epoch-NNNN`), train dashed (squares) and val solid (circles) with 95% Wilson error bars, the "
        "final weights at the run's last epoch; these evaluations appear in no other figure."),
        tables.satisfaction_curves_table),
    "all_specs": ("Every specification, solved by the data generator or not", (
        "Runs evaluated with `eval.specs=all` score the first specifications of a split whether the data "
        "generator's solver (gradient descent like Grad) solved them or not, each from its own start (the "
        "solver's first); `eval.specs=solved` scores only those with a demonstration, each from its best "
        "demonstration's start. Both rates of the same runs (of the same method where those runs have none: a "
        "classical sweep of its own); 95% Wilson intervals, n pooled over repeats. The two are different "
        "specifications and starts, so they are not paired."), tables.all_specs_table),
    "scenes": ("Example scenes", ("Val specifications of one trained run with their best planned trajectories "
               "(goals green, obstacles red; mazes: the executed path dashed black), from the run's "
               "`scenes*.json` (made by `ablate eval run=DIR scenes=8`; the report plans nothing)."),
               tables.scenes_table),
}


@dataclass
class Built:
    root: Path
    out: Path
    table: list[Path]  # table.csv (and table.parquet)
    report: Path
    figures: list[Drawn]
    n_results: int
    problems: list[str] = field(default_factory=list)  # unreadable results files
    paired: list[dict] = field(default_factory=list)  # reports.paired records
    scale: str | None = None  # the scale asked for (None: each figure's largest)
    scales: list[str] = field(default_factory=list)  # the scales under the root, largest first
    ode_pairs: list[dict] = field(default_factory=list)  # reports.paired.ode_steps records
    ood_pairs: list[dict] = field(default_factory=list)  # reports.paired.ood records
    method_pairs: list[dict] = field(default_factory=list)  # reports.paired_methods records
    ood_interactions: list[dict] = field(default_factory=list)  # reports.paired_ood records
    declared: analysis.Analysis = field(default_factory=analysis.Analysis)  # the declared comparisons
    specs: str = "solved"  # the specifications the figures and paired tables score (eval.specs)


def default_root() -> Path:
    return ablate_home() / "runs"


def build(root: Path | None = None, out: Path | None = None, scenes_file: Path | None = None,
          scenes: bool = True, scale: str | None = None, analysis_file: Path | None = None) -> Built:
    """Everything under ``root`` (default ``$ABLATE_HOME/runs``) into ``out``. The example
    scenes are drawn from ``scenes_file`` (a scenes file or a run folder), else from the newest
    ``scenes*.json`` under ``root`` (:func:`reports.figures.scenes`); ``scenes=False`` skips them.
    ``scale`` keeps the runs of that scale only (and the classical methods) in the figures and
    the paired comparison; by default each figure shows its largest scale with data, the paired
    comparison every scale, each pair within one. The declared comparisons (families, primary
    endpoint, margins: :mod:`reports.analysis`) are read from ``analysis_file``, else from
    ``<root>/analysis.yaml`` where present."""
    root = Path(root) if root else default_root()
    declared = analysis.load(analysis.find(root, analysis_file))  # a bad file fails before any work
    gathered = gather(root)
    out = Path(out) if out else root.resolve().parent / "report"
    if scenes_file and not Path(scenes_file).exists():
        raise FileNotFoundError(f"{scenes_file}: no such scenes file or run folder (--scenes)")
    present = views.scales(gathered.rows)
    if scale is not None and scale not in present:
        raise ValueError(f"--scale {scale}: no run at that scale under {root} "
                         f"(scales there: {', '.join(present) or 'none, classical methods only'})")
    table = write_table(gathered.rows, out)
    specs = views.figure_specs(gathered.rows, declared.specs)  # the figures' specifications
    rows = views.with_specs(gathered.rows, specs)  # the other set is in the all_specs section only
    at = views.at_scale(rows, scale)
    pairs, ode_pairs, ood_pairs = paired.paired(at), paired.ode_steps(at), paired.ood(at)
    method_pairs, interactions = paired_methods.methods(at), paired_ood.interactions(at)
    analysis.apply({"encoders": pairs, "methods": method_pairs, "ode_steps": ode_pairs, "ood": ood_pairs,
                    "ood_interaction": interactions}, declared)
    for name, columns, records in (("paired.csv", paired.COLUMNS, pairs),
                                   ("paired_ode_steps.csv", paired.ODE_COLUMNS, ode_pairs),
                                   ("paired_ood.csv", paired.OOD_COLUMNS, ood_pairs),
                                   ("paired_ood_interaction.csv", paired_ood.COLUMNS, interactions),
                                   ("paired_methods.csv", paired_methods.COLUMNS, method_pairs)):
        table.append(write_csv(out / name, columns, records))
    folder = out / "figures"
    candidates = [scale] if scale else (present or [None])
    draws = {**figures.FIGURES, "main_comparison": partial(figures.main_comparison, hardware=declared.hardware)}
    drawn = [at_largest_scale(draw, rows, folder, candidates) for draw in draws.values()]
    drawn.append(at_largest_scale(figures.all_specs, gathered.rows, folder, candidates))  # its own protocol
    if scenes:
        drawn.append(figures.scenes(root, folder, scenes_file))
    else:
        drawn.append(Drawn("scenes", None, "not drawn (--no-scenes)"))
    built = Built(root, out, table, out / "report.md", drawn, len(gathered.files), gathered.problems,
                  pairs, scale, present, ode_pairs, ood_pairs, method_pairs, interactions, declared, specs)
    write_text(built.report, render(built, rows))
    return built


def at_largest_scale(draw, rows: list[dict], folder: Path, scales: list[str | None]) -> Drawn:
    """``draw`` at the first of ``scales`` (largest first) that gives it data (the last one's
    reason where none does); the Drawn says its scale."""
    for scale in scales:
        drawn = draw(views.at_scale(rows, scale), folder)
        if drawn.paths is not None or scale == scales[-1]:
            drawn.scale = scale
            return drawn
    raise ValueError("no scale to draw at")  # unreachable: scales is never empty


INFERENCE = (
    "n: specifications x seeds. A seed repeats the specifications, it does not add new ones, so the "
    "unit of resampling and testing is the specification: diff's 95% interval is a percentile bootstrap "
    "over specifications, each resampled with all its seeds (and the seeds resampled too where there are "
    "three or more; 9999 resamples, seed 0); a rate's interval is Wilson's for a single run and this "
    "bootstrap where seeds are pooled. p: McNemar's exact test for a single seed, else a t test over the "
    "specifications' mean differences (`cluster t`); the csv also keeps `p_mcnemar`, McNemar on the pooled "
    "pairs as if they were independent, for the record only. Holm: within the test's family (declared in "
    "the analysis file, else one family per table, `<table> (undeclared)`). TOST: the two one-sided t tests "
    "of equivalence within the margin (+-0.05 unless declared), Holm-adjusted in the same family. Verdict: "
    "`higher` or `lower` where the Holm-adjusted p < 0.05, else `equivalent within +-m` where the adjusted "
    "TOST p < 0.05, else `inconclusive`; the primary endpoint is in bold.")

PAIRED = ("Encoders, paired", (
    "Every encoder against the reference encoder (GCN where present) on the same specifications, per "
    "scale, env, method, split and evaluation setting, from the runs' eval csv files (also in "
    "[`paired.csv`](paired.csv)). Each (seed, specification) evaluated by both the encoder's and the "
    "reference's run of that seed is one paired observation. Rate: the encoder's; reference rate: the "
    "reference's on the same pairs; diff: encoder - reference. " + INFERENCE))


ODE_PAIRED = (
    "### Paired against the most steps\n\nEach step count against the same series' most steps on the same "
    "(seed, specification) pairs (also in [`paired_ode_steps.csv`](paired_ode_steps.csv)): diff = these steps - "
    "the most. " + INFERENCE)


METHODS_PAIRED = (
    "### Paired against gcn + flow\n\nEvery method of an env against GCN + flow matching at 10 ODE steps (the "
    "paper's TeLoGraF Fast; of several such runs, the label with the most seeds) on the same (seed, specification) "
    "pairs of the same dataset (also in [`paired_methods.csv`](paired_methods.csv)); a classical method, "
    "which has no scale, is paired with the reference of each scale. Diff = the method - gcn + flow. " + INFERENCE)


OOD_PAIRED = (
    "### Paired against k = 0\n\nEach OOD k against the same series' k = 0 on the same (seed, specification) "
    "pairs, the formula grown by the duplication and its meaning unchanged (also in [`paired_ood.csv`](paired_ood.csv)): "
    "diff = at k - at 0. " + INFERENCE)


OOD_INTERACTION = (
    "### Against the reference encoder's change\n\nAn encoder's drop at k says little alone: a specification the "
    "reference encoder already fails at k = 0 cannot be lost by it. Per k, on the (seed, specification) cells "
    "that the encoder and the reference evaluated at k = 0 and at k (the same grown formula at k): "
    "`interaction` = (encoder at k - encoder at 0) - (reference at k - reference at 0); `both solved at k = 0` = "
    "the encoder's rate at k - the reference's, on the cells both satisfied at k = 0 (also in "
    "[`paired_ood_interaction.csv`](paired_ood_interaction.csv)). Seeds' formulas alike: `no` where the seeds "
    "were evaluated on different OOD formulas (variants drawn with the training seed), so pooling them mixes "
    "formulas. " + INFERENCE)


def analysis_section(built: Built) -> str:
    """What the analysis file declares (or that it declares nothing)."""
    declared = built.declared
    if declared.path is None:
        return ("## Declared comparisons\n\nNo analysis file (`analysis.yaml` in the runs root, or "
                "`--analysis FILE`): every paired table is one exploratory family, Holm within it, margin "
                f"+-{declared.margin:g}.\n")
    lines = [f"## Declared comparisons\n\nFrom `{declared.path.name}` (default margin +-{declared.margin:g}); a "
             "paired row takes the first declaration it matches, the others form one exploratory family per "
             "table.\n"]
    rows = [[c.family, c.table, c.reference or "any", ", ".join(c.compared) if c.compared else "any",
             ", ".join(f"{k}={v}" for k, v in c.where.items()) or "–", f"+-{c.margin:g}", "yes" if c.primary else "",
             sum(r.get("family") == c.family for r in _all_pairs(built))] for c in declared.comparisons]
    lines.append(tables.markdown(["family", "table", "reference", "compared", "where", "margin", "primary",
                                  "tests in the family"], rows))
    return "\n".join(lines)


def _all_pairs(built: Built) -> list[dict]:
    return built.paired + built.method_pairs + built.ode_pairs + built.ood_pairs + built.ood_interactions


def render(built: Built, rows: list[dict]) -> str:
    """The text of ``report.md`` (``rows``: the figures' rows, ``eval.specs=built.specs``)."""
    from reports.views import main

    headline = main(rows)
    scales = ", ".join(built.scales) or "none (classical methods only)"
    parts = [
        "# ablate report\n",
        (f"{built.n_results} results files under `{built.root}`; every number is in "
         f"[`{built.table[0].name}`]({built.table[0].name}) (one row per results file, split and metric, "
         "every scale). "
         "Paper numbers are TeLoGraF (ICML 2025) Fig. 2: val satisfaction / seconds per specification on "
         "a GPU; ours are from the machines these runs ran on. Repeats of a method (seeds, repeated "
         "evaluations) are pooled (satisfied specifications over specifications evaluated: their mean "
         "when they evaluate equally many), but a run evaluated with several sample counts counts with its "
         "largest; the main comparison and the templates use OOD-free results at 10 and 100 ODE steps. "
         "Rates carry their 95% Wilson score interval [low, high]; n is the number of specification "
         "evaluations a rate is over (summed over repeats).\n"),
        (f"**Specifications: {views.SPEC_SETS[built.specs]}** (`eval.specs={built.specs}`"
         + (", as the analysis file declares" if built.declared.specs else
            ", the default: the set that more evaluations scored, every specification on a tie")
         + "): every figure and paired table but the last section's scores these; "
         + ("a solved-only view leaves out the specifications the data generator could not solve, which "
            "flatters every method (the last section gives both rates). " if built.specs == "solved" else
            "the last section gives the solved-only rates beside them. ")
         + f"Scales under this root: {scales}. Scales are never mixed: "
         + (f"every figure shows scale={built.scale} runs only" if built.scale else
            "each figure shows the runs of one scale, the largest with data for it (`--scale NAME` picks one)")
         + ", with the classical methods (they train nothing, so have no scale).\n"),
    ]
    parts.append(analysis_section(built))
    for d in built.figures:
        title, about, table = SECTIONS[d.name]
        parts.append(f"## {title}\n\n{about}\n")
        if d.paths is None:
            parts.append(f"*Not drawn: {d.reason}.*\n")
            if d.name == "encoders":
                parts.append(paired_section(built))
            continue
        if d.scale:
            others = [s for s in built.scales if s != d.scale]
            parts.append(f"Runs at **scale={d.scale}**" + (f" (also under this root: {', '.join(others)})"
                                                          if others else "") + ".\n")
        pdf, png = (p.relative_to(built.out).as_posix() for p in d.paths)
        parts.append(f"![{title}]({png})\n\n[PDF]({pdf})\n\n{table(d.records)}")
        if d.name == "main_comparison":
            repeats = views.duplicate_labels([r for r in views.most_samples(rows) if not r.get("ood")])
            if repeats:
                parts.append("Left out as the same model shown twice (the same training settings, seed and "
                             "evaluation under another label): " + "; ".join(
                                 f"{env}: {label} (= {same})" for (env, _, label), same in sorted(repeats.items())) + ".\n")
            parts.append("### Against the paper\n\nOurs, then the paper's (val satisfaction / s). Ours is in bold "
                         "only for runs at scale=paper and classical methods, with its 95% interval and n; runs "
                         "at another scale say theirs and are not in bold: they are not the paper's setting. Runs on "
                         "another network than the paper's U-Net (`flow-mlp`: `model.net=mlp`, as `scale=study` "
                         "trains) fill a column only where no run on the U-Net does, named by their label and "
                         "method: they are not the paper's model either.\n\n"
                         f"{tables.paper_matrix(d.records)}")
            if built.method_pairs:
                parts.append(f"{METHODS_PAIRED}\n\n{tables.methods_paired_table(built.method_pairs)}")
        if d.name == "encoders":
            parts.append(paired_section(built))
        if d.name == "ode_steps" and built.ode_pairs:
            parts.append(f"{ODE_PAIRED}\n\n{tables.ode_paired_table(built.ode_pairs)}")
        if d.name == "ood" and built.ood_pairs:
            parts.append(f"{OOD_PAIRED}\n\n{tables.ood_paired_table(built.ood_pairs)}")
        if d.name == "ood" and built.ood_interactions:
            parts.append(f"{OOD_INTERACTION}\n\n{tables.ood_interaction_table(built.ood_interactions)}")
    parts.append("## Not yet run\n")
    missing = tables.missing_cells(headline)
    parts.append("Paper cells (env: method) without a val result here:\n\n"
                 + ("".join(f"- {m}\n" for m in missing) if missing else "- none\n"))
    skipped = [d for d in built.figures if d.paths is None]
    parts.append("\nFigures not drawn:\n\n"
                 + ("".join(f"- {d.name}: {d.reason}\n" for d in skipped) if skipped else "- none\n"))
    if built.problems:
        parts.append("\nResults files that could not be read:\n\n" + "".join(f"- {p}\n" for p in built.problems))
    return "\n".join(parts)


def paired_section(built: Built) -> str:
    title, about = PAIRED
    text = f"## {title}\n\n{about}\n\n"
    if not built.paired:
        return text + "*No pairs: no two encoders evaluated at the same settings with eval csv files.*\n"
    return text + tables.paired_table(built.paired)
