"""The main comparison, paired: every method of an env against gcn + flow on the same
specifications (reports.paired_methods), checked against counts worked out by hand from the
synthetic eval csv files of test_report (split at rate r: its first round(20 r) specs satisfied)."""

from __future__ import annotations

import csv

import pytest

from reports.build import build
from reports.gather import gather
from reports.paired_methods import _reference, methods
from reports.views import solved_only
from test_report import classical_root, learned_run
from test_stats import binomial_two_sided

BOTH = {"train": (0.8, 0.5), "val": (0.6, 0.5)}  # gcn + flow seed 0: 16 and 12 of 20


def linear_root(root):
    """Linear: grad 18, grad_lite 8, cem 10 of 20 val specs (seed 0); gcn + flow seeds 0 and 1
    (12 and 10 of 20 val); goal + ctg seed 0 (7); gcn + flow at 2 steps only (no 10: no
    reference); Dubins: a grad run and gcn + flow at 2 and 100 steps (no reference there)."""
    classical_root(root)
    learned_run(root, "gcn-s0", "linear", "gcn", "flow", 0, [("", 10, 0, BOTH)])
    learned_run(root, "gcn-s1", "linear", "gcn", "flow", 1, [("", 10, 0, {"train": (0.7, 0.5), "val": (0.5, 0.5)})])
    learned_run(root, "ctg-s0", "linear", "goal", "ctg", 0, [("", 10, 0, {"train": (0.4, 1.2), "val": (0.35, 1.2)})])
    learned_run(root, "dubins-gcn", "dubins", "gcn", "flow", 0,
                [(f"-ode_steps{n}", n, 0, {"train": (0.9, 0.1), "val": (0.4, 0.1)}) for n in (2, 100)])
    return root


def by_label(records: list[dict], split: str = "val") -> dict[str, dict]:
    return {r["label"]: r for r in records if r["split"] == split}


def test_each_method_is_paired_with_gcn_flow_on_the_same_specs_by_hand(tmp_path) -> None:
    records = methods(solved_only(gather(linear_root(tmp_path)).rows))
    assert {r["env"] for r in records} == {"linear"}  # Dubins has no gcn + flow at 10 steps
    val = by_label(records)
    assert set(val) == {"grad", "grad_lite", "cem", "goal+ctg"}  # the reference is not paired with itself
    # grad's seed 0 (18 of 20) against gcn + flow's seed 0 (12): specs 12..17 only grad satisfies
    grad = val["grad"]
    assert (grad["reference_label"], grad["seeds"], grad["n_pairs"]) == ("gcn+flow", 1, 20)
    assert (grad["only_reference"], grad["only_method"]) == (0, 6)
    assert (grad["rate"], grad["reference_rate"], grad["diff"]) == pytest.approx((0.9, 0.6, 0.3))
    assert grad["p_mcnemar"] == pytest.approx(binomial_two_sided(0, 6))
    assert grad["encoder"] == "" and grad["ode_steps"] is None
    assert (val["grad_lite"]["only_reference"], val["grad_lite"]["only_method"]) == (4, 0)
    ctg = val["goal+ctg"]
    assert (ctg["only_reference"], ctg["only_method"], ctg["ode_steps"], ctg["scale"]) == (5, 0, 10, "cpu")
    train = by_label(records, "train")
    assert set(train) == {"goal+ctg"}  # the classical runs have no train split
    assert (train["goal+ctg"]["only_reference"], train["goal+ctg"]["only_method"]) == (8, 0)
    order = [r["label"] for r in records if r["split"] == "val"]
    assert order == ["grad_lite", "grad", "cem", "goal+ctg"]  # the main comparison's order, val first
    assert [r["split"] for r in records] == ["val"] * 4 + ["train"]


def test_the_reference_is_the_gcn_flow_label_with_the_most_seeds_then_the_shortest() -> None:
    flow = {"encoder": "gcn", "method": "flow-mlp", "ode_steps": 10}
    labels = {"gcn+flow [a-long-sweep]": {0: flow, 1: flow}, "gcn+flow": {0: flow},
              "gcn+flow (100 steps)": {0: {**flow, "ode_steps": 100}, 1: {**flow, "ode_steps": 100}},
              "gru+flow": {0: {**flow, "encoder": "gru"}, 1: flow, 2: flow}}
    assert _reference(labels) == "gcn+flow [a-long-sweep]"
    labels["gcn+flow [b]"] = {0: flow, 1: flow}
    assert _reference(labels) == "gcn+flow [b]"
    assert _reference({"ctg": {0: {"encoder": "goal", "method": "ctg", "ode_steps": 10}}}) is None


def test_a_run_on_another_dataset_of_the_env_is_not_paired(tmp_path) -> None:
    root = linear_root(tmp_path)
    learned_run(root, "gru-other", "linear", "gru", "flow", 0, [("", 10, 0, BOTH)])
    cfg = root / "runs" / "gru-other" / "config.yaml"
    cfg.write_text(cfg.read_text().replace("/nowhere/linear", "/nowhere/linear-n4000"))
    assert "gru+flow" not in by_label(methods(solved_only(gather(root).rows)))


def test_report_writes_paired_methods_csv_and_its_table(tmp_path) -> None:
    built = build(linear_root(tmp_path / "home"), tmp_path / "out", scenes=False)
    with open(tmp_path / "out" / "paired_methods.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    grad = [r for r in rows if (r["split"], r["label"]) == ("val", "grad")][0]
    assert (grad["only_reference"], grad["only_method"], grad["dataset"]) == ("0", "6", "linear")
    section = built.report.read_text().split("### Paired against gcn + flow")[1].split("\n## ")[0]
    assert "| cpu | linear | val | grad | – | gcn+flow | 20 x 1 | 0.900 [0.70, 0.97] | 0.600 |" in section
    # one family (nothing declared): Holm over its rows' p; grad's verdict follows from its adjusted p
    from reports.stats import holm

    assert {r["family"] for r in rows} == {"methods (undeclared)"} and grad["test"] == "mcnemar"
    assert [float(r["p_holm"]) for r in rows] == pytest.approx(holm([float(r["p"]) for r in rows]))
    assert grad["verdict"] == ("higher" if float(grad["p_holm"]) < 0.05 else "inconclusive")
