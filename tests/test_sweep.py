"""Sweeps: the file format and its errors, stable cell ids, skipping finished cells, resuming
a killed cell, failures that do not stop the rest, the submitit path, and the shipped files."""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ablate.cli import main
from ablate.sweep.cell import CELL_FILE, is_done, run_cell
from ablate.sweep.run import run_sweep
from ablate.sweep.spec import cell_id, load
from envs import ENVS

SWEEPS = Path(__file__).parents[1] / "sweeps"
TINY = ["data.n_specs=10", "data.workers=1", "model.dim=8", "model.x0_dim=8", "encoder.hidden=16",
        "encoder.out_dim=16", "trainer.max_epochs=1", "trainer.batch_size=8", "eval.n_specs=1",
        "eval.samples=4", "eval.ode_steps=2", "logger.wandb=disabled"]


def write(tmp_path: Path, spec: dict, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(spec))  # JSON is YAML
    return path


def test_grid_zip_exclude_seeds_and_variants_expand_as_written(tmp_path) -> None:
    path = write(tmp_path, {
        "name": "x", "fixed": ["env=linear"],
        "grid": {"encoder": ["gcn", "gru", "treelstm"], "model.dim": [8, 16, 32],
                 "method": {"flow": ["backbone=flow"], "grad": ["method=grad"]}},
        "zip": [["encoder", "model.dim"]], "exclude": [{"encoder": "gru", "method": "grad"}],
        "seeds": [0, 1], "eval": {"fixed": ["split=val"], "grid": {"ode_steps": [10, 100]}}})
    cells = load(path).cells
    combos = [(c.values["encoder"], c.values["model.dim"], c.values["method"]) for c in cells[::2]]
    assert combos == [("gcn", "8", "flow"), ("gcn", "8", "grad"), ("gru", "16", "flow"),
                      ("treelstm", "32", "flow"), ("treelstm", "32", "grad")]
    assert [c.overrides[-1] for c in cells[:2]] == ["seed=0", "seed=1"]
    first = cells[0]
    assert first.overrides == ["env=linear", "encoder=gcn", "model.dim=8", "backbone=flow", "seed=0"]
    assert first.evals == [["split=val", "ode_steps=10"], ["split=val", "ode_steps=100"]]
    assert first.method == "learned" and first.label == "gcn-8-flow-s0"
    grad = cells[2]
    assert grad.method == "grad" and grad.evals == [["split=val"]]  # ode_steps means nothing to it


def test_cell_ids_are_stable_and_depend_only_on_the_resolved_settings(tmp_path) -> None:
    spec = {"name": "x", "grid": {"encoder": ["gcn", "gru"], "backbone": ["flow"]}, "seeds": [0]}
    a = [c.id for c in load(write(tmp_path, spec, "a.yaml")).cells]
    reordered = {"seeds": [0], "grid": {"backbone": ["flow"], "encoder": ["gcn", "gru"]}, "name": "x"}
    b = sorted(c.id.rsplit("-", 1)[1] for c in load(write(tmp_path, reordered, "b.yaml")).cells)
    assert sorted(i.rsplit("-", 1)[1] for i in a) == b
    assert a == [c.id for c in load(write(tmp_path, spec, "c.yaml")).cells]
    assert len(set(a)) == 2
    # a known value: the id is sha1 of the sorted overrides, so it never changes between versions
    assert cell_id("gcn-s0", ["encoder=gcn", "seed=0"], [[]]) == cell_id("gcn-s0", ["seed=0", "encoder=gcn"], [[]])
    assert cell_id("gcn-s0", ["encoder=gcn", "seed=0"], [[]]) == "gcn-s0-554a7be6"


@pytest.mark.parametrize("spec,message", [
    ({"name": "x", "grid": {"encoder": []}}, "grid.encoder: expected a non-empty list"),
    ({"name": "x", "grid": {"encoder": ["gcn"]}, "zip": [["encoder", "seed"]]}, "zip: 'seed' is not a grid key"),
    ({"name": "x", "grid": {"a": [1, 2], "b": [1]}, "zip": [["a", "b"]]}, "zip: zipped keys need lists of equal length"),
    ({"name": "x", "grid": {"a": [1]}, "exclude": [{"c": 1}]}, "exclude: 'c' is not a grid key"),
    ({"name": "x", "grid": {"a": [1]}, "seeds": "0"}, "seeds: expected a non-empty list of integers"),
    ({"name": "x", "gird": {"a": [1]}}, "unknown key(s) ['gird']"),
    ({"name": "x", "fixed": "env=linear"}, "fixed: expected a list of key=value strings"),
    ({"name": "x", "grid": {"m": {"a": ["method=grd"]}}}, "grid m=a: unknown method 'grd'"),
    ({"name": "x", "grid": {"a": [1]}, "exclude": [{"a": 1}]}, "the grid has no cells"),
    ({"name": "x", "eval": {"grid": {"ood": [0]}, "fixd": []}}, "eval: expected a mapping with keys"),
])
def test_bad_sweep_files_get_errors_naming_file_and_key(tmp_path, capsys, spec, message) -> None:
    path = write(tmp_path, spec)
    assert main(["sweep", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and message in err, err


def test_a_sweep_file_that_is_not_yaml_gets_one_line_with_its_position(tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: x\nfixed: [env=linear, eval.splits=[val]]\ngrid: {encoder: [gcn]}\n")
    assert main(["sweep", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"{path}: not valid YAML: expected ',' or ']', but got '[' at line 2, column 33" in err, err


def test_every_shipped_sweep_file_expands(capsys) -> None:
    names = {p.stem for p in SWEEPS.glob("*.yaml")}
    assert {"main", "encoders", "encoders_linear_cpu", "ode_steps", "templates", "ood", "smoke"} <= names
    for path in SWEEPS.glob("*.yaml"):
        sweep = load(path)
        assert sweep.cells and len({c.id for c in sweep.cells}) == len(sweep.cells), path
        assert "scale=paper" in load(path, ["scale=paper"]).cells[0].overrides
    main_cells = load(SWEEPS / "main.yaml").cells  # 5 envs x 7 methods, less 4 on each maze
    assert len(main_cells) == 27 and {c.values["env"] for c in main_cells} == set(ENVS)
    assert not [c for c in main_cells if c.values["env"] in ("pointmaze", "antmaze")
                and c.values["method"] in ("grad_lite", "grad", "cem", "ctg")]  # need differentiable dynamics
    assert len(load(SWEEPS / "ode_steps.yaml").cells) == 1  # eval-only grid: trained once
    assert len(load(SWEEPS / "ode_steps.yaml").cells[0].evals) == 8
    assert len(load(SWEEPS / "ood.yaml").cells) == 4 and len(load(SWEEPS / "ood.yaml").cells[0].evals) == 5
    study = load(SWEEPS / "study_encoders.yaml").cells  # 4 encoders x 2 seeds; OOD k = 1, 3, 5, 8 each
    assert len(study) == 8 and all(len(c.evals) == 4 and "scale=study" in c.overrides for c in study)
    assert [len(load(SWEEPS / f"study_{n}.yaml").cells) for n in ("ode_steps", "augment")] == [1, 2]
    envs = load(SWEEPS / "study_envs.yaml").cells  # gcn + flow on the four other envs; classical where they apply
    learned = {c.values["env"]: c.overrides for c in envs if c.values["method"] == "telograf"}
    assert sorted(learned) == ["antmaze", "dubins", "panda", "pointmaze"] and len(envs) == 25
    (longer,) = [c for c in envs if c.values["method"] == "telograf_e600"]  # Panda's few steps an epoch
    assert longer.values["env"] == "panda" and "trainer.max_epochs=600" in longer.overrides
    linear = sorted(c.values["method"] for c in envs if c.values["env"] == "linear")
    assert linear == ["cem", "ctg", "grad", "grad_lite", "ltldog", "telograd"]  # telograf: the encoder study's
    baselines = {c.values["env"] for c in envs if c.values["method"] in ("telograd", "ctg", "ltldog")}
    assert baselines == {"linear", "dubins", "panda"}
    assert "data.n_specs=4000" in learned["antmaze"] and all("scale=study" in o for o in learned.values())
    mazes = {(c.values["env"], c.values["method"]) for c in envs if c.values["env"] in ("pointmaze", "antmaze")}
    assert mazes == {(e, m) for e in ("pointmaze", "antmaze") for m in ("telograf", "telograf_unet")}
    unet = [c.overrides for c in envs if c.values["method"] == "telograf_unet"]
    assert all("model.net=unet" in o and "scale=study" in o for o in unet)


def test_a_classical_cell_evaluates_to_its_scale_s_protocol() -> None:
    """``scale=study`` in a sweep gives a classical cell the preset's dataset and evaluation
    (256 specifications a split), not the base config's 64: the same specifications as the
    learned cells beside it."""
    from ablate.config import compose, compose_eval
    from ablate.method_eval import split_overrides
    from ablate.sweep.cell import classical_overrides

    cell = next(c for c in load(SWEEPS / "study_envs.yaml").cells if c.values == {
        "env": "linear", "data.n_specs": "10000", "method": "cem"})
    run, evals, rest = split_overrides(classical_overrides(cell))
    assert "scale=study" in run and rest == []
    cfg = compose_eval(compose(run), evals)
    assert (cfg.eval.n_specs, cfg.eval.samples, cfg.data.n_specs) == (256, 1024, 10000)
    run, evals, _ = split_overrides([*classical_overrides(cell), "n_specs=8"])  # an explicit setting wins
    assert compose_eval(compose(run), evals).eval.n_specs == 8


def test_only_keeps_the_cells_matching_a_pattern(tmp_path, capsys) -> None:
    path = write(tmp_path, {"name": "x", "fixed": ["env=linear"], "grid": {"encoder": ["gcn", "gru"]},
                            "seeds": [0, 1]})
    root = str(tmp_path / "runs")
    assert main(["sweep", str(path), "--root", root, "--dry-run", "--only", "*-s0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("x: 2 cells") and "gcn-s0-" in out and "gru-s0-" in out and "-s1-" not in out
    assert main(["sweep", str(path), "--root", root, "--dry-run", "--only", "gru-s1", "--only", "gcn-*"]) == 0
    assert capsys.readouterr().out.startswith("x: 3 cells")
    assert main(["sweep", str(path), "--root", root, "--only", "treelstm*"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--only 'treelstm*' matches no cell; cells: gcn-s0, gcn-s1, gru-s0, gru-s1" in err
    assert not (tmp_path / "runs").exists()


# ----------------------------------------------------------------------------- settings checked first


@pytest.mark.parametrize("spec,extra,where,message", [
    ({"grid": {"encoder": ["gcn", "gru", "treelstn"]}}, [], "treelstn-s0-",
     "unknown encoder 'treelstn'; choose one of"),
    ({"fixed": ["trainer.max_epoch=3"], "grid": {"encoder": ["gcn"]}}, [], "gcn-s0-",
     "unknown key 'trainer.max_epoch'; did you mean 'trainer.max_epochs'?"),
    ({"grid": {"encoder": ["gcn"]}, "eval": {"fixed": ["split=val"], "grid": {"ode_step": [1, 2]}}}, [], "gcn-s0-",
     "eval [split=val ode_step=1]: unknown eval key 'ode_step'; did you mean 'ode_steps'?"),
    ({"grid": {"encoder": ["gcn"], "trainer.max_epochs": [2, 0]}}, [], "gcn-0-s0-",
     "trainer.max_epochs=0: must be >= 1"),
    ({"grid": {"encoder": ["gcn"]}, "eval": {"fixed": ["n_specs=0"]}}, [], "gcn-s0-",
     "eval [n_specs=0]: eval.n_specs=0: must be >= 1"),
    ({"grid": {"encoder": ["gcn"]}}, ["model.dim=12"], "gcn-s0-", "model.dim=12: the U-Net"),  # --set
    ({"grid": {"method": {"grad": ["method=grad", "iteration=3"]}}}, [], "grad-s0-",
     "unknown setting 'iteration' of method grad; did you mean 'iterations'?"),
    ({"grid": {"method": {"cem": ["method=cem"]}}, "eval": {"fixed": ["splt=val"]}}, [], "cem-s0-",
     "unknown key 'splt' (neither an eval key nor a setting of method cem); did you mean 'split'?"),
    ({"grid": {"method": {"cem": ["method=cem"]}}, "eval": {"fixed": ["n_specs=0"]}}, [], "cem-s0-",
     "eval.n_specs=0: must be >= 1"),
])
def test_a_cell_with_bad_settings_refuses_the_sweep_before_anything_is_made(tmp_path, capsys, spec, extra,
                                                                            where, message) -> None:
    path = write(tmp_path, {"name": "bad", "fixed": ["env=linear"], **spec})
    root = tmp_path / "runs"
    sets = [a for o in extra for a in ("--set", o)]
    for flags in (["--dry-run"], []):  # listed, or launched: refused the same way, nothing made
        assert main(["sweep", str(path), "--root", str(root), *sets, *flags]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"ablate sweep: error: {path}: cell {where}") and message in err, err
        assert len(err.strip().splitlines()) == 1, err
        assert not root.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_the_refusal_counts_the_other_bad_cells(tmp_path, capsys) -> None:
    path = write(tmp_path, {"name": "bad", "fixed": ["encoder.hiden=8"], "grid": {"encoder": ["gcn", "gru", "goal"]}})
    assert main(["sweep", str(path), "--root", str(tmp_path / "runs"), "--dry-run"]) == 2
    assert "(2 more of 3 cells refused)" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted(SWEEPS.glob("*.yaml")), ids=lambda p: p.stem)
@pytest.mark.parametrize("extra", [[], ["scale=paper"]], ids=["", "paper"])
def test_every_shipped_sweep_file_passes_the_check(tmp_path, path, extra) -> None:
    """sweeps/compare/ holds ablate compare's files (fit, eval, methods), not sweep files."""
    from ablate.sweep.run import check_settings, cell_folder

    sweep = load(path, extra)
    check_settings(sweep, {c.id: cell_folder(tmp_path, sweep, c) for c in sweep.cells})


def test_a_trained_cell_without_an_eval_section_is_done_with_its_fit(tmp_path) -> None:
    from ablate.sweep.cell import result_files

    sweep = load(write(tmp_path, {"name": "x", "grid": {"method": {"flow": ["encoder=gcn"], "cem": ["method=cem"]}}}))
    flow, cem = sorted(sweep.cells, key=lambda c: c.label, reverse=True)
    assert flow.evals == [[]] == cem.evals  # as the ids of cells run before have them
    assert result_files(flow, tmp_path) == [tmp_path / "results.json"]  # the fit's own evaluation, not again
    assert result_files(cem, tmp_path) == [tmp_path / "results-eval.json"]


@pytest.mark.heavy(30)
def test_a_failed_cell_is_reported_with_its_log_and_retried_while_done_ones_are_skipped(
        tiny_data, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path / "home"))
    spec = {"name": "t", "fixed": ["env=linear", f"data.path={tiny_data}", *TINY[2:]],
            "grid": {"method": {"cem": ["method=cem", "iterations=2"],
                                "broken": ["method=cem", "iterations=2", f"data.path={tmp_path / 'no-data'}"]}},
            "eval": {"fixed": ["split=val", "n_specs=1"]}}
    path = write(tmp_path, spec)
    root = tmp_path / "runs"
    summary, failed = run_sweep(path, root, workers=2, progress=False)
    assert failed == 1 and "FAILED" in summary and "1 of 2 cells failed" in summary
    sweep = load(path)
    assert {c.label: is_done(c, root / "t" / c.id) for c in sweep.cells} == {"cem-s0": True, "broken-s0": False}
    broken = next(c for c in sweep.cells if c.label == "broken-s0")
    log = root / "t" / broken.id / "log.txt"
    assert f"log: {log}" in summary and "no-data" in log.read_text()
    cem = next(c for c in sweep.cells if c.label == "cem-s0")
    assert [p.name for p in (root / "t" / cem.id).glob("results*.json")] == ["results-splitval-n_specs1.json"]
    stamps = {p: p.stat().st_mtime_ns for p in root.rglob("results*.json")}
    assert main(["sweep", str(path), "--root", str(root)]) == 1  # the broken cell fails again ...
    assert capsys.readouterr().out.count("skipped (done)") == 1  # ... and the finished one is not touched
    assert stamps == {p: p.stat().st_mtime_ns for p in root.rglob("results*.json")}


@pytest.mark.heavy(32)
def test_a_cell_killed_mid_training_resumes_from_its_checkpoint(tiny_data, tmp_path, caplog) -> None:
    fixed = ["env=linear", f"data.path={tiny_data}", *TINY[2:6], "trainer.max_epochs=10",
             "trainer.batch_size=8", "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1", "logger.wandb=disabled"]
    path = write(tmp_path, {"name": "k", "fixed": fixed, "grid": {"encoder": ["gcn"]}})
    root = tmp_path / "runs"
    (cell,) = load(path).cells
    folder = root / "k" / cell.id
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}
    proc = subprocess.Popen([sys.executable, "-m", "ablate", "sweep", str(path), "--root", str(root)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    ckpt = folder / "checkpoints" / "last.ckpt"
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline:
        time.sleep(0.05)
    assert ckpt.exists(), "no checkpoint within 2 minutes"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not is_done(cell, folder)
    import torch
    epoch_killed = torch.load(ckpt, map_location="cpu", weights_only=True)["epoch"]
    assert epoch_killed < 9
    with caplog.at_level(logging.INFO):
        run_cell(cell, folder)  # what the sweep's cell process runs: Lightning restores it, trains on
    assert is_done(cell, folder)
    assert "Restoring states from the checkpoint" in caplog.text or "Restored all states" in caplog.text
    assert torch.load(ckpt, map_location="cpu", weights_only=True)["epoch"] >= epoch_killed


@pytest.mark.heavy(17)
def test_the_submitit_executor_runs_cells(tiny_data, tmp_path) -> None:
    pytest.importorskip("submitit")
    path = write(tmp_path, {"name": "sub", "grid": {"method": {"cem": ["method=cem", "iterations=2", "population=8",
                                                                       "elites=2"]}},
                            "fixed": ["env=linear", f"data.path={tiny_data}"],
                            "eval": {"fixed": ["split=val", "n_specs=1"]}})
    root = tmp_path / "runs"
    summary, failed = run_sweep(path, root, executor="submitit", cluster="local", progress=False)
    assert failed == 0, summary
    (cell,) = load(path).cells
    assert is_done(cell, root / "sub" / cell.id)
    assert json.loads((root / "sub" / cell.id / CELL_FILE).read_text())["sweep"] == "sub"
    assert any((root / "sub" / ".submitit").rglob("*_log.out"))



@pytest.mark.heavy(70)
def test_the_smoke_sweep_and_the_report_run_end_to_end(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path))
    assert main(["sweep", str(SWEEPS / "smoke.yaml"), "--workers", "2"]) == 0
    assert "all 3 cells done" in capsys.readouterr().out
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*") if p.is_file()}
    assert main(["sweep", str(SWEEPS / "smoke.yaml")]) == 0  # a rerun skips every finished cell ...
    assert capsys.readouterr().out.count("skipped (done)") == 3
    assert stamps == {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*") if p.is_file()}  # ... untouched
    assert main(["sweep", str(SWEEPS / "smoke.yaml"), "--dry-run"]) == 0
    assert capsys.readouterr().out.count(" done ") == 3
    (cell,) = sorted((tmp_path / "runs" / "smoke").glob("gcn-flow-*"))
    assert sorted(p.name for p in cell.glob("results*.json")) == [  # the fit's, then one per eval setting
        "results-n_specs4-samples16-ode_steps10.json", "results-n_specs4-samples16-ode_steps2.json", "results.json"]
    assert main(["eval", f"run={cell}", "scenes=2"]) == 0  # the example scenes the report draws
    assert main(["report", str(tmp_path / "runs"), "--out", str(tmp_path / "report")]) == 0
    capsys.readouterr()
    report = (tmp_path / "report" / "report.md").read_text()
    for label in ("gcn+flow", "gru+flow", "grad_lite"):
        assert label in report, label
    for figure in ("main_comparison", "encoders", "templates_bars", "ode_steps", "scenes"):
        for suffix in (".png", ".pdf"):
            path = tmp_path / "report" / "figures" / (figure + suffix)
            assert path.exists() and path.stat().st_size > 1000, path
    with open(tmp_path / "report" / "table.csv") as f:
        rows = list(csv.DictReader(f))
    steps = {r["ode_steps"] for r in rows if r["sweep"] == "smoke" and r["method"] == "flow"}
    assert {"2", "10"} <= steps


# ----------------------------------------------------------------------------- folders stay apart


@pytest.mark.parametrize("name", ["../../escape", "a/b", "..", ".hidden", "a\\b", 5])
def test_a_sweep_name_must_be_one_folder_under_the_root(tmp_path, capsys, name) -> None:
    path = write(tmp_path, {"name": name, "grid": {"method": {"cem": ["method=cem"]}}})
    root = tmp_path / "a" / "runs"
    for flags in (["--dry-run"], []):
        assert main(["sweep", str(path), "--root", str(root), *flags]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ablate sweep: error:") and f"{path}: name:" in err and repr(name) in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["s.yaml"]  # nothing made, inside the root or out


def test_a_cell_folder_outside_the_root_is_refused(tmp_path) -> None:
    from ablate.config import ConfigError
    from ablate.sweep.run import cell_folder
    from ablate.sweep.spec import Sweep

    sweep = load(write(tmp_path, {"name": "x", "grid": {"encoder": ["gcn"]}}))
    assert cell_folder(tmp_path, sweep, sweep.cells[0]) == tmp_path / "x" / sweep.cells[0].id
    for name in ("../escape", ".", "a/b"):  # a Sweep made in code, past load()'s checks
        with pytest.raises(ConfigError, match="not inside the runs root"):
            cell_folder(tmp_path, Sweep(name, sweep.cells, {}, sweep.path), sweep.cells[0])


@pytest.mark.parametrize("spec", [{"seeds": [0, 0]}, {"grid": {"encoder": ["gcn", "gcn"]}},
                                  {"grid": {"ood": [1, "1"]}}])
def test_cells_that_would_share_a_folder_are_refused(tmp_path, spec) -> None:
    from ablate.config import ConfigError

    with pytest.raises(ConfigError, match="have the same settings"):
        load(write(tmp_path, {"name": "x", "grid": {"encoder": ["gcn"]}, **spec}))


def test_the_id_follows_the_settings_that_take_effect() -> None:
    """The last value of a key wins, so its order matters; the order of different keys does not."""
    assert cell_id("c", ["k=1", "k=2"], [[]]) != cell_id("c", ["k=2", "k=1"], [[]])
    assert cell_id("c", ["k=1", "k=2"], [[]]) == cell_id("c", ["k=2"], [[]])
    assert cell_id("c", ["a=1", "b=2"], [["x=1", "y=2"]]) == cell_id("c", ["b=2", "a=1"], [["y=2", "x=1"]])
    assert cell_id("c", [], [["split=val", "splits=[train]"]]) != cell_id("c", [], [["splits=[train]", "split=val"]])
    assert cell_id("gcn-s0", ["encoder=gcn", "seed=0"], [[]]) == "gcn-s0-554a7be6"  # unchanged


def test_a_folder_holding_another_cells_record_is_refused(tmp_path, capsys) -> None:
    path = write(tmp_path, {"name": "x", "grid": {"method": {"cem": ["method=cem", "iterations=2"]}},
                            "eval": {"fixed": ["split=val"]}})
    root = tmp_path / "runs"
    (cell,) = load(path).cells
    folder = root / "x" / cell.id
    folder.mkdir(parents=True)
    other = {**cell.to_json(), "overrides": [*cell.overrides[:-1], "iterations=3", cell.overrides[-1]]}
    (folder / CELL_FILE).write_text(json.dumps(other))
    (folder / "results-splitval.json").write_text(json.dumps({"metrics": {"val": {"satisfaction": 1.0, "n_specs": 1}}}))
    (folder / "eval-splitval.csv").write_text("split,spec,satisfied\nval,0,True\n")  # the other cell's, "done"
    assert is_done(cell, folder)
    for flags in (["--dry-run"], []):
        assert main(["sweep", str(path), "--root", str(root), *flags]) == 2
        err = capsys.readouterr().err
        assert f"{folder / CELL_FILE}: the folder holds cell" in err and "other settings" in err, err
    (folder / CELL_FILE).write_text(json.dumps(cell.to_json()))  # its own record: done, skipped
    assert main(["sweep", str(path), "--root", str(root), "--dry-run"]) == 0


def test_sweep_files_are_found_from_any_folder_and_a_local_one_wins(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)  # not the repository: the shipped files come from the package
    root = tmp_path / "runs"
    for name in ("smoke", "smoke.yaml", "sweeps/smoke.yaml"):
        assert main(["sweep", name, "--dry-run", "--root", str(root)]) == 0, capsys.readouterr().err
        assert capsys.readouterr().out.startswith(f"smoke: {len(load(SWEEPS / 'smoke.yaml').cells)} cells under ")
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "smoke.yaml").write_text("name: mine\nfixed: [env=linear]\ngrid:\n  encoder: [gcn, gru]\n")
    assert main(["sweep", "sweeps/smoke.yaml", "--dry-run", "--root", str(root)]) == 0
    assert capsys.readouterr().out.startswith("mine: 2 cells under ")  # the local file, not the shipped one
    (tmp_path / "smoke.yaml").write_text("name: here\ngrid:\n  encoder: [gcn]\n")
    assert main(["sweep", "smoke", "--dry-run", "--root", str(root)]) == 0
    assert capsys.readouterr().out.startswith("here: 1 cell under ")
    assert main(["sweep", "smok", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "smok: no such sweep file here, nor shipped with ablate (shipped: " in err and "smoke" in err
    assert err.count("\n") == 1


def test_dry_run_costs_cells_by_the_minutes_finished_ones_took(tmp_path, capsys) -> None:
    from ablate.sweep.executors import DONE_LINE, LOG_FILE
    from ablate.sweep.run import cell_folder

    path = write(tmp_path, {"name": "x", "fixed": ["env=linear"], "grid": {"encoder": ["gcn", "gru"]},
                            "seeds": [0, 1]})
    root = tmp_path / "runs"
    assert main(["sweep", str(path), "--root", str(root), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1].startswith("cost: 4 cells to run, minutes unknown: no finished cell")
    sweep = load(path)
    cells = {c.label: c for c in sweep.cells}
    for label, tries in (("gcn-s0", [(300.0, 1), (240.0, 0)]), ("gru-s0", [(60.0, 0)])):  # gcn: resumed once
        folder = cell_folder(root, sweep, cells[label])
        folder.mkdir(parents=True)
        (folder / "results.json").write_text(json.dumps({"metrics": {"val": {"satisfaction": 0.0, "n_specs": 1}}}))
        (folder / "eval.csv").write_text("split,spec,satisfied\nval,0,False\n")  # a result to trust
        (folder / LOG_FILE).write_text("".join(f"=== start\n{DONE_LINE} {s} s, exit {c}\n" for s, c in tries))
    assert main(["sweep", str(path), "--root", str(root), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    minutes = {line.split()[0].rsplit("-", 1)[0]: line.split()[4:6] for line in lines[3:7]}
    assert minutes == {"gcn-s0": ["9.0", "ran"], "gru-s0": ["1.0", "ran"],  # every try counts: 300 + 240 s
                       "gcn-s1": ["~9.0", "(its"], "gru-s1": ["~1.0", "(its"]}
    assert lines[-1] == ("cost: 2 cells to run x ~5.0 min = ~10 min on one worker (--workers N: about 1/N of it; "
                         "measured on 2 finished cells)")
