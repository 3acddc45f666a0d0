"""The report's inference on constructed runs: seeds that are copies of one run get that run's
intervals (not narrower ones), declared families get Holm within them and their primary endpoint
marked, the OOD interaction against the reference encoder and the change on specifications both
solved at k = 0, and bad analysis files as one-line errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from reports import analysis, paired, paired_ood
from reports.build import build
from reports.gather import gather
from reports.stats import cluster_bootstrap, holm, mcnemar_exact, wilson

TEMPLATES = ["single", "multi", "sequential", "partial"]


def run(root, name: str, encoder: str, seed: int, evals: dict, cell: dict | None = None,
        specs: dict | None = None) -> None:
    """A trained Linear run of ``encoder`` at ``seed``: one results file per ``tag -> (ood,
    satisfied)``, its eval csv with spec i of template i % 4 and 10 + 5 k nodes; ``specs``:
    tag -> eval.specs (default solved)."""
    specs = specs or {}
    folder = root / name
    folder.mkdir(parents=True)
    config = {"seed": seed, "scale": "study", "encoder": {"name": encoder}, "backbone": {"name": "flow"},
              "env": {"name": "linear"}, "data": {"path": "/nowhere/linear", "seed": 0}, "model": {"net": "mlp"}}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    if cell:
        (folder / "cell.json").write_text(json.dumps(cell))
    for tag, (ood, satisfied) in evals.items():
        rows = [{"spec": i, "split": "val", "template": TEMPLATES[i % 4], "nodes": 10 + 5 * ood, "ood": ood,
                 "best_rho": 0.1 if s else -0.1, "satisfied": bool(s), "seconds": 0.5} for i, s in enumerate(satisfied)]
        with open(folder / f"eval{tag}.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        metrics = {"val": {"n_specs": len(rows), "satisfaction": float(np.mean(satisfied)), "seconds_median": 0.5}}
        body = {"eval": {"samples": 16, "ode_steps": 10, "ood": ood, "refine_steps": 0, "specs": specs.get(tag, "solved")},
                "metrics": metrics}
        (folder / f"results{tag}.json").write_text(json.dumps(body))


def outcomes(n: int, rate: float, seed: int) -> np.ndarray:
    return (np.random.default_rng(seed).random(n) < rate).astype(int)


def test_seeds_that_are_copies_of_one_run_get_its_intervals_not_narrower_ones(tmp_path) -> None:
    gcn, gru = outcomes(200, 0.5, 1), outcomes(200, 0.6, 2)
    one, two = tmp_path / "one", tmp_path / "two"
    for seeds, root in (([0], one), ([0, 1], two)):
        for s in seeds:  # every seed's evaluation the same outcomes: copies of one run
            run(root, f"gcn-s{s}", "gcn", s, {"": (0, gcn)})
            run(root, f"gru-s{s}", "gru", s, {"": (0, gru)})
    (single,), (pooled,) = (paired.paired(gather(root).rows) for root in (one, two))
    assert (single["specs"], single["seeds"], pooled["specs"], pooled["seeds"]) == (200, 1, 200, 2)
    assert pooled["n_pairs"] == 400 and pooled["diff"] == single["diff"] == pytest.approx(gru.mean() - gcn.mean())
    assert (pooled["diff_low"], pooled["diff_high"]) == (single["diff_low"], single["diff_high"])
    assert (single["rate_low"], single["rate_high"]) == pytest.approx(wilson(int(gru.sum()), 200))  # one run: Wilson
    assert (pooled["rate_low"], pooled["rate_high"]) == cluster_bootstrap(gru)[1:]  # pooled: by specification
    # the test is at the specification level too: the pooled McNemar (as if 400 independent pairs) is smaller
    assert single["test"] == "mcnemar" and pooled["test"] == "cluster-t"
    b, c = int(((gcn == 1) & (gru == 0)).sum()), int(((gru == 1) & (gcn == 0)).sum())
    assert pooled["p_mcnemar"] == pytest.approx(mcnemar_exact(2 * b, 2 * c)) and pooled["p_mcnemar"] < pooled["p"]


def three_encoders(root) -> None:
    """gcn, gru, transformer at one seed on 400 specifications: gru clearly above gcn,
    transformer the same outcomes as gcn but for 4 specifications each way."""
    gcn = outcomes(400, 0.5, 3)
    gru = np.where(outcomes(400, 0.3, 4) == 1, 1, gcn)  # gains about 0.15
    transformer = gcn.copy()
    flip_down, flip_up = np.flatnonzero(gcn == 1)[:4], np.flatnonzero(gcn == 0)[:4]
    transformer[flip_down], transformer[flip_up] = 0, 1
    for name, values in (("gcn", gcn), ("gru", gru), ("transformer", transformer)):
        run(root, f"{name}-s0", name, 0, {"": (0, values)})


def test_declared_families_get_holm_within_them_and_a_primary_endpoint(tmp_path) -> None:
    three_encoders(tmp_path / "runs")
    (tmp_path / "runs" / "analysis.yaml").write_text(yaml.safe_dump({"margin": 0.05, "comparisons": [
        {"family": "primary", "table": "encoders", "reference": "gcn", "compared": ["gru"], "primary": True},
        {"family": "secondary", "table": "encoders", "reference": "gcn", "where": {"split": "val", "ood": 0},
         "margin": 0.04}]}))
    built = build(tmp_path / "runs", tmp_path / "out", scenes=False)
    with open(tmp_path / "out" / "paired.csv", newline="") as f:
        rows = {r["encoder"]: r for r in csv.DictReader(f)}
    gru, transformer = rows["gru"], rows["transformer"]
    assert (gru["family"], gru["primary"], transformer["family"], transformer["primary"]) == \
        ("primary", "yes", "secondary", "")
    assert float(gru["p_holm"]) == pytest.approx(float(gru["p"]))  # alone in its family: unadjusted
    assert float(transformer["margin"]) == 0.04 and gru["verdict"] == "higher"
    assert transformer["verdict"] == "equivalent within +-0.04"  # 4 / 4 discordant of 400
    assert float(transformer["p"]) == pytest.approx(1.0)  # McNemar of 4 against 4
    text = built.report.read_text()
    assert "## Declared comparisons" in text and "| primary | encoders | gcn | gru |" in text
    assert "**higher (primary)**" in text


def test_undeclared_rows_are_one_family_per_table(tmp_path) -> None:
    three_encoders(tmp_path / "runs")
    build(tmp_path / "runs", tmp_path / "out", scenes=False)
    with open(tmp_path / "out" / "paired.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["family"] for r in rows} == {"encoders (undeclared)"}
    assert [float(r["p_holm"]) for r in rows] == pytest.approx(holm([float(r["p"]) for r in rows]))


def test_ood_interaction_and_the_change_on_specifications_both_solved_at_k_0(tmp_path) -> None:
    # 8 specifications, two seeds alike: gcn solves 0-3 at k = 0 and keeps them at k = 2;
    # gru solves 0-7 at k = 0 and loses 4-7 (the ones gcn never solved) at k = 2
    root = tmp_path / "runs"
    for s in (0, 1):
        run(root, f"gcn-s{s}", "gcn", s, {"": (0, [1, 1, 1, 1, 0, 0, 0, 0]), "-ood2": (2, [1, 1, 1, 1, 0, 0, 0, 0])})
        run(root, f"gru-s{s}", "gru", s, {"": (0, [1] * 8), "-ood2": (2, [1, 1, 1, 1, 0, 0, 0, 0])})
    interaction, both = paired_ood.interactions(gather(root).rows)
    assert (interaction["contrast"], interaction["ood"], interaction["seeds"], interaction["specs"]) == \
        ("interaction", 2, 2, 8)
    assert (interaction["change"], interaction["reference_change"], interaction["diff"]) == (-0.5, 0.0, -0.5)
    assert interaction["seeds_same_formulas"] == "yes"
    # on the specifications both solved at k = 0 (0-3), neither loses anything
    assert (both["contrast"], both["specs"], both["n_pairs"]) == ("both solved at k = 0", 4, 8)
    assert (both["rate"], both["reference_rate"], both["diff"], both["change"]) == (1.0, 1.0, 0.0, 0.0)
    assert (both["diff_low"], both["diff_high"]) == (0.0, 0.0)


def test_the_seeds_formulas_are_checked_for_being_the_same(tmp_path) -> None:
    root = tmp_path / "runs"
    for s in (0, 1):
        run(root, f"gcn-s{s}", "gcn", s, {"": (0, [1, 0] * 4), "-ood2": (2 + s, [1, 0] * 4)})
        run(root, f"gru-s{s}", "gru", s, {"": (0, [1, 1] * 4), "-ood2": (2 + s, [1, 0] * 4)})
    rows = gather(root).rows
    for r in rows:  # both seeds' evaluations called k = 2, seed 1's formulas another size
        r["ood"] = 2 if r["ood"] else 0
    (interaction, _) = paired_ood.interactions(rows)
    assert interaction["seeds_same_formulas"] == "no"


@pytest.mark.parametrize("body, message", [
    ("- a", "expected a mapping"),
    ("margin: 2", "margin must be a number in (0, 1)"),
    ("comparisons: [{family: f, table: nope}]", "'nope' is not one of"),
    ("comparisons: [{table: encoders}]", "comparisons[0].family: required"),
    ("comparisons: [{family: f, table: encoders, compared: gru}]", "compared: expected a non-empty list"),
    ("comparisons: [{family: f, table: encoders, primary: maybe}]", "primary: expected true or false"),
    ("comparisons: [{family: f, table: encoders, typo: 1}]", "unknown key(s) ['typo']"),
    ("extra: 1", "unknown key(s) ['extra']"),
    ("a: [", "not YAML"),
])
def test_a_bad_analysis_file_is_one_line_naming_file_and_key(tmp_path, body, message) -> None:
    path = tmp_path / "analysis.yaml"
    path.write_text(body)
    with pytest.raises(ValueError) as info:
        analysis.load(path)
    assert message in str(info.value) and str(path) in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(FileNotFoundError, match="no such analysis file"):
        analysis.find(tmp_path, tmp_path / "missing.yaml")


def test_the_papers_columns_take_runs_sampled_as_the_paper_samples() -> None:
    from reports.paper import paper_method, paper_mismatch, paper_variant

    def row(method, steps, encoder="gcn"):
        return {"method": method, "encoder": encoder, "ode_steps": steps, "ood": 0, "refine_steps": 0}

    assert paper_method(row("flow", 10)) == "Fast" and paper_method(row("flow", 100)) == "TeLoGraF"
    assert paper_variant(row("flow-mlp", 10)) == "Fast" and paper_variant(row("flow-mlp", 100)) == "TeLoGraF"
    assert paper_method(row("ddpm", 100)) == "TeLoGraD" and paper_method(row("ddpm", 10)) is None
    assert paper_method(row("ctg", 100, "goal")) == "CTG" and paper_method(row("ctg", 10, "goal")) is None
    assert paper_variant(row("ctg-mlp", 10, "goal")) is None and paper_variant(row("ddpm-mlp", 100)) == "TeLoGraD"
    assert paper_mismatch(row("ctg-mlp", 10, "goal")) == "CTG sampled 10 steps; the paper's 100, guiding the last 10"
    assert paper_mismatch(row("ddpm", 10)) == "TeLoGraD sampled 10 steps; the paper's 100"
    assert paper_mismatch(row("ltldog", 100, "goal")) is None and paper_mismatch(row("flow", 10)) is None


def test_a_planner_with_declared_deviations_is_named_by_them_and_fills_the_papers_column_only_as_a_variant() -> None:
    from reports import names
    from reports.gather import base_label, deviations
    from reports.paper import paper_method, paper_variant

    assert deviations({"knots": 64, "states_only": True, "net": "unet"}, {"rank": "feasible"}) == \
        "64 knots, states only, feasible plan"
    assert deviations({"knots": 0, "states_only": False}, {"rank": "robustness"}) == "" == deviations({}, {})
    row = {"method": "flow", "encoder": "gcn", "ode_steps": 10, "ood": 0, "refine_steps": 0,
           "label": "gcn (10 steps) + feasible plan", "deviations": "64 knots, states only, feasible plan"}
    assert paper_method(row) is None and paper_variant(row) == "Fast"  # not the paper's planner: a variant
    assert paper_method({**row, "deviations": ""}) == "Fast" and paper_variant({**row, "deviations": ""}) is None
    assert names.display_name(row) == "TeLoGraF Fast (64 knots, states only, feasible plan)"
    e600 = {**row, "label": "telograf_e600 (10 steps) + feasible plan", "deviations": "feasible plan"}
    assert names.display_name(e600) == "TeLoGraF Fast (e600, feasible plan)"  # the label's suffix is not repeated
    record = {"cell_label": "gcn-s0", "seed": 0, "encoder": "gcn", "backbone": "flow", "method": "flow",
              "run_dir": "r", "ode_steps": 10, "refine_steps": 0, "checkpoint": "last"}
    assert base_label({**record, "rank": "feasible"}) == "gcn (10 steps) + feasible plan"  # never pooled with ...
    assert base_label({**record, "rank": "robustness"}) == "gcn (10 steps)" == base_label(record)  # ... the most robust


def test_the_same_model_under_two_labels_is_shown_once(tmp_path) -> None:
    from reports import views

    outcomes_ = [1, 0, 1, 1, 0, 1, 0, 0]
    for s in (0, 1):  # the encoder sweep's gcn at two seeds
        run(tmp_path, f"enc/gcn-s{s}", "gcn", s, {"": (0, outcomes_)},
            cell={"sweep": "enc", "cell": f"gcn-s{s}", "label": f"gcn-s{s}", "values": {"encoder": "gcn"}})
    # another sweep trained seed 0 again with the same settings: the same model, another name
    run(tmp_path, "ode/s0", "gcn", 0, {"": (0, outcomes_)}, cell={"sweep": "ode", "cell": "s0", "label": "s0"})
    run(tmp_path, "ode3/s3", "gcn", 3, {"": (0, outcomes_)}, cell={"sweep": "ode3", "cell": "s3", "label": "s3"})
    rows = gather(tmp_path).rows
    labels = {r["run_dir"].split("/")[-2]: r["label"] for r in rows}
    assert labels["ode"] == labels["ode3"] == "gcn+flow-mlp (10 steps)" and labels["enc"] == "gcn (10 steps)"
    assert views.duplicate_labels(rows) == {}  # seed 3 is a model of its own: the label stays
    (tmp_path / "ode3" / "s3" / "results.json").unlink()
    rows = gather(tmp_path).rows
    assert views.duplicate_labels(rows) == {("linear", "study", "gcn+flow-mlp (10 steps)"): "gcn (10 steps)"}
    assert [r["label"] for r in views.main(rows)] == ["gcn (10 steps)"]


def test_the_papers_scoring_and_the_encoders_parameter_count_are_shown_where_recorded(tmp_path) -> None:
    root = tmp_path / "runs"
    for name, count, paper in (("gcn", 1234, [1, 1, 0, 0]), ("gru", 56789, [1, 1, 1, 0])):
        run(root, f"{name}-s0", name, 0, {"": (0, [1, 0, 1, 0])})
        folder = root / f"{name}-s0"
        body = json.loads((folder / "results.json").read_text())
        body["metrics"]["val"]["satisfaction_paper"] = float(np.mean(paper))
        body["model"] = {"encoder_parameters": count, "planner_parameters": count + 10}
        (folder / "results.json").write_text(json.dumps(body))
    rows = gather(root).rows
    (gru,) = [r for r in rows if r["encoder"] == "gru" and r["metric"] == "satisfaction_paper"]
    assert (gru["value"], gru["successes"], gru["trials"], gru["encoder_parameters"]) == (0.75, 3, 4, 56789)
    built = build(root, tmp_path / "out", scenes=False)
    text = built.report.read_text()
    assert "val sat. (paper's scoring)" in text and "| encoder parameters |" in text and "56,789" in text
    encoders = text.split("## Encoders")[1].split("## Encoders, paired")[0]
    assert "| parameters |" in encoders and "1,234" in encoders
    plain = tmp_path / "plain"  # results without them: no such columns
    run(plain, "gcn-s0", "gcn", 0, {"": (0, [1, 0, 1, 0])})
    assert "paper's scoring" not in build(plain, tmp_path / "out2", scenes=False).report.read_text()


def test_the_figures_score_every_specification_in_a_study_and_label_a_solved_only_view(tmp_path) -> None:
    """Evaluated both ways, the runs' figures and paired tables use every specification by
    default; an analysis file's ``specs: solved`` gives the solved-only view, labelled; a few
    extra evaluations over every specification do not replace the rest."""
    root = tmp_path / "runs"
    solved, every = [1] * 16, [1, 0] * 8  # the solved specifications are all satisfied; all of them half
    for encoder in ("gcn", "gru"):
        run(root, encoder, encoder, 0, {"": (0, solved), "-specsall": (0, every)}, specs={"-specsall": "all"})

    def paired_rate(out) -> str:
        (row,) = [r for r in csv.DictReader(open(out / "paired.csv")) if r["encoder"] == "gru"]
        return row["rate"]

    built = build(root, tmp_path / "default", scenes=False)
    assert built.specs == "all" and float(paired_rate(built.out)) == 0.5
    assert "**Specifications: every specification** (`eval.specs=all`" in built.report.read_text()
    (root / "analysis.yaml").write_text("specs: solved\n")
    built = build(root, tmp_path / "declared", scenes=False)
    assert built.specs == "solved" and float(paired_rate(built.out)) == 1.0
    text = built.report.read_text()
    assert "**Specifications: solved-only: the specifications the data generator solved** (`eval.specs=solved`, " \
           "as the analysis file declares)" in text and "flatters every method" in text
    (root / "analysis.yaml").unlink()
    run(root, "gcn-s1", "gcn", 1, {"": (0, solved)})  # more runs scored on the solved ones only
    assert build(root, tmp_path / "mixed", scenes=False).specs == "solved"
    with pytest.raises(ValueError, match="specs: expected all or solved, got 'some'"):
        (root / "analysis.yaml").write_text("specs: some\n")
        analysis.load(root / "analysis.yaml")
