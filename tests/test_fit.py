"""Configs, the Planner over every encoder x backbone, the evaluation protocol, and a tiny
end-to-end fit + eval + resume through the CLI."""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

import backbones
import encoders
import envs
from ablate.cli import main
from ablate.config import CONFIG_DIR, ConfigError, compose
from ablate.data.module import STLDataModule, load_dataset
from ablate.evaluate import eval_specs, evaluate, summarize
from ablate.fit import build_planner, checkpoint_callbacks, load_run, run_dir
from ablate.methods import Method, Plans
from ablate.planner import paper_schedule
from ablate.stl import parse

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]


SCALES = {"cpu": 40, "study": 150, "paper": 1000}  # each preset's max_epochs


def test_every_scale_preset_is_listed_here() -> None:
    assert sorted(p.stem for p in (CONFIG_DIR / "scale").glob("*.yaml")) == sorted(SCALES)


@pytest.mark.parametrize("encoder,backbone,env,scale", [
    *itertools.product(sorted(encoders.ENCODERS), sorted(backbones.BACKBONES), sorted(envs.ENVS), ["cpu"]),
    *itertools.product(["gcn"], sorted(backbones.BACKBONES), sorted(envs.ENVS), sorted(set(SCALES) - {"cpu"}))])
def test_every_config_composes(encoder, backbone, env, scale) -> None:
    cfg = compose([f"encoder={encoder}", f"backbone={backbone}", f"env={env}", f"scale={scale}"])
    assert (cfg.encoder.name, cfg.backbone.name, cfg.env.name, cfg.scale) == (encoder, backbone, env, scale)
    assert cfg.trainer.max_epochs == SCALES[scale]


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"unknown encoder 'gnn'; choose one of \[.*'gcn', .*'treelstm', 'treelstm_hop'\]"):
        compose(["encoder=gnn"])
    with pytest.raises(ConfigError, match="did you mean 'trainer.max_epochs'"):
        compose(["trainer.max_epoch=3"])
    with pytest.raises(ConfigError, match="did you mean 'encoder.hidden'"):
        compose(["encoder=gru", "encoder.hiden=3"])
    with pytest.raises(ConfigError, match="eval.samples=many: expected int"):
        compose(["eval.samples=many"])
    assert compose(["encoder=treelstm", "encoder.hidden=128"]).encoder.hidden == 128
    assert compose(["optim.lr=1"]).optim.lr == 1  # an int where a float is expected is fine


def test_the_network_is_a_model_key_and_names_the_run(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path))
    assert compose([]).model.net == "unet"
    assert run_dir(compose([])).name == "gcn-flow-linear-cpu-s0"  # unchanged for the U-Net
    assert run_dir(compose(["model.net=mlp", "backbone=ddpm"])).name == "gcn-ddpm-mlp-linear-cpu-s0"
    with pytest.raises(ConfigError, match=r"model.net=cnn: unknown network; choose one of \['mlp', 'unet'\]"):
        compose(["model.net=cnn"])


def test_mlp_fit_and_runs_saved_before_model_net_load(tiny_data, tmp_path) -> None:
    common = [f"data.path={tiny_data}", "trainer.max_epochs=1", "logger.wandb=disabled", "eval.n_specs=1",
              "eval.samples=2", "eval.ode_steps=1", "eval.splits=[val]", "trainer.batch_size=8", *SMALL]
    assert main(["fit", "model.net=mlp", f"run.dir={tmp_path / 'mlp'}", *common]) == 0
    assert type(load_run(tmp_path / "mlp")[1].backbone.net).__name__ == "TrajectoryMLP"
    assert main(["fit", f"run.dir={tmp_path / 'old'}", *common]) == 0
    config = OmegaConf.load(tmp_path / "old" / "config.yaml")
    del config.model["net"]  # as written before model.net existed
    OmegaConf.save(config, tmp_path / "old" / "config.yaml")
    cfg, planner, _ = load_run(tmp_path / "old")
    assert cfg.model.net == "unet" and type(planner.backbone.net).__name__ == "TemporalUNet"


def test_paper_schedule() -> None:
    lr, final, total = 5e-4, 5e-5, 1000
    values = [paper_schedule(s, total, lr, final, 0.9) * lr for s in range(total)]
    assert values[0] == pytest.approx(lr)
    assert values[450] == pytest.approx((lr + final) / 2)  # half way through the cosine
    assert values[900] == pytest.approx(final) and values[999] == pytest.approx(final)
    assert all(a >= b - 1e-15 for a, b in zip(values, values[1:]))


FORMULAS = [
    "!circle(0, 0, 1) U[0,30] circle(2, 2, 0.5) & G[0,63] !circle(-2, 0, 1)",
    "F[0,20] G[0,5] circle(1, 1, 0.6) | F[30,60] circle(-3, 3, 0.5)",
    "F[2,30] (circle(3, -3, 0.5) & F[0,10] circle(-3, -3, 0.5))",
]


@pytest.mark.parametrize("encoder,backbone", itertools.product(sorted(encoders.ENCODERS), sorted(backbones.BACKBONES)))
def test_planner_trains_and_samples_for_every_pairing(encoder, backbone, tiny_data) -> None:
    manifest, _, _ = load_dataset(tiny_data)
    cfg = compose([f"encoder={encoder}", f"backbone={backbone}", *SMALL])
    planner, env = build_planner(cfg, manifest["stats"])
    enc = planner.encoder
    batch = {"cond": enc.collate([enc.featurize(parse(f)) for f in FORMULAS]),
             "controls": torch.randn(3, 64, 2), "states": torch.randn(3, 65, 2)}
    batch["x0"] = batch["states"][:, 0]
    loss = planner.backbone.loss(planner.rows(batch), planner.condition(batch["cond"], batch["x0"]))
    loss.backward()
    assert torch.isfinite(loss)
    grads = [p.grad for p in planner.parameters() if p.requires_grad]
    assert all(g is None or torch.isfinite(g).all() for g in grads)
    assert sum(g is not None and g.abs().sum() > 0 for g in grads) >= 0.8 * len(grads)
    one = enc.collate([enc.featurize(parse(FORMULAS[0]))])
    controls, states = planner.sample(one, torch.tensor([1.0, -1.0]), samples=5, steps=2)
    assert controls.shape == (5, 64, 2) and states.shape == (5, 65, 2)
    assert torch.equal(states[:, 0], torch.tensor([[1.0, -1.0]]).expand(5, 2))


class DemoMethod(Method):
    """A stand-in method that 'plans' a specification's stored demonstration (controls) and
    predicts states far from anything: the protocol must score the rollout, not the states."""

    name = "demo"

    def __init__(self, demos: dict, samples: int) -> None:
        self.demos, self.samples = demos, samples

    def plan(self, formula, x0, generator, also_keep=None) -> Plans:
        row = int(np.nonzero(np.all(self.demos["x0"] == x0.numpy(), axis=1))[0][0])
        controls = torch.from_numpy(self.demos["controls"][row]).float()[None].expand(self.samples, -1, -1)
        return Plans(controls, torch.full((self.samples, 65, 2), 99.0))


def test_evaluation_scores_rollouts_of_the_planned_controls(tiny_data) -> None:
    _, specs, demos = load_dataset(tiny_data)
    items = eval_specs(specs, demos, "train", 100) + eval_specs(specs, demos, "val", 100)
    assert {it.split for it in items} == {"train", "val"} and len(items) == len(set(demos["spec_index"].tolist()))
    env = envs.make("linear")
    rows = evaluate(DemoMethod(demos, samples=3), env, items, progress=False)
    assert all(r["satisfied"] and not r["satisfied_predicted"] for r in rows)
    for r in rows:  # the best rollout is the demo itself: its stored robustness
        stored = demos["robustness"][np.nonzero(demos["spec_index"] == r["spec"])[0][0]]
        assert r["best_rho"] == pytest.approx(stored, abs=1e-4)
    summary = summarize(rows)
    assert summary["train"]["satisfaction"] == 1.0 and summary["val"]["satisfaction_predicted_states"] == 0.0
    assert set(summary["train"]["per_template"]) <= {"single", "multi", "sequential", "partial"}


def test_fit_eval_and_resume_end_to_end(tiny_data, tmp_path, capsys) -> None:
    run_dir = tmp_path / "run"
    args = ["fit", f"data.path={tiny_data}", f"run.dir={run_dir}", "trainer.max_epochs=1", "logger.wandb=disabled",
            "eval.n_specs=2", "eval.samples=4", "eval.ode_steps=2", "trainer.batch_size=8", *SMALL]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "train: satisfaction" in out and f"run: {run_dir}" in out
    for name in ("config.yaml", "git.txt", "stats.json", "logs/metrics.csv", "checkpoints/last.ckpt",
                 "checkpoints/best.ckpt", "results.json", "eval.csv"):
        assert (run_dir / name).exists(), name
    assert OmegaConf.load(run_dir / "config.yaml").data.path == str(tiny_data)
    results = json.loads((run_dir / "results.json").read_text())
    for split in ("train", "val"):
        m = results["metrics"][split]
        assert m["n_specs"] == 2 and 0 <= m["satisfaction"] <= 1 and m["seconds_median"] > 0
        assert 0 <= m["satisfaction_paper"] <= 1  # the reference's score, beside ours
    weights = torch.load(run_dir / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    encoder = sum(v.numel() for k, v in weights.items() if k.startswith("encoder."))
    assert results["model"]["encoder_parameters"] == encoder
    assert results["model"]["planner_parameters"] > results["model"]["encoder_parameters"] > 0
    with open(run_dir / "eval.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {"best_rho", "best_rho_predicted", "best_rho_paper", "seconds"} <= set(rows[0])
    # eval of the saved run with other settings
    assert main(["eval", f"run={run_dir}", "split=val", "n_specs=1", "samples=2", "ode_steps=1"]) == 0
    summary = capsys.readouterr().out.splitlines()[0]  # names its settings; the rate with its interval
    assert summary.startswith("val: satisfaction ") and "with split=val n_specs=1 samples=2 ode_steps=1;" in summary
    assert "(95% Wilson) over 1 specs" in summary and " s/spec (planning " in summary
    tagged = json.loads((run_dir / "results-splitval-n_specs1-samples2-ode_steps1.json").read_text())
    assert list(tagged["metrics"]) == ["val"] and tagged["eval"]["samples"] == 2
    assert main(["eval", f"run={run_dir}", "sample=2"]) == 2
    assert "did you mean 'samples'" in capsys.readouterr().err
    # plan for a typed specification: a PNG and the best robustness
    assert main(["plan", FORMULAS[1], f"run={run_dir}", "x0=[1,1]", "samples=4", "ode_steps=1"]) == 0
    assert "best robustness" in capsys.readouterr().out
    assert (run_dir / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plan", FORMULAS[1], f"run={run_dir}", "x0=[1,1,1]"]) == 2
    assert "x0 needs 2 numbers (x, y) for linear, got 3" in capsys.readouterr().err
    assert main(["plan", "F[0,3] circle(1, 1", f"run={run_dir}", "x0=[1,1]"]) == 2
    assert "column" in capsys.readouterr().err
    # resume continues from the last checkpoint: epoch 1 is trained, epoch 0 is not redone
    assert main([*args, "trainer.max_epochs=2", "run.resume=true"]) == 0
    epochs = [float(r["epoch"]) for r in csv.DictReader(open(run_dir / "logs" / "metrics.csv")) if r.get("epoch")]
    assert max(epochs) == 1 and math.isfinite(max(epochs))


def test_data_module_uses_the_encoders_featurisation(tiny_data) -> None:
    enc = encoders.make("treelstm", hidden=8, out_dim=8)
    dm = STLDataModule(tiny_data, batch_size=4, featurize=type(enc).featurize, collate=type(enc).collate)
    batch = next(iter(dm.train_dataloader()))
    assert enc(batch["cond"]).shape == (len(batch["x0"]), 8)


def test_two_fits_in_one_process_log_to_their_own_wandb_runs(tiny_data, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("WANDB_SILENT", "true")
    folders = [tmp_path / "a", tmp_path / "b"]
    for folder in folders:
        args = ["fit", f"data.path={tiny_data}", f"run.dir={folder}", "trainer.max_epochs=1", "logger.wandb=offline",
                "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1", "trainer.batch_size=8", *SMALL]
        assert main(args) == 0
    runs = [sorted(p.name for p in (folder / "wandb").glob("offline-run-*")) for folder in folders]
    assert all(len(r) == 1 for r in runs) and runs[0] != runs[1]


class _WorseningModule(L.LightningModule):
    """A toy model whose val loss rises every epoch: the best epoch is the first."""

    def __init__(self) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))

    def training_step(self, batch, batch_idx):
        return (self.w - 1).square().sum()

    def validation_step(self, batch, batch_idx):
        self.log("val/loss", float(self.current_epoch))

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def test_last_checkpoint_is_the_last_epoch_even_when_val_loss_worsens(tmp_path) -> None:
    loader = torch.utils.data.DataLoader(torch.zeros(4, 1), batch_size=2)
    trainer = L.Trainer(max_epochs=3, callbacks=checkpoint_callbacks(tmp_path), logger=False,
                        enable_progress_bar=False, enable_model_summary=False, default_root_dir=tmp_path)
    trainer.fit(_WorseningModule(), loader, loader)
    read = {n: torch.load(tmp_path / "checkpoints" / f"{n}.ckpt", weights_only=True) for n in ("best", "last")}
    assert read["best"]["epoch"] == 0
    assert read["last"]["epoch"] == 2 and read["last"]["global_step"] == 6
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]


def test_validation_every_n_epochs_keeps_last_checkpoint_every_epoch(tiny_data, tmp_path, capsys) -> None:
    run_dir = tmp_path / "run"
    args = ["fit", f"data.path={tiny_data}", f"run.dir={run_dir}", "trainer.max_epochs=3", "logger.wandb=disabled",
            "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1", "trainer.batch_size=8", *SMALL]
    assert main([*args, "trainer.val_every_n_epochs=2", "trainer.log_every_n_steps=1"]) == 0
    with open(run_dir / "logs" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted({int(float(r["epoch"])) for r in rows if r.get("val/loss")}) == [1]  # after the 2nd epoch only
    assert {int(float(r["epoch"])) for r in rows if r.get("train/loss")} == {0, 1, 2}  # logged every step
    read = {n: torch.load(run_dir / "checkpoints" / f"{n}.ckpt", weights_only=True) for n in ("best", "last")}
    assert read["best"]["epoch"] == 1 and read["last"]["epoch"] == 2
    capsys.readouterr()
    for bad, message in (("0", "trainer.val_every_n_epochs=0: must be >= 1"),
                         ("true", "trainer.val_every_n_epochs=true: expected int")):
        assert main([*args, f"run.dir={tmp_path / 'bad'}", f"trainer.val_every_n_epochs={bad}"]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / "bad").exists()  # refused before the run folder is made


@pytest.mark.heavy(41)
def test_two_process_ddp_fit_trains_together_and_evaluates_once(tiny_data, tmp_path) -> None:
    """``trainer.devices=2`` on the CPU: Lightning's DDP starts a second process running the
    same command; both train, only rank 0 evaluates and reports (a subprocess: DDP re-runs
    the command line, which must be ``ablate fit``, not pytest)."""
    repo = Path(__file__).resolve().parents[1]
    run_dir = tmp_path / "ddp"
    command = [sys.executable, "-m", "ablate", "fit", f"data.path={tiny_data}", f"run.dir={run_dir}",
               "trainer.accelerator=cpu", "trainer.devices=2", "trainer.max_epochs=2", "trainer.batch_size=4",
               "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=4", "eval.ode_steps=2", *SMALL]
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    env.update(PYTHONPATH=str(repo), ABLATE_THREADS="2")  # as on 2 cores: each process gets 1
    out = subprocess.run(command, cwd=repo, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    for rank in (0, 1):  # not 2 each: two processes of 2 threads on 2 cores ran 2.3x slower
        assert f"DDP on the CPU: 2 processes, rank {rank} trains with 1 torch thread(s)" in out.stdout, out.stdout
    assert out.stdout.count(f"run: {run_dir}") == 1  # one report, from rank 0
    assert "train: satisfaction" in out.stdout and "val: satisfaction" in out.stdout
    with open(run_dir / "eval.csv") as f:
        assert len(list(csv.DictReader(f))) == 4  # 2 train + 2 val specifications, written once
    with open(run_dir / "logs" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert max(float(r["epoch"]) for r in rows if r.get("epoch")) == 1
    assert any(r.get("val/loss") for r in rows)
    state = torch.load(run_dir / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert state["epoch"] == 1


def test_fit_from_a_run_composes_its_settings_again(tmp_path, capsys):
    """--from RUN: the saved run's choices and changed keys, then the overrides after it win;
    a group chosen anew drops the old group's keys."""
    from omegaconf import OmegaConf

    from ablate.cli.fit import from_run
    from ablate.config import compose

    saved = compose(["encoder=gat", "encoder.heads=2", "trainer.max_epochs=7", "scale=cpu", f"run.dir={tmp_path}",
                     "run.resume=true", "data.path=/somewhere"])
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    again = compose(from_run(str(tmp_path), []))
    assert OmegaConf.to_container(again) == {**OmegaConf.to_container(saved), "run": {**saved.run, "resume": False}}
    other = compose(from_run(str(tmp_path), ["encoder=gru", "trainer.max_epochs=2", "data.n_specs=50"]))
    assert other.encoder.name == "gru" and other.encoder.hidden == compose(["encoder=gru"]).encoder.hidden
    assert other.trainer.max_epochs == 2 and other.data.path == "" and other.run.dir == str(tmp_path)
    assert "heads" not in other.encoder
    with pytest.raises(FileNotFoundError, match="no config.yaml there"):
        from_run(str(tmp_path / "none"), [])
