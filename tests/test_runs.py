"""ablate runs: one line per run folder under a root (settings, epochs, best val loss,
satisfaction), unreadable files shown as ?, never a traceback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from ablate.cli import main
from ablate.runs import describe, find_runs


def results(path: Path, **splits: tuple[float, int]) -> None:
    path.write_text(json.dumps({"eval": {}, "metrics": {
        split: {"satisfaction": rate, "n_specs": n} for split, (rate, n) in splits.items()}}))


def trained(folder: Path, encoder: str, backbone: str, net: str, env: str, seed: int, losses: list[float]) -> Path:
    (folder / "logs").mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump({
        "seed": seed, "scale": "cpu", "encoder": {"name": encoder, "hidden": 8}, "backbone": {"name": backbone},
        "env": {"name": env}, "model": {"net": net, "dim": 8}}))
    rows = ["epoch,step,train/loss,val/loss"]
    for epoch, loss in enumerate(losses):
        rows += [f"{epoch},{2 * epoch},1.5,", f"{epoch},{2 * epoch + 1},,{loss}"]
    (folder / "logs" / "metrics.csv").write_text("\n".join(rows) + "\n")
    return folder


@pytest.fixture
def root(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    a = trained(root / "gcn-flow-linear-cpu-s0", "gcn", "flow", "unet", "linear", 0, [2.5, 1.25, 1.5])
    results(a / "results.json", train=(0.61, 64), val=(0.515625, 64))
    results(a / "results-splitval-ode_steps100.json", val=(0.55, 64))
    b = trained(root / "sweeps" / "enc" / "gru-s1-0123abcd", "gru", "flow", "mlp", "dubins", 1, [3.0, 2.0])
    results(b / "results.json", val=(0.25, 4))
    (b / "wandb" / "run-1" / "files").mkdir(parents=True)  # wandb's own config.yaml: not a run
    (b / "wandb" / "run-1" / "files" / "config.yaml").write_text("x: 1\n")
    broken = root / "broken"
    (broken / "logs").mkdir(parents=True)
    (broken / "config.yaml").write_text("encoder: {name: [unclosed\n")
    (broken / "logs" / "metrics.csv").write_text("epoch,step,val/loss\nnot-a-number,1,x\n")
    (broken / "results.json").write_text("{truncated")
    (root / ".submitit" / "x").mkdir(parents=True)  # hidden: not searched
    (root / ".submitit" / "x" / "config.yaml").write_text("seed: 0\n")
    (root / "empty-cell").mkdir()  # a sweep cell not run yet: no config.yaml, no run
    (root / "empty-cell" / "cell.json").write_text("{}")
    return root


def test_each_run_folder_gets_one_line(root, capsys) -> None:
    assert [p.relative_to(root).as_posix() for p in find_runs(root)] == [
        "broken", "gcn-flow-linear-cpu-s0", "sweeps/enc/gru-s1-0123abcd"]
    assert main(["runs", str(root)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == f"3 run folders under {root}" and lines[1].split()[:3] == ["run", "encoder", "model"]
    by_run = {line.split()[0]: line for line in lines[3:]}
    assert set(by_run) == {"broken", "gcn-flow-linear-cpu-s0", "sweeps/enc/gru-s1-0123abcd"}
    assert by_run["gcn-flow-linear-cpu-s0"].split()[:8] == ["gcn-flow-linear-cpu-s0", "gcn", "flow", "linear",
                                                            "cpu", "0", "3", "1.25"]
    assert by_run["gcn-flow-linear-cpu-s0"].endswith(
        "train 0.61 (64) val 0.52 [0.40, 0.63] (64); splitval-ode_steps100: val 0.55 (64)")  # 0.61 x 64: no count
    assert by_run["sweeps/enc/gru-s1-0123abcd"].split()[1:8] == ["gru", "flow-mlp", "dubins", "cpu", "1", "2", "2"]
    assert by_run["broken"].split() == ["broken", *["?"] * 5, "?", "?", "?"]
    assert "Traceback" not in out


def test_classical_runs_checkpoint_epochs_and_unreadable_parts(tmp_path) -> None:
    import torch

    grad = tmp_path / "grad-linear-s0"
    grad.mkdir()
    (grad / "config.yaml").write_text(yaml.safe_dump({"method": {"name": "grad", "iterations": 50},
                                                      "env": {"name": "linear"}, "seed": 2}))
    results(grad / "results-splitval.json", val=(0.75, 8))
    (grad / "results-eval.json").write_text(json.dumps({"metrics": {"val": {"n_specs": 8}}}))  # no rate
    line = describe(grad, tmp_path)
    assert (line.encoder, line.model, line.env, line.scale, line.seed, line.epochs, line.best_val_loss) == (
        "-", "grad", "linear", "-", "2", "-", "-")
    assert line.satisfaction == "eval: ?; splitval: val 0.75 [0.41, 0.93] (8)"
    (grad / "eval-splitval-ood8.partial.json").write_text(json.dumps({"key": {"specs": [["val", 0]] * 5},
                                                                      "rows": [{}, {}]}))
    (grad / "eval.partial.json").write_text("{")
    assert describe(grad, tmp_path).satisfaction == (
        "eval: ?; splitval: val 0.75 [0.41, 0.93] (8); splitval-ood8: interrupted at 2 of 5 specs; interrupted at ?")

    run = trained(tmp_path / "ckpt", "gcn", "ddpm", "unet", "linear", 0, [])
    (run / "logs" / "metrics.csv").unlink()
    (run / "checkpoints").mkdir()
    torch.save({"epoch": 4, "state_dict": {"w": torch.zeros(1)}}, run / "checkpoints" / "last.ckpt")
    line = describe(run, tmp_path)
    assert (line.model, line.epochs, line.best_val_loss, line.satisfaction) == ("ddpm", "5", "-", "interrupted")
    (run / "checkpoints" / "last.ckpt").write_bytes(b"not a checkpoint")
    assert describe(run, tmp_path).epochs == "?"


def test_the_default_root_and_a_missing_one(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path))
    assert main(["runs"]) == 2
    assert capsys.readouterr().err.startswith(f"ablate runs: error: {tmp_path / 'runs'}: no such runs root")
    (tmp_path / "runs").mkdir()
    assert main(["runs"]) == 0
    assert capsys.readouterr().out.startswith("no run folders")
    trained(tmp_path / "runs" / "r", "gcn", "flow", "unet", "linear", 0, [1.0])
    assert main(["runs"]) == 0
    assert "1 run folder under" in capsys.readouterr().out


def test_export_copies_the_result_files_and_leaves_the_weights(root, tmp_path, capsys) -> None:
    b = root / "sweeps" / "enc" / "gru-s1-0123abcd"
    (b / "checkpoints").mkdir()
    (b / "checkpoints" / "last.ckpt").write_bytes(b"weights")
    (b / "eval.csv").write_text("split,nodes\nval,3\n")
    (b / "cell.json").write_text("{}")
    still_training = trained(root / "sweeps" / "enc" / "gcn-s1-4567cdef", "gcn", "flow", "mlp", "dubins", 1, [3.0])
    for name, evaluated in (("cem-s0", True), ("grad-s0", False)):  # classical cells: no fit, no results.json
        (root / "sweeps" / "envs" / name).mkdir(parents=True)
        (root / "sweeps" / "envs" / name / "config.yaml").write_text(yaml.safe_dump(
            {"method": {"name": name[:-3]}, "env": {"name": "linear"}, "seed": 0}))
        if evaluated:
            results(root / "sweeps" / "envs" / name / "results-eval.json", val=(0.9, 256))
    dest = tmp_path / "exported"
    assert main(["runs", str(root), "--export", str(dest)]) == 0
    out = capsys.readouterr().out
    assert "of 4 finished runs copied to" in out and "(2 unfinished left out)" in out, out
    assert (dest / "sweeps" / "envs" / "cem-s0" / "results-eval.json").exists()
    assert not (dest / "sweeps" / "envs" / "grad-s0").exists()
    assert not (dest / still_training.relative_to(root)).exists()  # exported once it has results
    shutil.rmtree(still_training)
    shutil.rmtree(root / "sweeps" / "envs" / "grad-s0")
    copied = sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file())
    assert "sweeps/enc/gru-s1-0123abcd/eval.csv" in copied and "sweeps/enc/gru-s1-0123abcd/cell.json" in copied
    assert "gcn-flow-linear-cpu-s0/results-splitval-ode_steps100.json" in copied
    assert "gcn-flow-linear-cpu-s0/logs/metrics.csv" in copied
    assert not [p for p in copied if p.endswith(".ckpt") or "wandb" in p or p.endswith(".partial")]
    assert (dest / "gcn-flow-linear-cpu-s0" / "results.json").read_text() == (
        root / "gcn-flow-linear-cpu-s0" / "results.json").read_text()
    assert [line.split()[0] for line in main_lines(dest, capsys)] == [line.split()[0] for line in main_lines(root, capsys)]


def main_lines(root: Path, capsys) -> list[str]:
    assert main(["runs", str(root)]) == 0
    return capsys.readouterr().out.splitlines()[2:]


def test_export_into_the_runs_root_is_refused(root, capsys) -> None:
    assert main(["runs", str(root), "--export", str(root / "copy")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "outside the runs root" in err, err


def test_interrupted_runs_and_evaluations_are_told_from_live_ones(tmp_path, capsys) -> None:
    """No results and no live writer: interrupted. A live writer (one holding the run's lock,
    as ablate fit and ablate eval do): training, evaluating."""
    from ablate import folder_lock, run_folder

    root = tmp_path / "runs"
    live = trained(root / "live", "gcn", "flow", "unet", "linear", 0, [2.0])
    stopped = trained(root / "stopped", "gcn", "flow", "unet", "linear", 1, [2.0])
    done = trained(root / "done", "gcn", "flow", "unet", "linear", 2, [2.0])
    results(done / "results.json", val=(0.5, 4))
    for folder in (live, done):
        (folder / "eval-ood3.partial.json").write_text(json.dumps({"key": {"specs": [["val", 0]] * 4},
                                                                   "rows": [{}]}))
    with folder_lock.hold(live / run_folder.LOCK, "busy"):
        assert describe(live, root).satisfaction == "training; ood3: evaluating, 1 of 4 specs"
        assert main(["runs", str(root)]) == 0
        out = capsys.readouterr().out
    assert describe(live, root).satisfaction == "interrupted; ood3: interrupted at 1 of 4 specs"  # lock released
    assert describe(stopped, root).satisfaction == "interrupted"
    assert describe(done, root).satisfaction == "val 0.50 [0.15, 0.85] (4); ood3: interrupted at 1 of 4 specs"
    lines = {line.split()[0]: line for line in out.splitlines()[3:]}
    assert lines["live"].endswith("training; ood3: evaluating, 1 of 4 specs")
    assert lines["stopped"].endswith("interrupted")
    assert out.splitlines()[-1].startswith("2 interrupted: continue a training with ablate fit --from ")
    classical = root / "grad-s0"
    classical.mkdir()
    (classical / "config.yaml").write_text(yaml.safe_dump({"method": {"name": "grad"}, "env": {"name": "linear"}}))
    assert describe(classical, root).satisfaction == "interrupted"
    with folder_lock.hold(classical / run_folder.LOCK, "busy"):
        assert describe(classical, root).satisfaction == "evaluating"


def test_rates_carry_their_wilson_interval() -> None:
    from test_stats import wilson_by_hand

    from ablate.rates import with_interval

    for k, n in ((33, 64), (0, 10), (10, 10), (1, 3)):
        low, high = wilson_by_hand(k, n)
        assert with_interval(k / n, n) == f"{k / n:.3f} [{low:.2f}, {high:.2f}]"
    assert with_interval(0.61, 64) == "0.610"  # not a count of 64: a mean, no interval


def test_diff_lists_the_settings_that_differ(tmp_path, capsys) -> None:
    a = trained(tmp_path / "a", "gcn", "flow", "unet", "linear", 0, [1.0])
    b = trained(tmp_path / "b", "gru", "flow", "mlp", "linear", 0, [1.0])
    assert main(["runs", "--diff", str(a), str(b)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "2 settings differ" and lines[1].split() == ["setting", str(a), str(b)]
    assert [line.split() for line in lines[3:]] == [["encoder.name", "gcn", "gru"], ["model.net", "unet", "mlp"]]
    assert main(["runs", "--diff", str(a), str(a)]) == 0
    assert capsys.readouterr().out.strip().endswith("the same settings")
    assert main(["runs", "--diff", str(a), str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none/config.yaml: no such file" in err
