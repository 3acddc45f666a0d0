"""``ablate fit protocol=paper`` end to end on every env (#41): the reference's data settings
build a dataset, the reference's encoder sizes train, and the fit's evaluation carries both
scores (ours on the executed rollout, the reference's on the predicted states). Linear runs
in the default suite; the other envs, whose demonstrations take seconds each, under ``-m slow``."""

import json
import math

import pytest
from omegaconf import OmegaConf

from ablate.cli import main

EXTRA = {"pointmaze": "gymnasium_robotics", "antmaze": "gymnasium_robotics", "panda": "pybullet"}
TINY = ["data.n_specs=8", "data.workers=1", "trainer.max_epochs=1", "trainer.batch_size=8",
        "model.dim=8", "model.x0_dim=8", "logger.wandb=disabled", "eval.n_specs=2", "eval.samples=4",
        "eval.ode_steps=2"]


def fit_at_paper_protocol(env: str, tmp_path, monkeypatch) -> tuple[dict, dict]:
    """The run's results and its composed settings."""
    if env in EXTRA:
        pytest.importorskip(EXTRA[env])
    monkeypatch.setenv("ABLATE_HOME", str(tmp_path))
    assert main(["fit", "protocol=paper", f"env={env}", f"run.dir={tmp_path / 'run'}", *TINY]) == 0
    config = OmegaConf.to_container(OmegaConf.load(tmp_path / "run" / "config.yaml"))
    return json.loads((tmp_path / "run" / "results.json").read_text()), config


def check_both_scores(results: dict, config: dict) -> None:
    assert config["protocol"] == "paper" and config["eval"]["shuffle_operands"] is True
    assert results["eval"]["shuffle_operands"] is True  # what the evaluation ran with
    for split in ("train", "val"):
        metrics = results["metrics"][split]
        for key in ("satisfaction", "satisfaction_paper"):
            assert 0.0 <= metrics[key] <= 1.0 and not math.isnan(metrics[key]), (split, key)
    assert results["model"]["encoder_parameters"] > 0


@pytest.mark.heavy(20)
def test_fit_at_paper_protocol_on_linear(tmp_path, monkeypatch) -> None:
    results, config = fit_at_paper_protocol("linear", tmp_path, monkeypatch)
    check_both_scores(results, config)
    assert config["data"]["template_ratios"] == [1, 3, 2, 4] and config["data"]["sequential_windows"] == "reference"
    assert config["encoder"]["layers"] == 5 and config["encoder"]["hidden"] == 256  # the reference's GCN


@pytest.mark.slow
@pytest.mark.parametrize("env", ["dubins", "pointmaze", "antmaze", "panda"])
def test_fit_at_paper_protocol_on_every_other_env(env, tmp_path, monkeypatch) -> None:
    check_both_scores(*fit_at_paper_protocol(env, tmp_path, monkeypatch))
