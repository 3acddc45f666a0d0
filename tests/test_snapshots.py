"""Learning-curve snapshots: ``trainer.snapshot_every_n_epochs`` keeps ``epoch-NNNN.ckpt``
files, and ``eval.checkpoint`` evaluates one of them (or best / last) instead of last."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import torch

from ablate.cli import main
from ablate.data.shards import read_json
from ablate.fit import load_run
from test_run_safety import fit_args, one_line_error


CHECKPOINT_LOG: list[str] = []  # what Lightning's checkpoint connector logged during the fit


class _Messages(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        CHECKPOINT_LOG.append(record.getMessage())


@pytest.fixture(scope="module")
def snapshot_run(tiny_data, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("runs") / "snap"
    logger, handler = logging.getLogger("lightning.pytorch.trainer.connectors.checkpoint_connector"), _Messages()
    level, logger.level = logger.level, logging.INFO
    logger.addHandler(handler)
    try:
        assert main(fit_args(tiny_data, folder, "trainer.max_epochs=4", "trainer.snapshot_every_n_epochs=2")) == 0
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    return folder


def test_snapshots_are_written_without_a_weights_only_notice(snapshot_run):
    """Lightning logs "`weights_only` was not set" for a save that does not say what it keeps."""
    assert not [m for m in CHECKPOINT_LOG if "weights_only" in m], CHECKPOINT_LOG


def weights(path: Path) -> dict:
    return torch.load(path, weights_only=True)["state_dict"]


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_snapshots_are_kept_every_n_epochs_counted_from_one(snapshot_run):
    kept = sorted(p.name for p in (snapshot_run / "checkpoints").glob("epoch-*.ckpt"))
    assert kept == ["epoch-0002.ckpt", "epoch-0004.ckpt"]
    folder = snapshot_run / "checkpoints"
    assert torch.load(folder / "epoch-0002.ckpt", weights_only=True)["epoch"] == 1  # Lightning's, from 0
    assert same(weights(folder / "epoch-0004.ckpt"), weights(folder / "last.ckpt"))
    assert not same(weights(folder / "epoch-0002.ckpt"), weights(folder / "last.ckpt"))


def test_no_snapshots_by_default(tiny_data, tmp_path):
    assert main(fit_args(tiny_data, tmp_path / "r", "trainer.max_epochs=2")) == 0
    assert not list((tmp_path / "r" / "checkpoints").glob("epoch-*.ckpt"))


@pytest.mark.parametrize("name", ["epoch-0002", "best", "last"])
def test_eval_checkpoint_loads_those_weights(snapshot_run, name):
    cfg, planner, _ = load_run(snapshot_run, [f"checkpoint={name}"])
    assert cfg.eval.checkpoint == name
    expected = weights(snapshot_run / "checkpoints" / f"{name}.ckpt")
    got = {k: v for k, v in planner.state_dict().items() if k in expected}
    assert same(got, expected)


def test_eval_of_a_snapshot_writes_its_own_results_file(snapshot_run):
    assert main(["eval", f"run={snapshot_run}", "checkpoint=epoch-0002", "n_specs=1", "samples=2",
                 "ode_steps=1", "split=val"]) == 0
    tagged = [p for p in snapshot_run.glob("results*.json") if read_json(p)["eval"]["checkpoint"] == "epoch-0002"]
    assert len(tagged) == 1 and "checkpoint" in tagged[0].name  # its own file, beside fit's results.json


def test_a_missing_snapshot_is_one_line_listing_what_the_run_has(snapshot_run, capsys):
    assert main(["eval", f"run={snapshot_run}", "checkpoint=epoch-0003", "n_specs=1"]) == 2
    one_line_error(capsys, "epoch-0003.ckpt", "no such checkpoint", "epoch-0002, epoch-0004")


@pytest.mark.parametrize("value", ["../last", "epoch-3", "latest"])
def test_a_checkpoint_name_outside_last_best_epoch_nnnn_is_refused(snapshot_run, capsys, value):
    assert main(["eval", f"run={snapshot_run}", f"checkpoint={value}", "n_specs=1"]) == 2
    one_line_error(capsys, "eval.checkpoint", "last, best or epoch-NNNN")
