"""Progress for log files: one line per epoch and about ten lines per evaluation when stderr is
not a terminal; the final rates printed once."""

from __future__ import annotations

import logging

import pytest

from ablate import progress
from ablate.cli import main

SMALL = ["encoder.hidden=16", "encoder.out_dim=16", "model.dim=8", "model.x0_dim=8"]


def test_durations_read_as_people_write_them():
    assert [progress.duration(s) for s in (0, 59.4, 75, 3599, 4000)] == ["0s", "59s", "1m15s", "59m59s", "1h06m"]


def test_tracked_work_logs_a_line_every_tenth_and_at_the_end_without_a_terminal(monkeypatch, caplog):
    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        assert list(progress.tracked(range(95), 95, "eval x", "spec")) == list(range(95))
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 11 and lines[0].startswith("eval x: 9/95 specs, ") and lines[-1].startswith("eval x: 95/95")
    assert all("s/spec, elapsed " in line and ", eta " in line for line in lines)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        assert list(progress.tracked(range(3), 3, "quiet", "spec", enabled=False)) == [0, 1, 2]
    assert not caplog.records


def test_work_in_uneven_pieces_logs_about_ten_lines_from_where_it_resumed(monkeypatch, caplog):
    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        counter = progress.Counter(1000, "ablate data linear", "spec", initial=200)
        for n in [64] * 12 + [32]:  # 800 specs left, in shards of 64 and a last one of 32
            counter.update(n)
        counter.close()
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("ablate data linear: 328/1000 specs, ") and lines[-1].startswith(
        "ablate data linear: 1000/1000 specs, ")
    assert 8 <= len(lines) <= 11 and all(" specs/s, elapsed " in line and ", eta " in line for line in lines)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        quiet = progress.Counter(10, "quiet", "spec", enabled=False)
        quiet.update(10)
    assert not caplog.records


def test_a_fit_into_a_log_file_prints_one_line_per_epoch_and_its_rates_once(tiny_data, tmp_path, capsys, caplog):
    args = ["fit", f"data.path={tiny_data}", f"run.dir={tmp_path / 'run'}", "trainer.max_epochs=2", "logger.wandb=disabled",
            "eval.n_specs=1", "eval.samples=2", "eval.ode_steps=1", "trainer.batch_size=8", *SMALL]
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        assert main(args) == 0
    epochs = [r.getMessage() for r in caplog.records if r.getMessage().startswith("epoch ")]
    assert [line.split("  ")[0] for line in epochs] == ["epoch 1/2", "epoch 2/2"]
    assert all(" loss " in line and " val " in line and " eta " in line for line in epochs)
    assert any(r.getMessage().startswith("eval learned: 2/2 specs") for r in caplog.records)
    out = capsys.readouterr()
    assert (out.out + out.err).count("train: satisfaction") == 1


def test_the_summary_gives_the_progress_lines_seconds_per_spec(monkeypatch, caplog) -> None:
    """Work after planning (here a slow paper's score) counts in seconds_total, as in the
    progress line's rate; ``seconds`` stays planning alone."""
    import time

    import numpy as np
    import torch

    import envs
    from ablate import evaluate as ev
    from ablate.cli.fit import _seconds
    from ablate.methods.base import Plans

    class Quick:
        name, device = "quick", torch.device("cpu")

        def plan(self, formula, x0, generator, also_keep=None) -> Plans:
            controls = torch.zeros(2, env.horizon, env.control_dim)
            return Plans(controls, env.rollout(x0[None].expand(2, -1), controls))

    def slow_score(*args):
        time.sleep(0.3)
        return torch.zeros(2)

    env = envs.make("linear")
    monkeypatch.setattr(progress, "on_terminal", lambda: False)
    monkeypatch.setattr(ev, "paper_scores", slow_score)
    items = [ev.EvalSpec(i, "F[0,20] circle(0.5, 0.5, 0.4)", 0, "val", np.zeros(2, dtype=np.float32)) for i in range(3)]
    with caplog.at_level(logging.INFO, logger="ablate.progress"):
        summary = ev.summarize(ev.evaluate(Quick(), env, items, seed=0))["val"]
    rate = float(caplog.records[-1].getMessage().split(", ")[1].split()[0])  # "3/3 specs, 0.30 s/spec, ..."
    assert summary["seconds_total_mean"] == pytest.approx(rate, abs=0.01) and rate >= 0.3
    assert summary["seconds_median"] < 0.3 <= summary["seconds_total_mean"]
    assert _seconds(summary).startswith(f"{summary['seconds_total_mean']:.3f} s/spec (planning ")
    assert _seconds({"seconds_median": 0.5}) == "planning 0.500 s/spec median"  # results from before
