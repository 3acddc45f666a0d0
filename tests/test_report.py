"""``ablate report``: the tidy table of a synthetic runs root, every figure (the example scenes
from a scenes file, as ``ablate eval run=DIR scenes=N`` writes it), report.md with the paper's
numbers and the cells not run yet, a classical-only root, and the CLI."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import statistics
from pathlib import Path

import matplotlib
import pytest
import yaml

from ablate.cli import main
from reports import figures
from reports.build import build
from reports.gather import COLUMNS, gather, read_table
from reports.paper import paper_method
from test_stats import binomial_two_sided, wilson_by_hand

matplotlib.use("Agg")

NODES = [10, 12, 14, 16]  # nodes of the specs of every synthetic split (cycled), before OOD copies
TEMPLATE_NAMES = ["single", "multi", "sequential", "partial"]  # spec i has template i % 4
N_SPECS = 20  # specs per synthetic split: rates are multiples of 1/20, templates' of 1/5
FIGURES = ["main_comparison", "encoders", "templates_bars", "ode_steps", "ood", "scenes"]


def spec_rows(split: str, sat: float, seconds: float, ood: int = 0) -> list[dict]:
    """The eval csv rows of a split: specs 0..N_SPECS-1, the first round(sat * N_SPECS) satisfied
    (half as many by their predicted states)."""
    k = round(sat * N_SPECS)
    return [{"spec": i, "split": split, "template": TEMPLATE_NAMES[i % 4], "nodes": NODES[i % 4] + 5 * ood,
             "ood": ood, "best_rho": 0.1 if i < k else -0.1, "satisfied": i < k, "best_rho_predicted": 0.0,
             "satisfied_predicted": i < round(k / 2), "seconds": seconds} for i in range(N_SPECS)]


def split_metrics(rows: list[dict]) -> dict:
    """The summary of a split's spec rows, as ablate.evaluate.summarize makes it."""
    def rate(part, key="satisfied"):
        return statistics.fmean(bool(r[key]) for r in part)

    return {"n_specs": len(rows), "satisfaction": rate(rows), "satisfaction_predicted_states":
            rate(rows, "satisfied_predicted"),
            "per_template": {t: rate([r for r in rows if r["template"] == t]) for t in TEMPLATE_NAMES},
            "seconds_median": statistics.median(r["seconds"] for r in rows),
            "seconds_mean": statistics.fmean(r["seconds"] for r in rows)}


def write_results(folder, tag: str, settings: dict, splits: dict[str, tuple[float, float]]) -> None:
    """``results<tag>.json`` and ``eval<tag>.csv`` as ``ablate eval`` writes them; a split's
    (sat, seconds) gives its specs (:func:`spec_rows`), the summary follows from them."""
    folder.mkdir(parents=True, exist_ok=True)
    ood = settings.get("ood", 0)
    rows = {s: spec_rows(s, *v, ood=ood) for s, v in splits.items()}
    body = {"eval": {**settings, "splits": list(splits)},
            "metrics": {s: split_metrics(r) for s, r in rows.items()}}
    (folder / f"results{tag}.json").write_text(json.dumps(body))
    with open(folder / f"eval{tag}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[next(iter(rows))][0]))
        w.writeheader()
        for part in rows.values():
            w.writerows(part)


def learned_run(root, name, env, encoder, backbone, seed=0, evals=(), scale="cpu") -> None:
    """A trained run: config.yaml and one results file per (tag, ode_steps, ood, splits)."""
    folder = root / "runs" / name
    folder.mkdir(parents=True)
    config = {"seed": seed, "scale": scale, "encoder": {"name": encoder, "hidden": 16},
              "backbone": {"name": backbone, "train_steps": 100}, "env": {"name": env},
              "data": {"path": f"/nowhere/{env}", "n_specs": 2000, "seed": 0}, "model": {"dim": 16},
              "eval": {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0}, "run": {"dir": str(folder)}}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    write_metrics(folder, seed)  # its training log (defined at the end)
    for tag, steps, ood, splits in evals:
        write_results(folder, tag, {"n_specs": N_SPECS, "samples": 16, "ode_steps": steps, "ood": ood,
                                    "refine_steps": 0}, splits)


def write_scenes(folder, name: str = "scenes.json", n: int = 2) -> None:
    """A Linear scenes file as ``ablate eval run=DIR scenes=N`` writes it: straight paths from
    x0 towards (2, 2), the first two per scene, best first."""
    scenes = []
    for i in range(n):
        x0 = [-3.0 + i, -3.0]
        paths = [[[x0[0] + (2.0 - x0[0]) * f * t / 64, x0[1] + (2.0 - x0[1]) * f * t / 64] for t in range(65)]
                 for f in (1.0, 0.5)]
        scenes.append({"spec": 10 + i, "split": "val", "template": "single", "formula": "F[0,64] circle(2, 2, 0.6)",
                       "x0": x0, "planned": paths, "planned_rho": [0.6, -1.2], "planned_satisfied": [True, False],
                       "executed": None, "executed_rho": None, "executed_satisfied": None,
                       "best_rho": 0.6, "satisfied": True})
    body = {"run": str(folder), "env": "linear", "seed": 0, "eval": {"samples": 16, "ode_steps": 10},
            "overrides": [], "planned_states": "rollout", "scenes": scenes}
    (folder / name).write_text(json.dumps(body))


def classical_run(root, name, env, method, sat, seconds, cell=None) -> None:
    folder = root / "compare" / name
    folder.mkdir(parents=True)
    settings = {"name": method, "inits": 64, "iterations": 50}
    config = {"method": settings, "env": {"name": env}, "data": {"path": f"/nowhere/{env}"}, "seed": 0,
              "eval": {"n_specs": N_SPECS, "splits": ["val"]}}
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    if cell:
        (folder / "cell.json").write_text(json.dumps(cell))
    write_results(folder, "-splitval", {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0,
                                        "method": settings}, {"val": (sat, seconds)})


def classical_root(root):
    classical_run(root, "grad", "linear", "grad", 0.9, 0.2)
    classical_run(root, "grad_lite", "linear", "grad_lite", 0.4, 0.05)
    classical_run(root, "cem", "linear", "cem", 0.5, 0.1)
    classical_run(root, "dubins-grad", "dubins", "grad", 0.6, 0.3,
                  cell={"sweep": "main", "cell": "dubins-grad-s0-1a2b3c4d", "label": "dubins-grad-s0",
                        "overrides": ["env=dubins", "method=grad", "seed=0"]})
    return root


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Several methods, two envs, three encoders, ODE steps 1..100, OOD k 0/1/3, a snapshot's
    evaluation, an evaluation over every specification; one corrupt file."""
    root = classical_root(tmp_path_factory.mktemp("home"))
    steps = [("", 10, 0, {"train": (0.8, 0.5), "val": (0.6, 0.5)})]
    steps += [(f"-ode_steps{n}", n, 0, {"train": (0.5 + n / 250, 0.05 * n), "val": (0.3 + n / 500, 0.05 * n)})
              for n in (1, 2, 5, 25, 50, 100)]
    oods = [(f"-splitval-ood{k}", 10, k, {"val": (0.6 - 0.1 * k, 0.6)}) for k in (1, 3)]
    learned_run(root, "gcn-flow-linear-cpu-s0", "linear", "gcn", "flow", 0, steps + oods)
    learned_run(root, "gcn-flow-linear-cpu-s1", "linear", "gcn", "flow", 1,
                [("", 10, 0, {"train": (0.7, 0.5), "val": (0.5, 0.5)})])
    learned_run(root, "gru-flow-linear-cpu-s0", "linear", "gru", "flow", 0,
                [("", 10, 0, {"train": (0.9, 0.4), "val": (0.3, 0.4)}),
                 *[(f"-splitval-ood{k}", 10, k, {"val": (0.3 - 0.1 * k, 0.4)}) for k in (1, 3)]])
    learned_run(root, "gcn-ddpm-linear-cpu-s0", "linear", "gcn", "ddpm", 0,
                [("", 10, 0, {"train": (0.7, 0.9), "val": (0.55, 0.9)})])
    learned_run(root, "goal-ctg-linear-cpu-s0", "linear", "goal", "ctg", 0,
                [("", 10, 0, {"train": (0.4, 1.2), "val": (0.35, 1.2)})])
    learned_run(root, "gcn-flow-dubins-cpu-s0", "dubins", "gcn", "flow", 0,
                [(f"-ode_steps{n}", n, 0, {"train": (0.9, 0.1 * n), "val": (0.4, 0.1 * n)}) for n in (2, 100)])
    write_scenes(root / "runs" / "gcn-flow-linear-cpu-s0")
    write_results(root / "runs" / "gcn-flow-linear-cpu-s0", "-~checkpoint~3depoch~2d0002-splittrain",  # a snapshot
                  {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0,
                   "checkpoint": "epoch-0002"}, {"train": (0.5, 0.5)})
    write_results(root / "compare" / "grad", "-splitval-specsall",  # over every specification
                  {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0, "specs": "all",
                   "method": {"name": "grad", "inits": 64, "iterations": 50}}, {"val": (0.7, 0.3)})
    (root / "runs" / "broken").mkdir()
    (root / "runs" / "broken" / "results.json").write_text("{not json")
    return root


@pytest.fixture(scope="module")
def reported(synthetic, tmp_path_factory):
    """``ablate report ROOT --out OUT`` on the synthetic root: (out, stdout, return code)."""
    out, stdout = tmp_path_factory.mktemp("report"), io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["report", str(synthetic), "--out", str(out)])
    return out, stdout.getvalue(), code


def pooled_by_hand(satisfied: list[int]) -> tuple[float, float]:
    """The cluster bootstrap interval of seeds satisfying the first k of the N_SPECS specifications."""
    import numpy as np

    from reports.stats import cluster_bootstrap

    m = np.array([[float(i < k) for k in satisfied] for i in range(N_SPECS)])
    return cluster_bootstrap(m)[1:]


def find(rows, **where) -> list[dict]:
    return [r for r in rows if all(r[k] == v for k, v in where.items())]


def test_tidy_table_rows_columns_and_hand_checked_values(synthetic) -> None:
    g = gather(synthetic)
    assert len(g.files) == 1 + 5 + 10 + 1 + 3 + 1 + 1 + 2  # broken + classical (grad: all specs too) + learned (gcn s0: a snapshot too)
    assert len(g.problems) == 1 and "broken" in g.problems[0]
    assert all(list(r) == COLUMNS for r in g.rows)
    # 9 metrics per (file, split): 4 base, 4 templates, nodes_mean
    n_splits = 5 + (7 * 2 + 2 + 1) + 2 + (2 + 2) + 2 + 2 + 2 * 2  # classical, gcn s0 (+ its snapshot), s1, gru, ddpm, ctg, dubins
    assert len(g.rows) == 9 * n_splits
    (grad,) = find(g.rows, env="linear", method="grad", split="val", metric="satisfaction", specs="solved")
    (every,) = find(g.rows, env="linear", method="grad", split="val", metric="satisfaction", specs="all")
    assert (every["value"], every["label"], every["results_file"]) == (0.7, "grad", "results-splitval-specsall.json")
    assert grad["value"] == 0.9 and grad["label"] == "grad" and grad["encoder"] == "" and grad["seed"] == 0
    assert grad["samples"] is None and grad["ode_steps"] is None and grad["ood"] == 0 and grad["n_specs"] == N_SPECS
    assert grad["results_file"] == "results-splitval.json" and grad["run_dir"].endswith("compare/grad")
    (nodes,) = find(g.rows, results_file="results-splitval-ood3.json", encoder="gcn", metric="nodes_mean")
    assert nodes["value"] == statistics.fmean(NODES) + 15 and nodes["ood"] == 3 and nodes["method"] == "flow"
    assert nodes["label"] == "gcn+flow (10 steps)" and nodes["backbone"] == "flow" and nodes["scale"] == "cpu"
    (partial,) = find(g.rows, env="linear", encoder="gru", split="train", ood=0, metric="template_partial")
    assert partial["value"] == 0.8  # 18 of 20 satisfied (specs 0..17): partial ones 3, 7, 11, 15 of 3..19
    (swept,) = find(g.rows, env="dubins", method="grad", metric="seconds_median")
    assert (swept["sweep"], swept["cell"], swept["label"], swept["value"]) == \
        ("main", "dubins-grad-s0-1a2b3c4d", "dubins-grad", 0.3)
    assert {r["seed"] for r in find(g.rows, label="gcn+flow (10 steps)", env="linear")} == {0, 1}


def test_a_run_on_the_mlp_network_is_its_own_method_and_not_the_papers(tmp_path) -> None:
    for name in ("unet", "mlp"):
        learned_run(tmp_path, name, "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.5, 0.1)})])
    path = tmp_path / "runs" / "mlp" / "config.yaml"
    config = yaml.safe_load(path.read_text())
    config["model"]["net"] = "mlp"
    path.write_text(yaml.safe_dump(config))
    rows = find(gather(tmp_path / "runs").rows, metric="satisfaction")
    by_method = {r["method"]: r for r in rows}
    assert set(by_method) == {"flow", "flow-mlp"}  # the U-Net run's config has no model.net: the U-Net
    assert by_method["flow-mlp"]["label"] == "gcn+flow-mlp (10 steps)" and by_method["flow-mlp"]["backbone"] == "flow"
    assert paper_method(by_method["flow"]) == "Fast" and paper_method(by_method["flow-mlp"]) is None


def test_a_run_on_another_network_fills_a_paper_column_only_where_no_u_net_run_does(tmp_path) -> None:
    """Linear: a U-Net run at 10 steps (Fast) and an MLP one at 10 and 100 steps; Dubins: an MLP
    one at 10 steps. The MLP runs stand for TeLoGraF (Linear) and Fast (Dubins), named as such."""
    from reports import tables
    from reports.views import main as main_records

    learned_run(tmp_path, "unet", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.5, 0.1)})])
    learned_run(tmp_path, "mlp", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.6, 0.1)}),
                                                                 ("-ode_steps100", 100, 0, {"val": (0.65, 1.0)})])
    learned_run(tmp_path, "dubins-mlp", "dubins", "gcn", "flow", evals=[("", 10, 0, {"val": (0.45, 0.2)})])
    for name in ("mlp", "dubins-mlp"):
        path = tmp_path / "runs" / name / "config.yaml"
        config = yaml.safe_load(path.read_text())
        config["model"]["net"] = "mlp"
        path.write_text(yaml.safe_dump(config))
    records = main_records(gather(tmp_path / "runs").rows)
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ")[1:] for line in
            tables.paper_matrix(records).splitlines()[2:]}
    fast, telograf = (tables.METHODS.index(m) for m in ("Fast", "TeLoGraF"))
    assert rows["Linear"][fast].startswith("0.50 / 0.1 s") and "flow-mlp" not in rows["Linear"][fast]
    assert rows["Linear"][telograf].startswith("0.65 / 1 s") and \
        rows["Linear"][telograf].endswith(": gcn+flow-mlp (100 steps), `flow-mlp` at scale=cpu (paper 0.49 / 1.4 s)")
    assert rows["Dubins"][fast].startswith("0.45 / 0.2 s") and "`flow-mlp` at scale=cpu (paper 0.46 / 0.2 s)" in \
        rows["Dubins"][fast]
    assert rows["Dubins"][telograf] == "not run (paper 0.46 / 1.25 s)"
    missing = tables.missing_cells(records)
    assert "Linear: TeLoGraF (paper 0.49 / 1.4 s; only on another network: flow-mlp)" in missing
    assert "Dubins: TeLoGraF (paper 0.46 / 1.25 s)" in missing and not any("Linear: Fast" in m for m in missing)
    # the main figure: a solid tick over the U-Net run, a hollow one over each MLP run (the column it stands in for)
    by_label = {(r["env"], r["label"]): i for i, r in enumerate(records)}
    mlp = [("linear", "gcn+flow-mlp (10 steps)"), ("linear", "gcn+flow-mlp (100 steps)"),
           ("dubins", "gcn+flow-mlp (10 steps)")]
    own, other = figures.paper_ticks(records, 0)
    assert own == [(by_label["linear", "gcn+flow (10 steps)"], 0.51)]
    assert dict(other) == {by_label[k]: v for k, v in zip(mlp, (0.51, 0.49, 0.46))}
    own, other = figures.paper_ticks(records, 1)  # seconds, over the same bars
    assert own == [(by_label["linear", "gcn+flow (10 steps)"], 0.15)]
    assert dict(other) == {by_label[k]: v for k, v in zip(mlp, (0.15, 1.4, 0.2))}


def test_table_csv_reads_back_as_the_gathered_rows(synthetic, reported) -> None:
    out, _, _ = reported
    with open(out / "table.csv") as f:
        assert next(csv.reader(f)) == COLUMNS
    assert read_table(out / "table.csv") == gather(synthetic).rows


def test_every_figure_is_written_as_pdf_and_png(reported, synthetic, tmp_path) -> None:
    out, _, _ = reported
    for name in FIGURES:
        pdf, png = out / "figures" / f"{name}.pdf", out / "figures" / f"{name}.png"
        assert pdf.read_bytes()[:4] == b"%PDF" and png.read_bytes()[:4] == b"\x89PNG", name
    rows = gather(synthetic).rows
    drawn = figures.ood(rows, tmp_path)
    assert [p.name for p in drawn.paths] == ["ood.pdf", "ood.png"]
    assert {(r["label"], r["ood"]) for r in drawn.records} == {(f"{e}+flow (10 steps)", k) for e in ("gcn", "gru")
                                                             for k in (0, 1, 3)}
    (gcn,) = [r for r in figures.encoders(rows, tmp_path).records if (r["env"], r["series"]) == ("linear", "gcn+flow")]
    assert gcn["val"] == pytest.approx(0.55) and gcn["ode_steps"] == 10  # seeds 0 and 1 averaged


def test_report_puts_paper_numbers_beside_ours_and_names_missing_cells(reported) -> None:
    out, _, _ = reported
    text = (out / "report.md").read_text()
    main_table = text.split("## Main comparison")[1].split("### Against the paper")[0].splitlines()
    (grad,) = [line for line in main_table if line.startswith("| linear | grad |")]
    assert "| Grad |" in grad and "0.900" in grad and "0.95 / 4.9 s" in grad
    (telograf,) = [line for line in main_table if line.startswith("| linear | gcn+flow (100 steps) |")]
    assert "TeLoGraF" in telograf and "0.49 / 1.4 s" in telograf
    assert "| 0.900 [0.70, 0.97] | 20 |" in grad  # val satisfaction with its Wilson interval, and n
    matrix = text.split("### Against the paper")[1].split("##")[0]
    assert "**0.90 / 0.2 s** [0.70, 0.97] n=20 (paper 0.95 / 4.9 s)" in matrix  # classical: no scale, bold
    # trained runs here are at scale=cpu: beside the paper's numbers, but not in bold and named so
    assert "0.50 / 5 s [0.30, 0.70] n=20 at scale=cpu (paper 0.49 / 1.4 s)" in matrix
    # two seeds pooled (12 and 10 of the same 20 specifications, nested): n is 20 specifications x
    # 2 seeds, the interval a bootstrap over the 20 specifications with both their seeds
    low, high = pooled_by_hand([12, 10])
    assert f"0.55 / 0.5 s [{low:.2f}, {high:.2f}] n=20 x 2 at scale=cpu (paper 0.51 / 0.15 s)" in matrix
    assert "[0.40, 0.69]" not in matrix  # Wilson's, as if the 40 evaluations were independent: narrower
    assert "**0.50 / 5" not in matrix and "**0.55" not in matrix
    missing = text.split("## Not yet run")[1]
    assert "- Panda: CTG (paper 0.45 / 5 s)" in missing and "- Dubins: LTLDoG" in missing
    assert "Linear: Grad " not in missing and "Linear: TeLoGraF" not in missing
    assert "| dubins | gcn+flow | 100 | 0.900 [0.70, 0.97] | 0.400 [0.22, 0.61] | 0.97 / 0.45 |" in text  # paper's
    assert "| linear | grad | 1.000 [0.57, 1.00], n=5 | 1.000 [0.57, 1.00], n=5 | 0.800 [0.38, 0.96], n=5 |" in text
    assert "Runs at **scale=cpu**." in text
    assert "Figures not drawn:\n\n- none" in missing and "broken" in missing
    for name in FIGURES:
        assert f"](figures/{name}.png)" in text
    scenes = text.split("## Example scenes")[1].split("##")[0]
    assert "`ablate eval run=DIR scenes=8`" in scenes and "gcn-flow-linear-cpu-s0" in scenes
    assert "| 10 | single | 0.600 | yes | `F[0,64] circle(2, 2, 0.6)` |" in scenes


def test_cli_end_to_end_prints_what_it_wrote(reported) -> None:
    out, stdout, code = reported
    assert code == 0
    assert f"table: {out / 'table.csv'}" in stdout and f"report: {out / 'report.md'}" in stdout
    for name in FIGURES:
        assert f"figure: {out / 'figures' / name}.png" in stdout and f"figure: {out / 'figures' / name}.pdf" in stdout
    assert "skipped figure" not in stdout and "unreadable: " in stdout


def test_classical_only_root_builds_with_figures_skipped(tmp_path, monkeypatch, capsys) -> None:
    home = tmp_path / "home"
    classical_root(home / "runs")
    monkeypatch.setenv("ABLATE_HOME", str(home))
    assert main(["report"]) == 0  # default root $ABLATE_HOME/runs, default out <root>/../report
    stdout = capsys.readouterr().out
    report = home / "report" / "report.md"
    assert f"report: {report}" in stdout
    for name in ("encoders", "ode_steps", "ood", "scenes"):
        assert f"skipped figure {name}: " in stdout
    assert "skipped figure scenes: no scenes file (scenes*.json) under " in stdout
    assert "run `ablate eval run=DIR scenes=8` on a trained run to make one" in stdout
    assert (home / "report" / "figures" / "main_comparison.png").exists()
    text = report.read_text()
    assert "*Not drawn: no trained run evaluated at two or more ODE step counts.*" in text
    assert "- Linear: TeLoGraF (paper 0.49 / 1.4 s)" in text


def test_a_run_evaluated_at_several_sample_counts_counts_with_its_largest(tmp_path) -> None:
    from reports import views

    root = tmp_path / "home"
    learned_run(root, "gcn-flow-linear-cpu-s0", "linear", "gcn", "flow", 0,
                [("", 10, 0, {"train": (0.4, 0.5), "val": (0.2, 0.5)})])  # fit's eval at 16 samples
    folder = root / "runs" / "gcn-flow-linear-cpu-s0"
    write_results(folder, "-samples1024", {"n_specs": N_SPECS, "samples": 1024, "ode_steps": 10, "ood": 0,
                                           "refine_steps": 0}, {"train": (0.8, 2.0), "val": (0.6, 2.0)})
    refined = json.loads((folder / "results-samples1024.json").read_text())
    refined["eval"]["refine_steps"] = 30
    refined["metrics"]["val"]["solver_iterations_median"] = 7.5
    refined["metrics"]["train"]["solver_iterations_median"] = None
    (folder / "results-samples1024-refine.json").write_text(json.dumps(refined))
    write_results(folder, "-ode_steps2", {"n_specs": N_SPECS, "samples": 16, "ode_steps": 2, "ood": 0,
                                          "refine_steps": 0}, {"train": (0.3, 0.1), "val": (0.1, 0.1)})
    rows = gather(root).rows
    (steps,) = find(rows, metric="solver_iterations_median")  # written where not None
    assert (steps["split"], steps["value"], steps["refine_steps"]) == ("val", 7.5, 30)
    rows = [r for r in rows if r["refine_steps"] == 0]
    (main,) = views.main(rows)
    assert (main["val"], main["train"], main["n_val"], main["seconds_median"]) == (0.6, 0.8, 1, 2.0)
    (encoder,) = views.encoders(rows)
    assert (encoder["train"], encoder["val"]) == (0.8, 0.6)
    steps = {r["ode_steps"]: r["val"] for r in views.ode_steps(rows)}
    assert steps == {2: 0.1, 10: 0.6}  # another step count is another setting, kept


@pytest.mark.parametrize("make", ["missing", "empty"])
def test_missing_or_empty_root_is_one_clear_error(tmp_path, capsys, make) -> None:
    root = tmp_path / "runs"
    if make == "empty":
        (root / "some-run").mkdir(parents=True)
    assert main(["report", str(root)]) == 2
    err = capsys.readouterr().err
    assert str(root) in err and ("no such runs folder" if make == "missing" else "no results*.json") in err


def test_scenes_choice_newest_file_no_scenes_and_a_missing_choice(tmp_path, capsys) -> None:
    import os

    root = tmp_path / "runs"
    learned_run(tmp_path, "a", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.5, 0.1)})])
    learned_run(tmp_path, "b", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.5, 0.1)})])
    write_scenes(root / "a", n=1)
    write_scenes(root / "b", "scenes-samples64.json", n=3)
    os.utime(root / "a" / "scenes.json", (1, 1))  # b's file is the newest
    assert [len(figures.scenes(root, tmp_path / "o", choice).records) for choice in
            (None, root / "a", root / "a" / "scenes.json", root / "b")] == [3, 1, 1, 3]
    out = tmp_path / "report"
    assert main(["report", str(root), "--out", str(out), "--scenes", str(root / "a")]) == 0
    assert f"figure: {out / 'figures' / 'scenes.png'}" in capsys.readouterr().out
    text = (out / "report.md").read_text()  # the run by its folder's name, not this machine's path
    assert "Run: `a`" in text and str(root) not in text.split("## Example scenes")[1]
    assert main(["report", str(root), "--out", str(out), "--no-scenes"]) == 0
    assert "skipped figure scenes: not drawn (--no-scenes)" in capsys.readouterr().out
    assert main(["report", str(root), "--out", str(out), "--scenes", str(root / "nowhere")]) == 2
    assert "no such scenes file or run folder (--scenes)" in capsys.readouterr().err


OLD_COLUMNS = ["sweep", "cell", "label", "run_dir", "results_file", "method", "encoder", "backbone", "env", "seed",
               "scale", "split", "n_specs", "samples", "ode_steps", "ood", "refine_steps", "metric", "value"]


def test_rate_rows_carry_their_counts_and_wilson_interval(synthetic) -> None:
    assert COLUMNS[:len(OLD_COLUMNS)] == OLD_COLUMNS  # the old columns first, in their order
    assert COLUMNS[len(OLD_COLUMNS):] == ["successes", "trials", "ci_low", "ci_high", "checkpoint", "specs",
                                          "encoder_parameters", "planner_parameters", "deviations", "operands"]
    rows = gather(synthetic).rows
    (grad,) = find(rows, env="linear", method="grad", split="val", metric="satisfaction", specs="solved")
    assert (grad["successes"], grad["trials"]) == (18, 20)
    assert (grad["ci_low"], grad["ci_high"]) == pytest.approx(wilson_by_hand(18, 20))
    (predicted,) = find(rows, env="linear", method="grad", metric="satisfaction_predicted_states", specs="solved")
    assert (predicted["successes"], predicted["trials"]) == (9, 20)
    (partial,) = find(rows, env="linear", encoder="gru", split="train", ood=0, metric="template_partial")
    assert (partial["successes"], partial["trials"]) == (4, 5)  # the template's specs, from the eval csv
    assert (partial["ci_low"], partial["ci_high"]) == pytest.approx(wilson_by_hand(4, 5))
    for r in rows:
        rate = r["metric"].startswith(("satisfaction", "template_"))
        assert (r["ci_low"] is not None) == rate, r  # every rate has its interval here, nothing else has one
        if rate:
            assert r["ci_low"] <= r["value"] <= r["ci_high"] and r["successes"] / r["trials"] == r["value"]
    # a results file without an eval csv: counts from n_specs x rate where that is whole, else none
    folder = synthetic / "runs" / "gcn-flow-linear-cpu-s1"
    (folder / "eval.csv").rename(folder / "eval.csv.away")
    try:
        mine = find(gather(synthetic).rows, run_dir=str(folder.resolve()), split="val")
    finally:
        (folder / "eval.csv.away").rename(folder / "eval.csv")
    by_metric = {r["metric"]: r for r in mine}
    assert (by_metric["satisfaction"]["successes"], by_metric["satisfaction"]["trials"]) == (10, 20)
    assert by_metric["template_single"]["ci_low"] is None  # a template's trials are only in the csv


def test_paired_encoder_comparison_in_report_and_paired_csv(reported) -> None:
    out, stdout, _ = reported
    assert f"table: {out / 'paired.csv'}" in stdout
    with open(out / "paired.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    (val,) = [r for r in rows if (r["split"], r["ood"]) == ("val", "0")]
    # gru (seed 0: 6 of 20 satisfied) against gcn's seed 0 (12 of 20; seed 1 has no gru to pair with)
    assert (val["encoder"], val["reference"], val["seeds"], val["n_pairs"]) == ("gru", "gcn", "1", "20")
    assert (float(val["rate"]), float(val["reference_rate"]), float(val["diff"])) == pytest.approx((0.3, 0.6, -0.3))
    assert (val["only_reference"], val["only_encoder"]) == ("6", "0")
    assert float(val["p_mcnemar"]) == pytest.approx(binomial_two_sided(6, 0))  # 2 / 2**6
    assert float(val["diff_low"]) < -0.3 < float(val["diff_high"]) <= 0
    assert {(r["split"], r["ood"]) for r in rows} == {("val", "0"), ("val", "1"), ("val", "3"), ("train", "0")}
    text = (out / "report.md").read_text()
    section = text.split("## Encoders, paired")[1].split("\n## ")[0]
    # one seed: McNemar is the test; the undeclared family is the table's 4 rows, 3 of them at
    # p = 2 / 2**6 (val k = 0, 1, 3) and train at 0.5: Holm gives 4 * 2 / 2**6 to the smallest
    assert (val["test"], val["p"], val["family"]) == ("mcnemar", val["p_mcnemar"], "encoders (undeclared)")
    assert float(val["p_holm"]) == pytest.approx(4 * binomial_two_sided(6, 0))
    assert val["verdict"] == "inconclusive"  # not below 0.05 after Holm; 20 specs show no equivalence
    assert "| encoder | vs | n (specs x seeds) | rate [95% CI] | reference rate | diff vs reference [95% CI] |" in section
    line = (f"| cpu | linear | flow | val | 10 | 0 | gru+flow | gcn+flow | 20 x 1 | 0.300 [0.15, 0.52] | 0.600 | "
            f"-0.300 [{float(val['diff_low']):+.2f}, {float(val['diff_high']):+.2f}] | 6 / 0 | 0.031 (McNemar) | "
            "encoders (undeclared) | 0.125 | 1.000 | inconclusive |")
    assert line in section


def test_shuffled_and_canonical_operands_are_two_series_never_pooled_or_paired_across(tmp_path) -> None:
    """#43's two protocols on the same weights: the fit's evaluation on shuffled operands
    (results.json) and the sweep's on canonical order (results-splitval-canonical.json). Each is its
    own labelled series and display name; encoders are paired within one order only."""
    from reports import paired, views
    from reports.names import display_name

    root = tmp_path / "home"
    for encoder, shuffled, canonical in (("gcn", 0.6, 0.6), ("gru", 0.3, 0.5)):
        folder = root / "runs" / f"{encoder}-s0"
        learned_run(root, folder.name, "linear", encoder, "flow", 0)
        base = {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0}
        write_results(folder, "", {**base, "shuffle_operands": True}, {"val": (shuffled, 0.5)})
        write_results(folder, "-splitval-canonical", {**base, "shuffle_operands": False}, {"val": (canonical, 0.5)})
    rows = [r for r in gather(root).rows if r["metric"] == "satisfaction"]
    assert {(r["encoder"], r["operands"], r["label"], r["value"]) for r in rows} == {
        ("gcn", "shuffled", "gcn+flow (10 steps) + shuffled operands", 0.6),
        ("gcn", "canonical", "gcn+flow (10 steps)", 0.6),
        ("gru", "shuffled", "gru+flow (10 steps) + shuffled operands", 0.3),
        ("gru", "canonical", "gru+flow (10 steps)", 0.5)}
    assert {display_name(r) for r in rows if r["encoder"] == "gru"} == {"GRU", "GRU (shuffled operands)"}
    assert not views.duplicate_labels(rows)  # the same weights, another evaluation: both shown
    records = {r["label"]: r for r in paired.paired(rows)}
    assert set(records) == {"gru+flow + shuffled operands", "gru+flow"}
    shuffled, canonical = records["gru+flow + shuffled operands"], records["gru+flow"]
    assert shuffled["reference_label"] == "gcn+flow + shuffled operands" and canonical["reference_label"] == "gcn+flow"
    assert (shuffled["rate"], shuffled["reference_rate"], shuffled["diff"]) == pytest.approx((0.3, 0.6, -0.3))
    assert (canonical["rate"], canonical["reference_rate"], canonical["diff"]) == pytest.approx((0.5, 0.6, -0.1))
    learned_run(root, "gcn-other", "linear", "gcn", "flow", 0,  # another setup of the same label, canonical only
                [("-splitval-canonical", 10, 0, {"val": (0.5, 0.5)})])
    config = root / "runs" / "gcn-other" / "config.yaml"
    config.write_text(config.read_text().replace("dim: 16", "dim: 32"))
    labels = {(Path(r["run_dir"]).name, r["label"]) for r in gather(root).rows if r["encoder"] == "gcn"}
    assert labels == {("gcn-s0", "gcn+flow (10 steps) + shuffled operands [gcn-s0]"),  # told apart alike
                      ("gcn-s0", "gcn+flow (10 steps) [gcn-s0]"), ("gcn-other", "gcn+flow (10 steps) [gcn-other]")}
    old = [{k: v for k, v in r.items() if k != "operands"} for r in rows if r["operands"] == "canonical"]
    assert [r["diff"] for r in paired.paired(old)] == pytest.approx([-0.1])  # rows without the column: canonical


def test_ode_steps_are_paired_against_the_most_steps_of_the_same_run(reported) -> None:
    out, stdout, _ = reported
    assert f"table: {out / 'paired_ode_steps.csv'}" in stdout
    with open(out / "paired_ode_steps.csv", newline="") as f:
        rows = {(r["env"], r["split"], r["ode_steps"]): r for r in csv.DictReader(f)}
    # linear gcn+flow, val: 100 steps satisfy specs 0-9 of 20 (0.3 + 100/500), 1 step specs 0-5
    # (0.302), 10 steps (the fit's own evaluation) specs 0-11
    one, ten = rows[("linear", "val", "1")], rows[("linear", "val", "10")]
    assert (one["reference_steps"], one["seeds"], one["n_pairs"]) == ("100", "1", "20")
    assert (float(one["rate"]), float(one["reference_rate"]), float(one["diff"])) == pytest.approx((0.3, 0.5, -0.2))
    assert (one["only_reference"], one["only_steps"]) == ("4", "0")
    assert float(one["p_mcnemar"]) == pytest.approx(binomial_two_sided(4, 0))  # 2 / 2**4
    assert (ten["only_reference"], ten["only_steps"], float(ten["diff"])) == ("0", "2", pytest.approx(0.1))
    assert ("dubins", "train", "2") in rows and ("linear", "val", "100") not in rows  # the reference itself: no row
    assert {k[2] for k in rows if k[:2] == ("linear", "val")} == {"1", "2", "5", "10", "25", "50"}
    section = (out / "report.md").read_text().split("## ODE steps")[1].split("\n## ")[0]
    assert "### Paired against the most steps" in section
    assert (f"| cpu | linear | gcn+flow | val | 1 | 100 | 20 x 1 | 0.300 [0.15, 0.52] | 0.500 | -0.200 "
            f"[{float(one['diff_low']):+.2f}, {float(one['diff_high']):+.2f}] | 4 / 0 | 0.125 (McNemar) | "
            f"ode_steps (undeclared) | {float(one['p_holm']):.3f} |") in section


def test_ood_evaluations_are_paired_against_k_0_of_the_same_runs(reported) -> None:
    out, stdout, _ = reported
    assert f"table: {out / 'paired_ood.csv'}" in stdout
    with open(out / "paired_ood.csv", newline="") as f:
        rows = {(r["label"], r["ood"]): r for r in csv.DictReader(f)}
    assert set(rows) == {(f"{e}+flow (10 steps)", k) for e in ("gcn", "gru") for k in ("1", "3")}
    # gcn val: k = 0 satisfies specs 0-11 of 20, k = 1 specs 0-9, k = 3 specs 0-5, their node
    # counts grown (NODES + 5 k) and templates kept; seed 1 has no OOD evaluation to pair
    one, three = rows[("gcn+flow (10 steps)", "1")], rows[("gcn+flow (10 steps)", "3")]
    assert (one["reference_ood"], one["seeds"], one["n_pairs"], one["split"]) == ("0", "1", "20", "val")
    assert (float(one["rate"]), float(one["reference_rate"]), float(one["diff"])) == pytest.approx((0.5, 0.6, -0.1))
    assert (one["only_reference"], one["only_ood"]) == ("2", "0")
    assert float(one["p_mcnemar"]) == pytest.approx(binomial_two_sided(2, 0))  # 2 / 2**2
    assert (three["only_reference"], three["only_ood"]) == ("6", "0")
    assert float(three["p_mcnemar"]) == pytest.approx(binomial_two_sided(6, 0))
    gru = rows[("gru+flow (10 steps)", "3")]  # 0.3 - 0.3: none satisfied at k = 3
    assert (float(gru["rate"]), float(gru["reference_rate"]), gru["only_reference"]) == (0.0, pytest.approx(0.3), "6")
    section = (out / "report.md").read_text().split("## Out-of-distribution specifications")[1].split("\n## ")[0]
    assert "### Paired against k = 0" in section
    assert (f"| cpu | linear | gcn+flow (10 steps) | val | 10 | 1 | 0 | 20 x 1 | 0.500 [0.30, 0.70] | 0.600 | "
            f"-0.100 [{float(one['diff_low']):+.2f}, {float(one['diff_high']):+.2f}] | 2 / 0 | 0.500 (McNemar) | "
            "ood (undeclared) | 1.000 | 1.000 | inconclusive |") in section
    # the four OOD rows are one family: p = 0.5, 2 / 2**6, 0.5, 2 / 2**6 -> Holm 1, 4 / 2**5, 1, 4 / 2**5
    assert [float(rows[(f"{e}+flow (10 steps)", k)]["p_holm"]) for e in ("gcn", "gru") for k in ("1", "3")] == \
        pytest.approx([1.0, 0.125, 1.0, 0.125])


def test_rate_bars_draw_the_interval_and_n() -> None:
    import numpy as np
    from matplotlib.container import ErrorbarContainer
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    recs = [{"val": 0.5, "val_ci": (0.3, 0.7), "val_n": 20}, {"val": 0.9, "val_ci": None, "val_n": None}]
    figures._rate_bars(ax, np.arange(2), recs, "val", 0.8, "C0")
    assert [t.get_text() for t in ax.texts] == ["n=20"] and ax.texts[0].get_position()[1] == pytest.approx(0.72)
    (errors,) = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    segments = errors.lines[2][0].get_segments()
    assert np.allclose(segments[0], [[0, 0.3], [0, 0.7]]) and np.allclose(segments[1], [[1, 0.9], [1, 0.9]])


def scaled_root(root):
    """cpu and paper runs of gcn+flow (paper: seeds 0 and 1, with gru+flow seeds 0 and 1) and grad."""
    classical_run(root / "runs", "grad", "linear", "grad", 0.9, 0.2)
    learned_run(root, "gcn-flow-linear-cpu-s0", "linear", "gcn", "flow", 0,
                [("", 10, 0, {"train": (0.8, 0.5), "val": (0.5, 0.5)})], scale="cpu")
    for seed, (gcn, gru) in enumerate([(0.7, 0.4), (0.6, 0.5)]):
        learned_run(root, f"gcn-flow-linear-paper-s{seed}", "linear", "gcn", "flow", seed,
                    [("", 10, 0, {"train": (0.9, 0.2), "val": (gcn, 0.2)})], scale="paper")
        learned_run(root, f"gru-flow-linear-paper-s{seed}", "linear", "gru", "flow", seed,
                    [("", 10, 0, {"train": (0.9, 0.2), "val": (gru, 0.2)})], scale="paper")
    return root / "runs"


def test_scales_are_never_mixed_the_largest_by_default_or_the_one_asked_for(tmp_path) -> None:
    root = scaled_root(tmp_path)
    built = build(root, tmp_path / "default", scenes=False)
    assert built.scales == ["paper", "cpu"]
    drawn = {d.name: d for d in built.figures}
    assert drawn["main_comparison"].scale == drawn["encoders"].scale == "paper"
    (fast,) = [r for r in drawn["main_comparison"].records if r["encoder"] == "gcn"]
    assert (fast["scale"], fast["val"], fast["val_n"]) == ("paper", 0.65, 40)  # both paper seeds, not the cpu run
    assert fast["label"] == "gcn+flow (10 steps)"  # the cpu run's setup differs, but it is another scale
    text = built.report.read_text()
    assert "Runs at **scale=paper** (also under this root: cpu)." in text
    matrix = text.split("### Against the paper")[1].split("##")[0]
    low, high = pooled_by_hand([14, 12])
    assert f"**0.65 / 0.2 s** [{low:.2f}, {high:.2f}] n=20 x 2 (paper 0.51 / 0.15 s)" in matrix
    assert "scale=cpu" not in matrix
    assert {r["scale"] for r in read_table(tmp_path / "default" / "table.csv")} == {"cpu", "paper", ""}
    (pair,) = [r for r in built.paired if r["split"] == "val"]
    assert (pair["scale"], pair["seeds"], pair["n_pairs"], pair["rate"], pair["reference_rate"]) == \
        ("paper", 2, 40, 0.45, 0.65)
    assert (pair["only_reference"], pair["only_encoder"]) == (8, 0)  # 14 vs 8 and 12 vs 10 of 20, nested
    assert pair["p_mcnemar"] == pytest.approx(binomial_two_sided(8, 0))

    cpu = build(root, tmp_path / "cpu", scenes=False, scale="cpu")
    drawn = {d.name: d for d in cpu.figures}
    assert drawn["main_comparison"].scale == "cpu" and cpu.paired == []  # one encoder at cpu: no pairs
    assert {r["scale"] for r in drawn["main_comparison"].records} == {"cpu", ""}
    text = cpu.report.read_text()
    assert "every figure shows scale=cpu runs only" in text
    assert "0.50 / 0.5 s [0.30, 0.70] n=20 at scale=cpu (paper 0.51 / 0.15 s)" in text
    assert "**0.90 / 0.2 s** [0.70, 0.97] n=20 (paper 0.95 / 4.9 s)" in text  # grad: no scale, in both
    assert "*No pairs: " in text.split("## Encoders, paired")[1]
    with pytest.raises(ValueError, match=r"--scale smoke: no run at that scale .*\(scales there: paper, cpu\)"):
        build(root, tmp_path / "smoke", scenes=False, scale="smoke")


def test_report_cli_takes_a_scale_and_refuses_an_absent_one(tmp_path, capsys) -> None:
    from ablate.cli import main

    root = tmp_path / "runs"
    (root / "a").mkdir(parents=True)
    (root / "a" / "results.json").write_text('{"eval": {}, "metrics": {"val": {"satisfaction": 0.5, "n_specs": 2}}}')
    (root / "a" / "config.yaml").write_text("scale: cpu\nencoder: {name: gcn}\nbackbone: {name: flow}\nenv: {name: linear}\n")
    assert main(["report", str(root), "--out", str(tmp_path / "r"), "--no-scenes", "--scale", "cpu"]) == 0
    capsys.readouterr()
    assert main(["report", str(root), "--out", str(tmp_path / "r2"), "--no-scenes", "--scale", "paper"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "paper" in err and "cpu" in err


# ----------------------------------------------------------------------------- learning curves

EPOCHS = 4


def train_loss(epoch: int, seed: int) -> float:
    """The mean train/loss of an epoch in :func:`write_metrics`' files."""
    return 2.0 * 0.5**epoch + 0.1 * seed + 0.01


def val_loss(epoch: int, seed: int) -> float:
    return 2.2 * 0.5**epoch + 0.1 * seed


def write_metrics(folder, seed: int = 0, epochs: int = EPOCHS) -> None:
    """``logs/metrics.csv`` as Lightning's CSVLogger writes it: train/loss on two steps of every
    epoch (mean :func:`train_loss`), then a row with the epoch's val/loss."""
    lines = ["epoch,step,train/loss,val/loss"]
    for e in range(epochs):
        for k in range(2):
            lines.append(f"{e},{2 * e + k},{train_loss(e, seed) - 0.01 + 0.02 * k!r},")
        lines.append(f"{e},{2 * e + 1},,{val_loss(e, seed)!r}")
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    (folder / "logs" / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_learning_curves_are_drawn_from_every_trained_runs_metrics_csv(reported) -> None:
    from reports import curves

    out, stdout, _ = reported
    assert f"figure: {out / 'figures' / 'learning_curves'}.png" in stdout
    text = (out / "report.md").read_text()
    section = text.split("## Learning curves")[1].split("\n## ")[0]
    assert "`logs/metrics.csv`" in section and "](figures/learning_curves.png)" in section
    assert "| sweep / folder | env | method | seed | run | epochs | last train loss | last val loss | best val loss |" \
        in section
    last = f"{train_loss(EPOCHS - 1, 1):.4g} (epoch {EPOCHS})"  # the last of EPOCHS epochs, counted from 1
    assert f"| runs | linear | gcn+flow | 1 | `gcn-flow-linear-cpu-s1` | {EPOCHS} | {last} |" in section
    assert curves.train_label("gcn+flow (10 steps) + refine (8) [main]") == "gcn+flow [main]"


def test_learning_curve_records_per_epoch_means_and_panels(synthetic, tmp_path) -> None:
    rows = gather(synthetic).rows
    drawn = figures.learning_curves(rows, tmp_path)
    assert [p.name for p in drawn.paths] == ["learning_curves.pdf", "learning_curves.png"]
    by_run = {c["run"]: c for c in drawn.records}
    assert set(by_run) == {"gcn-flow-linear-cpu-s0", "gcn-flow-linear-cpu-s1", "gru-flow-linear-cpu-s0",
                           "gcn-ddpm-linear-cpu-s0", "goal-ctg-linear-cpu-s0", "gcn-flow-dubins-cpu-s0"}
    s1 = by_run["gcn-flow-linear-cpu-s1"]
    assert (s1["group"], s1["env"], s1["label"], s1["seed"]) == ("runs", "linear", "gcn+flow", 1)
    assert s1["train"] == pytest.approx({e + 1: train_loss(e, 1) for e in range(EPOCHS)})  # counted from 1
    assert s1["val"] == pytest.approx({e + 1: val_loss(e, 1) for e in range(EPOCHS)})
    assert by_run["gcn-flow-linear-cpu-s0"]["label"] == "gcn+flow"  # one label for every step count evaluated


def test_learning_curves_read_odd_files_and_say_why_they_are_skipped(tmp_path) -> None:
    from reports.curves import read_losses

    odd = tmp_path / "odd.csv"
    odd.write_text("epoch,step,train/loss,val/loss,train/loss_epoch\n"
                   ",5,9.0,9.0,\n"             # no epoch: left out
                   "x,6,9.0,9.0,\n"            # an epoch that is not a number
                   "0,0,1.0,,\n0,1,nan,,\n0,2,3.0,,\n"  # NaN left out of the mean
                   "0,2,,inf,\n0,2,,2.5,\n"    # inf left out
                   "1.0,3,oops,,\n1,4,,1.5\n"  # a loss that is not a number; a short row
                   "2,5,0.5,,\n")
    assert read_losses(odd) == {"train": {1: 2.0, 3: 0.5}, "val": {1: 2.5, 2: 1.5}}  # epochs from 1
    odd.write_text("epoch,step,train/loss,train/loss_epoch\n0,0,5.0,\n0,1,5.0,1.0\n")
    assert read_losses(odd) == {"train": {1: 1.0}}  # Lightning's epoch mean is preferred
    for text in ("", "epoch,step\n", "no,header,at,all\n1,2,3,4\n"):
        odd.write_text(text)
        assert read_losses(odd) == {}
    odd.write_bytes(b"\xff\xfe\x00bin")
    assert read_losses(odd) == {} and read_losses(tmp_path / "nowhere.csv") == {}

    learned_run(tmp_path, "a", "linear", "gcn", "flow", evals=[("", 10, 0, {"val": (0.5, 0.1)})])
    metrics = tmp_path / "runs" / "a" / "logs" / "metrics.csv"
    metrics.write_text("epoch,step,val/loss\n,0,1.0\n0,1,nan\n")
    drawn = figures.learning_curves(gather(tmp_path / "runs").rows, tmp_path / "o")
    assert drawn.paths is None and "hold no finite train/loss or val/loss with an epoch" in drawn.reason
    metrics.unlink()
    built = build(tmp_path / "runs", tmp_path / "report", scenes=False)
    (curves,) = [d for d in built.figures if d.name == "learning_curves"]
    assert curves.paths is None
    assert curves.reason == "no trained run folder holds a logs/metrics.csv (ablate fit writes one)"
    assert f"- learning_curves: {curves.reason}" in built.report.read_text()


def test_a_snapshot_evaluation_is_tabled_but_never_pooled_with_the_final_weights(tmp_path) -> None:
    from reports import paired, views

    root = tmp_path / "home"
    for encoder, final in (("gcn", 0.8), ("gru", 0.6)):
        learned_run(root, f"{encoder}-flow-linear-cpu-s0", "linear", encoder, "flow", 0,
                    [("", 10, 0, {"train": (final, 0.5), "val": (final, 0.5)})])
        write_results(root / "runs" / f"{encoder}-flow-linear-cpu-s0", "-~checkpoint~3depoch~2d0010",
                      {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0,
                       "checkpoint": "epoch-0010"}, {"train": (0.1, 0.5), "val": (0.1, 0.5)})
    rows = gather(root / "runs").rows
    snapshot = find(rows, encoder="gcn", split="train", metric="satisfaction", checkpoint="epoch-0010")
    assert len(snapshot) == 1 and snapshot[0]["label"].endswith("@epoch-0010") and snapshot[0]["value"] == 0.1
    assert {r["checkpoint"] for r in views.most_samples(rows)} == {"last"}
    by_encoder = {r["encoder"]: r for r in views.encoders(rows)}
    assert by_encoder["gcn"]["train"] == pytest.approx(0.8) and by_encoder["gru"]["train"] == pytest.approx(0.6)
    (gru,) = [r for r in paired.paired(rows) if r["encoder"] == "gru" and r["split"] == "val"]
    assert (gru["rate"], gru["reference_rate"]) == (pytest.approx(0.6), pytest.approx(0.8))


def test_satisfaction_against_epochs_from_snapshot_evaluations(tmp_path) -> None:
    from reports import curves

    root = tmp_path / "home"
    learned_run(root, "gcn-flow-linear-cpu-s0", "linear", "gcn", "flow", 0,
                [("", 10, 0, {"train": (0.8, 0.5), "val": (0.6, 0.5)})])
    folder = root / "runs" / "gcn-flow-linear-cpu-s0"
    for epoch, rate in ((1, 0.2), (2, 0.5)):  # the final weights: epoch EPOCHS
        write_results(folder, f"-~checkpoint~3depoch~2d{epoch:04d}-splittrain",
                      {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0,
                       "checkpoint": f"epoch-{epoch:04d}"}, {"train": (rate, 0.5)})
    learned_run(root, "gru-flow-linear-cpu-s0", "linear", "gru", "flow", 0,  # no snapshots: no curve
                [("", 10, 0, {"train": (0.9, 0.5), "val": (0.3, 0.5)})])
    rows = gather(root / "runs").rows
    (record,) = curves.satisfaction(rows)
    assert record["run"] == "gcn-flow-linear-cpu-s0" and record["label"] == "gcn+flow"
    assert {c["label"] for c in curves.runs(rows)} == {"gcn+flow", "gru+flow"}  # no @epoch-NNNN
    assert {e: v[0] for e, v in record["train"].items()} == {1: pytest.approx(0.2), 2: pytest.approx(0.5),
                                                             EPOCHS: pytest.approx(0.8)}
    assert {e: v[0] for e, v in record["val"].items()} == {EPOCHS: pytest.approx(0.6)}
    rate, (low, high), n = record["train"][1]
    assert (low, high) == pytest.approx(wilson_by_hand(round(0.2 * N_SPECS), N_SPECS)) and n == N_SPECS
    built = build(root / "runs", tmp_path / "out", scenes=False)
    drawn = {d.name: d for d in built.figures}
    assert drawn["satisfaction_curves"].paths is not None
    assert "| train | 1 | 0.200 [" in built.report.read_text()


def test_a_cell_labelled_by_its_seed_alone_is_named_by_its_encoder_and_method():
    from reports.gather import base_label

    record = {"cell_label": "s0", "seed": 0, "encoder": "gcn", "method": "flow-mlp", "backbone": "flow",
              "run_dir": "runs/study-ode-steps/s0-5bd7b475", "ode_steps": 50, "refine_steps": 0, "checkpoint": "last"}
    assert base_label(record) == "gcn+flow-mlp (50 steps)"  # a sweep with no grid axes (study_ode_steps.yaml)
    assert base_label({**record, "cell_label": "gru-s0"}) == "gru (50 steps)"
    assert base_label({**record, "cell_label": "s1"}) == "s1 (50 steps)"  # another seed's label is kept


def test_a_sweep_cell_is_labelled_by_the_grid_values_that_differ_in_its_env(tmp_path) -> None:
    """study_envs.yaml's cells are labelled env-n_specs-method; in an env's panel only the method tells
    them apart. Labels not made of their cell's values (the older cell.json) are left as they are."""
    root = tmp_path / "home"

    def cell(env, n, method, seed=0):
        values = {"data.n_specs": n, "env": env, "method": method}  # sorted by key, as cell.json has them
        return {"sweep": "envs", "cell": f"{env}-{n}-{method}-s{seed}-0a1b2c3d", "label": f"{env}-{n}-{method}-s{seed}",
                "values": values}

    classical_run(root, "lin-grad", "linear", "grad", 0.9, 0.2, cell=cell("linear", "10000", "grad"))
    classical_run(root, "lin-cem", "linear", "cem", 0.5, 0.1, cell=cell("linear", "10000", "cem"))
    classical_run(root, "dub-grad", "dubins", "grad", 0.6, 0.3, cell=cell("dubins", "4000", "grad"))
    classical_run(root, "old", "panda", "cem", 0.2, 0.3, cell={"sweep": "envs", "label": "panda-cem-s0"})
    classical_run(root, "other", "panda", "grad", 0.2, 0.3, cell={"sweep": "envs", "label": "panda-x-s0",
                                                                  "values": {"env": "panda", "method": "grad"}})
    for env, n, name in (("dubins", "4000", "cem"), ("pointmaze", "4000", "cem")):  # one cell an env, the same
        classical_run(root, f"solo-{env}", env, name, 0.6, 0.3, cell={  # n_specs; no value differs within one
            "sweep": "one", "cell": f"{env}-{n}-cem-s0-0a1b2c3e", "label": f"{env}-{n}-cem-s0",
            "values": {"data.n_specs": n, "env": env, "method": "cem"}})
    labels = {(r["env"], r["method"]): r["label"] for r in gather(root / "compare").rows}
    assert labels == {("linear", "grad"): "grad", ("linear", "cem"): "cem",
                      ("dubins", "grad"): "grad",  # its env's only cell: the method, as Linear's cells
                      ("dubins", "cem"): "cem", ("pointmaze", "cem"): "cem",
                      ("panda", "cem"): "panda-cem", ("panda", "grad"): "panda-x"}


def test_an_evaluation_over_all_specs_is_never_pooled_with_the_solved_ones(tmp_path) -> None:
    """``eval.specs=all`` scores other specifications from other starts: its own section, beside
    the same method's rate over the solved ones, and in no figure."""
    from reports import views

    root = tmp_path / "home"
    classical_run(root, "grad", "panda", "grad", 0.9, 5.0)  # over the solved specs: 18 of 20
    settings = {"n_specs": N_SPECS, "samples": 16, "ode_steps": 10, "ood": 0, "refine_steps": 0,
                "method": {"name": "grad", "inits": 64, "iterations": 50}, "specs": "all"}
    write_results(root / "compare" / "grad", "-splitval-specsall", settings, {"val": (0.6, 7.0)})  # 12 of 20
    classical_run(root, "grad-again", "panda", "grad", 0.5, 5.0)  # a repeat over the solved specs only
    rows = [r for r in gather(root).rows if "again" not in r["run_dir"]]
    assert {(r["results_file"], r["specs"]) for r in rows} == {
        ("results-splitval.json", "solved"), ("results-splitval-specsall.json", "all")}
    built = build(root / "compare", tmp_path / "out", scenes=False)
    (main,) = [d for d in built.figures if d.name == "main_comparison"][0].records
    assert (main["val"], main["val_n"], main["n_val"]) == (0.7, 2 * N_SPECS, 2)  # the two solved; not the all-specs
    drawn = [d for d in built.figures if d.name == "all_specs"][0]
    assert all(path.exists() for path in drawn.paths)
    (record,) = drawn.records
    assert (record["env"], record["label"], record["split"]) == ("panda", "grad", "val")
    # beside it the same run's solved rate, not the label's pooled 0.7 over 40
    assert (record["all"], record["all_n"], record["solved"], record["solved_n"]) == (0.6, N_SPECS, 0.9, N_SPECS)
    assert record["all_ci"] == pytest.approx(wilson_by_hand(12, N_SPECS), abs=1e-9)
    text = built.report.read_text()
    assert "## Every specification, solved by the data generator or not" in text
    assert "| panda | grad | val | 0.600 [0.39, 0.78] | 20 | 0.900 [0.70, 0.97] | 20 |" in text
    (other,) = views.all_specs([{**r, "run_dir": "/elsewhere"} if r["specs"] == "all" else r for r in gather(root).rows])
    assert (other["solved"], other["solved_n"]) == (0.7, 2 * N_SPECS)  # no solved result of its own: the label's
    (root / "compare" / "grad" / "results-splitval-specsall.json").unlink()
    text = build(root / "compare", tmp_path / "none", scenes=False).report.read_text()
    assert "*Not drawn: no eval.specs=all results" in text
